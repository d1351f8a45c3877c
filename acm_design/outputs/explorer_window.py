"""The explorer's window: panels, sliders, selectors and buttons on one matplotlib figure.

:func:`draw_panels` draws an :class:`~acm_design.outputs.explorer.ExplorerState`
on six axes (data in, artists out; nothing is saved or switched):

* poles of A (3.17) with the stability margin and the Theorem 3.1 status;
* the Theorem 2.1 constants (2.12)-(2.16) as bars, the simulated max ||x|| beside d1;
* the hand error P_e(t) of every compared method, the previous design dashed;
* the envelope (2.17) over time against the simulated ||x(t)||;
* the peak torque per joint against the previous design;
* every check of ``analyze`` with PASS/FAIL and its figure.

:class:`ExplorerWindow` adds the controls (sliders for Lambda, gamma, beta, the
filter pole, eps, the leakage, L and the payload; radio buttons for the
environment and the delay mode; reset, undo, save design and export C) to a
figure it is given -- a pyplot figure for an interactive window (any
interactive backend, ipympl in Jupyter), a plain ``Figure`` for a headless
snapshot -- so the snapshot is the window's own canvas.  Keep a reference to
the window: matplotlib holds widgets weakly.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import matplotlib
import numpy as np
from matplotlib.ticker import FuncFormatter, NullLocator
from matplotlib.widgets import Button, RadioButtons, Slider

from acm_design.controllers.base import ESTIMATE_STATE
from acm_design.errors import CheckFailed, InputError
from acm_design.outputs.explorer import DELAY_MODES
from acm_design.outputs.plot_labels import label_poles

SIZE = (14.2, 8.8)  # [in]: 1562 x 968 px at the toolkit's 110 dpi, fits a 1080p screen
STYLE = {"font.size": 8, "axes.titlesize": 9}


@dataclass(frozen=True)
class SliderSpec:
    """One slider: design option, label, range and scale."""

    name: str
    label: str
    low: float
    high: float
    log: bool


SLIDERS = (
    SliderSpec("Lambda", "Λ (Kv = 2Λ, Kp = Λ²)", 1.0, 200.0, True),
    SliderSpec("gamma", "γ (3.9)", 0.0, 400.0, False),
    SliderSpec("beta", "β (3.9)", 0.0, 4.0, False),
    SliderSpec("filter_pole", "α filter pole (3.11)", 1e-4, 100.0, True),
    SliderSpec("eps", "ε (2.9)", 1e-5, 1.0, True),
    SliderSpec("leakage", "λ leakage (2.7)", 1e-3, 100.0, True),
    SliderSpec("L", "L (× I) (2.7)", 1.0, 1e5, True),
    SliderSpec("payload", "payload [kg] (3.2)", 0.0, 10.0, False),
)


def current_values(design) -> dict:
    """The sliders' values of a design (matrices by their first diagonal entry)."""
    g, a, s = design.gains, design.adaptive, design.settings
    return {
        "Lambda": float(g.kv[0, 0]) / 2.0,  # Theorem 3.1: Kv = 2 Lambda
        "gamma": g.gamma,
        "beta": g.beta,
        "filter_pole": g.filter_pole,
        "eps": a.eps,
        "leakage": a.leakage,
        "L": float(a.L[0, 0]),
        "payload": s.payload,
    }


# ----------------------------------------------------------------- the panels

POINTS = 500  # bins per curve on screen: each keeps its min and max, so no peak is lost


def _plain_log(ax):
    """Log-scale y with plain tick labels ("0.01", "10"): mathtext labels cost a third of a draw."""
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    ax.yaxis.set_minor_locator(NullLocator())  # minor ticks: ~200 Tick objects per redraw


def decimated(t, y, points: int = POINTS):
    """(t, y) with at most ``2 * points`` samples: the min and the max of each bin, in order."""
    t, y = np.asarray(t), np.asarray(y)
    if y.size <= 2 * points:
        return t, y
    edges = np.linspace(0, y.size, points + 1).astype(int)
    idx = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        i, j = a + int(np.argmin(y[a:b])), a + int(np.argmax(y[a:b]))
        idx += sorted((i, j))
    idx = np.unique(idx)
    return t[idx], y[idx]


