"""cli.py: every bad input and fault ends in one line, the right exit status, nothing written.

One table per kind of input -- command-line options, data files, output
paths -- each row: the command, the expected exit status, a fragment of the
expected message.  Every row also checks that nothing was computed (the
analysis and the simulator are replaced by tripwires) and that nothing was
written (the command runs in an empty folder, and every output it names is
inside it).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from acm_design.cli import main
from acm_design.model.data_files import models_dir, read_toml

ACM = sys.executable, "-m", "acm_design.cli"

# ---------------------------------------------------------------- command line
OPTION_CASES = [
    # analyze: every design option, huge and invalid values
    (["analyze", "--kp", "1e308"], "--kp = [[1e+308"),
    (["analyze", "--kp", "abc"], "--kp = 'abc': expected comma-separated numbers"),
    (["analyze", "--kp", "[[1, 2]"], "not a valid matrix"),
    (["analyze", "--kp", '[["a"]]'], "expected a number, a list or a matrix"),
    (["analyze", "--kv", "1e308"], "--kv = [[1e+308"),
    (["analyze", "--Lambda", "1e308"], "Lambda entry = 1e+308: must be in [1e-06, 1000]"),
    (["analyze", "--Lambda", "10", "--kp", "3"], "do not also give --kp/--kv"),
    (["analyze", "--filter-pole", "1e308"], "--filter-pole = 1e+308: must be in [0, 10000]"),
    (["analyze", "--filter-pole", "-1"], "--filter-pole = -1.0: must be in [0, 10000]"),
    (["analyze", "--beta", "nan"], "--beta = nan: must be finite"),
    (["analyze", "--gamma", "inf"], "--gamma = inf: must be finite"),
    (["analyze", "--eps", "1e308"], "--eps = 1e+308: must be in [1e-09, 1e+06]"),
    (["analyze", "--eps", "0"], "--eps = 0.0: must be in [1e-09, 1e+06]"),
    (["analyze", "--leakage", "1e308"], "--leakage = 1e+308: must be in [1e-09, 1e+06]"),
    (["analyze", "--leakage", "-1"], "--leakage = -1.0: must be in [1e-09"),
    (["analyze", "--L", "1e308"], "--L = [[1e+308"),
    (["analyze", "--L", "1,0,-3"], "L has eigenvalue -3: must be positive definite"),
    (["analyze", "--Q", "1e308"], "--Q = [[1e+308"),
    (["analyze", "--Q", "-1"], "Q has eigenvalue -1: must be positive definite ((2.5)"),
    (["analyze", "--Q", "[[1, 2], [3, 4]]"], "--Q = [[1, 2], [3, 4]]: expected a scalar"),
    (["analyze", "--payload", "1e308"], "--payload = 1e+308 kg: must be in [0, 1000] kg"),
    (["analyze", "--payload", "-5"], "--payload = -5.0 kg: must be in [0, 1000] kg"),
    (["analyze", "--digits", "29"], "--digits = 29: must be in [1, 15]"),
    (["analyze", "--digits", "2.5"], "--digits = 2.5: expected a whole number"),
    (["analyze", "--digits", "0"], "--digits = 0: must be in [1, 15]"),
    (["analyze", "--digits", "two"], "--digits = 'two': expected a whole number or 'none'"),
    (["analyze", "--box-margin", "1e308"], "--box-margin = 1e+308 deg: must be in [0, 180]"),
    (["analyze", "--box", "nowhere"], "argument --box: invalid choice: 'nowhere'"),
    (
        ["analyze", "--search-samples", "100000000000"],
        "--search-samples = 100000000000: must be in [10, 1e+06]",
    ),
    (
        ["analyze", "--search-samples", "1e9"],
        "argument --search-samples/--samples: invalid int value: '1e9'",
    ),
    (["analyze", "--design-set", "x"], "design set 'x' unknown (known: '*', '+', '#')"),
    (["analyze", "--experiments", "nosuch"], "unknown experiments file 'nosuch'"),
    (["analyze", "--experiments", "nosuch.toml"], "experiments file not found: nosuch.toml"),
    # model and trajectory
    (["model", "--q", "1e308,0,0"], "--q = [1e+308, 0.0, 0.0]: entries must be finite and in"),
    (["model", "--q", "0,0,0", "--qdot", "1e308,0,0"], "--qdot = [1e+308, 0.0, 0.0]"),
    (["model", "--q", "0,0,0", "--digits", "29"], "--digits = 29: must be in [1, 15]"),
    (["model", "--q", "0,0,0", "--payload", "1e308"], "--payload = 1e+308 kg"),
    (["model", "--q", "0,1,2", "--payload", "-2"], "--payload = -2.0 kg: must be in [0, 1000]"),
    (["model", "--q", "0,45"], "--q = '0,45': expected 3 numbers, got 2"),
    (["model", "--q", "0,1,2", "--digits", "0"], "--digits = 0: must be in [1, 15]"),
    (["model", "--q", "0,nan,1"], "must be finite"),
    (["model", "--q", "0,a,1"], "expected comma-separated numbers"),
    (["model", "--q", "0,1,2", "--model", "nosuch"], "unknown model file 'nosuch'"),
    (["model"], "the following arguments are required: --q"),
    (["trajectory", "--t", "1e308"], "--t = [1e+308]: entries must be finite and in"),
    (["trajectory", "--t", "x"], "--t = 'x'"),
    (["trajectory", "--file", "nosuch"], "unknown trajectory file 'nosuch'"),
    # simulate and table
    (["simulate", "ACM/X"], "unknown experiment 'ACM/X'"),
    (["simulate"], "the following arguments are required: experiment"),
    (["simulate", "ACM/L", "--horizon", "1e308"], "--horizon = 1e+308 s: must be in (0, 10000]"),
    (["simulate", "ACM/L", "--horizon", "0"], "--horizon = 0.0 s: must be in (0, 10000]"),
    (["simulate", "ACM/L", "--horizon", "9000", "--step", "1e-6"], "would not fit (limit 2 GB)"),
    (["simulate", "ACM/L", "--horizon", "1.0003"], "not a multiple of the step"),
    (["simulate", "ACM/L", "--step", "0"], "--step = 0.0 s: must be in [1e-06, 0.01]"),
    (["simulate", "ACM/L", "--step", "1e-300"], "--step = 1e-300 s"),
    (["simulate", "ACM/LD", "--delay", "1e308"], "--delay = 1e+308 s: must be in (0, 1]"),
    (["simulate", "ACM/LD", "--delay", "0.0503"], "not a multiple of the step"),
    (["simulate", "ACM/L", "--delay", "0.01"], "--delay = 0.01: ACM/L has no computational delay"),
    (["simulate", "ACM/L", "--delay-mode", "loop"], "--delay-mode = 'loop': ACM/L has no"),
    (["simulate", "ACM/LD", "--delay-mode", "soon"], "--delay-mode = 'soon': delay mode unknown"),
    (["table", "--design-set", "?"], "design set '?' unknown"),
    (["table", "--delay", "-1"], "--delay = -1.0 s: must be in (0, 1]"),
    # bench and report
    (["bench", "--repeats", "0"], "--repeats = 0: must be in [1, 1000]"),
    (["bench", "--repeats", "-3"], "--repeats = -3: must be in [1, 1000]"),
    (["report", "--format", "pdf"], "--format = 'pdf'"),
    (["report", "--eps", "-1"], "--eps = -1.0: must be in [1e-09, 1e+06]"),
    (["nosuch"], "argument command: invalid choice: 'nosuch'"),
    # options that would be ignored, empty values
    (["model", "--q", "0,0,0", "--qdot="], "--qdot = '': expected comma-separated numbers"),
    (["table", "--methods", "acm,,ctm"], "--methods = 'acm,,ctm': an empty method name"),
    (["simulate", "ACM/LD", "--delay-mode", "none", "--delay", "0.03"], "it would be ignored"),
    (["analyze", "--box", "joint_limits", "--box-margin", "9"], "widens the trajectory's box"),
    (["simulate", "ACM/L", "--delay-mode="], "--delay-mode = '': delay mode unknown"),
    # sampled data, C export, rate sweep
    (["simulate", "ACM/L", "--sample-rate", "300"], "is not a whole multiple of the step"),
    (["simulate", "ACM/L", "--sample-rate", "0"], "--sample-rate = 0.0 Hz: must be in (0"),
    (["simulate", "ACM/L", "--discretization", "rk4"], "--discretization: only with"),
    (["rate-sweep", "--rates", "100,abc"], "--rates = '100,abc': expected comma-separated"),
    (["rate-sweep", "--rates", "333"], "is not a whole multiple of the step"),
    (["export-c", "--out", "x", "--method", "XYZ"], "unknown method 'XYZ'"),
    (["export-c", "--out", "x", "--rate", "nan"], "--rate = nan: must be finite"),
    (["export-c", "--out", "x", "--rate", "300"], "is not a whole multiple"),
    (["export-c", "--out", "x", "--prefix", "example"], "reserved (example.c would be"),
    (["export-c", "--out", "x", "--prefix", "Example"], "reserved (Example.c would be"),
    # a delay the sampled-data run would drop; one file for two outputs; one option twice
    (["simulate", "ACM/LD", "--sample-rate", "1000"], "has a computational delay (T = 0.05 s)"),
    (["simulate", "CTM/LPD", "--sample-rate", "500"], "run one without it (P, L, LP)"),
    (["rate-sweep", "--experiment", "ACM/LD"], "rate-sweep of LD: its environment has a comp"),
    (["explore", "--snapshot", "x.png", "--save-design", "./x.png"], "format 'png' (known: toml)"),
    (["explore", "--snapshot", "x.png", "--save-design", "x.toml", "--design", "x.toml"], "input"),
    (["analyze", "--design", "d.toml", "--save-design", "./d.toml"], "is an input file of this"),
    (["sweep", "gamma=1:2:2", "--save-design", "best.csv"], "--save-design = 'best.csv': unkno"),
    (["analyze", "--save-design", ""], "--save-design: empty file name"),
    (["explore", "--snapshot", "x.png", "--set", "gamma=50", "--gamma", "60"], "also given"),
    (["explore", "--snapshot", "x.png", "--set", "eps=1", "--set", "eps=2"], "eps is set twice"),
    (["explore", "--snapshot", "x.png", "--methods", ""], "--methods = '': an empty method"),
    (["montecarlo", "--study", ""], "--study: empty file name"),
    ([], "the following arguments are required: command"),
]


@pytest.fixture
def tripwires(monkeypatch):
    """Fail the test if anything is computed: the analysis, a simulation or a benchmark."""
    import acm_design.analysis
    import acm_design.simulation.simulate
    import acm_design.studies.bench

    def computed(*_a, **_k):
        raise AssertionError("a computation ran before the input was checked")

    monkeypatch.setattr(acm_design.analysis, "analyze", computed)
    monkeypatch.setattr(acm_design.simulation.simulate.Simulator, "run", computed)
    monkeypatch.setattr(acm_design.studies.bench, "run_bench", computed)


@pytest.fixture
def empty_cwd(tmp_path, monkeypatch):
    """Run in an empty folder; afterwards it must still be empty."""
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    yield work
    assert sorted(os.listdir(work)) == [], "the command wrote files"


def one_line_error(capsys, argv, status=2):
    code = main(list(argv))
    out, err = capsys.readouterr()
    assert code == status, (code, err)
    assert err.count("\n") == 1 and err.startswith("acm-design: error: "), err
    assert "Traceback" not in err
    return out, err


@pytest.mark.parametrize("argv,message", OPTION_CASES, ids=[" ".join(c[0]) for c in OPTION_CASES])
def test_bad_option(capsys, tripwires, empty_cwd, argv, message):
    out, err = one_line_error(capsys, argv)
    assert message in err, err
    assert out == ""


# ------------------------------------------------------------------ data files
def toml_text(data: dict) -> str:
    """A small TOML writer for the test's mutated copies of the shipped files."""

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float) and math.isnan(v):
            return "nan"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{json.dumps(k)} = {value(x)}" for k, x in v.items()) + "}"
        raise TypeError(v)

    lines = []

    def table(prefix, d):
        plain = {k: v for k, v in d.items() if not isinstance(v, dict) or prefix.count(".") >= 1}
        subs = {k: v for k, v in d.items() if k not in plain}
        if prefix and plain:
            lines.append(f"[{prefix}]")

        def is_array_of_tables(v):
            return isinstance(v, list) and v and all(isinstance(x, dict) for x in v)

        plain = dict(sorted(plain.items(), key=lambda kv: bool(is_array_of_tables(kv[1]))))
        for k, v in plain.items():
            if is_array_of_tables(v):
                for item in v:  # an array of tables ([[link]])
                    lines.append(f"[[{k}]]")
                    lines.extend(f"{kk} = {value(vv)}" for kk, vv in item.items())
            else:
                lines.append(f"{json.dumps(k)} = {value(v)}")
        for k, v in subs.items():
            table(f"{prefix}.{json.dumps(k)}" if prefix else json.dumps(k), v)

    table("", data)
    return "\n".join(lines) + "\n"


