"""cli.py: the inspection commands and their one-line errors."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from acm_design import load_model
from acm_design.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_model_json_matches_api(capsys):
    code, out, _ = run(
        capsys, "model", "--q", "10,20,30", "--qdot", "5,-5,5", "--payload", "5", "--json"
    )
    assert code == 0
    data = json.loads(out)
    model = load_model().with_payload(5)
    q, qd = np.radians([10, 20, 30]), np.radians([5, -5, 5])
    np.testing.assert_allclose(data["D"], model.inertia(q), rtol=1e-15)
    np.testing.assert_allclose(data["N"], model.bias(q, qd), rtol=1e-15)
    np.testing.assert_allclose(data["hand_position_m"], model.hand_position(q), rtol=1e-15)


def test_model_options_change_the_model(capsys):
    base = json.loads(run(capsys, "model", "--q", "0,45,45", "--json")[1])["D"]
    no_arm = json.loads(run(capsys, "model", "--q", "0,45,45", "--no-armature", "--json")[1])["D"]
    nominal = json.loads(run(capsys, "model", "--q", "0,45,45", "--digits", "1", "--json")[1])["D"]
    assert base[0][0] - no_arm[0][0] == pytest.approx(200e-6 * 62.6111**2)
    assert abs(nominal[1][1] - base[1][1]) > 1e-3


def test_model_table(capsys):
    code, out, _ = run(capsys, "model", "--q", "0,45,45")
    assert code == 0 and "D(q)" in out and "hand position" in out and "-0.000000" not in out


def test_trajectory_output(capsys):
    code, out, _ = run(capsys, "trajectory", "--t", "0.2,0.5", "--json")
    assert code == 0
    samples = json.loads(out)["samples"]
    assert samples[0]["qdot_d_deg_s"][0] == pytest.approx(97.5)
    assert samples[1]["q_d_deg"] == pytest.approx([45.0, 0.0, 90.0], abs=1e-9)
    code, out, _ = run(capsys, "trajectory")
    assert code == 0 and "qd1 [deg/s]" in out


def test_console_script_has_no_traceback(tmp_path):
    exe = shutil.which("acm-design")
    cmd = [exe] if exe else [sys.executable, "-m", "acm_design.cli"]
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\n[[link]]\na = 1\n")
    proc = subprocess.run(
        [*cmd, "model", "--q", "1,2,3", "--model", str(bad)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "missing" in proc.stderr
    proc = subprocess.run([*cmd, "model"], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


def test_simulate_outputs(capsys, tmp_path):
    csv_path, png = tmp_path / "run.csv", tmp_path / "run.png"
    code, out, _ = run(
        capsys, "simulate", "ACM/L", "--json", "--csv", str(csv_path), "--plot", str(png)
    )
    assert code == 0
    data = json.loads(out)
    assert data["status"] == "stable" and data["metrics"]["max_pe"] > 0
    header = csv_path.read_text().splitlines()[0].split(",")
    assert header[:3] == ["t_s", "q1_rad", "q2_rad"] and "hand_error_mm" in header
    assert {"xf1_rad_s", "theta_hat1", "tau1_Nm", "u1_rad_s2", "rho_rad_s2"} <= set(header)
    assert len(csv_path.read_text().splitlines()) == 4002
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_unstable_is_reported_not_nan(capsys):
    code, out, _ = run(capsys, "simulate", "ACM/LD", "--delay-mode", "loop")
    assert code == 0 and "unstable at t = " in out and "nan" not in out.lower()


def test_table_json(capsys):
    code, out, _ = run(capsys, "table", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["methods"] == ["ACM", "CTM"] and len(data["rows"]) == 12
    assert data["ratio"]["of"] == "ACM" and data["ratio"]["to"] == "CTM"
    assert set(data["ratio"]["max_pe"]) == {"P", "PD", "L", "LD", "LP", "LPD"}
    code, out, _ = run(capsys, "table", "--delay-mode", "loop")
    assert code == 0 and "unstable at t = " in out and "nan" not in out.lower()


def test_table_of_a_custom_design_shows_it_beside_the_paper_s_design(capsys, tmp_path):
    """table --design FILE: your figures beside the paper's design on the same runs, never
    beside the paper's published Table 2; the header line names your design."""
    from conftest import CUSTOM_DESIGN, custom_design_file

    from acm_design.analysis.design import load_design
    from acm_design.simulation.simulate import Simulator

    mine = custom_design_file(tmp_path)
    code, out, _ = run(capsys, "table", "--design", str(mine), "--json")
    assert code == 0
    data = json.loads(out)
    assert data["design"]["is_papers_design"] is False
    assert data["design"]["gains"]["gamma"] == 40.0 and data["design"]["adaptive"]["eps"] == 0.2
    yours, papers = Simulator(design=load_design(**CUSTOM_DESIGN)), Simulator()
    for row in data["rows"]:
        name = row["experiment"]
        assert row["max_pe"] == pytest.approx(yours.run(name).metrics.max_pe, rel=1e-12)
        ref = data["papers_design"][name]["max_pe"]
        assert ref == pytest.approx(papers.run(name).metrics.max_pe, rel=1e-12)
    code, out, _ = run(capsys, "table", "--design", str(mine))
    lines = out.splitlines()
    assert lines[1].startswith("your design: Kp = diag(144, 100, 100), Kv = diag(24, 20, 20)")
    assert "gamma = 40; eps = 0.2" in lines[1] and "Q = diag(2, 2, 2, 1, 1, 1, 1, 1, 1)" in lines[1]
    assert "Table 2 reproduced" not in out and lines[2].startswith("Your design: position errors")
    acm_l = next(line for line in lines if line.startswith("ACM/L "))
    by_name = {r["experiment"]: r for r in data["rows"]}
    ours, ref = by_name["ACM/L"]["max_pe"], data["papers_design"]["ACM/L"]["max_pe"]
    assert acm_l.split()[1:4] == [f"{ours:.4g}", f"{ref:.4g}", f"{ours / ref:.3g}"]
    published = by_name["ACM/L"]["paper_max_pe"]  # the paper's Table 2: not in the text
    assert f"{published:.4g}" not in acm_l


