"""What actuators and sensors do to the design: each realism setting alone and all together,
on every method, and a Monte Carlo over the noise seed -- ``acm-design realism``.

The settings (:mod:`acm_design.simulation.realism`) at a documented, realistic level
(:data:`LEVELS`): the arm's effort limits (where its model file gives them), a 12-bit
encoder per motor turn, 0.1 mrad of noise on q, q̇ estimated through a 200 Hz filter, 1 %
of the samples dropped, samples up to 5 % of T late.  Every method of the experiments
file runs the payload environment (no delay) sampled at :data:`RATE_HZ`; each result
carries its status and the samples a limit changed or that were dropped.  Then the
proposed method with every setting on, over :data:`SEEDS` noise seeds: the failure
probability (diverged, max P_e above :data:`FAILURE_FACTOR` times the ideal sampled
run's, or a torque limit binding on more than :data:`LIMITED_SHARE` of the samples: a loop
chattering between its motors' limits, held only by them) with its Clopper-Pearson
interval.

Which assumption of Theorem 2.1 each setting breaks is stated with it
(:data:`BREAKS`): the theorem is about the continuous loop with the torque applied as
computed and the state measured exactly.  Whether the proposed method's run still stayed
inside the envelopes (2.17)-(2.18) is checked for every scenario and seed
(:func:`~acm_design.simulation.guarantees.theorem_check`), with its margin: the smallest
ratio of envelope to norm over the run (> 1: held; within :data:`MARGINAL` of 1:
marginal, not a verdict).
"""

from __future__ import annotations

import multiprocessing
import signal
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from acm_design.analysis.design_files import load_design_file
from acm_design.analysis.environments import UncertaintyStore
from acm_design.errors import InputError
from acm_design.files import JsonDocument
from acm_design.simulation.codegen import STORE
from acm_design.simulation.guarantees import theorem_check
from acm_design.simulation.realism import LIMITED_SHARE, realism_for
from acm_design.simulation.simulate import Simulator
from acm_design.studies.montecarlo_stats import clopper_pearson

#: the controller's rate of every run [Hz] (the export's default)
RATE_HZ = 1000.0
#: each setting alone at its level, then all together ("all")
LEVELS = {
    "saturation": {"torque_limit": "effort"},
    "encoder": {"encoder_counts": 4096},
    "noise": {"q_noise": 1e-4},
    "velocity": {"velocity_cutoff_hz": 200.0},
    "drops": {"drop_probability": 0.01},
    "jitter": {"jitter": 0.05},
}
#: what each setting breaks of Theorem 2.1 (Section 2) and of the arm's model (Section 3)
BREAKS = {
    "saturation": "the torque (3.7) is applied as computed: the feedback linearisation "
    "and so the error system (3.16)-(3.17) hold only while no limit binds",
    "encoder": "the state x of (2.1) is measured exactly: quantisation adds a bounded "
    "measurement error the bounds (2.11)-(2.20) do not include",
    "noise": "the state x of (2.1) is measured exactly: noise adds a measurement error the "
    "bounds do not include",
    "velocity": "qdot is measured: the estimate's lag and noise enter the error system as "
    "an unmodelled disturbance",
    "drops": "the controller runs every period: a dropped sample holds the torque and the "
    "states one more period",
    "jitter": "the controller runs exactly every T (its discrete step and velocity estimate "
    "assume it): a late sample holds the old torque longer, a varying delay the bounds do not "
    "include",
}
#: noise seeds of the Monte Carlo with every setting on
SEEDS = 50
#: a run fails when it diverged or its max P_e exceeds this factor times the ideal run's
FAILURE_FACTOR = 2.0
#: the shipped design whose URDF arm the report also studies when its own arm is not one
URDF_DESIGN = "ur5_design"
#: an envelope margin within this of 1 is marginal (round-off), not held or broken
MARGINAL = 1e-6


@dataclass(frozen=True)
class RealismStudy(JsonDocument):
    """:func:`realism_study`'s result (the ``--json`` document; no NaN).

    Attributes
    ----------
    arm : str
        The arm's name.
    environment : str
        The environment every run uses.
    rate_hz : float
        The controller's rate.
    levels : dict
        Setting -> its options (:data:`LEVELS`), or None when the arm cannot have it
        (no effort limits in its file), with ``breaks`` (:data:`BREAKS`); the encoder's
        ``count_rad`` (one count of each joint [rad]: through its gear ratio, 1 when the
        arm's file gives none) and the saturation's ``torque_limit`` [N m].
    runs : dict
        Scenario (``ideal``, each setting, ``all``) -> method -> ``status``, ``max_pe``
        [mm] (None unless stable), ``ratio`` (over the ideal run's), ``samples_limited``,
        ``samples_dropped``, ``samples``, ``envelope`` (the proposed method's only, else None:
        ``verdict`` held / broken / marginal / diverged, ``margin``, the smallest
        envelope-to-norm ratio of (2.17)-(2.18) over the run, ``at_s``, its time,
        ``x_margin`` and ``theta_margin``, those of (2.17) and (2.18) alone; None when
        diverged).
    seeds : dict
        The Monte Carlo with every setting on: ``method``, ``samples``, ``failures``,
        ``failure_probability``, ``failure_ci95``, ``failure_factor``, ``limited_share``,
        ``max_pe``
        quantiles [mm], ``envelope_held`` (seeds whose run stayed inside the envelopes,
        margin above 1 + :data:`MARGINAL`).
    """

    arm: str
    environment: str
    rate_hz: float
    levels: dict
    runs: dict
    seeds: dict


