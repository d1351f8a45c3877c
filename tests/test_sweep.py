"""studies/sweep.py, outputs/sweep.py: the design over a parameter grid, against closed forms."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_error_system import joint_cubic  # det(sI - A_i) of (3.17), expanded by hand

from acm_design.cli import main
from acm_design.errors import InputError
from acm_design.files import dumps
from acm_design.simulation.simulate import Simulator
from acm_design.studies.sweep import Sweep, sweep

#: the document's keys as ``acm-design sweep --json`` wrote them before Sweep (a plain dict)
KEYS = ["experiment", "parameters", "friction", "rows"]
ROW_KEYS = ["values", "poles", "slowest_pole", "lambda_min_P", "mu", "d0", "d1", "d2", "passed"]
ROW_KEYS += ["failure", "status", "max_pe", "pe_1", "pe_2", "tau_max", "why"]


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
    from acm_design.analysis.checks import analyze
    from acm_design.analysis.design import load_design

    data = sweep(Simulator(), {"Lambda": np.array([10.0])}, "ACM/L", base={"kp": 9.0, "kv": 6.0})
    (row,) = data.rows
    assert row["slowest_pole"] == analyze(load_design(Lambda=10.0)).poles.max_real


def test_a_sweep_is_its_json_document_and_reads_back_equal(capsys):
    """Sweep at the edge: the command's --json is to_json() (the keys, in the order of the
    plain dict before Sweep); from_json() of it through real JSON text is the same result;
    a stable point and one that diverges (nulls) both survive the trip."""
    ranges = {"gamma": np.array([100.0, 10000.0])}
    result = sweep(Simulator(), ranges, "ACM/L", base={"search_samples": 500})
    argv = ["sweep", "gamma=100:10000:2", "--search-samples", "500", "--json"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out == dumps(result.to_json(), indent=2) + "\n"  # print_json of the document
    document = json.loads(out)
    assert list(document) == KEYS and all(list(r) == ROW_KEYS for r in document["rows"])
    assert (result.experiment, result.parameters, result.friction) == ("ACM/L", ["gamma"], "none")
    stable, diverged = result.rows
    assert stable["status"] == "stable" and stable["max_pe"] > 0 and len(stable["tau_max"]) == 3
    assert diverged["status"].startswith("unstable at t = ") and diverged["max_pe"] is None
    assert Sweep.from_json(document) == result
    with pytest.raises(
        InputError, match=r"sweep.json: not a Sweep document \(missing key\(s\) rows"
    ):
        Sweep.from_json({k: v for k, v in document.items() if k != "rows"}, "sweep.json")


def test_a_sweep_varies_the_simulator_s_design():
    """The fields a sweep does not vary are the simulator's design's (not the paper's)."""
    from acm_design.analysis.checks import analyze
    from acm_design.analysis.design import load_design

    sim = Simulator(design=load_design(eps=0.05, search_samples=500))
    data = sweep(sim, {"gamma": np.array([50.0, 100.0])}, "CTM/L")
    for row in data.rows:
        design = load_design(eps=0.05, search_samples=500, gamma=row["values"]["gamma"])
        assert row["d1"] == pytest.approx(analyze(design).bounds.d1, rel=1e-12)
    with pytest.raises(InputError, match=r"sweep: eps = 0.1 given beside a design whose eps"):
        sweep(sim, {"gamma": np.array([50.0])}, "CTM/L", base={"eps": 0.1})
    with pytest.raises(InputError, match=r"sweep gamma: both swept and in base="):
        sweep(sim, {"gamma": np.array([50.0])}, "CTM/L", base={"gamma": 1.0})


def test_save_design_writes_the_best_point_of_a_custom_design(capsys, tmp_path):
    """sweep --save-design: the point of the stated criterion, printed, written as a design
    file; analyze and simulate --design of it give that point's numbers again."""
    from conftest import CUSTOM_DESIGN, custom_design_file

    from acm_design.analysis.design import load_design
    from acm_design.analysis.design_files import design_file_text, load_design_file
    from acm_design.studies.sweep import BEST_POINT

    mine = custom_design_file(tmp_path, search_samples=500)
    saved = tmp_path / "best.toml"
    argv = ["sweep", "L=100:1000:3", "--design", str(mine), "--save-design", str(saved)]
    assert main([*argv, "--json"]) == 0
    out, err = capsys.readouterr()
    rows = json.loads(out)["rows"]  # --json: the document alone on stdout, the rest on stderr
    good = [r for r in rows if r["passed"] and r["max_pe"] is not None]
    best = min(good, key=lambda r: r["max_pe"])
    assert f"best point ({BEST_POINT}): L = {best['values']['L']:g}" in err
    assert f"design written to {saved}" in err
    expected = load_design(**CUSTOM_DESIGN, search_samples=500, L=best["values"]["L"])
    assert design_file_text(load_design_file(saved)) == design_file_text(expected)
    assert main(["simulate", "ACM/L", "--design", str(saved), "--json"]) == 0
    again = json.loads(capsys.readouterr().out)["metrics"]["max_pe"]
    assert again == pytest.approx(best["max_pe"], rel=1e-12)
    assert main(["analyze", "--design", str(saved), "--json"]) == 0
    d1 = json.loads(capsys.readouterr().out)["theorem_2_1"]["d1"]
    assert d1 == pytest.approx(best["d1"], rel=1e-12)


def test_no_design_is_saved_when_no_point_qualifies(capsys, tmp_path):
    saved = tmp_path / "best.toml"
    argv = ["sweep", "gamma=0:1:2", "--search-samples", "500", "--save-design", str(saved)]
    assert main(argv) == 1  # both points diverge (the stiff loop of gamma ~ 0)
    out, err = capsys.readouterr()
    assert "sweep of gamma" in out and not saved.exists()
    assert err.startswith("acm-design: check failed: sweep: no grid point passes every check")


def test_the_figure_puts_d1_and_max_pe_on_their_own_labelled_axes(tmp_path):
    """The sweep's figure: d1 on the left axis and max P_e on a right one, each labelled with
    its unit and holding its own column of the rows; the poles coloured by the parameter with
    a labelled colour bar; a point without a run (gamma = 0 diverges) an x on the lower edge
    (axes coordinates: not a value of either axis), named in the legend; no texts overlap."""
    from conftest import text_overlaps, texts_outside

    from acm_design.outputs.plots import new_figure, save_figure, styled
    from acm_design.outputs.sweep import plot_sweep

    data = sweep(Simulator(), {"gamma": np.array([0.0, 100.0, 200.0])}, "ACM/L", {})
    fig = new_figure((11, 4))
    poles, left, right = styled(plot_sweep)(data, fig)
    save_figure(fig, tmp_path / "sweep.png")
    assert "d1" in left.get_ylabel() and "[" in left.get_ylabel()
    assert right.get_ylabel() == "max P_e [mm]" and left.get_xlabel() == "gamma"
    (d1,) = left.get_lines()
    (pe,) = right.get_lines()
    np.testing.assert_array_equal(d1.get_ydata(), [r["d1"] for r in data.rows])
    assert np.isnan(pe.get_ydata()[0]) and pe.get_ydata()[1] == data.rows[1]["max_pe"]
    (bar,) = [ax for ax in fig.axes if ax not in (poles, left, right)]  # the colour bar
    assert bar.get_ylabel() == "gamma"
    (marks,) = left.collections
    assert marks.get_offset_transform() == left.get_xaxis_transform()
    np.testing.assert_array_equal(marks.get_offsets(), [[0.0, 0.0]])  # gamma 0, lower edge
    labels = [t.get_text() for t in left.get_legend().get_texts()]
    assert labels == ["d1 (2.15)", "max P_e [mm]", "unstable or not simulated (1)"]
    assert text_overlaps(fig) == [] and texts_outside(fig) == []


def test_the_table_s_columns_line_up():
    from conftest import unaligned_rows

    from acm_design.outputs.sweep import format_sweep

    data = sweep(Simulator(), {"gamma": np.array([0.0, 100.0])}, "ACM/L", {})
    lines = format_sweep(data).splitlines()[1:]
    table = [line for line in lines if not line.startswith("  note")]  # gamma = 0's why
    assert len(table) == 3 and unaligned_rows(table) == []
    assert len(lines) == 4 and "although every check passes" in lines[3]
