"""outputs/explorer.py: the explorer's numbers are the commands' numbers for that design."""

from __future__ import annotations

import json

import matplotlib.image as mpimg
import numpy as np
import pytest

from acm_design.analysis.checks import analyze
from acm_design.analysis.design import load_design
from acm_design.cli import main
from acm_design.outputs.explorer import Explorer
from acm_design.simulation.simulate import Simulator


@pytest.fixture(scope="module")
def explorer():
    return Explorer(Simulator())


def test_a_change_gives_the_numbers_of_analyze_and_simulate(explorer):
    state = explorer.set(gamma=50.0, eps=0.05)
    design = load_design(gamma=50.0, eps=0.05)
    a = analyze(design)
    assert state["slowest_pole"] == pytest.approx(a.poles.max_real, rel=1e-12)
    assert state["bounds"]["d1"] == pytest.approx(a.bounds.d1, rel=1e-12)
    ours = Simulator(design=design).run("ACM/L").metrics
    assert state["metrics"]["ACM"].max_pe == pytest.approx(ours.max_pe, rel=1e-12)
    back = explorer.undo()
    assert back["changes"] == {} and back["metrics"]["ACM"].max_pe != ours.max_pe
    with pytest.raises(Exception, match="unknown parameter"):
        explorer.set(colour=1.0)


def test_snapshot_and_saved_design_round_trip(capsys, tmp_path):
    png, toml = tmp_path / "ex.png", tmp_path / "ex.toml"
    argv = ["explore", "--set", "gamma=50", "--snapshot", str(png), "--save-design", str(toml)]
    assert main(argv) == 0
    img = mpimg.imread(png)
    assert img.shape[0] > 400 and np.std(img[..., :3]) > 0.02  # drawn, not blank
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
        (["explore"], "the interactive window is not built yet"),
    ],
)
def test_bad_explore_input(capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert list(tmp_path.iterdir()) == []


def test_the_starting_design_s_options_stay_under_every_change():
    ex = Explorer(Simulator(), base={"eps": 0.05})
    state = ex.set(gamma=50.0)
    assert state["design"].adaptive.eps == 0.05 and state["design"].gains.gamma == 50.0
    ours = Simulator(design=load_design(eps=0.05, gamma=50.0)).run("ACM/L").metrics
    assert state["metrics"]["ACM"].max_pe == pytest.approx(ours.max_pe, rel=1e-12)
