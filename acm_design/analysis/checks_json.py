"""The sections of the analysis' document (:class:`~acm_design.analysis.checks.AnalysisDocument`).

Plain JSON values of the uncertainty constants and of Remarks 3.4 and 3.5, as
``acm-design analyze --json`` and the report's ``results.json`` hold them.
"""

from __future__ import annotations

import numpy as np

from acm_design.analysis.compensator import Remark34, Remark35
from acm_design.analysis.uncertainty import UncertaintyConstants


def uncertainty_dict(u: UncertaintyConstants) -> dict:
    """``Analysis.to_json()["uncertainty"]``: c, b1-b4, theta and their worst cases."""
    return {
        "c": u.c,
        "b1": u.b1,
        "b2": u.b2,
        "b3": u.b3,
        "b4": u.b4,
        "theta": u.theta.tolist() if u.assumption_3_1 else None,
        "theta_norm": float(np.linalg.norm(u.theta)) if u.assumption_3_1 else None,
        "lemma_3_1_min": u.lemma_3_1_min,
        "assumption_3_1": u.assumption_3_1,
        "assumption_2_2": u.assumption_2_2,
        "worst": {k: w.to_json() for k, w in u.worst.items()},
    }


def remark_3_4_dict(r4: Remark34) -> dict:
    """``Analysis.to_json()["remark_3_4"]``: K1-K3 of (3.22)-(3.23) and the PID/PD limits."""
    return {
        "K1": r4.K1.tolist(),
        "K2": r4.K2.tolist(),
        "K3": r4.K3.tolist(),
        "max_relative_error": r4.max_relative_error,
        "gains_error": r4.gains_error,
        "holds": r4.holds,
        "pid_limit": {k: v.tolist() for k, v in r4.pid_limit.items()},
        "pd_limit": {k: v.tolist() for k, v in r4.pd_limit.items()},
    }


def remark_3_5_dict(r5: Remark35) -> dict:
    """``Analysis.to_json()["remark_3_5"]``: the errors of the characteristic polynomial."""
    return {
        "coefficient_error": r5.coefficient_error,
        "pole_error": r5.pole_error,
        "pole_tolerance": r5.pole_tolerance,
        "holds": r5.holds,
    }


def jsonable(value):
    """An array as a (nested) list, anything else as it is."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value
