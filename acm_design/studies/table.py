"""Table 2 reproduced: our position errors of the hand beside the paper's.

For each experiment: max P_e, P_e(1), P_e(2) [mm], the paper's values (where
Table 2 has the method) and our/paper ratios, peak and RMS torques; and per
environment the ratio of max P_e between the proposed method and its
baseline (the experiments file's ``[comparison]``: ACM / CTM).  An unstable
run shows "unstable at t = ..." instead of numbers (never NaN).  The rows as
text: :func:`acm_design.outputs.table.format_table`.
"""

from __future__ import annotations

from acm_design.controllers.base import ESTIMATE_STATE

FIGURES = (("max_pe", "max", "max P_e"), ("pe_1", "at1", "P_e(1)"), ("pe_2", "at2", "P_e(2)"))


def table_rows(suite, results) -> list[dict]:
    """One row per run with our figures, the paper's and their ratios.

    Parameters
    ----------
    suite : ExperimentSuite
        For the paper's Table 2 values.
    results : list of SimResult
        The runs.
    """
    rows = []
    for res in results:
        exp = suite.get(res.name)
        paper = suite.paper_value(exp) or {}
        row = {
            "experiment": res.name,
            "method": exp.method,
            "environment": exp.environment.name,
            "status": res.status,
            "delay_mode": res.delay_mode,
        }
        m = res.metrics
        for ours_key, paper_key, _ in FIGURES:
            ours = None if m is None else getattr(m, ours_key)
            ref = paper.get(paper_key)
            row[ours_key] = ours
            row[f"paper_{ours_key}"] = ref
            row[f"ratio_{ours_key}"] = None if ours is None or not ref else ours / ref
        if m is not None:
            row["tau_max"] = list(m.tau_max)
            row["tau_rms"] = list(m.tau_rms)
            if ESTIMATE_STATE in m.final_states:  # theta_hat of (2.7)
                row[f"{ESTIMATE_STATE}_final"] = m.final_states[ESTIMATE_STATE]
            if m.notes:
                row["notes"] = list(m.notes)
        rows.append(row)
    return rows


def method_ratios(rows: list[dict], proposed: str, baseline: str) -> dict:
    """Per environment: max P_e of ``proposed`` / of ``baseline`` (None if either is unstable)."""
    by = {(r["method"], r["environment"]): r for r in rows}
    out = {}
    for (method, env), row in by.items():
        if method != proposed or (baseline, env) not in by:
            continue
        a, b = row["max_pe"], by[(baseline, env)]["max_pe"]
        out[env] = None if a is None or b is None else a / b
    return out
