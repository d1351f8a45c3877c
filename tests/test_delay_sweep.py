"""studies/delay_sweep.py, outputs/delay_sweep.py: the delay claim over T, against direct runs."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from acm_design.cli import main
from acm_design.errors import InputError
from acm_design.simulation.simulate import Simulator
from acm_design.studies.delay_sweep import DelaySweep, delay_claim, delay_sweep


def test_growth_is_the_delay_run_over_the_no_delay_run():
    sim = Simulator()
    data = delay_sweep(sim, delays=(0.002, 0.01), modes=("loop",), methods=["CTM"])
    ref = sim.run("CTM/L").metrics.max_pe
    other = Simulator(suite=replace(sim.suite, delay_seconds=0.01))
    direct = other.run("CTM/LD", delay_mode="loop").metrics.max_pe
    run = data.methods["CTM"]["modes"]["loop"][1]
    assert run["delay"] == 0.01 and run["max_pe"] == direct
    assert run["growth"] == pytest.approx(direct / ref, rel=1e-15)
    assert data.methods["CTM"]["reference_max_pe"] == ref


def test_the_sweep_reads_back_equal():
    """DelaySweep at the edge: its fields are the document's keys in order and from_json() of
    to_json() through real JSON text is the same sweep (the report's sweep against the
    committed section: test_report's test_the_report_s_studies_read_back_and_are_its_sections)."""
    sweep = delay_sweep(Simulator(), (0.01,), modes=("loop",))
    document = json.loads(json.dumps(sweep.to_json()))
    assert DelaySweep.from_json(document) == sweep
    assert list(document) == [
        "environment",
        "reference",
        "delays",
        "modes",
        "friction",
        "methods",
        "claim",
    ]
    with pytest.raises(InputError, match=r"sweep.json: not a DelaySweep document \(missing"):
        DelaySweep.from_json({k: v for k, v in document.items() if k != "claim"}, "sweep.json")


def _claim(growths, verdict_of_none="unstable"):
    """:func:`delay_claim` of ACM with one loop run per T = 0.01, 0.05 s of these growths."""

    def row(T, g):
        verdict = "stable" if g is not None else verdict_of_none
        return {"delay": T, "growth": g, "max_pe": g, "verdict": verdict}

    delays = [0.01, 0.05]
    runs = [row(T, g) for T, g in zip(delays, growths, strict=True)]
    return delay_claim(delays, {"ACM": {"modes": {"loop": runs}}}, "ACM")


def test_the_claim_is_read_off_the_growths():
    held = _claim([1.2, 2.5])
    assert held["holds_at"] == [{"mode": "loop", "delay": 0.05, "growth": 2.5}]
    assert "grows 2-3 times under: loop at T = 0.05 s" in held["statement"]
    none = _claim([1.2, None])
    assert none["holds_at"] == [] and "largest growth is x1.2" in none["statement"]
    assert "unstable under loop from T = 0.05 s" in none["statement"]
    assert "marginal" not in none["statement"]
    edge = _claim([1.2, None], verdict_of_none="marginal")
    assert "unstable" not in edge["statement"]
    assert "marginal (at the edge of stability) under loop at T = 0.05 s" in edge["statement"]


def test_bad_delays_are_refused(capsys):
    assert main(["delay-sweep", "--delays", "0.0001"]) == 2
    assert "whole number (>= 2) of steps" in capsys.readouterr().err
    assert main(["delay-sweep", "--delay-modes", "late"]) == 2
    assert "--delay-modes = 'late': delay mode unknown" in capsys.readouterr().err


def _by_hand() -> DelaySweep:
    """ACM: stable, then marginal, then unstable under loop; CTM stable with growths of
    every width (x1, x0.9999, x1.067): the cells a table must keep in line."""

    def row(T, pe, ref, verdict="stable"):
        return {
            "delay": T,
            "status": "stable" if pe is not None else "unstable at t = 0.1170 s",
            "verdict": verdict,
            "margin": None,
            "amplification": None,
            "unstable_at": None,
            "max_pe": pe,
            "growth": None if pe is None else pe / ref,
        }

    delays = [0.001, 0.003, 0.05]
    acm = {
        "model": [row(T, 1.279, 1.28) for T in delays],
        "loop": [row(0.001, 1.287, 1.28), row(0.003, None, 1.28, "marginal")]
        + [row(0.05, None, 1.28, "unstable")],
    }
    ctm = {
        "model": [row(T, 32.86 * (1 - T / 10), 32.86) for T in delays],
        "loop": [row(T, 32.86 * (1 + 1.34 * T), 32.86) for T in delays],
    }
    return DelaySweep(
        environment="LD",
        reference="L",
        delays=delays,
        modes=["model", "loop"],
        friction="none",
        methods={
            "ACM": {"reference_max_pe": 1.28, "modes": acm},
            "CTM": {"reference_max_pe": 32.86, "modes": ctm},
        },
        claim={"holds_at": [], "statement": "no delay mode makes ACM's max P_e grow 2-3 times"},
    )


def test_the_table_s_columns_line_up():
    from conftest import unaligned_rows

    from acm_design.outputs.delay_sweep import format_delay_sweep

    lines = format_delay_sweep(_by_hand()).splitlines()
    table = lines[1:-1]  # between the title and the claim
    assert table[0].startswith("method, delay mode") and len(table) == 7
    assert unaligned_rows(table) == []
    assert sum(len(row.split("  ")) > 1 for row in table[1:]) == 4  # every mode row compared


def test_a_marker_means_one_thing_and_the_legend_covers_no_data(tmp_path):
    """Circles are the stable runs' growths (on their lines); a marginal run is a hollow
    square, an unstable one its mode's cross, on the lower edge; the legend beside the axes
    (it covers no line, mark or the claim's band) names each; no texts overlap."""
    from conftest import text_overlaps, texts_outside
    from matplotlib.markers import MarkerStyle

    from acm_design.outputs.delay_sweep import plot_delay_sweep
    from acm_design.outputs.plots import SIZES, new_figure, save_figure, styled

    fig = new_figure(SIZES["delay_sweep"])
    (ax,) = styled(plot_delay_sweep)(_by_hand(), fig)
    save_figure(fig, tmp_path / "delay.png")
    assert {line.get_marker() for line in ax.get_lines() if line.get_label()[:1] != "_"} == {"o"}
    marks = {c.get_label(): c for c in ax.collections}
    assert set(marks) == {"ACM, loop: marginal", "ACM, loop: unstable"}
    for label, shape in (("ACM, loop: marginal", "s"), ("ACM, loop: unstable", "+")):
        style = MarkerStyle(shape)
        drawn = marks[label].get_paths()[0].vertices
        np.testing.assert_allclose(
            drawn, style.get_path().transformed(style.get_transform()).vertices
        )
    assert text_overlaps(fig) == [] and texts_outside(fig) == []  # drawn on the Agg canvas
    renderer = fig.canvas.get_renderer()
    legend = ax.get_legend().get_window_extent(renderer)
    assert legend.x0 >= ax.get_window_extent(renderer).x1