def mutated(folder: Path, name: str, change) -> Path:
    """A copy of the shipped ``models/NAME.toml`` changed by ``change(data)``."""
    data = read_toml(models_dir() / f"{name}.toml")
    change(data)
    path = folder / f"{name}-bad.toml"
    path.write_text(toml_text(data), encoding="utf-8")
    return path


def _set(path, value):
    def change(data):
        *parents, last = path
        d = data
        for p in parents:
            d = d[p]
        if value is DELETE:
            del d[last]
        else:
            d[last] = value

    return change


DELETE = object()
EXP = "paper_experiments"
FILE_CASES = [
    # (file, change, command, message)
    (EXP, _set(["gains", "kp"], "400"), "analyze", "gains.kp = '400': expected a number"),
    (EXP, _set(["gains"], 5), "analyze", "gains = 5: expected a table [gains]"),
    (EXP, _set(["gains", "kpp"], 1.0), "analyze", "[gains] has unknown field(s) kpp"),
    (EXP, _set(["gains", "gamma"], 1e308), "analyze", "gains.gamma = 1e+308: must be in"),
    (EXP, _set(["gains", "beta"], True), "analyze", "gains.beta = True: expected a number"),
    (EXP, _set(["design_sets", "*", "L"], "x"), "analyze", "design_sets.*.L = 'x'"),
    (EXP, _set(["design_sets", "*", "eps"], 0.0), "analyze", "design_sets.*.eps = 0.0: must be"),
    (EXP, _set(["analysis", "theta0"], [0.0, 0.0]), "analyze", "theta0 = [0.0, 0.0]: expected 3"),
    (EXP, _set(["analysis", "theta0"], "zero"), "analyze", "theta0 = 'zero': expected a list"),
    (EXP, _set(["analysis", "digits"], 2.5), "analyze", "analysis.digits = 2.5: expected a whole"),
    (
        EXP,
        _set(["analysis", "search_samples"], 1e12),
        "analyze",
        "analysis.search_samples = 1000000000000.0: must be in",
    ),
    (EXP, _set(["analysis", "box"], "moon"), "analyze", "analysis.box = 'moon': expected one of"),
    (EXP, _set(["analysis", "Q"], [[1.0]]), "analyze", "analysis.Q = [[1.0]]: expected a scalar"),
    (EXP, _set(["extra"], 1), "analyze", "unknown top-level key(s) extra"),
    (EXP, _set(["gains"], DELETE), "analyze", "missing table [gains]"),
    (EXP, _set(["delay", "seconds"], float("nan")), "table", "delay.seconds = nan: must be finite"),
    (EXP, _set(["delay", "seconds"], "0.05"), "table", "delay.seconds = '0.05': expected a number"),
    (EXP, _set(["delay"], 0.05), "table", "delay = 0.05: expected a table [delay]"),
    (EXP, _set(["environments", "L", "payload"], "yes"), "table", "environments.L.payload = 'yes'"),
    (EXP, _set(["environments", "L"], True), "table", "environments.L = True: expected a table"),
    (EXP, _set(["table2", "ACM", "L", "max"], -1.0), "table", "table2.ACM.L.max = -1.0: must be"),
    (
        EXP,
        _set(["table2", "XYZ"], {"L": {"max": 1.0, "at1": 1.0, "at2": 1.0}}),
        "table",
        "[table2] has unknown field(s) XYZ",
    ),
    (
        "puma560",
        _set(["link", 1, "inertia"], [[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.5]]),
        "model",
        "violate the triangle inequality I1 + I2 >= I3",
    ),
    ("puma560", _set(["link", 1, "mass"], -1.0), "model", "link[2].mass = -1.0: a mass must be"),
    ("puma560", _set(["link", 1, "mass"], 1e308), "model", "link[2].mass = 1e+308: |entries|"),
    ("puma560", _set(["link", 1, "G"], 1e308), "model", "link[2].G = 1e+308: |entries| must"),
    ("puma560", _set(["link", 2, "a"], -1e200), "model", "link[3].a = -1e+200: |entries|"),
    ("puma560", _set(["gravity"], 9.81), "model", "gravity = 9.81: expected a table [gravity]"),
    ("puma560", _set(["options", "colour"], 1), "model", "[options] has unknown field(s) colour"),
    ("puma560", _set(["extra"], 1), "model", "unknown top-level key(s) extra"),
    ("puma560", _set(["link", 1, "mass"], "heavy"), "model", "link[2].mass = 'heavy': expected"),
    ("puma560", _set(["link", 1, "colour"], "red"), "model", "link[2]: unknown field(s) colour"),
    ("puma560", _set(["link", 0, "inertia_waiver"], 3), "model", "inertia_waiver = 3: expected"),
    (
        "paper_trajectory",
        _set(["trajectory", "times"], [0, 0.2, "x", 1]),
        "trajectory",
        "trajectory.times.2 = 'x': expected a number",
    ),
    (
        "paper_trajectory",
        _set(["trajectory", "positions_deg"], [[0, 0, 0]]),
        "trajectory",
        "positions_deg = [[0, 0, 0]]: expected 4 rows",
    ),
    (
        "paper_trajectory",
        _set(["trajectory", "positions_deg", 1, 0], 1e308),
        "trajectory",
        "positions_deg = [[0.0, 45.0, 45.0], [1e+308",
    ),
]
FILE_OPTION = {
    "analyze": "--experiments",
    "table": "--experiments",
    "model": "--model",
    "trajectory": "--file",
}


