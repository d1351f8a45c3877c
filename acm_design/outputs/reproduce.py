"""Text and figures of :mod:`acm_design.studies.reproduce` (renderers: a
:class:`~acm_design.studies.reproduce.Reproduction` in, text or artists out; nothing here
computes a study or writes a file)."""

from __future__ import annotations

import numpy as np

from acm_design.studies.reproduce import Reproduction
from acm_design.studies.table import FIGURES


def format_reproduce(grid: Reproduction, top: int = 15) -> str:
    """The ranked grid as text (the ``top`` rows, and the default's row)."""
    rows = grid.interpretations
    lines = [
        f"{len(rows)} interpretations, each on {grid.figures} figures of Table 2; distance = "
        f"mean |log10(ours/paper)| (unstable: {grid.penalty:g}); {grid.seconds:.1f} s",
        f"{'rank':>4}  {'distance':>8}  {'unstable':>8}  interpretation",
    ]
    shown = rows[:top]
    d = grid.default
    if d is not None and all(r["label"] != d["label"] for r in shown):
        shown = [*shown, next(r for r in rows if r["label"] == d["label"])]
    for r in shown:
        mark = "  <- default" if d is not None and r["label"] == d["label"] else ""
        lines.append(
            f"{r['rank']:>4}  {r['distance']:8.3f}  {len(r['unstable']):>8}  {r['label']}{mark}"
        )
    best = rows[0]
    lines.append(f"closest interpretation found: {best['label']} (distance {best['distance']:.3f})")
    lines.append(
        "  claims under it: "
        + ", ".join(f"{k} {'holds' if v else 'fails'}" for k, v in best["claims"].items())
    )
    return "\n".join(lines)


def plot_reproduce(grid: Reproduction, fig, top: int = 20):
    """Distance of the ``top`` interpretations (bars) and the best one's figures vs Table 2."""
    a1, a2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.1, 1]})
    rows = grid.interpretations[:top]
    y = np.arange(len(rows))[::-1]
    d = grid.default
    colours = ["C1" if d and r["label"] == d["label"] else "C0" for r in rows]
    a1.barh(y, [r["distance"] for r in rows], color=colours)
    a1.set_yticks(y, [r["label"] for r in rows], fontsize=6)
    a1.set_xlabel("distance to Table 2: mean |log10(ours / paper)|")
    a1.set_title("interpretations ranked (orange: the model in use)")
    a1.grid(alpha=0.3, axis="x")
    best = grid.interpretations[0]
    for k, (key, _, label) in enumerate(FIGURES):
        ours = [r[key] for r in best["rows"]]
        paper = [r[f"paper_{key}"] for r in best["rows"]]
        pts = [(p, o) for p, o in zip(paper, ours, strict=True) if p and o]
        if pts:
            a2.loglog(*zip(*pts, strict=True), "o", color=f"C{k}", label=label)
    lo, hi = a2.get_xlim()
    a2.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="ours = paper")
    a2.set_xlabel("paper (Table 2) [mm]")
    a2.set_ylabel("ours [mm]")
    a2.set_title(f"closest found: distance {best['distance']:.3f}", fontsize=9)
    a2.legend(fontsize=7)
    a2.grid(alpha=0.3, which="both")
    return [a1, a2]
