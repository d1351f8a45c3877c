"""trajectory_files.py: every kind of trajectory file, a CSV of samples, their errors, and a
simulation on the user's own reference."""

from __future__ import annotations

import numpy as np
import pytest

from acm_design import InputError, load_design
from acm_design.cli import main
from acm_design.model.trajectory_files import load_trajectory, read_samples
from acm_design.simulation.runspec import SimSettings
from acm_design.simulation.simulate import Simulator

PAPER = load_trajectory("paper_trajectory")


def write(path, text):
    path.write_text(text)
    return path


def test_default_kind_is_the_papers_434(tmp_path):
    """A file without ``kind`` (every shipped one) is the 4-3-4, unchanged."""
    same = write(
        tmp_path / "t.toml",
        '[trajectory]\nkind = "4-3-4"\ntimes = [0.0, 0.2, 0.8, 1.0]\n'
        "positions = [[0, 0.7853981633974483, 0.7853981633974483], [0.15707963267948966, "
        "0.6283185307179586, 0.9424777960769379], [1.413716694115407, -0.6283185307179586, "
        "2.199114857512855], [1.5707963267948966, -0.7853981633974483, 2.356194490192345]]\n"
        'units = "rad"\nhold_until = 2.0\n',
    )
    tr = load_trajectory(same)
    assert tr.kind == "4-3-4" and PAPER.kind == "4-3-4" and PAPER.units == ("deg",) * 3
    for t in (0.1, 0.5, 0.9, 1.5):
        for a, b in zip(tr(t), PAPER(t), strict=True):
            np.testing.assert_allclose(a, b, atol=1e-12)


def test_via_points_file_in_mixed_units(tmp_path):
    path = write(
        tmp_path / "via.toml",
        '[trajectory]\nkind = "quintic"\ntimes = [0.0, 0.5, 1.5]\n'
        "positions = [[0.0, 100.0], [30.0, 150.0], [90.0, 120.0]]\n"
        'units = ["deg", "mm"]\nhold_until = 2.0\n',
    )
    tr = load_trajectory(path)
    assert tr.kind == "quintic" and tr.units == ("deg", "mm") and tr.hold_until == 2.0
    np.testing.assert_allclose(tr(0.5)[0], [np.pi / 6, 0.15], atol=1e-12)
    np.testing.assert_allclose(tr(1.9)[0], [np.pi / 2, 0.12], atol=1e-12)


def test_csv_of_the_papers_motion_simulates_like_the_papers_file(tmp_path):
    """The 4-3-4 sampled at 1 kHz into a CSV, smoothed back: ACM/L's hand error is the
    paper file's to within 1 % (its own reference, its own run)."""
    t = np.linspace(0.0, 1.0, 1001)
    q = PAPER.positions_at(t).T
    csv = tmp_path / "motion.csv"
    np.savetxt(csv, np.column_stack([t, q]), delimiter=",", header="t,q1,q2,q3", comments="")
    toml = write(
        tmp_path / "mine.toml",
        f'[trajectory]\nkind = "csv"\nfile = "{csv.name}"\nunits = "rad"\n'
        "knot_spacing = 0.02\ntolerance = 1e-4\nhold_until = 2.0\n",
    )
    fitted = load_trajectory(toml)
    assert fitted.kind == "fitted" and fitted.n == 3
    times = np.linspace(0, 2, 81)
    assert np.max(np.abs(fitted.positions_at(times) - PAPER.positions_at(times))) < 1e-4
    settings = SimSettings(horizon=1.2)
    ours = Simulator(load_design(reference=str(toml)), settings=settings, compile=False)
    paper = Simulator(load_design(), settings=settings, compile=False)
    a = ours.run("ACM/L").signals["hand_error"][0]
    b = paper.run("ACM/L").signals["hand_error"][0]
    assert np.isfinite(a).all()
    assert abs(a.max() - b.max()) < 0.01 * b.max()


def test_a_csv_path_is_a_reference_in_si_units(tmp_path):
    t = np.linspace(0, 1, 501)
    s = t
    q = np.column_stack([10 * s**3 - 15 * s**4 + 6 * s**5] * 3) * 0.5
    path = tmp_path / "plain.csv"
    np.savetxt(path, np.column_stack([t, q]), delimiter=",")
    tr = load_trajectory(str(path))
    assert tr.units == ("rad",) * 3 and tr.hold_until == 1.0
    np.testing.assert_allclose(tr(0.5)[0], 0.25, atol=1e-6)
    code = main(["trajectory", "--file", str(path), "--t", "0.5"])
    assert code == 0


BAD_CSV = {
    "text cell": ("t,q1\n0,0\n0.5,abc\n1,0\n", "row 3, column 2 = 'abc': expected a finite number"),
    "ragged": ("t,q1\n0,0\n0.5,1,2\n", "row 3 has 3 columns, expected 2"),
    "nan": ("0,0\n0.5,nan\n1,0\n", "row 2, column 2 = 'nan'"),
    "one column": ("t\n0\n1\n", "expected columns t, q1..qn"),
    "not increasing": ("0,0\n0.5,0\n0.5,0\n1,0\n", "must increase strictly"),
    "empty": ("\n", "empty"),
}


