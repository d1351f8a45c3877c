"""Table 2 reproduced: our position errors of the hand beside the paper's.

For each experiment: max P_e, P_e(1), P_e(2) [mm], the paper's values (where
Table 2 has the method) and our/paper ratios, peak and RMS torques; and per
environment the ratio of max P_e between the proposed method and its
baseline (the experiments file's ``[comparison]``: ACM / CTM).  An unstable
run shows "unstable at t = ..." instead of numbers (never NaN).
"""

from __future__ import annotations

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
            if "theta_hat" in m.final_states:
                row["theta_hat_final"] = m.final_states["theta_hat"]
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


def _cell(value, fmt="{:.4g}") -> str:
    """A number, or ``-`` right-aligned to the format's width."""
    if value is None:
        width = fmt[2:].split(".")[0] if fmt.startswith("{:") else ""
        return f"{'-':>{width}}" if width.isdigit() else "-"
    return fmt.format(value)


def format_table(rows: list[dict], ratios: dict, proposed: str, baseline: str) -> str:
    """Aligned text of the reproduced Table 2."""
    width = max([11, *(len(r["experiment"]) + 1 for r in rows)])
    head = (
        f"{'experiment':{width}s} {'max P_e':>10s} {'paper':>9s} {'ratio':>7s} "
        f"{'P_e(1)':>10s} {'paper':>9s} {'ratio':>7s} {'P_e(2)':>10s} {'paper':>9s} {'ratio':>7s}"
    )
    lines = ["Table 2 reproduced: position errors of the hand [mm] (ours, paper, ours/paper)", head]
    for r in rows:
        if r["max_pe"] is None:
            lines.append(f"{r['experiment']:{width}s} {r['status']}")
            continue
        cells = []
        for key, _, _ in FIGURES:
            cells += [
                _cell(r[key], "{:10.4g}"),
                _cell(r[f"paper_{key}"], "{:9.4g}"),
                _cell(r[f"ratio_{key}"], "{:7.3g}"),
            ]
        lines.append(f"{r['experiment']:{width}s} " + " ".join(cells))
    notes = sorted({n for r in rows for n in r.get("notes", [])})
    lines += [f"  note: {n}" for n in notes]
    if ratios:
        lines += ["", f"{proposed}/{baseline} ratio of max P_e per environment"]
        lines.append("  " + "  ".join(f"{env}: {_cell(v, '{:.3g}')}" for env, v in ratios.items()))
    lines += ["", "peak |tau| per joint [N m]"]
    for r in rows:
        if "tau_max" in r:
            peaks = ", ".join(f"{x:.2f}" for x in r["tau_max"])
            lines.append(f"  {r['experiment']:{width}s} {peaks}")
    return "\n".join(lines)
