"""plots.py: figure functions draw into what they are given and write nothing."""

from __future__ import annotations

import os

import matplotlib
import numpy as np
import pytest

from acm_design.analysis.design import load_design
from acm_design.outputs import plots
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