def payload_environment(suite) -> str:
    """The study's environment: the first with a payload and no delay (one-line error)."""
    env = next((e.name for e in suite.environments.values() if e.payload and not e.delay), None)
    if env is None:
        raise InputError("the experiments file has no environment with a payload and no delay")
    return env


def realism_jobs(sim) -> list[tuple]:
    """``(key, build)`` of the compiled Functions the study runs (every method, sampled)."""
    env = payload_environment(sim.suite)
    jitter = realism_for(sim.model.arm, **LEVELS["jitter"])  # the split step's Functions too
    return [
        job
        for m in sim.suite.methods
        for job in sim.jobs(f"{m}/{env}", sample_rate=RATE_HZ, realism=jitter)
    ]


def _levels(arm) -> dict:
    """The settings this arm can have: saturation needs effort limits in its file."""
    out = {}
    for name, options in LEVELS.items():
        try:
            realism = realism_for(arm, **options)
        except InputError as exc:
            out[name] = {"options": None, "why_not": str(exc), "breaks": BREAKS[name]}
            continue
        out[name] = {"options": dict(options), "why_not": None, "breaks": BREAKS[name]}
        if realism.sensors.resolution is not None:  # what a count is on this arm's joints
            out[name]["count_rad"] = list(realism.sensors.resolution)
        if realism.hardware.torque_limit is not None:
            out[name]["torque_limit"] = list(realism.hardware.torque_limit)
    return out


def _run(sim, method: str, env: str, options: dict, seed: int = 0, store=None) -> dict:
    """One run's record (:attr:`RealismStudy.runs`); with ``store`` its envelope check."""
    name = f"{method}/{env}"
    res = sim.run(
        name, sample_rate=RATE_HZ, realism=realism_for(sim.model.arm, seed=seed, **options)
    )
    record = (res.sampling or {}).get("realism", {})
    stable = res.metrics is not None and res.unstable_at is None
    return {
        "status": res.status,
        "max_pe": float(res.metrics.max_pe) if stable else None,
        "samples_limited": record.get("samples_limited", 0),
        "samples_dropped": record.get("samples_dropped", 0),
        "samples": record.get("samples", 0),
        "envelope": None if store is None else _envelope(sim, name, res, stable, store),
    }


def failed(record: dict, ideal_pe: float | None) -> bool:
    """Whether a run failed (module doc): diverged, max P_e over :data:`FAILURE_FACTOR` x
    the ideal run's, or limited on more than :data:`LIMITED_SHARE` of its samples."""
    pe = record["max_pe"]
    if pe is None or ideal_pe is None or pe > FAILURE_FACTOR * ideal_pe:
        return True
    return record["samples_limited"] > LIMITED_SHARE * max(record["samples"], 1)


def _envelope(sim, name: str, res, stable: bool, store) -> dict:
    """Whether the run stayed inside (2.17)-(2.18), and by what margin (module doc)."""
    if not stable:
        return {
            "verdict": "diverged",
            "margin": None,
            "at_s": None,
            "x_margin": None,
            "theta_margin": None,
        }
    chk = theorem_check(sim, name, res, store=store)
    x_ratio = chk.x_bound / np.maximum(chk.x_norm, 1e-300)  # (2.17)
    theta_ratio = chk.theta_bound / np.maximum(chk.theta_error_norm, 1e-300)  # (2.18)
    ratio = np.minimum(x_ratio, theta_ratio)
    k = int(np.argmin(ratio))
    margin = float(ratio[k])
    if abs(margin - 1) <= MARGINAL:
        verdict = "marginal"
    else:
        verdict = "held" if margin > 1 else "broken"
    return {
        "verdict": verdict,
        "margin": margin,
        "at_s": float(chk.t[k]),
        "x_margin": float(np.min(x_ratio)),
        "theta_margin": float(np.min(theta_ratio)),
    }