def test_table_of_every_method(capsys):
    code, out, _ = run(capsys, "table", "--methods", "acm,PID,sl", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["methods"] == ["ACM", "PID", "SL"] and len(data["rows"]) == 18
    assert {r["method"] for r in data["rows"]} == {"ACM", "PID", "SL"}
    sl = {r["environment"]: r for r in data["rows"] if r["method"] == "SL"}
    assert sl["L"]["paper_max_pe"] is None and sl["L"]["max_pe"] > 0  # not in Table 2
    code, out, err = run(capsys, "table", "--methods", "ACM,XYZ")
    assert code == 2 and "unknown method 'XYZ' (known: ACM, CTM, PID, SL)" in err
    code, out, _ = run(capsys, "simulate", "SL/L")
    assert code == 0 and "SL/L: stable" in out


def test_sampled_data_run_is_reported_beside_the_continuous_design(capsys):
    code, out, _ = run(capsys, "simulate", "ACM/L", "--sample-rate", "1000", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["sampling"] == {"rate_hz": 1000.0, "period_s": 0.001, "discretization": "euler"}
    sampled, cont = data["metrics"]["max_pe"], data["continuous"]["metrics"]["max_pe"]
    assert 1.0 < sampled / cont < 1.1  # 1 kHz tracks within 10 % of the continuous design


def test_the_design_option_list_is_the_parsers():
    """commands.common.DESIGN_OPTION_DESTS (used where a command builds its own Namespace)
    names exactly the design options cli.add_design_options adds."""
    import argparse

    from acm_design.cli import add_design_options
    from acm_design.commands.common import DESIGN_OPTION_DESTS

    parser = argparse.ArgumentParser()
    add_design_options(parser)
    dests = {a.dest for a in parser._actions} - {"help", "experiments", "design", "design_set"}
    assert set(DESIGN_OPTION_DESTS) == dests
    assert len(DESIGN_OPTION_DESTS) == len(set(DESIGN_OPTION_DESTS))


# ------------------------------------------------------------ another arm


SIX = ("--arm", "puma560_6dof", "--reference", "puma560_6dof_trajectory")


def test_the_six_joint_puma_passes_analyze_and_runs_every_method(capsys):
    """n comes from the arm: --arm with a six-joint model and its reference, the paper's
    design (its gains are scalars x I) -- analyze passes; each method runs, the ACM still
    estimating 3 parameters (the paper: "independent of the number of joints")."""
    code, out, err = run(capsys, "analyze", *SIX)
    assert code == 0 and "verdict: all checks pass" in out, err
    assert "Poles of A (3.17)" in out and "  18 " in out  # 3n = 18 error states
    for method in ("ACM", "CTM", "PID"):
        code, out, err = run(capsys, "simulate", f"{method}/L", *SIX, "--json")
        assert code == 0, err
        result = json.loads(out)
        assert result["status"] == "stable" and len(result["metrics"]["tau_max"]) == 6
        if method == "ACM":
            assert len(result["metrics"]["final_states"]["theta_hat"]) == 3


def test_a_reference_for_another_joint_count_is_one_line(capsys):
    code, _out, err = run(capsys, "analyze", "--arm", "puma560_6dof")
    assert code == 2
    assert err.strip() == (
        "acm-design: error: paper_trajectory.toml: the trajectory has 3 joints, the model "
        "puma560_6dof.toml has 6 driven joints (give a reference for 6 joints: --reference)"
    )
    code, _out, err = run(capsys, "analyze", "--arm", "nowhere")
    assert code == 2 and "unknown model file 'nowhere'" in err and err.count("\n") == 1


def test_montecarlo_runs_on_the_six_joint_arm(capsys, tmp_path):
    """montecarlo --arm reaches the study: its sampled assumption check takes the six-joint
    arm's eigenvalues in NumPy (tests/test_montecarlo.py checks them)."""
    out = tmp_path / "mc"
    code, text, err = run(capsys, "montecarlo", "--samples", "3", "--out", str(out), *SIX)
    assert code == 0, err
    assert "Assumptions 3.1/2.2 held (sampled): 3/3" in text
    header = (out / "samples.csv").read_text().splitlines()[0].split(",")
    assert "tau_max6_Nm" in header and "tau_max7_Nm" not in header  # six joints' torques


# ------------------------------------------------- where did my files go (issue 22, item 6)


@pytest.fixture(scope="module")
def own_files(tmp_path_factory):
    """An experiments file of one's own (the paper's, copied elsewhere) and a design file
    (other gains, eps, L): every output must name these, not the shipped ones."""
    from acm_design.model.data_files import models_dir

    folder = tmp_path_factory.mktemp("own")
    experiments = folder / "my_experiments.toml"
    experiments.write_text((models_dir() / "paper_experiments.toml").read_text())
    design = folder / "my_design.toml"
    design.write_text("kp = 900.0\nkv = 60.0\neps = 0.1\nL = 500.0\n")
    return experiments, design


#: every command that writes files, with a cheap run of it: argv after the command and the
#: files or folders it writes (OUT stands for the test's folder)
WRITERS = {
    "simulate": (
        ["ACM/L", "--csv", "OUT/run.csv", "--plot", "OUT/run.png"],
        ["run.csv", "run.png"],
    ),
    "sweep": (["gamma=50:100:2", "--search-samples", "500", "--plot", "OUT/s.png"], ["s.png"]),
    "rate-sweep": (["--rates", "1000", "--methods", "ACM", "--plot", "OUT/r.png"], ["r.png"]),
    "delay-sweep": (
        ["--delays", "0.01", "--delay-modes", "loop", "--methods", "ACM", "--plot", "OUT/d.svg"],
        ["d.svg"],
    ),
    "reproduce": (
        ["--grid-digits", "2", "--grid-armature", "on", "--grid-frictions", "none"]
        + ["--grid-delay-modes", "model", "--top", "1", "--plot", "OUT/fit.png"],
        ["fit.png"],
    ),
    "explore": (
        ["--snapshot", "OUT/ex.png", "--save-design", "OUT/ex.toml"],
        ["ex.png", "ex.toml"],
    ),
    "montecarlo": (["--samples", "2", "--horizon", "0.3", "--out", "OUT/mc"], ["mc/"]),
    "export-c": (["--out", "OUT/c"], ["c/"]),
    "export-fmu": (["--out", "OUT/acm.fmu"], ["acm.fmu"]),
}


@pytest.mark.parametrize("command", sorted(WRITERS))
def test_a_command_says_what_it_wrote_and_which_files_it_read(capsys, tmp_path, own_files, command):
    """One ``written to PATH`` line per file or folder written, each of which exists; the
    experiments file and the design file given (one's own, not the shipped ones) named on
    stdout, beside the arm and the reference in use; nothing said twice."""
    experiments, design = own_files
    argv, written = WRITERS[command]
    argv = [a.replace("OUT", str(tmp_path)) for a in argv]
    if command == "montecarlo":  # a study takes the design's files, not its gains
        files = ["--experiments", str(experiments)]
    else:
        files = ["--experiments", str(experiments), "--design", str(design)]
    assert main([command, *argv, *files]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    for name in written:
        path = tmp_path / name
        assert path.exists(), name
        assert lines.count(f"written to {str(tmp_path)}/{name}") == 1, (name, out[-600:])
    assert sum(line.startswith("written to ") for line in lines) == len(written)
    (used,) = [line for line in lines if line.startswith("files: ")]
    assert f"experiments {experiments}" in used and "models/paper_experiments" not in used
    assert "arm models/puma560.toml" in used and "reference models/paper_trajectory" in used
    if command != "montecarlo":
        assert f"design {design}" in used


def test_with_json_stdout_is_the_document_and_the_rest_goes_to_stderr(capsys, tmp_path, own_files):
    """``simulate --json``: stdout parses as one document that names its input files;
    ``written to`` goes to stderr.  ``analyze --json``: the analysis' document, the files on
    stderr."""
    experiments, design = own_files
    png = tmp_path / "run.png"
    argv = ["simulate", "ACM/L", "--json", "--plot", str(png), "--experiments", str(experiments)]
    assert main([*argv, "--design", str(design)]) == 0
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert doc["input_files"] == {
        "experiments": str(experiments),
        "design": str(design),
        "arm": "models/puma560.toml",
        "reference": "models/paper_trajectory.toml",
    }
    assert f"written to {png}" in err.splitlines()
    assert (
        main(["analyze", "--search-samples", "500", "--json", "--experiments", str(experiments)])
        == 0
    )
    out, err = capsys.readouterr()
    json.loads(out)
    assert f"files: experiments {experiments}, arm models/puma560.toml" in err


@pytest.mark.parametrize(
    "argv",
    [
        ["analyze", "--search-samples", "500"],
        ["table", "--methods", "ACM"],
        ["realism", "--seeds", "1"],
    ],
)
def test_a_command_that_writes_nothing_names_the_files_it_read(capsys, own_files, argv):
    experiments, _ = own_files
    assert main([*argv, "--experiments", str(experiments)]) == 0
    out = capsys.readouterr().out
    assert f"files: experiments {experiments}, arm models/puma560.toml" in out
    assert "written to" not in out


def test_the_model_and_joint_scaling_name_their_files(capsys, tmp_path):
    assert main(["model", "--q", "0,45,45"]) == 0
    assert "(file models/puma560.toml)" in capsys.readouterr().out.splitlines()[0]
    png = tmp_path / "js.png"
    assert (
        main(
            ["joint-scaling", "--counts-only", "--designs", "paper,ur5_design", "--plot", str(png)]
        )
        == 0
    )
    lines = capsys.readouterr().out.splitlines()
    assert (
        "paper: files: experiments models/paper_experiments.toml, arm models/puma560.toml"
        in "\n".join(lines)
    )
    assert any(
        line.startswith("ur5_design: files:") and "design models/ur5_design.toml" in line
        for line in lines
    )
    assert lines[-1] == f"written to {png}"


def test_the_table_s_columns_line_up(capsys):
    """Table 2 with runs that diverge (their status across the row) and methods without the
    paper's figures ('-'): every column ends where its header does, two blanks apart."""
    from conftest import unaligned_rows

    assert main(["table", "--methods", "ACM,SL", "--delay-mode", "loop"]) == 0
    lines = capsys.readouterr().out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("experiment"))
    table = lines[start : start + 13]
    assert unaligned_rows(table) == [] and sum("unstable at t = " in x for x in table) >= 2
    assert all("  " in line for line in table)
