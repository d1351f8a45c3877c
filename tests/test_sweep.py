"""studies/sweep.py, outputs/sweep.py: the design over a parameter grid, against closed forms."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_error_system import joint_cubic  # det(sI - A_i) of (3.17), expanded by hand

from acm_design.cli import main


def test_slowest_pole_follows_the_closed_forms(capsys):
    code = main(
        ["sweep", "gamma=0:200:5", "--search-samples", "500", "--experiment", "CTM/L", "--json"]
    )
    assert code == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [r["values"]["gamma"] for r in rows] == [0.0, 50.0, 100.0, 150.0, 200.0]
    # gamma = 0: A is block triangular, the filter's pole -alpha is the slowest (Remark 3.5 form)
    assert rows[0]["slowest_pole"] == pytest.approx(-0.01, rel=1e-9)
    for r in rows[1:]:
        roots = np.roots(joint_cubic(400.0, 40.0, 0.01, 0.9999, r["values"]["gamma"]))
        assert r["slowest_pole"] == pytest.approx(roots.real.max(), rel=1e-9)
        assert r["passed"] and r["max_pe"] > 0 and r["d1"] > 0


def test_a_swept_payload_reaches_the_simulation(capsys):
    assert main(["sweep", "payload=1:5:2", "--search-samples", "500", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert rows[0]["max_pe"] < rows[1]["max_pe"]  # a heavier unknown payload, a larger error


@pytest.mark.parametrize(
    "argv,message",
    [
        (["sweep", "colour=0:1:3"], "expected NAME=START:STOP:N with NAME one of"),
        (["sweep", "gamma=0:1"], "expected NAME=START:STOP:N"),
        (["sweep", "gamma=0:1:1.5"], "N = '1.5' must be a whole number in [2, 400]"),
        (["sweep", "gamma=0:1e308:3"], "sweep gamma = 1e+308: must be in [0, 10000]"),
        (["sweep", "eps=0:1:3", "--log"], "--log needs START and STOP > 0"),
        (["sweep", "gamma=0:1:30", "beta=0:1:30"], "900 grid points, more than 400"),
        (["sweep", "gamma=0:1:3", "--gamma", "5"], "sweep gamma: also given as an option"),
    ],
)
def test_bad_sweeps(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


def test_the_other_design_options_hold_at_every_point(capsys, tmp_path):
    args = ["sweep", "gamma=50:100:2", "--search-samples", "500", "--experiment", "CTM/L", "--json"]
    assert main(args) == 0
    plain = json.loads(capsys.readouterr().out)["rows"]
    assert main([*args, "--eps", "0.05"]) == 0
    with_eps = json.loads(capsys.readouterr().out)["rows"]
    for a, b in zip(plain, with_eps, strict=True):  # eps enters (2.13): d1 changes
        assert b["d1"] != pytest.approx(a["d1"], rel=1e-6)
    design = tmp_path / "d.toml"
    design.write_text("eps = 0.05\n")
    assert main([*args, "--design", str(design)]) == 0
    from_file = json.loads(capsys.readouterr().out)["rows"]
    assert [r["d1"] for r in from_file] == [r["d1"] for r in with_eps]


def test_a_swept_lambda_replaces_a_design_file_s_kp_and_kv():
    """As --Lambda does on the command line: kp/kv of the base give way to the swept Lambda."""
    import numpy as np

    from acm_design.analysis.checks import analyze
    from acm_design.analysis.design import load_design
    from acm_design.simulation.simulate import Simulator
    from acm_design.studies.sweep import sweep

    data = sweep(Simulator(), {"Lambda": np.array([10.0])}, "ACM/L", base={"kp": 9.0, "kv": 6.0})
    (row,) = data["rows"]
    assert row["slowest_pole"] == analyze(load_design(Lambda=10.0)).poles.max_real