def _file_case_id(case):
    return f"{case[0]}:{case[3][:40]}"


@pytest.mark.parametrize(
    "name,change,command,message", FILE_CASES, ids=map(_file_case_id, FILE_CASES)
)
def test_bad_data_file(capsys, tripwires, empty_cwd, tmp_path, name, change, command, message):
    path = mutated(tmp_path, name, change)
    argv = [command, FILE_OPTION[command], str(path)]
    if command == "model":
        argv += ["--q", "0,0,0"]
    _, err = one_line_error(capsys, argv)
    assert message in err, err


@pytest.mark.parametrize(
    "content,message",
    [
        (b"name = 'caf\xe9'\n", "not UTF-8 text (byte 0xe9 at offset 11)"),
        (b"name = = 1\n", "not valid TOML"),
    ],
)
@pytest.mark.parametrize("command", ["analyze", "model", "trajectory"])
def test_unreadable_data_file(capsys, tripwires, empty_cwd, tmp_path, content, message, command):
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    argv = [command, FILE_OPTION[command], str(path)] + (
        ["--q", "0,0,0"] if command == "model" else []
    )
    _, err = one_line_error(capsys, argv)
    assert message in err


def test_a_folder_is_not_a_data_file(capsys, tripwires, empty_cwd, tmp_path):
    _, err = one_line_error(capsys, ["analyze", "--experiments", str(tmp_path)])
    assert "is a folder, expected a TOML file" in err


