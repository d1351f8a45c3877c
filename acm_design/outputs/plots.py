"""Figures and CSV export of simulation results.

Every figure function draws into a figure (or axes) it is given and returns
the axes it drew; none writes a file, chooses or changes matplotlib's backend,
or touches global settings (the style is a local ``rc_context``).  Saving is
at the edge, :func:`save_figure` (atomic, deterministic PNG/PDF/SVG); the
figures are plain ``matplotlib.figure.Figure`` objects (:func:`new_figure`),
so they also work in an interactive window or a notebook.
"""

from __future__ import annotations

import csv
import functools
import io
import re
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogFormatterSciNotation, LogLocator

from acm_design.errors import InputError
from acm_design.files import write_bytes, write_text
from acm_design.outputs.plot_labels import label_poles

# units of the simulation signals, for the CSV header (SI; angles in rad)
SIGNAL_UNITS = {
    "t": "s",
    "q": "rad",
    "qdot": "rad_s",
    "e": "rad",
    "edot": "rad_s",
    "xf": "rad_s",
    "theta_hat": "",
    "tau": "Nm",
    "u": "rad_s2",
    "rho": "rad_s2",
    "hand_error": "mm",
}


STYLE = {"font.size": 9}
DPI = 110
SIZES = {  # figure sizes [in] of the report's figures
    "run": (7, 7.5),
    "pole_map": (6, 3.6),
    "bode_compensator": (7, 5.4),
    "theorem_envelopes": (9, 3.6),
    "time_series": (7, 3.4),
    "torque_bars": (10, 3.8),
    "baseline_bars": (11, 3.9),
    "rate_sweep": (7, 4),
    "delay_sweep": (9, 4),  # the legend beside the axes
}


def new_figure(size) -> Figure:
    """A matplotlib Figure not managed by pyplot (no backend is chosen or changed)."""
    return Figure(figsize=size, dpi=DPI)


def styled(draw):
    """Run a drawing function in the toolkit's style (a local rc context, nothing global)."""

    @functools.wraps(draw)
    def wrapper(*args, **kwargs):
        with matplotlib.rc_context(STYLE):
            return draw(*args, **kwargs)

    return wrapper


def _open_for_writing(path) -> Path:
    path = Path(path)
    if not path.parent.exists():
        raise InputError(f"cannot write {path}: folder {path.parent} does not exist")
    return path


def csv_header(signals: dict, units: dict | None = None) -> list[str]:
    """Column names with units: ``t_s, q1_rad, ..., tau1_Nm, ..., hand_error_mm``."""
    names = []
    for key, values in signals.items():
        unit = (units or {}).get(key, SIGNAL_UNITS.get(key, ""))
        for i in range(values.shape[0]):
            base = key if values.shape[0] == 1 else f"{key}{i + 1}"
            names.append(f"{base}_{unit}" if unit else base)
    return names


def write_csv(result, path) -> Path:
    """Every step's signals of a run as CSV (one column per signal entry, units in the header).

    A diverged run has only its samples before the divergence (see
    :class:`~acm_design.simulation.simulate.SimResult`), so the file holds finite numbers
    only.  The file is written atomically.
    """
    path = _open_for_writing(path)
    data = np.vstack(list(result.signals.values())).T
    if not np.all(np.isfinite(data)):  # SimResult guarantees it; never write NaN rows
        data = data[: int(np.argmin(np.all(np.isfinite(data), axis=1)))]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(csv_header(result.signals, getattr(result, "units", None)))
    for line in data:
        writer.writerow([f"{x + 0.0:.10g}" for x in line])
    return write_text(path, buf.getvalue())


#: a controller state drawn as the run figure's third panel, and its symbol
ESTIMATES = {
    "theta_hat": ("theta_hat", r"\hat\theta"),  # ACM, (2.7)
    "a_hat": ("a_hat", r"\hat a"),  # Slotine-Li's parameter estimate
}


