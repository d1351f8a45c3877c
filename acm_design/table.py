"""Table 2 reproduced: our position errors of the hand beside the paper's.

For each of the twelve experiments: max P_e, P_e(1), P_e(2) [mm], the
paper's values and our/paper ratios, peak and RMS torques; and per
environment the ACM/CTM ratio of max P_e.  An unstable run shows
"unstable at t = ..." instead of numbers (never NaN).
"""

from __future__ import annotations

from acm_design.simulate import SimResult, Simulator

FIGURES = (("max_pe", "max", "max P_e"), ("pe_1", "at1", "P_e(1)"), ("pe_2", "at2", "P_e(2)"))


def table_rows(simulator: Simulator, results: list[SimResult]) -> list[dict]:
    """One row per experiment with our figures, the paper's and their ratios."""
    rows = []
    for res in results:
        exp = simulator.suite.get(res.name)
        paper = simulator.suite.paper_value(exp) or {}
        row = {"experiment": res.name, "status": res.status, "delay_mode": res.delay_mode}
        for ours_key, paper_key, _ in FIGURES:
            ours = None if res.metrics is None else res.metrics[ours_key]
            ref = paper.get(paper_key)
            row[ours_key] = ours
            row[f"paper_{ours_key}"] = ref
            row[f"ratio_{ours_key}"] = None if ours is None or not ref else ours / ref
        if res.metrics is not None:
            row["tau_max"] = res.metrics["tau_max"]
            row["tau_rms"] = res.metrics["tau_rms"]
            row["theta_hat_final"] = res.metrics["theta_hat_final"]
        rows.append(row)
    return rows


def method_ratios(rows: list[dict]) -> dict:
    """Per environment: ACM max P_e / CTM max P_e (None if either is unstable)."""
    by = {r["experiment"]: r for r in rows}
    out = {}
    for name, row in by.items():
        method, env = name.split("/")
        if method != "ACM" or f"CTM/{env}" not in by:
            continue
        acm, ctm = row["max_pe"], by[f"CTM/{env}"]["max_pe"]
        out[env] = None if acm is None or ctm is None else acm / ctm
    return out


def _cell(value, fmt="{:.4g}") -> str:
    return "-" if value is None else fmt.format(value)


def format_table(rows: list[dict], ratios: dict) -> str:
    """Aligned text of the reproduced Table 2."""
    head = (
        f"{'experiment':11s} {'max P_e':>10s} {'paper':>9s} {'ratio':>7s} "
        f"{'P_e(1)':>10s} {'paper':>9s} {'ratio':>7s} {'P_e(2)':>10s} {'paper':>9s} {'ratio':>7s}"
    )
    lines = ["Table 2 reproduced: position errors of the hand [mm] (ours, paper, ours/paper)", head]
    for r in rows:
        if r["max_pe"] is None:
            lines.append(f"{r['experiment']:11s} {r['status']}")
            continue
        cells = []
        for key, _, _ in FIGURES:
            cells += [
                _cell(r[key], "{:10.4g}"),
                _cell(r[f"paper_{key}"], "{:9.4g}"),
                _cell(r[f"ratio_{key}"], "{:7.3g}"),
            ]
        lines.append(f"{r['experiment']:11s} " + " ".join(cells))
    lines += ["", "ACM/CTM ratio of max P_e per environment"]
    lines.append("  " + "  ".join(f"{env}: {_cell(v, '{:.3g}')}" for env, v in ratios.items()))
    lines += ["", "peak |tau| per joint [N m] (ACM vs CTM)"]
    by = {r["experiment"]: r for r in rows}
    for name, r in by.items():
        if (
            name.startswith("ACM/")
            and "tau_max" in r
            and "tau_max" in by.get("CTM/" + name[4:], {})
        ):
            ctm = by["CTM/" + name[4:]]["tau_max"]
            pairs = ", ".join(f"{a:.2f}/{c:.2f}" for a, c in zip(r["tau_max"], ctm, strict=True))
            lines.append(f"  {name[4:]:4s} {pairs}")
    return "\n".join(lines)
