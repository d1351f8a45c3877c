"""A Monte Carlo study's sampled-data runs: the controller at its rate, with actuators and
sensors (:mod:`acm_design.simulation.realism`), one drawn arm at a time.

A study with ``[montecarlo.sampling] rate_hz`` (``montecarlo --sample-rate``) runs every
sample through the sampled-data loop (:mod:`acm_design.simulation.sampled`, the exported
C's loop) instead of the compiled continuous-time batches; ``[montecarlo.realism]`` adds
the motors' limits and the encoders', noise, drops and jitter, each sample drawing them
from its own seed (:func:`sample_seed`), so a sample is reproducible alone.  Each run's
figures become a :class:`~acm_design.simulation.batch.RunMetrics` as the batches' do, its
envelope check of (2.17)-(2.18) computed from its signals (:func:`envelope_stats`) and,
with torque limits, the share of its samples they changed (a sample limited on more than
:data:`~acm_design.simulation.realism.LIMITED_SHARE` of them fails: a loop chattering
between its motors' limits).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from acm_design.controllers.base import ESTIMATE_STATE, FILTER_STATE
from acm_design.simulation.batch import RunMetrics
from acm_design.simulation.batch_graph import envelope_layout
from acm_design.simulation.realism import Realism, realism_for
from acm_design.simulation.sampled import execute_sampled, sample_steps, sampled_jobs


def study_realism(study, arm) -> Realism | None:
    """The study's actuators and sensors on ``arm`` (checked now, one-line errors); None
    for a continuous or an ideal sampled study."""
    if study.sample_rate is None or not study.realism:
        return None
    return realism_for(arm, **dict(study.realism))


def sample_seed(study_seed: int, index: int) -> int:
    """The sensor seed of sample ``index``: from ``SeedSequence([S, index])`` (its own, apart
    from the seed of its drawn arm)."""
    return int(np.random.SeedSequence([int(study_seed), int(index)]).generate_state(1)[0])


def check_sampling(study) -> None:
    """The study's rate has a whole number of steps h per period (one-line error)."""
    if study.sample_rate is not None:
        sample_steps(study.sample_rate, study.step, "sampling.rate_hz")


def sampled_study_jobs(study, specs, trajectory, realism) -> list[tuple]:
    """``(key, build)`` of the compiled Functions of every method's sampled runs."""
    M = sample_steps(study.sample_rate, study.step, "sampling.rate_hz")
    jitter = realism is not None and bool(realism.sensors.jitter)
    return [
        job
        for spec in specs
        for job in sampled_jobs(spec.controller, trajectory, study.discretization, M, jitter)
    ]


def seeded(study, realism: Realism | None, index: int) -> Realism | None:
    """``realism`` with sample ``index``'s sensor seed (:func:`sample_seed`)."""
    if realism is None:
        return None
    return replace(realism, sensors=replace(realism.sensors, seed=sample_seed(study.seed, index)))


def run_sampled(study, spec, index: int, trajectory, toolchain, realism, envelope) -> RunMetrics:
    """Sample ``index``'s run ``spec`` sampled-data (module doc), as a RunMetrics.

    ``envelope``: its packed envelope input (:func:`~acm_design.simulation.batch.envelope_input`)
    or None.
    """
    res = execute_sampled(
        spec,
        trajectory,
        study.sample_rate,
        study.discretization,
        toolchain,
        realism=seeded(study, realism, index),
    )
    stats = None
    if envelope is not None and res.metrics is not None:
        stats = envelope_stats(spec.controller, res.signals, envelope)
    record = (res.sampling or {}).get("realism")
    share = None
    if record is not None and realism.hardware.limits_torque:
        share = record["samples_limited"] / max(record["samples"], 1)
    return RunMetrics(
        name=spec.name,
        method=spec.controller.name,
        unstable_at=res.unstable_at,
        metrics=res.metrics,
        envelope=stats,
        delay_mode="sampled",
        friction=dict(spec.friction_info),
        limited_share=share,
    )


def envelope_stats(controller, signals: dict, envelope) -> dict | None:
    """Violations of (2.17)-(2.18) over a run's steps and the largest norm-to-envelope ratios.

    The envelopes ``d sqrt(1 + a exp(-2 mu (t - t0)))`` of the packed ``envelope`` input
    (:func:`~acm_design.simulation.batch_graph.envelope_layout`); None when inactive.
    """
    e = envelope_layout(controller).unpack(np.asarray(envelope, float).ravel())
    if not float(np.ravel(e["active"])[0]):
        return None
    t = signals["t"][0]
    grow = np.sqrt(1 + float(e["a"][0]) * np.exp(-2 * float(e["mu"][0]) * (t - float(e["t0"][0]))))
    x = np.linalg.norm(np.vstack([signals["e"], signals["edot"], signals[FILTER_STATE]]), axis=0)
    theta = np.asarray(e["theta"], float).reshape(-1, 1)
    th = np.linalg.norm(signals[ESTIMATE_STATE] - theta, axis=0)
    x_ratio, theta_ratio = x / (float(e["d1"][0]) * grow), th / (float(e["d2"][0]) * grow)
    return {
        "violations": int(np.sum((x_ratio > 1) | (theta_ratio > 1))),
        "x_ratio": float(np.max(x_ratio)),
        "theta_ratio": float(np.max(theta_ratio)),
    }