def _pole_panel(state, ax):
    p = state.poles
    a = state.analysis
    slowest = state.slowest_pole
    ok = a.poles.holds
    lo = min(p.real.min() * 1.15, -1.0)
    hi = 0.08 * abs(lo) if ok else max(slowest * 1.3, 0.08 * abs(lo))
    ax.axvspan(min(slowest, 0), max(slowest, 0), color="C2" if ok else "C3", alpha=0.12, lw=0)
    ax.axvline(0, color="k", lw=0.8)
    artists = [ax.scatter(p.real, p.imag, marker="x", s=40, color="C3", zorder=3)]
    ax.set_xlim(lo, hi)
    span = max(1.0, np.abs(p.imag).max() * 1.6)
    ax.set_ylim(-span, span)
    label_poles(ax, p, fontsize=7)  # each pole (pair) once, no label over another
    t31 = {True: "Kv = 2Λ, Kp = Λ²", False: "gains not of Theorem 3.1's form", None: "—"}
    verdict = f"margin {-slowest:.4g} 1/s" if ok else f"UNSTABLE: max Re = {slowest:.4g}"
    ax.set_title(f"poles of A (3.17): {verdict}\n{t31[a.theorem_3_1]}", color="k" if ok else "C3")
    ax.set_xlabel("Re(s) [1/s] (shaded: the stability margin)")
    ax.set_ylabel("Im(s) [rad/s]")
    ax.grid(alpha=0.3)
    return artists


#: units of the Theorem 2.1 norms: x = [e, edot, x_f] of (3.16) in rad and rad/s; theta of
#: (2.4) (the ACM's estimate) is dimensionless here, as the report's Fig. 3 shows it
X_NORM = "‖x‖, ‖z‖ [rad, rad/s]"
THETA_NORM = "‖θ̃‖ [-]"


def _bounds_panel(state, ax):
    """d0, d1 (bounds on ||z(t0)||, ||x||) beside the simulated max ||x|| on the left axis,
    d2 (on ||theta_tilde||) beside the simulated max on a right one: one norm per axis;
    mu [1/s] and eps-bar, which are not norms, in the title."""
    env = state.envelope
    b = state.bounds if env is None else env.bounds  # the shown environment's constants
    old = getattr(ax, "_acm_design_twin", None)
    if old is not None:  # the right axis of the last redraw (cla() leaves a twin in place)
        old.remove()
        ax._acm_design_twin = None
    if b is None:
        ax.text(
            0.5,
            0.5,
            "no Theorem 2.1 bounds\n(see the checks)",
            ha="center",
            va="center",
            transform=ax.transAxes,
            color="C3",
        )
        ax.set_title("Theorem 2.1 constants")
        ax.set_xticks([])
        ax.set_yticks([])
        return []
    where = state.environment if env is not None else "the analysis' environment"
    title = f"Theorem 2.1 ({where}): μ = {b.mu:.3g} 1/s, ε̄ = {b.eps_bar:.3g}"
    simulated = f"simulated max ({state.environment})"
    right = ax.twinx()
    ax._acm_design_twin = right
    bars = {ax: [(0.0, b.d0, "C0", "bound of Theorem 2.1"), (1.0, b.d1, "C0", None)], right: []}
    if state.x_max is not None:
        bars[ax].append((1.45, state.x_max, "C1", simulated))
        title += f"; d1 / max ‖x‖ = {b.d1 / state.x_max:.3g}"
    bars[right].append((2.5, b.d2, "C0", None))
    if env is not None:
        bars[right].append((2.95, float(np.max(env.theta_error_norm)), "C1", None))
    artists = []
    for axis, label in ((ax, X_NORM), (right, THETA_NORM)):
        values = [v for _, v, _, _ in bars[axis]]
        for x, v, color, name in bars[axis]:
            width = 0.6 if color == "C0" else 0.3
            artists += list(axis.bar([x], [v], width, color=color, label=name))
            artists.append(axis.text(x, v, f"{v:.3g}", ha="center", va="bottom", fontsize=6))
        _plain_log(axis)
        low = 10.0 ** np.floor(np.log10(max(min(values), 1e-300)))
        axis.set_ylim(low, 10.0 ** np.ceil(np.log10(max(values) * 30.0)))  # room: legend
        axis.set_ylabel(label)
    ax.set_xticks([0, 1, 2.5], ["d0 (2.14)\n‖z(t0)‖", "d1 (2.15)\n‖x‖", "d2 (2.16)\n‖θ̃‖"])
    ax.set_xlim(-0.5, 3.4)
    ax.axvline(1.95, color="0.5", lw=0.8)
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper left", ncol=2)
    ax.grid(alpha=0.3, axis="y", which="major")
    return artists


