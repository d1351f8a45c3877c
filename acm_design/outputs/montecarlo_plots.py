"""Figures of a Monte Carlo study: the ECDF and the histogram of a metric per method.

Each drawing function draws into the axes it is given and returns the
artists it added; nothing here saves a file or touches matplotlib's backend
(saving is :func:`acm_design.outputs.plots.save_figure`, at the edge).  The
metrics are over the stable samples (an unstable one has no max P_e); the
legend says how many samples of each method diverged.
"""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import MaxNLocator, NullFormatter

from acm_design.outputs.plots import new_figure, styled

METRICS = {  # metric -> (axis label, value of a SampleResult)
    "max_pe": ("max P_e [mm]", lambda s: s.max_pe),
    "peak_tau": ("peak |tau| over the joints [N m]", lambda s: s.peak_tau),
}
SIZE = (6.5, 3.8)


def _log_axis(ax) -> None:
    ax.set_xscale("log")
    ax.xaxis.set_minor_formatter(NullFormatter())  # minor labels of a short decade overlap


def metric_values(results, metric: str) -> np.ndarray:
    """The metric of the stable samples, sorted."""
    value = METRICS[metric][1]
    return np.sort(np.asarray([value(s) for s in results if s.stable], dtype=float))


def _label(method: str, results) -> str:
    unstable = sum(not s.stable for s in results)
    if results and unstable == len(results):
        return f"{method} ({len(results)} samples, all unstable)"
    return f"{method} ({len(results)} samples" + (f", {unstable} unstable)" if unstable else ")")


def _legend_only(ax, method: str, results) -> list:
    """A legend entry for a method without any stable sample (it would vanish otherwise)."""
    return ax.plot([], [], ls="none", marker="x", color="C3", label=_label(method, results))


@styled
def draw_ecdf(by_method: dict, metric: str, ax, tolerance: float | None = None) -> list:
    """Empirical CDF of ``metric`` per method (steps); a dashed line at ``tolerance``.

    Parameters
    ----------
    by_method : dict of str to list of SampleResult
        Results per method.
    metric : str
        A key of :data:`METRICS`.
    ax : matplotlib.axes.Axes
        Where to draw.
    tolerance : float, optional
        The failure threshold (max P_e only).
    """
    artists = []
    for method, results in by_method.items():
        x = metric_values(results, metric)
        if x.size == 0:
            artists += _legend_only(ax, method, results)
            continue
        y = np.arange(1, x.size + 1) / len(results)  # unstable samples never reach it
        artists += ax.step(
            np.r_[x[0], x], np.r_[0.0, y], where="post", label=_label(method, results)
        )
    if tolerance is not None and metric == "max_pe":
        artists.append(ax.axvline(tolerance, color="0.3", ls="--", lw=1, label="tolerance"))
    ax.set_xlabel(METRICS[metric][0])
    ax.set_ylabel("fraction of samples")
    ax.set_ylim(0, 1.02)
    if metric == "max_pe":
        _log_axis(ax)
    ax.grid(alpha=0.3)
    if artists:
        ax.legend(loc="best")  # where it covers the fewest steps
    return artists


@styled
def draw_histogram(by_method: dict, metric: str, ax, bins: int = 30) -> list:
    """Histogram of ``metric`` per method on shared (log-spaced for max P_e) bins."""
    values = {m: metric_values(r, metric) for m, r in by_method.items()}
    every = np.concatenate([v for v in values.values() if v.size] or [np.zeros(0)])
    artists = []
    for method, x in values.items():
        if x.size == 0 and by_method[method]:
            artists += _legend_only(ax, method, by_method[method])
    if every.size == 0:
        if artists:
            ax.legend()
        return artists
    lo, hi = float(every.min()), float(every.max())
    if metric == "max_pe" and lo > 0:
        edges = np.geomspace(lo, hi if hi > lo else lo * 1.01, bins + 1)
        _log_axis(ax)
    else:
        edges = np.linspace(lo, hi if hi > lo else lo + 1.0, bins + 1)
    top = 0.0
    for method, x in values.items():
        if x.size:
            counts, _, patches = ax.hist(
                x, bins=edges, alpha=0.6, label=_label(method, by_method[method])
            )
            artists += list(patches)
            top = max(top, float(np.max(counts)))
    ax.set_ylim(0, np.ceil(top * 1.45))  # room above the bars for the legend
    ax.set_xlabel(METRICS[metric][0])
    ax.set_ylabel("samples")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # a count: no 0.25 of a sample
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    return artists


def draw_study(result, metric: str, ax, kind: str = "ecdf") -> list:
    """The ECDF (``kind="ecdf"``) or histogram (``"hist"``) of a study's ``metric`` on ``ax``."""
    st = result.context.study
    by_method = {m: result.of(m) for m in st.methods}
    if kind == "ecdf":
        artists = draw_ecdf(by_method, metric, ax, st.tolerance_mm)
    else:
        artists = draw_histogram(by_method, metric, ax)
    ax.set_title(f"Monte Carlo: {st.samples} samples, seed {st.seed}, horizon {st.horizon:g} s")
    return artists


def study_figure(result, metric: str, kind: str = "ecdf"):
    """A new Figure with :func:`draw_study`."""
    fig = new_figure(SIZE)
    draw_study(result, metric, fig.subplots(), kind)
    return fig
