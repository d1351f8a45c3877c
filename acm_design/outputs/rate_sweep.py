"""Text and figures of :mod:`acm_design.studies.rate_sweep` (renderers: a
:class:`~acm_design.studies.rate_sweep.RateSweep` in, text or artists out; nothing here
computes a study or writes a file)."""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import FuncFormatter, NullFormatter

from acm_design.outputs.text_table import aligned
from acm_design.studies.rate_sweep import RateSweep

#: height of each method's row of not-stable marks above the lower edge [axes fraction]
EDGE_ROW = 0.035
#: P_e labels as plain numbers (20, 1.3), not 2×10¹
PLAIN = FuncFormatter(lambda v, _p: f"{v:.6g}")


def format_rate_sweep(sweep: RateSweep) -> str:
    """The sweep as aligned text."""
    rates = sweep.rates
    lines = [
        f"sample-rate sweep: {sweep.environment} environment, controller states by "
        f"{sweep.discretization}, max P_e [mm] (x continuous)",
    ]
    rows = []
    for method, m in sweep.methods.items():
        cont = "unstable" if m["continuous_max_pe"] is None else f"{m['continuous_max_pe']:.4g}"
        rows.append(
            [
                method,
                cont,
                *(
                    r["verdict"]
                    if r["max_pe"] is None
                    else f"{r['max_pe']:.4g} (x{r['relative']:.3g})"
                    for r in m["runs"]
                ),
            ]
        )
    lines += aligned(["method", "continuous", *(f"{r:g} Hz" for r in rates)], rows)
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
    """max P_e against the rate per method (log rate axis), the continuous design's level
    dashed, a rate without a stable run an x on the lower edge (not a value: it has none).

    The P_e axis is logarithmic when the values are decades apart, else linear; its labels
    are plain numbers.  Returns the artists drawn on ``ax``.
    """
    artists, values = [], []
    for k, (method, m) in enumerate(sweep.methods.items()):
        rates = np.array([r["rate_hz"] for r in m["runs"]])
        pe = np.array([np.nan if r["max_pe"] is None else r["max_pe"] for r in m["runs"]])
        values += list(pe[np.isfinite(pe)])
        (line,) = ax.plot(rates, pe, "o-", color=f"C{k}", label=f"{method}, sampled-data")
        artists.append(line)
        if m["continuous_max_pe"] is not None:
            values.append(m["continuous_max_pe"])
            artists.append(
                ax.axhline(
                    m["continuous_max_pe"],
                    color=f"C{k}",
                    ls="--",
                    lw=0.8,
                    label=f"{method}, continuous design",
                )
            )
        unstable = np.isnan(pe)
        if unstable.any():
            artists.append(
                ax.scatter(
                    rates[unstable],
                    np.full(unstable.sum(), EDGE_ROW * k),  # a row per method: none hidden
                    transform=ax.get_xaxis_transform(),  # x: the rate; y: the lower edge
                    marker="x",
                    s=50,
                    color=f"C{k}",
                    clip_on=False,
                    zorder=4,
                    label=f"{method}, not stable at that rate",
                )
            )
    ax.set_xscale("log")
    values = np.array(values, dtype=float)
    if values.size and values.min() > 0 and values.max() > 20 * values.min():
        ax.set_yscale("log")
        ax.yaxis.set_minor_formatter(PLAIN)
    ax.yaxis.set_major_formatter(PLAIN)
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _p: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    rates = sorted({r["rate_hz"] for m in sweep.methods.values() for r in m["runs"]})
    ax.set_xticks(rates)
    ax.set_xlim(rates[0] / 1.3, rates[-1] * 1.3)  # an edge mark stays inside the axes
    ax.set_xlabel("controller sampling rate [Hz]")
    ax.set_ylabel("max P_e [mm]")
    ax.set_title(f"{sweep.environment}: max P_e of the sampled-data controller against its rate")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="best")
    return artists