def _hand_error_panel(state, ax, previous):
    artists, dashed = [], False
    for k, (method, run) in enumerate(state.runs.items()):
        t, pe = decimated(run.signals["t"][0][1:], run.signals["hand_error"][0][1:])
        (line,) = ax.plot(
            t[1:], np.maximum(pe[1:], 1e-9), color=f"C{k}", label=f"{method}: {_status(run)}"
        )
        artists.append(line)
        old = previous.runs.get(method) if previous is not None else None
        if old is not None and old is not run:
            t0, pe0 = decimated(old.signals["t"][0][1:], old.signals["hand_error"][0][1:])
            ax.plot(t0, np.maximum(pe0, 1e-9), "--", color=f"C{k}", lw=0.8, alpha=0.6)
            dashed = True
    if not state.runs:
        ax.text(
            0.5,
            0.5,
            "not simulated: A is not Hurwitz",
            ha="center",
            va="center",
            transform=ax.transAxes,
            color="C3",
        )
    else:
        ax.legend(  # "previous design" only once there is one (not in the first frame)
            fontsize=7,
            loc="lower right",
            title="dashed: previous design" if dashed else None,
            title_fontsize=7,
        )
    _plain_log(ax)
    delay = "" if state.delay_mode == "none" else f", delay mode {state.delay_mode}"
    ax.set_title(f"hand error P_e(t), environment {state.environment}{delay}")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("P_e [mm]")
    ax.grid(alpha=0.3, which="major")
    return artists


def _status(run) -> str:
    m = run.metrics
    return run.status if m is None else f"max {m.max_pe:.4g} mm"


def _envelope_panel(state, ax):
    env = state.envelope
    if env is None:
        adaptive = [r for r in state.runs.values() if ESTIMATE_STATE in r.signals]
        why = (
            "not simulated"
            if not state.runs
            else "no bounds"
            if state.bounds is None
            else "delay environments are outside Theorem 2.1"
            if state.delay_mode != "none"
            else "Theorem 2.1 is the proposed method's guarantee; it is not compared"
            if not adaptive
            else "the run diverged"
        )
        ax.text(0.5, 0.5, f"no envelope: {why}", ha="center", va="center", transform=ax.transAxes)
        ax.set_title("Theorem 2.1 envelope (2.17)")
        return []
    (a1,) = ax.plot(*decimated(env.t[1:], env.x_norm[1:]), color="C0", label="simulated ‖x(t)‖")
    (a2,) = ax.plot(*decimated(env.t, env.x_bound), "--", color="C3", label="bound (2.17)")
    _plain_log(ax)
    verdict = "holds" if env.holds else "VIOLATED"
    modes = {r.friction.get("mode", "none") for r in state.runs.values()}
    if modes - {"none"}:  # the constants are of (3.1), without the friction torque
        verdict += " (friction: outside Theorem 2.1)"
    ax.set_title(
        f"envelope (2.17), {state.environment}: {verdict}, min ratio {env.conservatism:.3g}"
    )
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("‖x‖ [rad, rad/s]")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3, which="major")
    return [a1, a2]


