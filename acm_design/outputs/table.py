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


def design_text(design) -> str:
    """One line of a design's gains and design parameters (what a table of it is of)."""
    g, a = design.gains.describe(), design.adaptive.describe()
    return (
        f"Kp = {g['Kp']}, Kv = {g['Kv']}, alpha = {g['filter_pole (alpha)']:g}, "
        f"beta = {g['beta']:g}, gamma = {g['gamma']:g}; eps = {a['eps']:g}, "
        f"lambda = {a['leakage (lambda)']:g}, L = {a['L']}, Q = {a['Q']}, "
        f"theta0 = {', '.join(f'{x:g}' for x in a['theta0'])}"
    )


def _title(papers: bool, beside: bool, is_papers: bool) -> str:
    """The table's title: the paper's Table 2 reproduced, your design beside the paper's, or
    neither (another arm or task; the paper's gains in other experiments)."""
    if papers:
        return "Table 2 reproduced: position errors of the hand [mm] (ours, paper, ours/paper)"
    if beside:
        return (
            "Your design: position errors of the hand [mm] beside the paper's design on the same "
            "runs (yours, the paper's design, yours/paper's); the paper's Table 2 is of its design"
        )
    if not is_papers:
        return (
            "Position errors of the hand [mm] of the paper's gains and design parameters in "
            "other experiments (payload, rounding): the paper's Table 2 does not apply"
        )
    return (
        "Position errors of the hand [mm] (the experiments file's Table 2 is of its own arm "
        "and reference, not of these: no paper columns)"
    )


def format_table(
    rows: list[dict],
    ratios: dict,
    proposed: str,
    baseline: str,
    papers_design: dict | None = None,
    is_papers: bool = True,
) -> str:
    """Aligned text of the reproduced Table 2 (every column as wide as its widest cell).

    The paper's columns only for the paper's design (and where a row has a paper
    value: not on another arm or task than the paper's).  Your design
    (``is_papers`` False) is set beside ``papers_design`` (experiment -> figures of
    the paper's design on the same runs), never beside the paper's published numbers.
    """
    width = max([11, *(len(r["experiment"]) + 1 for r in rows)])
    papers = is_papers and any(
        r.get(f"paper_{key}") is not None for r in rows for key, _, _ in FIGURES
    )
    beside = None if is_papers else papers_design
    if beside is not None:  # the paper's design's figures in the paper columns, and ratios
        rows = [
            {
                **r,
                **{f"paper_{k}": beside[r["experiment"]][k] for k, _, _ in FIGURES},
                **{
                    f"ratio_{k}": None
                    if r[k] is None or not beside[r["experiment"]][k]
                    else r[k] / beside[r["experiment"]][k]
                    for k, _, _ in FIGURES
                },
            }
            for r in rows
        ]
    compared = papers or beside is not None
    other = "paper's" if beside is not None else "paper"
    first = max(len("experiment"), *(len(r["experiment"]) for r in rows))
    header = ["experiment".ljust(first)]  # the first column as wide as every row's name
    for name in ("max P_e", "P_e(1)", "P_e(2)"):
        header += [name, other, "ratio"] if compared else [name]
    title = _title(papers, beside is not None, is_papers)
    stable = []
    for r in rows:
        if r["max_pe"] is None:
            continue
        cells = [r["experiment"]]
        for key, _, _ in FIGURES:
            cells.append(_cell(r[key]))
            if compared:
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
