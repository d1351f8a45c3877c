"""perturbation.py and --true-arm: a true arm apart from the designer's, checked against
Pinocchio's model of the same URDF with the same changes and against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from acm_design import load_design, load_model
from acm_design.analysis.design_files import load_design_file
from acm_design.analysis.environments import environment_models
from acm_design.cli import main
from acm_design.model.data_files import models_dir
from acm_design.simulation.experiments import Experiment
from acm_design.simulation.simulate import Simulator

UR5_URDF = models_dir() / "urdf" / "ur5_robot.urdf"
UR5_DESIGN = models_dir() / "ur5_design.toml"


def write(path, text):
    path.write_text(text)
    return path


def test_uniform_mass_scale_scales_D_and_N(tmp_path, rng):
    """Every body 10 % denser, no armature (URDF): D = 1.1 D_o and N = 1.1 N_o exactly."""
    path = write(tmp_path / "heavy.toml", 'arm = "ur5"\n[perturbation]\nmass_scale = 1.1\n')
    true = load_model(path).with_nominal(load_model("ur5").arm)
    nominal = true.nominal()
    assert nominal.arm.name == "ur5" and true.arm.name == "heavy"
    for _ in range(5):
        q, qd = rng.uniform(-np.pi, np.pi, 6), rng.uniform(-2, 2, 6)
        np.testing.assert_allclose(
            true.inertia(q), 1.1 * nominal.inertia(q), rtol=1e-12, atol=1e-14
        )
        np.testing.assert_allclose(
            true.bias(q, qd), 1.1 * nominal.bias(q, qd), rtol=1e-12, atol=1e-12
        )


def test_body_changes_equal_pinocchios(tmp_path, rng):
    """inertia_scale on one body and a point mass on another, against Pinocchio's model of the
    UR5 URDF with the same changes made to its own inertias (CRBA, RNEA)."""
    pin = pytest.importorskip("pinocchio")
    path = write(
        tmp_path / "changed.toml",
        'arm = "ur5"\n[perturbation]\ninertia_scale = [1, 1, 1.3, 1, 1, 1]\n'
        "[[perturbation.payload]]\nbody = 5\nmass = 0.7\noffset = [0.02, -0.03, 0.05]\n",
    )
    ours = load_model(path)
    model = pin.buildModelFromUrdf(str(UR5_URDF))
    body3 = model.inertias[3]
    model.inertias[3] = pin.Inertia(body3.mass, body3.lever, 1.3 * body3.inertia)
    model.inertias[5] = model.inertias[5] + pin.Inertia(
        0.7, np.array([0.02, -0.03, 0.05]), np.zeros((3, 3))
    )
    data = model.createData()
    for _ in range(5):
        q, qd = rng.uniform(-np.pi, np.pi, 6), rng.uniform(-2, 2, 6)
        D = pin.crba(model, data, q)
        D = np.triu(D) + np.triu(D, 1).T
        N = pin.rnea(model, data, q, qd, np.zeros(6))
        np.testing.assert_allclose(ours.inertia(q), D, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(ours.bias(q, qd), N, rtol=1e-9, atol=1e-10)


def test_two_files_nominal_and_true(tmp_path):
    """A URDF with other masses (identified) as the true arm of the shipped UR5 design: the
    analysis and the simulation use both; the environment adds payload and rounding."""
    text = UR5_URDF.read_text().replace('<mass value="8.393"/>', '<mass value="9.1"/>')
    assert text != UR5_URDF.read_text()
    write(tmp_path / "ur5_identified.urdf", text)
    toml = write(
        tmp_path / "ur5_identified.toml",
        'name = "ur5_identified"\nurdf = "ur5_identified.urdf"\n[hand]\nlink = "tool0"\n',
    )
    design = load_design_file(UR5_DESIGN, true_arm=str(toml))
    assert design.true_model == str(toml)
    base = design.true_arm()
    true, nominal = environment_models(base, False, False, design.settings)
    assert true.arm.name == "ur5_identified" and nominal.arm.name == "ur5"
    q = np.zeros(6)
    assert not np.allclose(true.inertia(q), nominal.inertia(q))
    true_lp, nominal_lp = environment_models(base, True, True, design.settings)
    assert true_lp.payload_mass == 1.0 and nominal_lp.digits == 2
    assert nominal_lp.arm.name == "ur5" and nominal_lp.payload_mass == 0.0
    code = main(["analyze", "--design", str(UR5_DESIGN), "--true-arm", str(toml)])
    assert code == 0


def test_paper_arm_with_a_true_arm_has_no_table2(tmp_path):
    """The paper's Table 2 is of the paper's arm: not compared with a perturbed one."""
    path = write(
        tmp_path / "puma_heavy.toml",
        'arm = "puma560"\n[perturbation]\nmass_scale = [1.0, 1.2, 1.1, 1.0, 1.0, 1.0]\n',
    )
    design = load_design(true_arm=str(path))
    sim = Simulator(design, compile=False)
    assert sim.suite.table2 == {} and Simulator(load_design(), compile=False).suite.table2
    assert sim.model.nominal_arm == load_model("puma560").arm
    # the uncertainty of (3.3) is their difference: in the unrounded environment "L", the
    # true arm is the perturbed one with the payload, the designer's the file's arm exactly
    true, nominal = sim.models(Experiment("ACM", sim.suite.environments["L"]))
    assert nominal.parameters().tolist() == load_model("puma560").parameters().tolist()
    masses = [lk.mass for lk in true.without_payload().links()]
    assert masses == [
        lk.mass * f
        for lk, f in zip(
            load_model("puma560").arm.links, [1.0, 1.2, 1.1, 1.0, 1.0, 1.0], strict=True
        )
    ]
    result = sim.run("CTM/L")
    assert np.isfinite(result.signals["hand_error"][0]).all()


BAD = {
    "geometry": ('arm = "panda"\n[perturbation]\n', "--true-arm = bad.toml: 7 driven joints"),
    "body range": (
        'arm = "ur5"\n[[perturbation.payload]]\nbody = 9\nmass = 1.0\n',
        "perturbation.payload[1].body = 9: expected a body from 1 to 6",
    ),
    "factor sign": (
        'arm = "ur5"\n[perturbation]\nmass_scale = -1\n',
        "in [0.001, 1000] (factor on a body",
    ),
    "factor count": (
        'arm = "ur5"\n[perturbation]\ninertia_scale = [1, 2]\n',
        "expected one factor or 6",
    ),
    "unknown": ('arm = "ur5"\n[perturbation]\nscale = 2\n', "unknown field(s) scale"),
    "huge factor": ('arm = "ur5"\n[perturbation]\nmass_scale = 1e200\n', "mass_scale = [1e+200]"),
    "huge mass": (
        'arm = "ur5"\n[[perturbation.payload]]\nbody = 2\nmass = 1e12\n',
        "payload[1].mass = 1000000000000.0 kg: must be in [0, 1000] kg",
    ),
    "far offset": (
        'arm = "ur5"\n[[perturbation.payload]]\nbody = 2\nmass = 1\noffset = [0, 0, 50]\n',
        "payload[1].offset",
    ),
    "other joints": ('arm = "panda"\n', "7 driven joints and 7 bodies, the arm ur5.toml has 6"),
    "no arm": ("[perturbation]\nmass_scale = 1.1\n", "missing field 'arm'"),
    "itself": ('arm = "bad.toml"\n[perturbation]\n', "perturb each other"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_true_arm_one_line(case, tmp_path, capsys):
    text, message = BAD[case]
    path = write(tmp_path / "bad.toml", text)
    code = main(["analyze", "--design", str(UR5_DESIGN), "--true-arm", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err, err
    assert err.count("\n") == 1


def test_empty_or_misnamed_true_arm(tmp_path, capsys):
    """An empty --true-arm is refused (not read as "none"); an experiments file's true_model
    that does not fit is named as that field."""
    code = main(["analyze", "--true-arm", " "])
    assert code == 2 and "--true-arm = ' ': expected a model file" in capsys.readouterr().err
    experiments = (models_dir() / "paper_experiments.toml").read_text()
    path = write(tmp_path / "exp.toml", 'true_model = "ur5"\n' + experiments)
    code = main(["analyze", "--experiments", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and "exp.toml: true_model = ur5.toml: 6 driven joints" in err


def test_design_file_paths_beside_it(tmp_path, monkeypatch):
    """A design file's relative arm, true arm and reference are found beside it first."""
    folder = tmp_path / "d"
    folder.mkdir()
    write(folder / "heavy.toml", 'arm = "ur5"\n[perturbation]\nmass_scale = 1.1\n')
    write(
        folder / "mine.toml",
        'arm = "ur5"\nreference = "ur5_trajectory"\npayload = 1.0\ntrue_arm = "heavy.toml"\n',
    )
    monkeypatch.chdir(tmp_path)  # not the design file's folder
    design = load_design_file(folder / "mine.toml")
    assert design.true_model == str(folder / "heavy.toml")
    assert design.true_arm().arm.name == "heavy"


def test_same_true_arm_same_analysis(tmp_path):
    """mass_scale = 1: the true arm is the designer's; the analysis' numbers are the same."""
    from acm_design.analysis.checks import analyze

    path = write(tmp_path / "same.toml", 'arm = "ur5"\n[perturbation]\nmass_scale = 1.0\n')
    plain = analyze(load_design_file(UR5_DESIGN))
    same = analyze(load_design_file(UR5_DESIGN, true_arm=str(path)))
    a, b = plain.uncertainty, same.uncertainty
    assert (a.c, a.b1, a.b2, a.b3, a.b4) == (b.c, b.b1, b.b2, b.b3, b.b4)
