"""outputs/explorer.py, explorer_window.py: the explorer's numbers are the commands' numbers.

The window is driven the way a user drives it -- ``Slider.set_val``, the radio
buttons, the buttons' callbacks -- and every figure it shows is compared with
``analyze`` and ``Simulator.run`` of the same design, computed separately.
"""

from __future__ import annotations

import json

import matplotlib
import matplotlib.image as mpimg
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from acm_design.analysis.checks import analyze
from acm_design.analysis.design import load_design
from acm_design.cli import main
from acm_design.outputs.explorer import Explorer
from acm_design.outputs.explorer_window import SIZE, ExplorerWindow, current_values, decimated
from acm_design.outputs.plots import DPI, new_figure
from acm_design.simulation.simulate import Simulator


@pytest.fixture(scope="module")
def sim():
    return Simulator()


@pytest.fixture(scope="module")
def explorer(sim):
    return Explorer(sim)


class _IdleCanvas(FigureCanvasAgg):
    """Draws only when asked (``draw_idle`` deferred, as an interactive backend does)."""

    def draw_idle(self, *args, **kwargs):
        pass


def _window(explorer):
    fig = new_figure(SIZE)
    _IdleCanvas(fig)
    return ExplorerWindow(explorer, fig)


def test_a_change_gives_the_numbers_of_analyze_and_simulate(explorer):
    state = explorer.set(gamma=50.0, eps=0.05)
    design = load_design(gamma=50.0, eps=0.05)
    a = analyze(design)
    assert state.slowest_pole == pytest.approx(a.poles.max_real, rel=1e-12)
    assert state.bounds.d1 == pytest.approx(a.bounds.d1, rel=1e-12)
    ours = Simulator(design=design).run("ACM/L").metrics
    assert state.metrics["ACM"].max_pe == pytest.approx(ours.max_pe, rel=1e-12)
    summary = json.loads(json.dumps(state.summary()))  # plain data
    assert summary["runs"]["ACM"]["max_pe_mm"] == pytest.approx(ours.max_pe, rel=1e-12)
    back = explorer.undo()
    assert back.changes == {} and back.metrics["ACM"].max_pe != ours.max_pe
    with pytest.raises(Exception, match="unknown parameter"):
        explorer.set(colour=1.0)


def test_slider_and_radio_events_give_the_numbers_of_analyze_and_simulate(explorer):
    w = _window(explorer)
    w.sliders["gamma"].set_val(50.0)
    w.sliders["eps"].set_val(np.log10(0.05))  # a log slider moves on log10 of the value
    state = explorer.state
    assert state.design.gains.gamma == 50.0 and state.design.adaptive.eps == 0.05
    design = load_design(gamma=50.0, eps=0.05)
    a = analyze(design)
    assert state.slowest_pole == pytest.approx(a.poles.max_real, rel=1e-12)
    assert state.bounds.d1 == pytest.approx(a.bounds.d1, rel=1e-12)
    assert w.sliders["eps"].valtext.get_text() == "0.05"  # the value, not its log
    w.environment.set_active(list(explorer.sim.suite.environments).index("P"))
    assert explorer.state.environment == "P"
    ours = Simulator(design=design).run("CTM/P").metrics
    assert explorer.state.metrics["CTM"].max_pe == pytest.approx(ours.max_pe, rel=1e-12)
    # undo (the button's callback) goes back to L; reset goes to the paper's design
    w.buttons["undo"]._observers.process("clicked", None)
    assert explorer.state.environment == "L"
    w.buttons["reset"]._observers.process("clicked", None)
    assert explorer.state.changes == {} and explorer.state.design.gains.gamma == 100.0
    assert w.sliders["gamma"].val == 100.0  # the controls follow the design
    assert float(w.sliders["eps"].valtext.get_text()) == load_design().adaptive.eps


def test_the_panels_show_the_state(explorer):
    w = _window(explorer)
    w.sliders["Lambda"].set_val(np.log10(10.0))
    state = explorer.state
    poles, bounds, errors, envelope, torque, checks = w.axes
    assert "margin" in poles.get_title() and f"{-state.slowest_pole:.4g}" in poles.get_title()
    heights = [p.get_height() for p in bounds.patches]  # the shown environment's constants
    assert heights[1] == pytest.approx(state.envelope.bounds.d1)  # d0, d1, simulated max ||x||
    assert heights[-1] == pytest.approx(state.x_max) and "(L)" in bounds.get_title()
    labels = [t.get_text() for t in errors.get_legend().get_texts()]
    assert f"ACM: max {state.metrics['ACM'].max_pe:.4g} mm" in labels
    assert "holds" in envelope.get_title() and state.envelope.holds
    text = "".join(t.get_text() for t in checks.texts)
    assert text.count("PASS") == len(state.checks)
    bar_heights = [p.get_height() for p in torque.patches]
    assert state.metrics["ACM"].tau_max[0] in bar_heights


def test_decimation_keeps_every_peak():
    t = np.linspace(0, 1, 10001)
    y = np.abs(np.sin(40 * t)) + (t == t[5003]) * 5.0
    td, yd = decimated(t, y, 200)
    assert yd.size <= 400 and yd.max() == y.max() and yd.min() == y.min()
    assert np.all(np.diff(td) > 0)


