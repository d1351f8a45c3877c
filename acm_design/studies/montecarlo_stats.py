"""A Monte Carlo study summarised (the folder it is written to and read back from:
:mod:`acm_design.outputs.montecarlo_folder`).

* :func:`clopper_pearson` -- the exact (Clopper-Pearson) interval of a
  failure probability;
* :func:`method_summary` -- per method: failure probability with its 95 %
  interval, quantiles of max P_e and peak torque, the worst sample, the
  assumption and envelope counts;
* :func:`summary_document` -- the JSON summary (schema
  ``acm-design-montecarlo/1``, below); the folder's ``samples.csv`` (one row
  per sample and method), figures, study and design files and ``run.json``
  are written by :func:`acm_design.outputs.montecarlo_folder.write_study`.

``montecarlo.json`` (deterministic: the same study gives the same file on any
engine, batch size and worker count)::

    schema    "acm-design-montecarlo/1"
    study     the study (the [montecarlo] table, resolved)
    design    experiments file, design set, model, trajectory
    checks    what "assumptions" and "envelope" mean (text)
    methods   per method: samples, stable, unstable, failures, tolerance_mm,
              marginal (the stable samples whose max_pe is within MARGINAL_RTOL of
              the tolerance: a failure verdict round-off may flip),
              failure_probability, failure_ci95 [low, high], quantiles
              {max_pe, peak_tau: {"5", "50", "95", "99"}; tau_max: one such
              per joint} over the stable samples (null without any), worst
              {index, reason, max_pe, unstable_at, drawn}, assumptions_held,
              envelope {checked, held, violated_with_assumptions,
              confirmed_violations: those also outside the envelope of analyze's
              guaranteed constants, the counterexamples to Theorem 2.1} (checked: the
              samples whose arm met the assumptions, possibly 0; null where the
              study does not check the envelope: a method without the Theorem
              2.1 states, or a study with delay or friction)

``run.json`` holds what differs between runs: engine, workers, batch, seconds,
runs per second.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.stats import beta

from acm_design.controllers import make_controller
from acm_design.errors import InputError
from acm_design.model.data_files import models_dir
from acm_design.simulation.realism import LIMITED_SHARE
from acm_design.studies.montecarlo_checks import envelope_applies

SCHEMA = "acm-design-montecarlo/1"
QUANTILES = (5, 50, 95, 99)
CONFIDENCE = 0.95
#: a sample whose max P_e is this close (relative) to the tolerance fails or not by
#: round-off: counted as ``marginal`` beside the failures (figures agree to ~1e-10)
MARGINAL_RTOL = 1e-6
FILES = {
    "summary": "montecarlo.json",
    "samples": "samples.csv",
    "study": "study.toml",
    "design": "design.toml",
    "run": "run.json",
    "experiments": "experiments.toml",  # a copy, when the experiments file is not a shipped one
}


def experiments_ref(source) -> str:
    """How a study folder names its experiments file: a shipped one by name, else the copy."""

    source = Path(source)
    shipped = models_dir() / source.name
    if source.resolve() == shipped.resolve():
        return source.stem  # found again on any machine (acm_design/models)
    return FILES["experiments"]  # copied into the folder by write_study


CHECKS = {
    "assumptions": (
        "Assumptions 3.1 (||D^-1 dD|| < 1) and 2.2 (Lemma 3.1) of each sample's arm against the "
        "nominal model, sampled at the study's check_points fixed (q, u) points of the design's "
        "search box: a sampled maximum, not a guaranteed one"
    ),
    "envelope": (
        "Theorem 2.1: the run is stable and ||x(t)|| <= (2.17), ||theta_hat(t) - theta|| <= "
        "(2.18) at every step, with c and theta (Lemma 3.2) from the same sampled constants; "
        "checked where both assumptions hold, for methods with states xf and theta_hat, and "
        "only without delay and friction (the theorem's model); the sampled constants are a "
        "sampled worst case, so each violation is re-checked against the envelope of the "
        "guaranteed constants analyze computes for that arm (dense sampling and IPOPT): only a "
        "confirmed violation is a counterexample"
    ),
}


def clopper_pearson(failures: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The exact two-sided interval of a binomial probability from ``failures`` of ``n``.

    ``[B(a/2; k, n-k+1), B(1-a/2; k+1, n-k)]`` with ``B`` the beta quantile and
    ``a = 1 - confidence``; 0 and 1 at the ends (k = 0, k = n).
    """
    if not 0 <= failures <= n or n < 1:
        raise InputError(f"clopper_pearson: {failures} failures of {n} samples")
    a = 1.0 - confidence
    low = 0.0 if failures == 0 else float(beta.ppf(a / 2, failures, n - failures + 1))
    high = 1.0 if failures == n else float(beta.ppf(1 - a / 2, failures + 1, n - failures))
    return low, high


