"""plots.py: figure functions draw into what they are given and write nothing."""

from __future__ import annotations

import os
import re

import matplotlib
import numpy as np
import pytest
from conftest import text_overlaps, texts_outside

from acm_design.analysis.design import load_design
from acm_design.outputs import plot_labels, plots
from acm_design.simulation.simulate import Simulator


@pytest.fixture(scope="module")
def runs():
    sim = Simulator()
    return sim, {name: sim.run(name) for name in ("ACM/L", "CTM/L")}


def test_figure_functions_draw_into_the_given_figure_only(runs, tmp_path, monkeypatch):
    sim, by = runs
    monkeypatch.chdir(tmp_path)
    backend, font = matplotlib.get_backend(), matplotlib.rcParams["font.size"]
    rows = [
        {
            "method": m,
            "environment": "L",
            "max_pe": r.metrics.max_pe,
            "tau_max": list(r.metrics.tau_max),
            "tau_rms": list(r.metrics.tau_rms),
        }
        for m, r in (("ACM", by["ACM/L"]), ("CTM", by["CTM/L"]))
    ]
    calls = [
        (plots.pole_map, (np.array([-1 + 0j, -2 + 1j, -2 - 1j]),), "fig"),
        (plots.bode_compensator, (load_design().gains,), "fig"),
        (plots.time_series, (by["ACM/L"], "e", "t", "e [deg]", "joint {i}"), "ax"),
        (plots.hand_errors_all, (list(by.values()), ["ACM", "CTM"]), "fig"),
        (plots.torque_bars, (rows, "ACM", "CTM"), "fig"),
        (plots.baseline_bars, (rows, ["ACM", "CTM"], ["L"]), "fig"),
        (plots.plot_run, (by["ACM/L"],), "fig"),
    ]
    for draw, args, where in calls:
        fig = plots.new_figure((6, 4))
        artists = draw(*args, ax=fig.subplots()) if where == "ax" else draw(*args, fig=fig)
        assert artists is not None, draw.__name__  # it returns what it drew
        assert fig.axes and any(ax.has_data() for ax in fig.axes), draw.__name__
    assert os.listdir(tmp_path) == []  # nothing written
    assert matplotlib.get_backend() == backend  # the backend is not switched
    assert matplotlib.rcParams["font.size"] == font  # the style was local (rc_context)


def test_a_run_figure_draws_the_estimates_a_method_has(runs):
    """ACM: theta_hat of (2.7) in a third panel; SL: its a_hat; CTM has none: two panels."""
    sim, by = runs
    for name, panels, state in (
        ("ACM/L", 3, "theta_hat"),
        ("CTM/L", 2, None),
        ("SL/L", 3, "a_hat"),
    ):
        result = by.get(name) or sim.run(name)
        fig = plots.plot_run(result, fig=plots.new_figure((6, 6)))
        assert len(fig.axes) == panels, name
        if state is not None:  # every estimate drawn, as the signals hold it
            lines = fig.axes[2].get_lines()
            assert len(lines) == result.signals[state].shape[0], name
            np.testing.assert_array_equal(lines[0].get_ydata(), result.signals[state][0])


def test_save_figure_is_the_only_writer_and_is_deterministic(tmp_path):
    fig = plots.new_figure((4, 3))
    plots.pole_map(np.array([-1 + 0j]), fig=fig)
    a = plots.save_figure(fig, tmp_path / "a.png").read_bytes()
    fig = plots.new_figure((4, 3))
    plots.pole_map(np.array([-1 + 0j]), fig=fig)
    b = plots.save_figure(fig, tmp_path / "b.png").read_bytes()
    assert a == b and a[:8] == b"\x89PNG\r\n\x1a\n"


def test_log_axes_are_labelled_in_plain_text_as_matplotlib_chooses(tmp_path):
    """The saved figure's log labels: matplotlib's ticks and numbers, Unicode instead of TeX;
    minor ticks at 2 and 5 of each decade; an axis a plot set up itself is left alone."""
    fig = plots.new_figure((4, 3))
    wide, narrow, own = fig.subplots(1, 3)
    wide.loglog([1e-3, 1e4], [1e-5, 10])
    narrow.semilogy([0, 1], [0.3, 0.9])
    own.semilogy([0, 1], [0.3, 0.9])
    own.yaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    own.yaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _p: f"{v:g}"))
    plots.save_figure(fig, tmp_path / "log.png")
    assert (tmp_path / "log.png").stat().st_size > 0

    def labels(axis, minor=False):
        ticks = axis.get_minorticklabels() if minor else axis.get_majorticklabels()
        return [t.get_text() for t in ticks if t.get_text()]

    assert "10⁻³" in labels(wide.xaxis) and "10⁴" in labels(wide.xaxis)
    assert "10⁻⁵" in labels(wide.yaxis) and not any("$" in s for s in labels(wide.yaxis))
    minor = list(wide.xaxis.get_minor_locator().tick_values(1.0, 10.0))
    assert 2.0 in minor and 5.0 in minor and 3.0 not in minor
    assert "3×10⁻¹" in labels(narrow.yaxis, minor=True)
    assert isinstance(own.yaxis.get_minor_locator(), matplotlib.ticker.NullLocator)
    assert not any("⁻" in s for s in labels(own.yaxis))