def test_the_shipped_inertia_waivers_are_reported():
    from acm_design import load_model

    notes = load_model().arm.source
    assert "triangle inequality" in notes["link3.inertia_waiver"]
    assert "link1.inertia_waiver" in notes


# ---------------------------------------------------------------- output paths
def output_cases(tmp: Path):
    a_file = tmp / "a-file"
    a_file.write_text("x")
    return [
        (["simulate", "ACM/L", "--csv", str(tmp)], "is a folder, expected a file name"),
        (["simulate", "ACM/L", "--csv", ""], "--csv: empty file name"),
        (["simulate", "ACM/L", "--csv", "/proc/run.csv"], "folder '/proc' is not writable"),
        (["simulate", "ACM/L", "--csv", str(a_file / "x.csv")], "is not a folder"),
        (["simulate", "ACM/L", "--csv", "/nonexistent/x.csv"], "folder '/nonexistent' does not"),
        (["simulate", "ACM/L", "--plot", "run.gif"], "unknown format 'gif' (known: png, pdf, svg)"),
        (["simulate", "ACM/L", "--plot", "run"], "unknown format '(none)'"),
        (["simulate", "ACM/L", "--plot", str(tmp)], "is a folder"),
        (["report", "--out", str(a_file)], "exists and is not a folder"),
        (["report", "--out", "/proc/acm-report"], "'/proc' is not writable"),
        (["report", "--out", ""], "--out: empty folder name"),
    ]


