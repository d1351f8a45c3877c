"""studies/reproduce.py, outputs/reproduce.py: interpretations ranked by distance to Table 2."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest

from acm_design.cli import main
from acm_design.errors import InputError
from acm_design.simulation.simulate import Simulator
from acm_design.studies.reproduce import (
    UNSTABLE_PENALTY,
    Interpretation,
    Reproduction,
    distance,
    parse_grid,
    reproduce,
)


def test_distance_on_hand_made_figures():
    paper = {"a": 1.0, "b": 2.0, "c": None, "d": 4.0}
    assert distance({"a": 10.0, "b": 2.0, "d": 0.4}, paper) == pytest.approx((1 + 0 + 1) / 3)
    assert distance({"a": 1.0, "b": None, "d": 4.0}, paper) == pytest.approx(UNSTABLE_PENALTY / 3)
    assert distance({"a": 0.0, "b": 2.0, "d": 4.0}, paper) == pytest.approx(UNSTABLE_PENALTY / 3)
    assert distance({"a": 1 / math.e, "b": 2, "d": 4}, paper, penalty=9) == pytest.approx(
        math.log10(math.e) / 3
    )
    with pytest.raises(InputError, match="no figure"):
        distance({"a": 1.0}, {"a": None})


def test_a_two_point_grid_equals_two_direct_table_runs(capsys):
    grid = [
        Interpretation(2, True, "none", "model", 0.05),
        Interpretation(1, True, "coulomb", "model", 0.05),
    ]
    data = reproduce(Simulator(), grid)
    assert [r["rank"] for r in data.interpretations] == [1, 2]
    assert data.default["label"] == grid[0].label()  # the toolkit's default is in the grid
    by_label = {r["label"]: r for r in data.interpretations}
    for it, argv in (
        (grid[0], ["table", "--json"]),
        (grid[1], ["table", "--digits", "1", "--friction", "coulomb", "--json"]),
    ):
        assert main(argv) == 0
        table = {r["experiment"]: r for r in json.loads(capsys.readouterr().out)["rows"]}
        ours = by_label[it.label()]
        assert len(ours["rows"]) == 12
        for row in ours["rows"]:
            for key in ("max_pe", "pe_1", "pe_2", "paper_max_pe"):
                assert row[key] == table[row["experiment"]][key], (it, row["experiment"], key)
        figures = {
            (r["experiment"], k): r[k] for r in ours["rows"] for k in ("max_pe", "pe_1", "pe_2")
        }
        paper = {
            (r["experiment"], k): r[f"paper_{k}"]
            for r in ours["rows"]
            for k in ("max_pe", "pe_1", "pe_2")
        }
        assert ours["distance"] == pytest.approx(distance(figures, paper), rel=1e-12)
    best, second = data.interpretations
    assert best["distance"] <= second["distance"]


def test_the_grid_reads_back_and_is_the_command_s_json(capsys):
    """Reproduction at the edge: its fields are the document's keys in order, from_json() of
    to_json() through real JSON text is the same grid, and the command's ``--json`` is the
    document without its wall time (the report's grid against the committed section:
    test_report's test_the_report_s_studies_read_back_and_are_its_sections)."""
    grid = parse_grid(
        digits=[2], armature=[True], friction=["none", "viscous"], delay_modes=["model"]
    )
    fit = reproduce(Simulator(), grid)
    document = json.loads(json.dumps(fit.to_json()))
    assert Reproduction.from_json(document) == fit
    assert list(document) == ["interpretations", "penalty", "figures", "default", "seconds"]
    with pytest.raises(InputError, match=r"grid.json: not a Reproduction document \(unknown"):
        Reproduction.from_json({**document, "extra": 1}, "grid.json")
    argv = ["reproduce", "--grid-digits", "2", "--grid-armature", "on", "--grid-frictions"]
    assert main([*argv, "none,viscous", "--grid-delay-modes", "model", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == {k: v for k, v in document.items() if k != "seconds"}
    assert Reproduction.from_json(printed) == replace(fit, seconds=None)  # --json reads back


def test_the_grid_is_checked():
    assert len(parse_grid()) == 48 and len(parse_grid(Q=[1.0, 10.0])) == 96
    assert (
        len(parse_grid(digits=[2], friction=["none"], delay_modes=["model"], delays=[0.01, 0.05]))
        == 4
    )
    for kwargs, message in (
        ({"digits": [7]}, "digits = 7"),
        ({"friction": ["sticky"]}, "friction = 'sticky': friction mode unknown"),
        ({"delay_modes": ["late"]}, "reproduce: delay_modes = 'late': delay mode unknown"),
        ({"delays": [0.0003]}, "delay T = 0.0003"),
        ({"Q": [0.0]}, "Q scale = 0.0"),
    ):
        with pytest.raises(InputError, match=message):
            parse_grid(**kwargs)


@pytest.mark.parametrize(
    "argv,message",
    [
        (["reproduce", "--grid-armature", "maybe"], "--grid-armature = 'maybe'"),
        (["reproduce", "--grid-digits", "2,,1"], "an empty entry"),
        (["reproduce", "--grid-frictions", "sticky"], "friction = 'sticky': friction mode unknown"),
        (["reproduce", "--top", "0"], "--top = 0"),
        (["reproduce", "--plot", "x.gif"], "--plot"),
    ],
)
def test_bad_reproduce_input(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