def test_snapshot_is_the_window_canvas(capsys, tmp_path, sim):
    png, toml = tmp_path / "ex.png", tmp_path / "ex.toml"
    argv = ["explore", "--set", "gamma=50", "--snapshot", str(png), "--save-design", str(toml)]
    assert main(argv) == 0
    snap = np.round(mpimg.imread(png) * 255).astype(np.uint8)
    assert snap.shape[0] > 800 and np.std(snap[..., :3]) > 5  # drawn, not blank
    import matplotlib.pyplot as plt

    backend = matplotlib.get_backend()
    plt.switch_backend("agg")
    try:  # the window as a user has it: a pyplot figure, moved by a slider
        fig = plt.figure(figsize=SIZE, dpi=DPI)
        w = ExplorerWindow(Explorer(sim), fig)
        w.sliders["gamma"].set_val(50.0)
        fig.canvas.draw()
        canvas = np.asarray(fig.canvas.buffer_rgba())
        plt.close(fig)
    finally:
        plt.switch_backend(backend)
    assert canvas.shape == snap.shape
    assert np.array_equal(canvas, snap)
    # the saved design reproduces the run in simulate
    capsys.readouterr()
    assert main(["simulate", "ACM/L", "--design", str(toml), "--json"]) == 0
    saved = json.loads(capsys.readouterr().out)["metrics"]["max_pe"]
    assert main(["simulate", "ACM/L", "--gamma", "50", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["metrics"]["max_pe"] == pytest.approx(saved, 1e-12)


@pytest.mark.parametrize(
    "argv,message",
    [
        (["explore", "--set", "gamma=fast", "--snapshot", "x.png"], "the value must be a number"),
        (["explore", "--set", "colour=1", "--snapshot", "x.png"], "expected NAME=VALUE"),
        (["explore", "--set", "gamma=1e308", "--snapshot", "x.png"], "--gamma = 1e+308"),
        (["explore", "--experiment", "ACM", "--snapshot", "x.png"], "expected METHOD/ENV"),
        (["explore", "--environment", "Q", "--snapshot", "x.png"], "environment 'Q' unknown"),
        (
            ["explore", "--delay-mode", "late", "--snapshot", "x.png"],
            "--delay-mode = 'late': delay mode unknown",
        ),
        (["explore"], "no display for the window"),
    ],
)
def test_bad_explore_input(capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "MPLBACKEND"):
        monkeypatch.delenv(name, raising=False)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert list(tmp_path.iterdir()) == []


def test_the_starting_design_s_options_stay_under_every_change(sim):
    ex = Explorer(sim, base={"eps": 0.05})
    state = ex.set(gamma=50.0)
    assert state.design.adaptive.eps == 0.05 and state.design.gains.gamma == 50.0
    ours = Simulator(design=load_design(eps=0.05, gamma=50.0)).run("ACM/L").metrics
    assert state.metrics["ACM"].max_pe == pytest.approx(ours.max_pe, rel=1e-12)
    assert current_values(state.design)["eps"] == 0.05


def test_lambda_moves_over_a_design_with_kp_and_kv(sim):
    """A saved design file holds kp/kv; the Lambda slider replaces them (as --Lambda does)."""
    ex = Explorer(sim, base={"kp": 400.0, "kv": 40.0, "gamma": 50.0})
    state = ex.set(Lambda=12.0)
    assert state.design.gains.kv[0, 0] == 24.0 and state.design.gains.gamma == 50.0
    assert ex.set(kp=100.0, kv=20.0).design.gains.kp[0, 0] == 100.0


def test_the_explorer_starts_from_the_simulator_s_design():
    """``Explorer(Simulator(design=mine))`` explores mine (README's API example): its poles,
    bounds and runs are those of ``analyze`` and of another Simulator of the same design."""
    from conftest import CUSTOM_DESIGN

    from acm_design.analysis.design_files import design_file_text

    mine = load_design(**CUSTOM_DESIGN)
    ex = Explorer(Simulator(design=mine))
    state = ex.state
    assert state.design.gains.gamma == 40.0 and state.design.adaptive.eps == 0.2
    assert np.array_equal(state.design.adaptive.Q, mine.adaptive.Q)
    a = analyze(mine)
    assert state.slowest_pole == pytest.approx(a.poles.max_real, rel=1e-12)
    assert state.bounds.d1 == pytest.approx(a.bounds.d1, rel=1e-12)
    ours = Simulator(design=load_design(**CUSTOM_DESIGN)).run("ACM/L").metrics
    assert state.metrics["ACM"].max_pe == pytest.approx(ours.max_pe, rel=1e-12)
    assert ex.starting_design().gains.gamma == 40.0
    moved = ex.set(gamma=50.0)  # a change keeps the rest of the simulator's design
    assert moved.design.adaptive.eps == 0.2 and moved.design.gains.kp[0, 0] == 144.0
    assert design_file_text(moved.design) == design_file_text(
        load_design(**{**CUSTOM_DESIGN, "gamma": 50.0})
    )
    assert ex.reset().design.gains.gamma == 100.0  # reset: the paper's design, as documented
    back = ex.undo()
    assert design_file_text(back.design) == design_file_text(moved.design)


def test_base_options_apply_over_the_simulator_s_design_or_are_refused():
    from acm_design.errors import InputError

    sim = Simulator(design=load_design(gamma=77.0))
    ex = Explorer(sim, base={"eps": 0.05})  # a field the design leaves at the file's value
    assert (ex.state.design.gains.gamma, ex.state.design.adaptive.eps) == (77.0, 0.05)
    assert Explorer(sim, base={"gamma": 77.0}).state.design.gains.gamma == 77.0  # the same
    with pytest.raises(InputError, match=r"gamma = 50.0 given beside a design whose gamma is 77"):
        Explorer(sim, base={"gamma": 50.0})
    lam = Simulator(design=load_design(Lambda=25.0))
    with pytest.raises(InputError, match=r"Lambda = 20.0 given beside a design whose kp is 625 I"):
        Explorer(lam, base={"Lambda": 20.0})
    eps = Simulator(design=load_design(eps=0.3))
    with pytest.raises(InputError, match=r"design_set = '\+' given beside a design whose eps"):
        Explorer(eps, base={"design_set": "+"})


def test_save_design_writes_the_sliders_as_the_window_closes(capsys, tmp_path, sim):
    """explore --save-design FILE (a window): the design of the sliders when it closes is
    written; analyze --design FILE reads it back with the slider's value and the rest."""
    from conftest import CUSTOM_DESIGN

    from acm_design.analysis.design_files import design_file_text, load_design_file
    from acm_design.commands.explore import _explore_window

    class Pyplot:  # the window's pyplot: show() is the user moving a slider, then closing
        figures = []

        @classmethod
        def figure(cls, figsize, dpi):
            fig = new_figure(figsize)
            _IdleCanvas(fig)
            cls.figures.append(fig)
            return fig

        @classmethod
        def show(cls):
            cls.figures[-1]._acm_design_window.sliders["gamma"].set_val(50.0)

    ex = Explorer(Simulator(design=load_design(**CUSTOM_DESIGN)))
    saved = tmp_path / "closed.toml"
    assert _explore_window(Pyplot, ex, saved, tmp_path / "export", at_exit=True) == 0
    assert f"design written to {saved}" in capsys.readouterr().out
    expected = load_design(**{**CUSTOM_DESIGN, "gamma": 50.0})
    assert design_file_text(load_design_file(saved)) == design_file_text(expected)
    assert main(["analyze", "--design", str(saved), "--search-samples", "500", "--json"]) == 0
    gains = json.loads(capsys.readouterr().out)["design"]["gains"]
    assert gains["gamma"] == 50.0 and gains["Kp"] == "diag(144, 100, 100)"


def _texts(fig) -> str:
    from conftest import drawn_texts

    return "\n".join(t.get_text() for t in drawn_texts(fig))


def test_the_first_frame_shows_the_current_design_only_and_its_bars_have_units(sim):
    """The window as it opens: no dashed previous design and no word of one (there is none
    yet); after a move, both.  The Theorem 2.1 bars: d0, d1 beside the simulated max ||x||
    on an axis of ||x|| with its unit, d2 beside the simulated max ||theta_tilde|| on a
    right axis of its own, labelled; every redraw replaces that right axis (not one more
    per move).  No two texts overlap and none runs past the figure's edge, before or after."""
    from conftest import text_overlaps, texts_outside

    explorer = Explorer(sim)
    w = _window(explorer)
    poles, bounds, errors, envelope, torque, checks = w.axes
    first = _texts(w.fig)
    assert "previous" not in first
    assert errors.get_legend().get_title().get_text() == ""
    assert all(line.get_linestyle() == "-" for line in errors.get_lines())
    assert "[N m]" in torque.get_ylabel()
    (right,) = [
        ax for ax in w.fig.axes if ax is not bounds and ax.bbox.bounds == bounds.bbox.bounds
    ]
    assert "‖x‖" in bounds.get_ylabel() and "[rad, rad/s]" in bounds.get_ylabel()
    assert right.get_ylabel() == "‖θ̃‖ [-]"
    ticks = [t.get_text() for t in bounds.get_xticklabels()]
    assert [t.split()[0] for t in ticks] == ["d0", "d1", "d2"]
    b, env = explorer.state.envelope.bounds, explorer.state.envelope
    assert [p.get_height() for p in right.patches] == pytest.approx(
        [b.d2, env.theta_error_norm.max()]
    )
    assert "μ =" in bounds.get_title() and "1/s" in bounds.get_title()
    assert text_overlaps(w.fig) == [] and texts_outside(w.fig) == []
    axes_before = len(w.fig.axes)
    w.sliders["gamma"].set_val(50.0)
    assert len(w.fig.axes) == axes_before
    moved = _texts(w.fig)
    assert "dashed: previous design" in moved and "previous design" in torque.get_title()
    assert any(line.get_linestyle() == "--" for line in errors.get_lines())
    assert text_overlaps(w.fig) == [] and texts_outside(w.fig) == []
