"""Text and figures of :mod:`acm_design.studies.table` (renderers: data in, text or
artists out; nothing here computes a study or writes a file)."""

from __future__ import annotations

from acm_design.outputs.text_table import aligned
from acm_design.studies.table import FIGURES


def _cell(value, fmt="{:.4g}") -> str:
    """A number, or ``-`` right-aligned to the format's width."""
    if value is None:
        width = fmt[2:].split(".")[0] if fmt.startswith("{:") else ""
        return f"{'-':>{width}}" if width.isdigit() else "-"
    return fmt.format(value)


def format_table(rows: list[dict], ratios: dict, proposed: str, baseline: str) -> str:
    """Aligned text of the reproduced Table 2 (without the paper's columns when no row has
    a paper value: another arm or task than the paper's)."""
    width = max([11, *(len(r["experiment"]) + 1 for r in rows)])
    papers = any(r.get(f"paper_{key}") is not None for r in rows for key, _, _ in FIGURES)
    first = max(len("experiment"), *(len(r["experiment"]) for r in rows))
    header = ["experiment".ljust(first)]  # the first column as wide as every row's name
    for name in ("max P_e", "P_e(1)", "P_e(2)"):
        header += [name, "paper", "ratio"] if papers else [name]
    title = (
        "Table 2 reproduced: position errors of the hand [mm] (ours, paper, ours/paper)"
        if papers
        else "Position errors of the hand [mm] (the experiments file's Table 2 is of its own arm "
        "and reference, not of these: no paper columns)"
    )
    stable = []
    for r in rows:
        if r["max_pe"] is None:
            continue
        cells = [r["experiment"]]
        for key, _, _ in FIGURES:
            cells.append(_cell(r[key]))
            if papers:
                cells += [_cell(r[f"paper_{key}"]), _cell(r[f"ratio_{key}"], "{:.3g}")]
        stable.append(cells)
    table = iter(aligned(header, stable))  # columns as wide as their widest cell
    lines = [title, next(table)]
    for r in rows:  # a run without figures: its status across the row
        lines.append(
            next(table) if r["max_pe"] is not None else f"{r['experiment']:{width}s} {r['status']}"
        )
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