@styled
def plot_run(result, fig=None):
    """Hand error, joint position errors [deg] and the parameter estimates (a method
    without estimates, CTM or PID: the first two panels only) of one run.

    Parameters
    ----------
    result : SimResult
        The run.
    fig : matplotlib.figure.Figure, optional
        Figure to draw into (three axes are added); default a new one.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    sig = result.signals
    t = sig["t"][0]
    if fig is None:
        fig = new_figure(SIZES["run"])
    estimates = next((ESTIMATES[k] for k in ESTIMATES if k in sig), None)  # none: CTM, PID
    axes = fig.subplots(3 if estimates else 2, 1, sharex=True)
    axes[0].plot(t, sig["hand_error"][0], color="C3")
    axes[0].set_ylabel("hand error $P_e$ [mm]")
    for i in range(sig["e"].shape[0]):
        axes[1].plot(t, np.degrees(sig["e"][i]), label=f"joint {i + 1}")
    axes[1].set_ylabel("position error e [deg]")
    axes[1].legend(loc="best", fontsize=8)
    if estimates:
        key, symbol = estimates
        rows = sig[key]
        for i in range(rows.shape[0]):
            axes[2].plot(t, rows[i], lw=1.0, label=rf"${symbol}_{{{i + 1}}}$")
        axes[2].set_ylabel(rf"estimate ${symbol}$" + (" [-]" if key == "theta_hat" else ""))
        if rows.shape[0] <= 6:
            axes[2].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"{result.name} ({result.status}, delay mode {result.delay_mode})")
    return fig


#: minor ticks of a logarithmic axis: 2 and 5 of each decade (matplotlib's default, 2 to 9,
#: draws eight minor grid lines per decade, and making their ticks is most of the time a
#: figure with log axes takes to lay out and draw)
LOG_MINOR_SUBS = (2.0, 5.0)


_SUPERSCRIPTS = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")
_MATHTEXT_LABEL = re.compile(r"^\$\\mathdefault\{(?:([0-9.]+)\\times)?10\^\{(-?[0-9]+)\}\}\$$")


class PlainLogFormatter(LogFormatterSciNotation):
    """matplotlib's labels of a log axis (which ticks, which numbers) in plain text.

    ``10⁻³`` and ``2×10⁻¹`` with Unicode superscripts instead of mathtext:
    the same look, without parsing a TeX string per label (the mathtext parser
    was a third of the time a report figure with log axes took to lay out and
    draw).  A label that is not of that form is left as matplotlib writes it.
    """

    def __call__(self, x, pos=None):
        label = super().__call__(x, pos)
        found = _MATHTEXT_LABEL.match(label)
        if found is None:
            return label
        mantissa, exponent = found.groups()
        power = "10" + exponent.translate(_SUPERSCRIPTS)
        return power if mantissa is None else f"{mantissa}×{power}"


def _log_axes(fig) -> None:
    """Every logarithmic axis of ``fig`` with matplotlib's own ticks: plainer and faster.

    Minor ticks at :data:`LOG_MINOR_SUBS` and labels in plain text
    (:class:`PlainLogFormatter`).  Ticks a plot chose itself (the explorer's)
    are kept.
    """
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() != "log":
                continue
            if type(axis.get_minor_locator()) is LogLocator:
                axis.set_minor_locator(LogLocator(base=10.0, subs=LOG_MINOR_SUBS))
            for get, put in (
                (axis.get_major_formatter, axis.set_major_formatter),
                (axis.get_minor_formatter, axis.set_minor_formatter),
            ):
                old = get()
                if type(old) is LogFormatterSciNotation:
                    put(PlainLogFormatter(old._base, old.labelOnlyBase, old.minor_thresholds))


def save_figure(fig, path, tight: bool = True) -> Path:
    """Save a figure atomically and deterministically (no software/date metadata), close it.

    The format follows the suffix (png, pdf, svg).  Logarithmic axes get their
    minor ticks at 2 and 5 of each decade and plain-text labels (:func:`_log_axes`).
    """
    path = Path(path)
    _log_axes(fig)
    fmt = path.suffix.lower().lstrip(".") or "png"
    metadata = {"Software": None} if fmt == "png" else {"Creator": None}
    if fmt in ("pdf", "svg"):
        metadata["Date"] = None
    if tight:
        fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, metadata=metadata, dpi=DPI)
    return write_bytes(path, buf.getvalue())


# ----------------------------------------------------------------- report figures


@styled
def pole_map(poles, fig):
    """The poles of A (3.17) in the complex plane, each distinct pole (pair) labelled once
    where no label covers another (:func:`~acm_design.outputs.plot_labels.label_poles`)."""
    ax = fig.subplots()
    poles = np.asarray(poles)
    ax.scatter(poles.real, poles.imag, marker="x", s=70, color="C3", zorder=3, label="pole of A")
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlabel("Re(s) [1/s]")
    ax.set_ylabel("Im(s) [rad/s]")
    ok = bool(np.all(poles.real < 0))
    ax.set_title(
        "Poles of A (3.17): "
        + ("all in the left half-plane" if ok else "NOT all in the left half-plane")
        + " (Assumption 2.1)"
    )
    ax.set_xlim(
        min(poles.real.min() * 1.1, -1),
        max(5.0, -0.05 * poles.real.min(), 1.1 * poles.real.max()),
    )
    span = max(1.0, np.abs(poles.imag).max() * 1.6)
    ax.set_ylim(-span, span)
    ax.grid(alpha=0.3)
    label_poles(ax, poles, fontsize=8)
    return fig.axes


@styled
def bode_compensator(gains, fig):
    """Joint 1 of the compensator (3.9)/(3.11) vs the form (3.23), with its PD and PID limits."""
    from acm_design.analysis.compensator import (
        compensator_gains,
        compensator_response,
        pid_form_response,
    )
    from acm_design.analysis.design import Gains

    w = np.logspace(-3, 4, 400)
    G = compensator_response(gains, w)[:, 0, 0]
    K1, K2, K3 = compensator_gains(gains)
    F = pid_form_response(K1, K2, K3, gains.filter_pole, w)[:, 0, 0]
    pid = Gains(kp=gains.kp, kv=gains.kv, filter_pole=0.0, beta=gains.beta, gamma=gains.gamma)
    P1, P2, P3 = compensator_gains(pid)
    Gpid = pid_form_response(P1, P2, P3, 0.0, w)[:, 0, 0]
    Gpd = gains.kv[0, 0] * 1j * w + gains.kp[0, 0]
    a1, a2 = fig.subplots(2, 1, sharex=True)
    for data, label, style in (
        (G, "compensator (3.9), (3.11)", "-"),
        (F, "K1 s + K2 + K3/(s+alpha) (3.23)", "--"),
        (Gpid, "PID limit (alpha = 0)", ":"),
        (Gpd, "PD limit (gamma = 0)", "-."),
    ):
        a1.loglog(w, np.abs(data), style, label=label)
        a2.semilogx(w, np.degrees(np.angle(data)), style, label=label)
    a1.set_ylabel("|G(jw)| [1/s^2]")
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("frequency w [rad/s]")
    a2.legend(fontsize=8, loc="lower right")
    a1.set_title("Remark 3.4: joint 1, from E(s) to U(s) - s^2 Q_d(s)")
    for ax in (a1, a2):
        ax.grid(alpha=0.3, which="both")
    return fig.axes


@styled
def theorem_envelopes(check, name: str, fig):
    """Simulated ||x(t)||, ||theta_tilde(t)|| against (2.17)-(2.18)."""
    a1, a2 = fig.subplots(1, 2)
    a1.semilogy(check.t[1:], check.x_norm[1:], label="simulated ||x(t)|| (t > 0)")
    a1.semilogy(check.t, check.x_bound, "--", color="C3", label="bound (2.17)")
    a1.set_title(f"{name}: error state")
    a2.semilogy(check.t, check.theta_error_norm, label="simulated ||theta_hat - theta||")
    a2.semilogy(check.t, check.theta_bound, "--", color="C3", label="bound (2.18)")
    a2.set_title(f"{name}: parameter error")
    a1.set_ylabel("||x(t)||, x = [e, edot, x_f] [rad, rad/s]")
    a2.set_ylabel("||theta_hat(t) - theta|| [-]")
    a1.legend(fontsize=8, loc="lower right")
    a2.legend(fontsize=8, loc="center right")
    for ax in (a1, a2):
        ax.set_xlabel("time t [s]")
        ax.grid(alpha=0.3, which="both")
        lo, hi = ax.get_ylim()
        if hi < 100 * lo:  # under two decades: label the 2s and 5s too, in plain numbers
            ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _p: f"{v:.6g}"))
            ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _p: f"{v:.6g}"))
    return fig.axes


@styled
def time_series(result, key: str, title: str, ylabel: str, label: str, ax, degrees=False):
    """One signal of a run, one line per entry (the paper's Figs. 1-3).

    Parameters
    ----------
    result : SimResult
        The run.
    key : str
        Signal name (``"e"`` for the joint errors, ``"theta_hat"`` for the estimates).
    title, ylabel : str
        Axis texts.
    label : str
        Legend entry with ``{i}`` for the 1-based entry number.
    ax : matplotlib.axes.Axes
        Where to draw.
    degrees : bool
        Convert radians to degrees.

    Returns
    -------
    list
        The lines drawn.
    """
    t = result.signals["t"][0]
    rows = result.signals[key]
    for i in range(rows.shape[0]):
        ax.plot(t, np.degrees(rows[i]) if degrees else rows[i], label=label.format(i=i + 1))
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return ax.lines


@styled
def hand_errors_all(results, methods, fig):
    """P_e(t) of all experiments, one panel per method (log scale).

    Parameters
    ----------
    results : list of SimResult
        The runs (``method`` says which panel).
    methods : sequence of str
        The panels, left to right.
    fig : matplotlib.figure.Figure
        Where to draw (one axes per method is added).
    """
    axes = fig.subplots(1, len(methods), sharey=True, squeeze=False)
    panel = dict(zip(methods, axes[0], strict=True))
    for res in results:
        ax = panel[res.method]
        t, pe = res.signals["t"][0], res.signals["hand_error"][0]
        ok = np.isfinite(pe)
        ok[0] = False  # P_e(0) = 0 has no logarithm
        ax.semilogy(t[ok], np.maximum(pe[ok], 1e-7), label=res.name.split("/")[1])
    for k, (method, ax) in enumerate(panel.items()):
        ax.set_title(f"{method}: hand position error")
        ax.set_xlabel("time t [s]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, ncol=2, loc="upper right" if k == 0 else "lower right")
    axes[0][0].set_ylabel("P_e(t) [mm]")
    return fig.axes


@styled
def torque_bars(rows, proposed: str, baseline: str, fig):
    """Peak and RMS torque per joint, ``proposed`` vs ``baseline``, per environment."""
    by = {(r["method"], r["environment"]): r for r in rows}
    envs = [
        r["environment"]
        for r in rows
        if r["method"] == proposed
        and "tau_max" in r
        and "tau_max" in by.get((baseline, r["environment"]), {})
    ]
    n = len(rows[0]["tau_max"]) if rows and "tau_max" in rows[0] else 3
    axes = fig.subplots(1, 2)
    width = 0.8 / (2 * n)
    for ax, key, title in ((axes[0], "tau_max", "peak |tau_i|"), (axes[1], "tau_rms", "RMS tau_i")):
        x = np.arange(len(envs))
        for j in range(n):
            ours = [by[(proposed, e)][key][j] for e in envs]
            theirs = [by[(baseline, e)][key][j] for e in envs]
            offset = (2 * j - n + 0.5) * width
            ax.bar(x + offset, ours, width, color=f"C{j}", label=f"{proposed} joint {j + 1}")
            ax.bar(
                x + offset + width,
                theirs,
                width,
                color=f"C{j}",
                alpha=0.45,
                label=f"{baseline} joint {j + 1}",
            )
        ax.set_xticks(x, envs)
        ax.set_ylabel("torque [N m]")
        ax.set_title(f"{title}: {proposed} (solid) vs {baseline} (light)")
        ax.grid(alpha=0.3, axis="y")
    axes[1].legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.12))
    return fig.axes


@styled
def baseline_bars(rows, methods, environments, fig):
    """max P_e of every method on every environment (log scale), and peak torque."""
    by = {(r["method"], r["environment"]): r for r in rows}
    axes = fig.subplots(1, 2)
    width = 0.8 / len(methods)
    x = np.arange(len(environments))
    for k, method in enumerate(methods):
        offset = (k - (len(methods) - 1) / 2) * width
        pe = [by[(method, e)]["max_pe"] for e in environments]
        peak = [max(by[(method, e)].get("tau_max") or [np.nan]) for e in environments]
        axes[0].bar(x + offset, [np.nan if v is None else v for v in pe], width, label=method)
        axes[1].bar(x + offset, peak, width, label=method)
        for xi, v in zip(x + offset, pe, strict=True):
            if v is None:  # unstable: say so where the bar would be
                axes[0].annotate("unstable", (xi, 1e-3), rotation=90, fontsize=7, ha="center")
    axes[0].set_yscale("log")
    axes[0].set_ylabel("max P_e [mm]")
    axes[0].set_title("maximum hand position error")
    axes[1].set_ylabel("max_i peak |tau_i| [N m]")
    axes[1].set_title("largest peak joint torque")
    for ax in axes:
        ax.set_xticks(x, environments)
        ax.grid(alpha=0.3, axis="y", which="both")
    fig.legend(
        *axes[0].get_legend_handles_labels(),
        fontsize=8,
        ncol=len(methods),
        loc="lower center",
        bbox_to_anchor=(0.5, -0.01),
    )
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return fig.axes


@styled
def delay_modes(runs: dict, fig):
    """P_e(t) of the delay environment under each delay interpretation."""
    names = sorted({name for by_name in runs.values() for name in by_name})
    axes = fig.subplots(1, len(names), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        for mode, by_name in runs.items():
            res = by_name[name]
            t, pe = res.signals["t"][0], res.signals["hand_error"][0]
            ok = np.isfinite(pe)
            ok[0] = False  # P_e(0) = 0 has no logarithm
            if res.unstable_at is not None:
                ok &= t < res.unstable_at
            label = (
                mode if res.unstable_at is None else f"{mode} (unstable at {res.unstable_at:.3f} s)"
            )
            ax.semilogy(t[ok], np.maximum(pe[ok], 1e-7), label=label)
        ax.set_title(f"{name}: delay interpretations")
        ax.set_xlabel("time t [s]")
        ax.set_ylabel("P_e(t) [mm]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    return fig.axes