def _torque_panel(state, ax, previous):
    artists, dashed = [], False
    width = 0.8 / max(1, len(state.runs))
    n = None
    for k, (method, run) in enumerate(state.runs.items()):
        m = run.metrics
        old = previous.runs.get(method) if previous is not None else None
        if m is None:
            continue
        n = len(m.tau_max)
        x = np.arange(n) + k * width
        artists += list(ax.bar(x, m.tau_max, width * 0.9, color=f"C{k}", label=method))
        if old is not None and old.metrics is not None:
            ax.bar(
                x,
                old.metrics.tau_max,
                width * 0.9,
                fill=False,
                edgecolor="k",
                lw=0.8,
                ls="--",
                label="previous design" if not dashed else None,
            )
            dashed = True
    if n is not None:
        ax.set_ylim(0, ax.get_ylim()[1] * 1.3)  # room for the legend
        ax.set_xticks(np.arange(n) + 0.4 - width / 2, [f"joint {j + 1}" for j in range(n)])
        ax.legend(fontsize=7, ncol=3, loc="upper center")
    ax.set_title("peak |τ_i| per joint" + (" (dashed: previous design)" if dashed else ""))
    ax.set_ylabel("peak |τ_i| [N m]")
    ax.grid(alpha=0.3, axis="y")
    return artists


#: width of a monospace character as a fraction of the font size (measured: 0.644)
MONO_WIDTH = 0.66


def _checks_panel(state, ax):
    ax.axis("off")
    lines = []
    fig = ax.get_figure()  # a line runs to the figure's right edge at most, never past it
    room = (1.0 - ax.get_position().x0) * fig.get_size_inches()[0] * 72.0
    width = int(room / (MONO_WIDTH * 7)) - 7  # 7 pt text, less "PASS  " and a margin
    for ref, _, ok, detail in state.checks:
        detail = detail.split("; ")[0].split(", max ||")[0]  # the figure, without the hints
        text = f"{ref}: {detail}"
        lines.append(
            (
                ok,
                ("PASS  " if ok else "FAIL  ")
                + (text if len(text) <= width else text[: width - 1] + "…"),
            )
        )
    artists = []
    for ok, color in ((True, "C2"), (False, "C3")):  # one text per colour, the others blanked
        block = "\n".join(line if good == ok else "" for good, line in lines)
        artists.append(
            ax.text(
                0.0,
                1.0,
                block,
                color=color if ok else color,
                family="monospace",
                fontsize=7,
                va="top",
                linespacing=1.6,
                transform=ax.transAxes,
            )
        )
    verdict = "every check passes" if state.passed else f"FAILS: {state.analysis.failure()}"
    ax.set_title(f"checks: {verdict}"[:90], color="k" if state.passed else "C3")
    return artists


def draw_panels(state, axes, previous=None) -> list:
    """Draw ``state`` on six axes (module doc); returns the artists drawn.

    Parameters
    ----------
    state : ExplorerState
    axes : sequence of 6 Axes
        Poles, bounds, hand error, envelope, torque, checks.
    previous : ExplorerState, optional
        The design before the last move, drawn dashed.
    """
    with matplotlib.rc_context(STYLE):
        poles, bounds, errors, envelope, torque, checks = axes
        return [
            *_pole_panel(state, poles),
            *_bounds_panel(state, bounds),
            *_hand_error_panel(state, errors, previous),
            *_envelope_panel(state, envelope),
            *_torque_panel(state, torque, previous),
            *_checks_panel(state, checks),
        ]


# ----------------------------------------------------------------- the window


