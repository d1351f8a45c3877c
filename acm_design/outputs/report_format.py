"""The report's number and label formats, shared by its sections
(:mod:`~acm_design.outputs.report_text`, :mod:`~acm_design.outputs.report_studies`,
:mod:`~acm_design.outputs.report_fidelity`): one number format, a run's status, an
environment in words, Table 2's rows by run.
"""

from __future__ import annotations

import math


def env_text(r: dict, env: str) -> str:
    """What an environment has, from its flags: '5 kg payload + rounded parameters'."""
    flags = r["roles"]["environments"][env]
    parts = []
    if flags["payload"]:
        parts.append(f"{num(r['design']['settings']['payload'])} kg payload")
    if flags["rounded"]:
        parts.append("rounded parameters")
    if flags["delay"]:
        parts.append("delay")
    return " + ".join(parts) or "no uncertainty"


def num(x) -> str:
    """The one number format of the report's tables (4 significant digits; "-" for no figure)."""
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if not math.isfinite(x):  # results.json holds null there
        return "-"
    return f"{x:.4g}"


def vec(values) -> str:
    """A vector in the report's number format: [1.28, 32.9, ...]."""
    return "[" + ", ".join(num(v) for v in values) + "]"


def run_status(fig: dict) -> str:
    """A run's status from its figures: stable, unstable at t = ..., or marginal."""
    if fig.get("verdict") == "marginal":
        return "marginal (at the edge of stability)"
    return (
        "stable"
        if fig.get("unstable_at") is None
        else f"unstable at t = {num(fig['unstable_at'])} s"
    )


def rows_by_run(r):
    """Table 2's rows by (method, environment)."""
    return {(row["method"], row["environment"]): row for row in r["simulation"]["rows"]}


def proposed_baseline(r):
    """The proposed method and its baseline (the experiments file's roles)."""
    return r["roles"]["proposed"], r["roles"]["baseline"]