def realism_study(sim, seeds: int = SEEDS, progress=None, store=None) -> RealismStudy:
    """Every method under each realism setting alone and all together (module doc).

    Parameters
    ----------
    sim : Simulator
        The design, its arm and settings.
    seeds : int
        Noise seeds of the Monte Carlo with every setting on (>= 1).
    progress : callable, optional
        ``progress(message)`` before each part.
    store : UncertaintyStore, optional
        The uncertainty constants of the envelope checks, if already computed.
    """
    say = progress or (lambda _m: None)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise InputError(f"--seeds = {seeds!r}: expected a whole number >= 1")
    suite = sim.suite
    store = store or UncertaintyStore()
    env = payload_environment(suite)
    levels = _levels(sim.model.arm)
    usable = {k: v["options"] for k, v in levels.items() if v["options"] is not None}
    scenarios = {
        "ideal": {},
        **usable,
        "all": {k: v for o in usable.values() for k, v in o.items()},
    }
    runs = {}
    for scenario, options in scenarios.items():
        say(f"realism: {scenario}")
        runs[scenario] = {
            m: _run(sim, m, env, options, store=store if m == suite.proposed else None)
            for m in suite.methods
        }
    for by_method in runs.values():
        for m, r in by_method.items():
            ideal = runs["ideal"][m]["max_pe"]
            r["ratio"] = None if r["max_pe"] is None or not ideal else r["max_pe"] / ideal
    say(f"realism: {seeds} noise seeds with every setting on")
    proposed = suite.proposed
    ideal = runs["ideal"][proposed]["max_pe"]
    seeded = [_run(sim, proposed, env, scenarios["all"], s, store) for s in range(seeds)]
    pes = [r["max_pe"] for r in seeded]
    failures = sum(1 for r in seeded if failed(r, ideal))
    stable = np.array([pe for pe in pes if pe is not None], dtype=float)
    lo, hi = clopper_pearson(failures, seeds)
    quantiles = (
        {f"q{int(q * 100)}": float(np.quantile(stable, q)) for q in (0.05, 0.5, 0.95)}
        if stable.size
        else None
    )
    return RealismStudy(
        arm=sim.model.arm.name,
        environment=env,
        rate_hz=RATE_HZ,
        levels=levels,
        runs=runs,
        seeds={
            "method": proposed,
            "samples": seeds,
            "failures": failures,
            "failure_probability": failures / seeds,
            "failure_ci95": [float(lo), float(hi)],
            "failure_factor": FAILURE_FACTOR,
            "limited_share": LIMITED_SHARE,
            "max_pe": quantiles,
            "envelope_held": sum(1 for r in seeded if r["envelope"]["verdict"] == "held"),
        },
    )


def study_documents(
    design, settings, toolchain, seeds: int, urdf: bool = False
) -> tuple[dict, dict | None]:
    """:func:`realism_study` of ``design``'s arm and (``urdf``), when that arm is not read
    from URDF, of :data:`URDF_DESIGN`'s (the UR5, read from URDF), as their JSON documents:
    what the
    report computes in a process of its own, beside its other sections
    (:func:`start_studies`)."""

    def simulator(d):
        return Simulator(
            design=d, settings=settings, toolchain=toolchain, compile=toolchain is not None
        )

    sims = [simulator(design)]
    if urdf and sims[0].model.arm.chain is None:
        sims.append(simulator(load_design_file(URDF_DESIGN)))
    # their libraries compiled ahead, one compiler per CPU, while the first study runs
    STORE.prefetch([job for sim in sims for job in realism_jobs(sim)], toolchain)
    docs = [realism_study(sim, seeds).to_json() for sim in sims]
    return docs[0], (docs[1] if len(docs) > 1 else None)


class StudyWorker:
    """:func:`study_documents` started in a worker process (spawned: nothing of the
    caller's CasADi objects is shared), a context manager: :meth:`result` waits for the
    documents, leaving the context (or :meth:`close`) stops it -- on an error or a signal
    of the caller's too."""

    def __init__(self, design, settings, toolchain, seeds: int, urdf: bool = False):
        self._pool = ProcessPoolExecutor(
            1, mp_context=multiprocessing.get_context("spawn"), initializer=_quiet_worker
        )
        self._future = self._pool.submit(study_documents, design, settings, toolchain, seeds, urdf)

    def __enter__(self) -> StudyWorker:
        return self

    def __exit__(self, *_exc) -> None:
        self.close()

    def result(self) -> tuple[dict, dict | None]:
        """The studies' documents (the worker's error raised here, as it was raised there)."""
        try:
            return self._future.result()
        finally:
            self.close()

    def close(self) -> None:
        """Stop the worker (a no-op once it has finished)."""
        self._future.cancel()
        for proc in list((getattr(self._pool, "_processes", None) or {}).values()):
            if proc.is_alive():
                proc.terminate()
        self._pool.shutdown(wait=False, cancel_futures=True)


def _quiet_worker() -> None:
    """The worker ignores SIGINT: a Ctrl-C reaches the whole process group, and the caller,
    which prints the one line, stops the worker itself (:meth:`StudyWorker.close`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def start_studies(sim, seeds: int, urdf: bool = False) -> StudyWorker:
    """The actuator-and-sensor studies of ``sim``'s design (and, with ``urdf``, a URDF
    arm's) started in a worker process, with ``sim``'s settings and toolchain
    (:func:`study_documents`)."""
    return StudyWorker(sim.design, sim.settings, sim.toolchain, seeds, urdf)