class ExplorerWindow:
    """Panels and controls of an :class:`Explorer` on a figure (module doc).

    Parameters
    ----------
    explorer : Explorer
    fig : Figure
        The figure to build on (empty; ``SIZE`` inches fits the layout).
    on_save : callable, optional
        ``on_save(text) -> message``: what "save design" does with the design
        file text (default: the button is shown but says there is no target).
    on_export : callable, optional
        ``on_export(design) -> message``: what "export C" does.
    """

    def __init__(self, explorer, fig, on_save=None, on_export=None, show_timing: bool = False):
        self.explorer = explorer
        self.fig = fig
        self.show_timing = show_timing  # off in snapshots: the same design, the same pixels
        self.on_save, self.on_export = on_save, on_export
        self._syncing = False
        self.draw_seconds: list[float] = []
        self.update_seconds: list[float] = []
        with matplotlib.rc_context(STYLE):
            self._build()
        self.redraw()

    # -------------------------------------------------------------- building
    def _build(self):
        fig = self.fig
        gs = fig.add_gridspec(
            2, 3, left=0.05, right=0.985, top=0.915, bottom=0.38, hspace=0.45, wspace=0.5
        )
        self.axes = [fig.add_subplot(gs[i, j]) for i in range(2) for j in range(3)]
        values = current_values(self.explorer.state.design)
        start = current_values(self.explorer.starting_design())  # marked on each slider
        self.sliders = {}
        for k, spec in enumerate(SLIDERS):
            col, row = divmod(k, 4)
            ax = fig.add_axes((0.10 + 0.33 * col, 0.27 - 0.058 * row, 0.19, 0.03))
            lo, hi = spec.low, spec.high
            v = values[spec.name]
            if spec.log:
                v, lo, hi = np.log10(max(v, 1e-300)), np.log10(lo), np.log10(hi)
            lo, hi = min(lo, v), max(hi, v)
            s = Slider(ax, spec.label, lo, hi, valinit=v, valfmt="%.4g")
            mark = start[spec.name]
            mark = np.log10(max(mark, 1e-300)) if spec.log else mark
            s.vline.set_xdata([mark, mark])  # the starting design's value, not the window's
            s.label.set_fontsize(8)
            if spec.log:
                s._format = lambda val: f"{10.0**val:.4g}"  # the value, not its log
                s.valtext.set_text(s._format(v))
            s.on_changed(lambda val, name=spec.name: self._on_slider(name, val))
            self.sliders[spec.name] = s
        envs = list(self.explorer.sim.suite.environments)
        ax = fig.add_axes((0.735, 0.06, 0.075, 0.26))
        ax.set_title("environment", fontsize=8)
        self.environment = RadioButtons(ax, envs, active=envs.index(self.explorer.environment))
        self.environment.on_clicked(lambda label: self._on_select(environment=label))
        ax = fig.add_axes((0.82, 0.16, 0.075, 0.16))
        ax.set_title("delay mode", fontsize=8)
        self.delay_mode = RadioButtons(
            ax, list(DELAY_MODES), active=DELAY_MODES.index(self.explorer.delay_mode)
        )
        self.delay_mode.on_clicked(lambda label: self._on_select(delay_mode=label))
        self.buttons = {}
        for k, (name, label, action) in enumerate(
            (
                ("reset", "reset to paper", self._on_reset),
                ("undo", "undo", self._on_undo),
                ("save", "save design", self._on_save),
                ("export", "export C", self._on_export),
            )
        ):
            ax = fig.add_axes((0.91, 0.27 - 0.06 * k, 0.08, 0.045))
            b = Button(ax, label)
            b.label.set_fontsize(8)
            b.on_clicked(lambda _event, action=action: action())
            self.buttons[name] = b
        self.status = fig.text(0.05, 0.025, "", fontsize=8, va="bottom")
        self.title = fig.text(0.05, 0.965, "", fontsize=10, weight="bold", va="bottom")

    # -------------------------------------------------------------- callbacks
    def _on_slider(self, name: str, val: float):
        if self._syncing:
            return
        spec = next(s for s in SLIDERS if s.name == name)
        value = float(f"{10.0**val if spec.log else val:.4g}")  # 4 significant digits
        self._move(lambda: self.explorer.set(**{name: value}))

    def _on_select(self, environment=None, delay_mode=None):
        if not self._syncing:
            self._move(lambda: self.explorer.select(environment, delay_mode))

    def _on_reset(self):
        self._move(self.explorer.reset)

    def _on_undo(self):
        self._move(self.explorer.undo)

    def _on_save(self):
        if self.on_save is None:
            self._say("save design: no file given (start with --save-design FILE)", error=True)
            return
        try:
            self._say(self.on_save(self.explorer.design_file()))
        except (InputError, OSError) as exc:
            self._say(f"save design: {exc}", error=True)
        self.fig.canvas.draw_idle()

    def _on_export(self):
        if self.on_export is None:
            self._say("export C: not available here", error=True)
            return
        self._say("exporting C ... (code generation takes a few seconds)")
        self.fig.canvas.draw()  # show the message before the export blocks the event loop
        self.fig.canvas.flush_events()
        try:
            self._say(self.on_export(self.explorer.state.design))
        except (InputError, CheckFailed, OSError) as exc:  # CheckFailed: the example diverges
            self._say(f"export C: {exc}", error=True)
        self.fig.canvas.draw_idle()

    def _move(self, action):
        start = time.perf_counter()
        try:
            action()
        except InputError as exc:  # a value out of range: say so, keep the design
            self._sync()
            self._say(str(exc), error=True)
            self.fig.canvas.draw_idle()
            return
        self.update_seconds.append(time.perf_counter() - start)
        self._sync()
        self.redraw()

    def _sync(self):
        """Controls show the explorer's current design (after reset/undo/refusals)."""
        self._syncing = True
        try:
            values = current_values(self.explorer.state.design)
            for spec in SLIDERS:
                s, v = self.sliders[spec.name], values[spec.name]
                shown = 10.0**s.val if spec.log else s.val
                if not np.isclose(shown, v, rtol=5e-4, atol=1e-12):  # beyond the 4 digits kept
                    s.set_val(np.log10(max(v, 1e-300)) if spec.log else v)
            envs = list(self.explorer.sim.suite.environments)
            k = envs.index(self.explorer.environment)
            if self.environment.value_selected != envs[k]:
                self.environment.set_active(k)
            k = DELAY_MODES.index(self.explorer.delay_mode)
            if self.delay_mode.value_selected != DELAY_MODES[k]:
                self.delay_mode.set_active(k)
        finally:
            self._syncing = False

    def _say(self, text: str, error: bool = False):
        self.status.set_text(text)
        self.status.set_color("C3" if error else "k")

    # ---------------------------------------------------------------- drawing
    def redraw(self):
        """Redraw the panels for the explorer's state (the controls stay)."""
        start = time.perf_counter()
        ex = self.explorer
        for ax in self.axes:
            ax.cla()
        draw_panels(ex.state, self.axes, ex.previous)
        changed = ", ".join(f"{k} = {v:g}" for k, v in ex.state.changes.items())
        start_text = "your design" if ex.base else "the paper's design"
        self.title.set_text(
            f"acm-design explore: {start_text}"
            + (f", changed {changed}" if changed else "")
            + f"  —  checks {'PASS' if ex.state.passed else 'FAIL'}"
        )
        self.title.set_color("k" if ex.state.passed else "C3")
        env = ex.sim.suite.environments[ex.environment]
        note = "" if env.delay else f" (no delay in {ex.environment}: the mode is unused)"
        what = "drag a slider, pick an environment, or undo"
        if self.show_timing:
            what = (
                f"update {1e3 * ex.state.seconds:.0f} ms (analysis and {len(ex.state.runs)} "
                "simulations); " + what
                if self.update_seconds
                else f"ready in {1e3 * ex.state.seconds:.0f} ms (the uncertainty constants of "
                "each environment are computed once, then reused); " + what
            )
        self._say(f"{what}{note}.")
        self.fig.canvas.draw_idle()
        self.draw_seconds.append(time.perf_counter() - start)