@pytest.mark.parametrize("case", list(BAD_CSV))
def test_bad_csv_one_line(case, tmp_path, capsys):
    text, message = BAD_CSV[case]
    path = write(tmp_path / "bad.csv", text)
    with pytest.raises(InputError) as info:
        load_trajectory(str(path))
    assert message in str(info.value) and "\n" not in str(info.value)
    code = main(["simulate", "ACM/L", "--reference", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err


BAD_TOML = {
    "unknown kind": ('kind = "bezier"', "trajectory.kind = 'bezier': expected one of"),
    "434 with 3 times": ("times = [0, 1, 2]\npositions_deg = [[0], [1], [2]]", "expected 4 times"),
    "both positions": (
        'kind = "cubic"\ntimes = [0, 1]\npositions_deg = [[0], [1]]\npositions = [[0], [1]]\n'
        'units = "rad"',
        "one of them",
    ),
    "bad unit": (
        'kind = "cubic"\ntimes = [0, 1]\npositions = [[0], [1]]\nunits = "furlong"',
        "unknown unit 'furlong'",
    ),
    "csv field on via points": (
        'kind = "cubic"\ntimes = [0, 1]\npositions_deg = [[0], [1]]\nknot_spacing = 0.1',
        "unknown field(s) knot_spacing for kind 'cubic'",
    ),
    "missing csv": ('kind = "csv"\nfile = "nope.csv"', "no such file"),
    "hold before end": (
        'kind = "cubic"\ntimes = [0, 1]\npositions_deg = [[0], [1]]\nhold_until = 0.5',
        "must be >= the final time",
    ),
}


@pytest.mark.parametrize("case", list(BAD_TOML))
def test_bad_trajectory_file_one_line(case, tmp_path):
    body, message = BAD_TOML[case]
    path = write(tmp_path / "bad.toml", f"[trajectory]\n{body}\n")
    with pytest.raises(InputError) as info:
        load_trajectory(path)
    assert message in str(info.value) and "\n" not in str(info.value), str(info.value)


def test_read_samples_header_names_the_joints(tmp_path):
    path = write(tmp_path / "h.csv", "time,shoulder,elbow\n0,0,0\n1,1,2\n")
    t, q, names = read_samples(path, "h.csv")
    assert names == ["shoulder", "elbow"] and q.shape == (2, 2) and t.tolist() == [0.0, 1.0]


@pytest.mark.parametrize("name,kind", [("ur5_via_points", "quintic"), ("ur5_motion", "fitted")])
def test_shipped_examples_load_and_the_csv_is_the_via_points(name, kind):
    """The shipped examples of each format; the CSV (the via-point reference sampled at
    500 Hz, 1e-4 deg) smoothed back equals it to 1e-3 deg."""
    tr = load_trajectory(name)
    assert tr.kind == kind and tr.n == 6
    via = load_trajectory("ur5_via_points")
    times = np.linspace(0, 2, 101)
    err = np.degrees(np.abs(tr.positions_at(times) - via.positions_at(times))).max()
    assert err < 1e-3


def test_a_bom_is_not_a_header(tmp_path):
    """A UTF-8 BOM before a headerless CSV: its first row is a sample, not a header."""
    t = np.linspace(0, 1, 201)
    q = 0.3 * (10 * t**3 - 15 * t**4 + 6 * t**5)
    rows = "\n".join(f"{a:.6f},{b:.9f}" for a, b in zip(t, q, strict=True))
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + rows.encode())
    tr = load_trajectory(str(path))
    assert tr.times[0] == 0.0 and tr.n == 1


def test_a_column_named_in_degrees_is_not_read_as_radians(tmp_path):
    path = write(tmp_path / "deg.csv", "t,q1_deg\n0,0\n0.5,10\n1,10\n")
    with pytest.raises(InputError, match=r"column 'q1_deg' is in deg, read as rad"):
        load_trajectory(str(path))


def test_a_missed_sample_is_shown_in_the_files_units(tmp_path):
    t = np.linspace(0, 1, 401)
    q = np.where(t > 0.5, 10.0, 0.0)  # a step: the fit cannot follow it
    np.savetxt(tmp_path / "step.csv", np.column_stack([t, q]), delimiter=",")
    toml = write(
        tmp_path / "step.toml",
        '[trajectory]\nkind = "csv"\nfile = "step.csv"\nunits = "deg"\ntolerance = 0.5\n',
    )
    with pytest.raises(InputError, match=r"deg \(off by [0-9.]+ > tolerance 0\.5 deg\)"):
        load_trajectory(toml)


def test_the_piece_limit_counts_pieces(tmp_path):
    from acm_design.model.piecewise import MAX_PIECES, fitted_samples

    t = np.linspace(0, 1, 20 * MAX_PIECES)
    q = (10 * t**3 - 15 * t**4 + 6 * t**5)[:, None]
    fitted_samples(t, q, 1.0 / MAX_PIECES, 1e-3)  # exactly the limit
    with pytest.raises(InputError, match=f"gives {MAX_PIECES + 1} pieces"):
        fitted_samples(t, q, 1.0 / (MAX_PIECES + 1), 1e-3)
