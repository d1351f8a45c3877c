"""Text and figures of :mod:`acm_design.studies.rate_sweep` (renderers: a
:class:`~acm_design.studies.rate_sweep.RateSweep` in, text or artists out; nothing here
computes a study or writes a file)."""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import FuncFormatter, LogFormatter, NullFormatter

from acm_design.studies.rate_sweep import RateSweep


def format_rate_sweep(sweep: RateSweep) -> str:
    """The sweep as aligned text."""
    rates = sweep.rates
    lines = [
        f"sample-rate sweep: {sweep.environment} environment, controller states by "
        f"{sweep.discretization}, max P_e [mm] (x continuous)",
        f"{'method':8s} {'continuous':>11s} " + " ".join(f"{r:>14g}" for r in rates),
    ]
    for method, m in sweep.methods.items():
        cells = []
        for r in m["runs"]:
            cells.append(
                f"{r['verdict']:>14s}"
                if r["max_pe"] is None
                else f"{r['max_pe']:8.4g} x{r['relative']:<5.3g}"
            )
        cont = "unstable" if m["continuous_max_pe"] is None else f"{m['continuous_max_pe']:.4g}"
        lines.append(f"{method:8s} {cont:>11s} " + " ".join(cells))
    lines.append("")
    for method, m in sweep.methods.items():
        lines.append(
            f"{method}: slowest stable rate {_hz(m['slowest_stable_hz'])}; slowest rate within "
            f"{sweep.tolerance:.0%} of the continuous design "
            f"{_hz(m['slowest_within_tolerance_hz'])}"
            + (
                f"; marginal at {', '.join(f'{r:g}' for r in m['marginal_hz'])} Hz"
                if m["marginal_hz"]
                else ""
            )
        )
    return "\n".join(lines)


def _hz(value) -> str:
    return "none of the tested" if value is None else f"{value:g} Hz"


def plot_rate_sweep(sweep: RateSweep, ax):
    """max P_e against the rate per method (log-log), the continuous level dashed.

    Returns the artists drawn on ``ax``.
    """
    artists = []
    for k, (method, m) in enumerate(sweep.methods.items()):
        rates = np.array([r["rate_hz"] for r in m["runs"]])
        pe = np.array([np.nan if r["max_pe"] is None else r["max_pe"] for r in m["runs"]])
        (line,) = ax.loglog(rates, pe, "o-", color=f"C{k}", label=method)
        artists.append(line)
        unstable = np.isnan(pe)
        if unstable.any():
            y = np.nanmin(pe) if np.isfinite(pe).any() else 1.0
            artists.append(
                ax.scatter(rates[unstable], np.full(unstable.sum(), y), marker="x", color=f"C{k}")
            )
        if m["continuous_max_pe"] is not None:
            artists.append(ax.axhline(m["continuous_max_pe"], color=f"C{k}", ls="--", lw=0.8))
    # plain numbers (1.3, 200), not 1.3 x 10^0; a narrow P_e range still gets labels
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _p: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.yaxis.set_major_formatter(LogFormatter())
    ax.yaxis.set_minor_formatter(LogFormatter(minor_thresholds=(2, 0.5)))
    ax.set_xticks(sorted({r["rate_hz"] for m in sweep.methods.values() for r in m["runs"]}))
    ax.set_xlabel("controller sampling rate [Hz]")
    ax.set_ylabel("max P_e [mm]")
    ax.set_title(
        f"{sweep.environment}: sampled-data vs continuous (dashed); x = not stable at that rate"
    )
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return artists