def test_bad_output_paths(capsys, tripwires, empty_cwd, tmp_path):
    for argv, message in output_cases(tmp_path):
        _, err = one_line_error(capsys, argv)
        assert message in err, (argv, err)
    assert sorted(os.listdir(tmp_path)) == ["a-file", "work"]


# ----------------------------------------------------- silently wrong results
def test_failing_design_prints_every_check_then_exits_1(capsys):
    code = main(["analyze", "--search-samples", "500", "--kp", "-400"])
    out, err = capsys.readouterr()
    assert code == 1
    assert err.count("\n") == 1 and err.startswith("acm-design: check failed: ")
    assert "Assumption 2.1 fails (max Re = 8.28" in err and "Kp must be positive definite" in err
    for line in (
        "[FAIL] Assumption 2.1",
        "[FAIL] (2.5)",
        "[PASS] Assumption 3.1",
        "[FAIL] Theorem 2.1",
        "[PASS] Remark 3.4",
    ):
        assert line in out, line
    assert "not computed: A is not Hurwitz" in out


def test_failing_design_json_carries_the_same(capsys):
    code = main(
        ["analyze", "--search-samples", "500", "--payload", "10", "--box", "joint_limits", "--json"]
    )
    out, err = capsys.readouterr()
    assert code == 1 and "Assumption 3.1 fails (c = -0.06" in err
    data = json.loads(out, parse_constant=_no_constants)
    assert data["passed"] is False and "Assumption 3.1 fails" in data["status"]
    checks = {c["ref"]: c for c in data["checks"]}
    assert not checks["Assumption 3.1"]["passed"] and checks["Assumption 2.1"]["passed"]
    assert data["uncertainty"]["theta"] is None and data["theorem_2_1"] is None


