"""Text and figures of :mod:`acm_design.studies.delay_sweep` (renderers: a
:class:`~acm_design.studies.delay_sweep.DelaySweep` in, text or artists out; nothing here
computes a study or writes a file)."""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import FuncFormatter

from acm_design.outputs.text_table import aligned
from acm_design.studies.delay_sweep import CLAIM, DelaySweep


def format_delay_sweep(sweep: DelaySweep) -> str:
    """The sweep as text: max P_e and growth per method, mode and T, in aligned columns
    (:func:`~acm_design.outputs.text_table.aligned`)."""
    env, ref = sweep.environment, sweep.reference
    fr = sweep.friction
    lines = [
        f"max P_e [mm] of METHOD/{env} against the delay T (growth: x max P_e of METHOD/{ref})"
        + ("" if fr == "none" else f"; friction {fr} in the true arm")
    ]
    header = ["method, delay mode", *(f"T = {T:g} s" for T in sweep.delays)]
    rows = []
    for method, m in sweep.methods.items():
        rows.append(
            [f"{method} (no delay: {_n(m['reference_max_pe'])} mm)", *([""] * len(sweep.delays))]
        )
        for mode, runs in m["modes"].items():
            rows.append(
                [
                    f"  {mode}",
                    *(
                        r["verdict"]
                        if r["max_pe"] is None
                        else f"{_n(r['max_pe'])} (x{_n(r['growth'])})"
                        for r in runs
                    ),
                ]
            )
    lines += aligned(header, rows)
    lines.append(sweep.claim["statement"])
    return "\n".join(lines)


def _n(x) -> str:
    return "--" if x is None else f"{x:.4g}"


def plot_delay_sweep(sweep: DelaySweep, fig):
    """Growth of max P_e against T, one line per method and mode; the claim's band shaded."""
    ax = fig.subplots()
    ax.axhspan(*CLAIM, color="C2", alpha=0.12, label="the paper's claim: x2-3")
    styles = {"model": "-", "loop": "--", "sampled": ":"}
    marks = {"model": "x", "loop": "+", "sampled": "1"}  # unstable runs, per delay mode
    unstable = {}
    methods = list(sweep.methods.items())
    for k, (method, m) in reversed(list(enumerate(methods))):  # the first method drawn on top
        for mode, runs in m["modes"].items():
            T = np.array([r["delay"] for r in runs])
            g = np.array([np.nan if r["growth"] is None else r["growth"] for r in runs])
            ax.plot(
                T,
                g,
                styles.get(mode, "-"),
                marker="o",
                ms=5 - k,
                color=f"C{k}",
                label=f"{method}, {mode}",
                zorder=3 - k,
            )
            for verdict in ("unstable", "marginal"):
                picked = np.array([r["verdict"] == verdict for r in runs])
                unstable[(k, method, mode, verdict)] = T[picked]
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.axhline(1.0, color="k", lw=0.6)
    low = 0.5  # growths below 1 are round-off-sized here; the not-stable marks sit on this edge
    ax.set_ylim(low, max(4.0, ax.get_ylim()[1]))
    ax.set_yticks([0.5, 1, 2, 3, 4])
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _p: f"{v:g}"))
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _p: ""))
    rows = list(styles)
    for (k, method, mode, verdict), T in sorted(unstable.items()):
        if T.size:  # on the lower edge, one row per method and mode so that none hides another
            row = k * len(rows) + (rows.index(mode) if mode in rows else 0)
            edge = verdict == "marginal"  # at the edge of stability: a hollow square (a
            # circle is a stable run's growth, on its line)
            ax.scatter(
                T,
                np.full(T.size, low * 1.05**row),
                marker="s" if edge else marks.get(mode, "x"),
                facecolors="none" if edge else None,
                edgecolors=f"C{k}" if edge else None,
                color=None if edge else f"C{k}",
                s=60,
                clip_on=False,
                zorder=4,
                label=f"{method}, {mode}: {verdict}",
            )
    delays = sorted({r["delay"] for _, m in methods for runs in m["modes"].values() for r in runs})
    ax.set_xticks(delays)  # the swept T, in ms
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _p: f"{v * 1e3:g}"))
    ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _p: ""))
    ax.set_xlabel("computational delay T [ms]")
    ax.set_ylabel(f"max P_e({sweep.environment}) / max P_e({sweep.reference})")
    ax.set_title("growth of the maximum hand error with the delay (lower edge: not stable)")
    ax.grid(alpha=0.3, which="both")
    handles, labels = ax.get_legend_handles_labels()
    order = [m for m, _ in methods]  # the methods in their own order (drawn in reverse)
    rank = sorted(
        range(len(labels)),
        key=lambda i: next((order.index(m) for m in order if labels[i].startswith(f"{m},")), -1),
    )
    ax.legend(
        [handles[i] for i in rank],
        [labels[i] for i in rank],
        fontsize=7,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),  # beside the axes: over no line, mark or band
    )
    return [ax]
