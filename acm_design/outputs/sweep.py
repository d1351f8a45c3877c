"""Text and figures of :mod:`acm_design.studies.sweep` (renderers: data in, text or
artists out; nothing here computes a study or writes a file)."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.ticker import FuncFormatter

from acm_design.options import design_field
from acm_design.studies.sweep import Sweep

#: tick labels of a log axis as plain numbers (55, 0.8), not 5.5×10¹
PLAIN = FuncFormatter(lambda v, _pos: f"{v:.6g}")


def axis_label(name: str) -> str:
    """A swept parameter as an axis names it: with its declared unit when it has one."""
    try:
        unit = design_field(name).unit
    except KeyError:
        unit = ""
    return f"{name} [{unit}]" if unit else name


def _log_spaced(x) -> bool:
    """Whether the grid's values are log-spaced (``sweep --log``): drawn on a log axis."""
    u = np.unique(x)
    if u.size < 3 or u[0] <= 0:
        return False
    steps = np.diff(np.log(u))
    return bool(np.allclose(steps, steps[0], rtol=1e-6))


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
    """Pole paths (root-locus style, coloured by the first parameter) and, against it, the
    bound d1 on the left axis and the simulated max P_e [mm] on a right one (two quantities,
    two labelled axes); a grid point without a run is an x on the lower edge.

    Returns the axes drawn on ``fig`` (the poles, d1, max P_e).
    """
    a1, a2 = fig.subplots(1, 2)
    name = data.parameters[0]
    x = np.array([r["values"][name] for r in data.rows])
    order = np.argsort(x)
    poles = [np.array(r["poles"]) for r in data.rows]
    dots = a1.scatter(
        np.concatenate([p[:, 0] for p in poles]),
        np.concatenate([p[:, 1] for p in poles]),
        c=np.concatenate([np.full(len(p), v) for p, v in zip(poles, x, strict=True)]),
        cmap="coolwarm",
        norm=LogNorm() if _log_spaced(x) else None,
        s=10,
    )
    fig.colorbar(dots, ax=a1, label=axis_label(name))
    a1.axvline(0, color="k", lw=0.8)
    a1.set_xlabel("Re(s) [1/s]")
    a1.set_ylabel("Im(s) [rad/s]")
    a1.set_title(f"poles of A (3.17) as {name} goes {x.min():g} -> {x.max():g}")
    a1.grid(alpha=0.3)
    a3 = a2.twinx()
    lines = []
    for ax, key, label, colour in (
        (a2, "d1", "d1 (2.15): bound on ||x|| [rad, rad/s]", "C0"),
        (a3, "max_pe", "max P_e [mm]", "C1"),
    ):
        y = np.array([np.nan if r[key] is None else r[key] for r in data.rows], float)
        finite = y[np.isfinite(y) & (y > 0)]
        if finite.size and finite.max() > 20 * finite.min():  # decades apart: a log axis
            ax.set_yscale("log")
            ax.yaxis.set_major_formatter(PLAIN)
            ax.yaxis.set_minor_formatter(PLAIN)
        ax.set_ylabel(label, color=colour)
        ax.tick_params(axis="y", colors=colour)
        if np.isfinite(y).any():
            lines += ax.plot(x[order], y[order], "o-", color=colour, label=label.split(":")[0])
    bad = [r for r in data.rows if r["max_pe"] is None]  # unstable or not simulated
    if bad:
        lines.append(
            a2.scatter(
                [r["values"][name] for r in bad],
                np.zeros(len(bad)),
                transform=a2.get_xaxis_transform(),  # on the lower edge: not a value
                marker="x",
                s=60,
                color="C3",
                clip_on=False,
                zorder=3,
                label=f"unstable or not simulated ({len(bad)})",
            )
        )
    a2.set_xlabel(axis_label(name))
    if _log_spaced(x):
        a2.set_xscale("log")
    a2.set_title(f"guarantee and tracking of {data.experiment}")
    a2.grid(alpha=0.3, which="both")
    a2.legend(lines, [h.get_label() for h in lines], fontsize=8, loc="best")
    return [a1, a2, a3]