def quantiles(values) -> dict | None:
    """``{"5": q5, "50": ..., "95": ..., "99": ...}`` (linear), None without values."""
    arr = np.asarray([v for v in values if v is not None], dtype=float)
    if arr.size == 0:
        return None
    return {str(p): float(np.quantile(arr, p / 100)) for p in QUANTILES}


def worst_sample(results) -> dict | None:
    """The earliest divergence if any sample diverged, else the largest max P_e."""
    if not results:
        return None
    unstable = [s for s in results if not s.stable]
    if unstable:
        w = min(unstable, key=lambda s: (s.unstable_at, s.index))
        reason = "earliest divergence"
    else:
        w = max(results, key=lambda s: (s.max_pe, -s.index))
        reason = "largest max P_e"
    return {
        "index": w.index,
        "reason": reason,
        "max_pe": w.max_pe,
        "unstable_at": w.unstable_at,
        "drawn": dict(w.drawn),
    }


def method_summary(results, tolerance_mm: float, envelope_checked: bool = False) -> dict:
    """The summary of one method's samples (module doc).

    ``envelope_checked``: whether the study checks this method's Theorem 2.1
    envelope (:func:`~acm_design.studies.montecarlo_checks.envelope_applies`);
    then ``envelope`` is a count even when no sample met the assumptions.
    """
    n = len(results)
    stable = [s for s in results if s.stable]
    failures = sum(s.failed for s in results)
    checked = [s for s in results if s.envelope_held is not None]
    n_joints = len(stable[0].tau_max) if stable else 0
    envelope = None
    if envelope_checked or checked:
        envelope = {
            "checked": len(checked),
            "held": sum(bool(s.envelope_held) for s in checked),
            "violated_with_assumptions": sum(
                s.envelope_held is False and s.assumptions_hold for s in checked
            ),
            # of those, the runs that also leave the envelope of analyze's guaranteed constants
            "confirmed_violations": sum(s.envelope_confirmed is True for s in checked),
        }
    return {
        "samples": n,
        "stable": len(stable),
        "unstable": n - len(stable),
        "failures": int(failures),
        "tolerance_mm": tolerance_mm,
        "marginal": sum(
            abs(s.max_pe - tolerance_mm) <= MARGINAL_RTOL * tolerance_mm for s in stable
        ),
        "failure_probability": failures / n if n else None,
        "failure_ci95": list(clopper_pearson(int(failures), n)) if n else None,
        "quantiles": {
            "max_pe": quantiles(s.max_pe for s in stable),
            "peak_tau": quantiles(s.peak_tau for s in stable),
            "tau_max": [quantiles(s.tau_max[j] for s in stable) for j in range(n_joints)],
        },
        "worst": worst_sample(results),
        # a sampled-data study with torque limits: samples failed by a limit binding on
        # more than LIMITED_SHARE of their samples (None: no limits)
        "limited": None
        if all(s.limited_share is None for s in results)
        else sum(s.limited_share is not None and s.limited_share > LIMITED_SHARE for s in results),
        "assumptions_held": sum(s.assumptions_hold for s in results),
        "envelope": envelope,
    }


def _checks_envelope(ctx, method: str) -> bool:

    arm = (ctx.model.arm.geometry_key(), ctx.model.arm.n_params)
    return envelope_applies(ctx.study, make_controller(method, ctx.suite.methods[method], arm))


def summary_document(result) -> dict:
    """``montecarlo.json`` of a :class:`~acm_design.studies.montecarlo.StudyResult`."""
    ctx = result.context
    d = ctx.design
    return {
        "schema": SCHEMA,
        "study": ctx.study.to_json(),
        "design": {
            "experiments": experiments_ref(d.source),
            "design_set": d.adaptive.name,
            "model": d.model,
            "trajectory": d.trajectory,
        },
        "checks": dict(CHECKS),
        "methods": {
            m: method_summary(result.of(m), ctx.study.tolerance_mm, _checks_envelope(ctx, m))
            for m in ctx.study.methods
        },
    }
