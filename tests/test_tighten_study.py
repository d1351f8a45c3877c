"""studies/tighten_study.py (its text: outputs/tighten_study.py): the optimised Q simulated."""

from __future__ import annotations

import json

import numpy as np
import pytest

from acm_design.analysis.design import load_design
from acm_design.cli import main
from acm_design.errors import InputError
from acm_design.simulation.simulate import Simulator
from acm_design.studies.tighten_study import TightenStudy, tighten_study

#: the document's keys as the study wrote them before TightenStudy (a plain dict)
KEYS = ["optimization", "experiment", "before", "after"]
RUN_KEYS = ["status", "max_pe", "pe_2", "step", "d1", "mu", "d2", "max_x_norm", "conservatism"]
RUN_KEYS += ["envelope_holds", "why"]


def test_the_optimised_q_is_simulated_as_its_own_design(capsys):
    assert main(["analyze", "--optimize-Q", "diagonal", "--max-condition", "10", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    t = out["optimize_q"]
    Q = np.array(t["optimization"]["Q_optimal"])
    assert np.linalg.eigvalsh(Q).min() == pytest.approx(1.0, rel=1e-9)  # the normalisation
    assert np.linalg.cond(Q) <= 10 * (1 + 1e-9)
    assert t["optimization"]["objective_optimal"] < t["optimization"]["objective_initial"]
    ours = Simulator(design=load_design(Q=Q.tolist())).run("ACM/L").metrics
    assert t["after"]["max_pe"] == pytest.approx(ours.max_pe, rel=1e-12)
    assert t["before"]["max_pe"] == pytest.approx(Simulator().run("ACM/L").metrics.max_pe, 1e-12)
    for key in ("before", "after"):  # the guarantee holds along both runs, and is looser
        assert t[key]["envelope_holds"] and t[key]["conservatism"] > 1
    assert t["after"]["d1"] < t["before"]["d1"]


def test_max_condition_needs_optimize_q(capsys):
    assert main(["analyze", "--max-condition", "10"]) == 2
    assert "without --optimize-Q" in capsys.readouterr().err


@pytest.mark.parametrize(
    "Q,mode",
    [
        ([1, 1, 1, 1, 1, 1, 1, 1, 100], "diagonal"),  # kappa(Q) = 100 > the report's 10
        ((np.eye(9) + 0.05 * (np.eye(9, k=1) + np.eye(9, k=-1))).tolist(), "full"),  # not diagonal
    ],
)
def test_the_report_s_search_starts_from_any_design_s_q(monkeypatch, Q, mode):
    """The mode and the kappa bound follow the design's Q (the search itself: test_tighten)."""
    from acm_design.studies import tighten_study as ts

    seen = {}

    def record(sim, mode, store=None, max_condition=None):
        seen.update(mode=mode, max_condition=max_condition)
        return TightenStudy(optimization={}, experiment="ACM/L", before={}, after={})

    monkeypatch.setattr(ts, "tighten_study", record)
    design = load_design(Q=Q)
    assert "not_applicable" not in ts.tightest_for_report(Simulator(design=design), None, 10.0)
    assert seen["mode"] == mode
    assert seen["max_condition"] == pytest.approx(max(10.0, np.linalg.cond(design.adaptive.Q)))


def test_a_design_the_search_cannot_start_from_is_said_so(monkeypatch):
    from acm_design.studies import tighten_study as ts

    def refuse(*_a, **_k):
        raise InputError("Assumption 2.1 fails")

    monkeypatch.setattr(ts, "tighten_study", refuse)
    out = ts.tightest_for_report(Simulator(), None, 10.0)
    assert out == {"not_applicable": "Assumption 2.1 fails"}


def test_the_study_is_its_json_document_and_reads_back_equal(capsys):
    """TightenStudy at the edge: analyze --optimize-Q --json's ``optimize_q`` is to_json()
    without the search's seconds (the keys, in the order of the plain dict before it), the
    report's section is to_json(), and from_json() of it through real JSON text is equal."""
    from acm_design.studies.tighten_study import tightest_for_report

    result = tighten_study(Simulator(), "diagonal", max_condition=10.0)
    document = json.loads(json.dumps(result.to_json(), allow_nan=False))
    assert list(document) == KEYS
    assert list(document["before"]) == RUN_KEYS == list(document["after"])
    assert result.experiment == "ACM/L" and result.optimization["seconds"] > 0
    assert TightenStudy.from_json(document) == result
    assert main(["analyze", "--optimize-Q", "diagonal", "--max-condition", "10", "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)["optimize_q"]
    del document["optimization"]["seconds"]  # on stderr: the same design, the same JSON
    assert shown == document
    section = tightest_for_report(Simulator(), None, 10.0)
    assert list(section) == KEYS and section["after"] == document["after"]
    with pytest.raises(InputError, match=r"q.json: not a TightenStudy document \(unknown key"):
        TightenStudy.from_json({**document, "extra": 1}, "q.json")


def test_the_optimised_q_is_saved_as_a_design_file_every_command_reads(capsys, tmp_path):
    """analyze --optimize-Q --save-design on a custom design: analyze --design of the file
    finds the optimised Q and its d1 again (from scratch), with the rest of the design."""
    from conftest import CUSTOM_DESIGN, custom_design_file

    from acm_design.analysis.design_files import design_file_text, load_design_file

    mine = custom_design_file(tmp_path, search_samples=500)
    saved = tmp_path / "tight.toml"
    argv = ["analyze", "--design", str(mine), "--optimize-Q", "diagonal", "--max-condition", "10"]
    assert main([*argv, "--save-design", str(saved), "--json"]) == 0
    out, _ = capsys.readouterr()
    opt = json.loads(out)["optimize_q"]["optimization"]
    Q = np.array(opt["Q_optimal"])
    design = load_design_file(saved)
    assert np.array_equal(design.adaptive.Q, Q)  # exact, through the file's text
    expected = load_design(**{**CUSTOM_DESIGN, "Q": Q.tolist()}, search_samples=500)
    assert design_file_text(design) == design_file_text(expected)
    assert main(["analyze", "--design", str(saved), "--json"]) == 0
    d1 = json.loads(capsys.readouterr().out)["theorem_2_1"]["d1"]
    assert d1 == pytest.approx(opt["objective_optimal"], rel=1e-9)
    assert main(["analyze", "--design", str(mine), "--save-design", str(saved)]) == 0
    assert "design written to" in capsys.readouterr().out  # without --optimize-Q: as analysed
    assert design_file_text(load_design_file(saved)) == design_file_text(
        load_design(**CUSTOM_DESIGN, search_samples=500)
    )