# ------------------------------------------------------- figures that read at a glance

#: a design of one's own: other gains, another eps, L and a diagonal Q (issue 22)
CUSTOM = {
    "kp": 900.0,
    "kv": 60.0,
    "gamma": 50.0,
    "beta": 0.999,
    "eps": 0.1,
    "L": 500.0,
    "Q": [1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 5.0, 5.0, 5.0],
}


@pytest.fixture(scope="module")
def custom():
    design = load_design(**CUSTOM)
    return design, Simulator(design=design)


def test_pole_groups_name_a_complex_pair_once_with_its_multiplicity():
    """By hand: -1 once, -2 +- 3j three times (its conjugates not counted again)."""
    poles = np.array([-1.0, *([-2 + 3j] * 3), *([-2 - 3j] * 3)])
    assert plot_labels.pole_groups(poles) == [(-2.0, 3.0, "-2 ± 3j (×3)"), (-1.0, 0.0, "-1")]
    assert plot_labels.pole_groups([-19.557758] * 3) == [(-19.56, 0.0, "-19.56 (×3)")]


def test_pole_labels_name_every_pole_once_and_cover_no_other_text(custom, tmp_path):
    """The report's pole map for the paper's design, a design of one's own (a complex pair
    beside a real triple), poles crowded within 3 1/s, and an unstable design: one label per
    distinct pole (pair), no two texts overlapping (boxes of the rendered Text artists), none
    cut off by the figure's edge, and the title saying whether A is stable."""
    from acm_design.analysis import analyze

    design, _ = custom
    cases = {
        "paper": analyze(load_design()).poles.poles,
        "custom": analyze(design).poles.poles,
        "crowded": np.array([-20, -20.5, -21, -19.7, -19.4, -22, -5 + 3j, -5 - 3j, -5.2 + 2.8j]),
        "unstable": np.array([0.5, -1, -2 + 0.1j, -2 - 0.1j, -100]),
    }
    for name, poles in cases.items():
        fig = plots.new_figure(plots.SIZES["pole_map"])
        (ax,) = plots.pole_map(poles, fig=fig)
        plots.save_figure(fig, tmp_path / f"{name}.png")  # laid out as saved
        labels = [t.get_text() for t in ax.texts]
        assert labels == [g[2] for g in plot_labels.pole_groups(poles)], name
        assert text_overlaps(fig) == [], name
        assert texts_outside(fig) == [], name
        stable = bool(np.all(np.real(poles) < 0))
        assert ("NOT all" in ax.get_title()) is not stable, name
    custom_labels = plot_labels.pole_groups(cases["custom"])
    assert any("±" in text and "(×3)" in text for *_, text in custom_labels)


def _data_axes(fig):
    return [ax for ax in fig.axes if ax.has_data()]


def test_every_axis_of_a_design_s_figures_is_one_quantity_with_its_unit(custom, runs, tmp_path):
    """The run figure, Theorem 2.1's envelopes and the Bode plot of the paper's design and of
    one's own: every y axis with data says what it is and its unit in brackets, the bottom
    axes their time or frequency, and no two texts overlap."""
    from acm_design.simulation.guarantees import theorem_check

    design, sim_custom = custom
    sim, by = runs
    for s, d in ((sim, load_design()), (sim_custom, design)):
        run = by["ACM/L"] if s is sim else s.run("ACM/L")
        figures = [
            plots.plot_run(run, fig=plots.new_figure(plots.SIZES["run"])),
            plots.styled(plots.theorem_envelopes)(
                theorem_check(s, "ACM/L", run),
                "ACM/L",
                fig=plots.new_figure(plots.SIZES["theorem_envelopes"]),
            )[0].get_figure(),
            plots.bode_compensator(d.gains, fig=plots.new_figure(plots.SIZES["bode_compensator"]))[
                0
            ].get_figure(),
        ]
        for fig in figures:
            axes = _data_axes(fig)
            for ax in axes:
                assert re.search(r"\[[^\]]+\]", ax.get_ylabel()), ax.get_ylabel()
            assert re.search(r"\[(s|rad/s)\]", axes[-1].get_xlabel()), axes[-1].get_xlabel()
            plots.save_figure(fig, tmp_path / "figure.png")
            assert text_overlaps(fig) == [], [ax.get_title() for ax in axes]
