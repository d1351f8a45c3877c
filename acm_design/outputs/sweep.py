"""Text and figures of :mod:`acm_design.studies.sweep` (renderers: data in, text or
artists out; nothing here computes a study or writes a file)."""

from __future__ import annotations

import numpy as np

from acm_design.studies.sweep import Sweep


def format_sweep(data: Sweep) -> str:
    """The sweep as aligned text."""
    names = data.parameters
    head = "  ".join(f"{n:>10s}" for n in names)
    lines = [
        f"sweep of {', '.join(names)}; simulated: {data.experiment}"
        + ("" if data.friction == "none" else f" with friction {data.friction} in the true arm"),
        f"{head}  {'slowest pole':>12s} {'lambda_m(P)':>11s} {'d1':>10s} {'d2':>10s} "
        f"{'checks':>6s} {'max P_e':>10s}  status",
    ]
    for r in data.rows:
        vals = "  ".join(f"{r['values'][n]:10.4g}" for n in names)

        def cell(x, w=10):
            return f"{'-':>{w}}" if x is None else f"{x:{w}.4g}"

        lines.append(
            f"{vals}  {r['slowest_pole']:12.5g} {cell(r['lambda_min_P'], 11)} {cell(r['d1'])} "
            f"{cell(r['d2'])} {'PASS' if r['passed'] else 'FAIL':>6s} {cell(r['max_pe'])}  "
            f"{r['status']}"
        )
    for r in data.rows:  # a surprise (a run diverging although its checks pass): why
        if r.get("why"):
            point = ", ".join(f"{n} = {r['values'][n]:g}" for n in names)
            lines.append(f"  note ({point}): {r['why']}")
    return "\n".join(lines)


def plot_sweep(data: Sweep, fig):
    """Pole paths (root-locus style), and d1 and max P_e against the first parameter.

    Returns the two axes drawn on ``fig``.
    """
    a1, a2 = fig.subplots(1, 2)
    name = data.parameters[0]
    x = np.array([r["values"][name] for r in data.rows])
    order = np.argsort(x)
    colours = (x - x.min()) / (np.ptp(x) or 1.0)
    for r, c in zip(data.rows, colours, strict=True):
        p = np.array(r["poles"])
        a1.scatter(p[:, 0], p[:, 1], s=10, color=(c, 0.2, 1 - c))
    a1.axvline(0, color="k", lw=0.8)
    a1.set_xlabel("Re(s) [1/s]")
    a1.set_ylabel("Im(s) [rad/s]")
    a1.set_title(f"poles of A (3.17) as {name} goes {x.min():g} (blue) -> {x.max():g} (red)")
    a1.grid(alpha=0.3)
    for key, label in (("d1", "d1 (2.15) bound on ||x||"), ("max_pe", "max P_e [mm]")):
        y = np.array([np.nan if r[key] is None else r[key] for r in data.rows], float)
        if np.isfinite(y).any():
            a2.semilogy(x[order], y[order], "o-", label=label)
    bad = [r for r in data.rows if r["max_pe"] is None]  # unstable or not simulated
    if bad:
        xs = [r["values"][name] for r in bad]
        a2.scatter(
            xs,
            np.full(len(xs), a2.get_ylim()[0]),
            marker="x",
            s=60,
            color="C3",
            clip_on=False,
            zorder=3,
            label=f"unstable or not simulated ({len(bad)})",
        )
    a2.set_xlabel(name)
    a2.set_title(f"guarantee and tracking of {data.experiment}")
    a2.grid(alpha=0.3, which="both")
    a2.legend(fontsize=8)
    return [a1, a2]