def _no_constants(name):
    raise AssertionError(f"JSON holds {name}")


def test_table_2_times_past_the_horizon_are_absent(capsys):
    assert main(["simulate", "ACM/L", "--horizon", "0.5", "--json"]) == 0
    data = json.loads(capsys.readouterr().out, parse_constant=_no_constants)
    m = data["metrics"]
    assert m["pe_1"] is None and m["pe_2"] is None and m["horizon"] == pytest.approx(0.5)
    assert any("P_e(1) not reached" in n for n in m["notes"])
    assert main(["simulate", "ACM/L", "--horizon", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "P_e(1) [mm]" in out and "not reached" in out and "over [0, 0.5] s" in out


def test_table_2_times_between_grid_points_are_interpolated():
    import numpy as np

    from acm_design.simulation.metrics import metrics

    t = np.array([[0.0, 0.7, 1.4, 2.1]])
    pe = np.array([[0.0, 1.0, 3.0, 5.0]])
    z = np.zeros((3, 4))
    m = metrics({"t": t, "hand_error": pe, "tau": z})
    assert m.pe_1 == pytest.approx(1.0 + 2.0 * 0.3 / 0.7)  # not the nearest sample (1.0)
    assert m.pe_2 == pytest.approx(3.0 + 2.0 * 0.6 / 0.7)


def test_diverging_run_csv_stops_at_the_divergence(capsys, tmp_path):
    csv_path = tmp_path / "run.csv"
    argv = ["simulate", "ACM/LD", "--delay-mode", "loop", "--csv", str(csv_path), "--json"]
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out, parse_constant=_no_constants)
    assert data["status"].startswith("unstable at t = ") and data["metrics"] is None
    text = csv_path.read_text()
    assert "nan" not in text.lower() and "inf" not in text.lower()
    rows = [line.split(",") for line in text.splitlines()]
    assert rows[0][:2] == ["t_s", "q1_rad"] and "hand_error_mm" in rows[0]
    last_t = float(rows[-1][0])
    assert last_t < float(data["status"].split("= ")[1].split()[0])


# ------------------------------------------------------- signals, pipes, faults
def _child_env():
    return dict(os.environ, PYTHONUNBUFFERED="1")


def _wait_until_computing(proc, cpu_seconds: float = 2.0, timeout: float = 60.0) -> None:
    """Until the child has used ``cpu_seconds`` of CPU (its imports take well under one):
    past start-up whatever the machine's load (a fixed wall-clock wait is not, on a busy
    machine).  Without /proc (not Linux), three seconds."""
    stat = Path(f"/proc/{proc.pid}/stat")
    if not stat.exists():
        time.sleep(3.0)
        return
    ticks = os.sysconf("SC_CLK_TCK")
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # it ended meanwhile
            return
        if (int(fields[11]) + int(fields[12])) / ticks >= cpu_seconds:  # utime + stime
            return
        time.sleep(0.05)


@pytest.mark.parametrize(
    "sig,status,word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")]
)
def test_signal_ends_in_one_line(tmp_path, sig, status, word):
    # a long computation (~20 s: 10^6 samples per worst-case search), interrupted in it
    proc = subprocess.Popen(
        [*ACM, "analyze", "--search-samples", "1000000"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_child_env(),
        cwd=tmp_path,
    )
    _wait_until_computing(proc)
    assert proc.poll() is None, "finished before the signal"
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    assert err.strip().splitlines() == [f"acm-design: {word}"], err
    assert os.listdir(tmp_path) == []


def test_a_signal_still_pending_when_the_command_stops_does_not_escape():
    """A library raised KeyboardInterrupt before the handler ran (the signal still pending):
    the command stops with its status, and the handler, run late (at the latest by
    signal.signal() restoring the handlers), records the signal without raising again --
    raised, it would end the process by the signal (status -2) instead of exit status 130."""
    from acm_design.cli import _Signals

    with _Signals() as signals:
        signals.received = signal.SIGINT  # as main() does for a KeyboardInterrupt it caught
        os.kill(os.getpid(), signal.SIGINT)  # the same signal, pending
        for _ in range(100):  # bytecode: the pending handler runs here
            pass
    assert signals.received == signal.SIGINT


def test_a_second_signal_after_a_swallowed_one_still_stops_the_command():
    """A library swallowed the first Ctrl-C (the command goes on): the next one raises."""
    from acm_design.cli import _Signals

    with _Signals():
        try:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(100):
                pass
        except KeyboardInterrupt:
            pass  # as a library that swallows it
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(100):
                pass


def test_the_console_script_ignores_signals_while_exiting_after_one_stopped_it(monkeypatch):
    """entry(): after a command a signal stopped, a later SIGINT/SIGTERM (the interpreter's
    shutdown) cannot end the process by the signal; after a normal run nothing changes."""
    from acm_design import cli

    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        monkeypatch.setattr(cli, "main", lambda: 0)
        assert cli.entry() == 0 and signal.getsignal(signal.SIGINT) == previous[signal.SIGINT]
        monkeypatch.setattr(cli, "main", lambda: 130)
        assert cli.entry() == 130
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_IGN
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def test_interrupted_write_leaves_no_file(tmp_path, monkeypatch):
    from acm_design import files

    target = tmp_path / "run.csv"
    target.write_text("previous")

    def interrupted(*_a):
        raise KeyboardInterrupt

    monkeypatch.setattr(files.os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        files.write_text(target, "new content")
    assert os.listdir(tmp_path) == ["run.csv"] and target.read_text() == "previous"


@pytest.mark.parametrize("value", ["nosuch", "Agg ", "tk"])
def test_a_bad_mplbackend_is_one_line(capsys, tripwires, empty_cwd, monkeypatch, value):
    """matplotlib fails on import with a traceback for an unknown MPLBACKEND: said first."""
    monkeypatch.setenv("MPLBACKEND", value)
    _, err = one_line_error(capsys, ["simulate", "ACM/L", "--plot", "x.png"])
    assert f"MPLBACKEND = {value!r}: not a matplotlib backend" in err


def test_a_known_mplbackend_passes(monkeypatch):
    from acm_design.cli import check_mplbackend

    for value in ("", "agg", "Agg", "svg", "TkAgg", "module://matplotlib.backends.backend_agg"):
        monkeypatch.setenv("MPLBACKEND", value)  # "": unset, matplotlib's default
        check_mplbackend()


@pytest.mark.parametrize(
    "argv,note",
    [
        (["simulate", "CTM/L", "--eps", "0.1"], "--eps does not apply to CTM/L: CTM does not"),
        (["simulate", "SL/L", "--gamma", "50"], "--gamma does not apply to SL/L: SL does not"),
        (["simulate", "ACM/P", "--payload", "3"], "ACM/P: its environment has no payload"),
        (["simulate", "ACM/L", "--digits", "1"], "ACM/L: the nominal model is not rounded"),
        (["simulate", "ACM/L", "--box-margin", "9"], "only the analysis' worst-case searches"),
        (["table", "--methods", "CTM", "--L", "5"], "--L does not apply to the 6 runs: CTM"),
    ],
)
def test_an_option_that_changes_nothing_says_so_once(capsys, argv, note):
    """Accepted (a design file may hold every option) but it changes none of the runs."""
    assert main([*argv, "--horizon", "0.05", "--json"]) == 0
    err = capsys.readouterr().err
    assert err.count(note) == 1 and err.count("\n") == 1, err


def test_an_option_that_applies_says_nothing(capsys):
    assert main(["simulate", "ACM/LP", "--payload", "3", "--eps", "0.1", "--horizon", "0.05"]) == 0
    assert capsys.readouterr().err == ""


def test_an_unstable_gain_is_one_line_without_a_solver_warning(capsys):
    """Kp = 0: A is not Hurwitz; said before SciPy's Lyapunov solver warns and perturbs A."""
    _, err = one_line_error(capsys, ["simulate", "ACM/L", "--kp", "0"])
    assert "(2.5): A has an eigenvalue with real part +0" in err
    assert "Assumption 2.1 must hold" in err


def test_a_write_the_machine_refuses_is_one_line(capsys, tmp_path, monkeypatch):
    """A full disk (or a read-only folder) met while writing -- here during export-c's
    install step -- ends in one line naming the file, and nothing is left behind."""
    import errno

    write = Path.write_text

    def full(self, *args, **kwargs):
        if ".c.export-" not in str(self):  # the disk fills during the install step only
            return write(self, *args, **kwargs)
        raise OSError(errno.ENOSPC, "No space left on device", str(self))

    monkeypatch.setattr(Path, "write_text", full)
    _, err = one_line_error(capsys, ["export-c", "--out", str(tmp_path / "c"), "--rate", "1000"])
    assert f"cannot write {tmp_path / 'c'}/" in err and ": No space left on device" in err
    assert list(tmp_path.iterdir()) == []
    # and the top-level rule, for a writer that does not say it itself (cli.WRITE_ERRORS)
    import acm_design.commands.inspect as inspect_cmd

    def refused(_args):
        raise OSError(errno.EROFS, "Read-only file system", "/ro/out.csv")

    monkeypatch.setattr(inspect_cmd, "cmd_model", refused)
    _, err = one_line_error(capsys, ["model", "--q", "0,0,0"])
    assert err == "acm-design: error: cannot write /ro/out.csv: Read-only file system\n"


@pytest.mark.parametrize(
    "argv",
    [
        ["trajectory", "--t", ",".join(f"{i / 1000:.3f}" for i in range(3000))],  # ~450 kB
        ["simulate", "CTM/L", "--csv", "/dev/stdout"],  # a file option naming stdout
    ],
    ids=["stdout", "csv-to-stdout"],
)
def test_closed_pipe_ends_quietly(argv):
    """``... | head -1``: exit 141, nothing on stderr -- stdout itself or a file option
    pointing at it."""
    proc = subprocess.Popen(
        [*ACM, *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_child_env()
    )
    proc.stdout.readline()
    proc.stdout.close()  # like `| head -1`
    err = proc.stderr.read().decode()
    proc.wait(timeout=120)
    assert proc.returncode == 141 and err == "", err


@pytest.mark.parametrize("cc", ["false"])  # the other faults: tests/test_codegen.py
def test_unusable_compiler_is_one_warning_and_the_same_numbers(tmp_path, cc):
    env = dict(_child_env(), CC=cc, ACM_DESIGN_CACHE=str(tmp_path))
    proc = subprocess.run(
        [*ACM, "simulate", "CTM/L", "--json"], capture_output=True, text=True, env=env
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("acm-design: warning: the C compiler ")
    assert "virtual machine" in lines[0]
    vm = json.loads(proc.stdout)["metrics"]
    from acm_design.simulation.simulate import Simulator

    ref = Simulator().run("CTM/L").metrics  # compiled (the session's cache)
    for key in ("max_pe", "pe_1", "pe_2"):
        assert vm[key] == pytest.approx(getattr(ref, key), rel=1e-12), key


def test_help_shows_usage_and_exits_0(capsys):
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--help"])
    assert info.value.code == 0 and "usage: acm-design simulate" in capsys.readouterr().out


def test_outputs_never_replace_devices_fifos_or_links(capsys, tmp_path):
    import stat

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    target = tmp_path / "target.csv"
    target.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    reader = subprocess.Popen(["cat", str(fifo)], stdout=subprocess.PIPE)
    assert main(["simulate", "CTM/L", "--horizon", "0.01", "--csv", str(fifo)]) == 0
    assert reader.communicate(timeout=30)[0].startswith(b"t_s,")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)  # still a FIFO, written through
    assert main(["simulate", "CTM/L", "--horizon", "0.01", "--csv", str(link)]) == 0
    assert link.is_symlink() and target.read_text().startswith("t_s,")  # the target replaced
    assert main(["simulate", "CTM/L", "--horizon", "0.01", "--csv", "/dev/null"]) == 0
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    (tmp_path / "nowhere.png").symlink_to(tmp_path / "missing" / "y.png")
    capsys.readouterr()
    for argv, message in (
        (["--csv", str(tmp_path / "a.x"), "--plot", str(tmp_path / "a.x")], "unknown format"),
        (["--csv", str(tmp_path / "b.png"), "--plot", str(tmp_path / "b.png")], "the same file"),
        (["--csv", "x" * 300 + ".csv"], "longer than 255 bytes"),
        (["--csv", "/dev/full"], "cannot write /dev/full: No space left on device"),
        (["--plot", str(tmp_path / "nowhere.png")], "a link into a missing folder"),
    ):
        _, err = one_line_error(capsys, ["simulate", "CTM/L", "--horizon", "0.01", *argv])
        assert message in err, err


def test_a_negative_value_right_after_its_option(capsys):
    assert main(["model", "--q", "-10,45,45", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["q_deg"] == [-10.0, 45.0, 45.0]
