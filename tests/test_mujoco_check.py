"""The exported controller in MuJoCo (issue 21, item 5): the MJCF and the closed loop.

* the MJCF built from the toolkit's model (:mod:`acm_design.simulation.mjcf`):
  MuJoCo's mass matrix (``mj_fullM``), bias (``qfrc_bias``) and hand site equal
  the toolkit's D(q), N(q, qdot) and hand point at random states to 1e-9
  relative, for the PUMA 560 with its payload (armature on and off, proxy
  inertials) and the UR5 from its URDF;
* the exported C (ctypes) closed around MuJoCo's RK4 at h gives the toolkit's
  sampled-data max P_e within 1 % (in fact to round-off) for ACM/L and CTM/L
  (short horizon), and with Coulomb friction the smooth-Coulomb MuJoCo run
  agrees while ``frictionloss`` does not have to;
* without MuJoCo the command ends in one line, exit 2.
"""

from __future__ import annotations

import numpy as np
import pytest

from acm_design.cli import main
from acm_design.model.robot import load_model
from acm_design.simulation import mjcf
from acm_design.simulation.mjcf import build_mjcf, mujoco_model
from acm_design.simulation.runspec import SimSettings
from acm_design.simulation.simulate import Simulator
from acm_design.simulation.toolchain import find_compiler
from acm_design.studies.mujoco_check import TARGET, dynamics_agreement, mujoco_check

ARMS = {  # id -> (model, payload [kg], armature)
    "puma-payload": ("puma560", 5.0, True),
    "puma-no-armature": ("puma560", 5.0, False),
    "ur5-payload": ("ur5", 1.0, None),
}


@pytest.mark.parametrize("key", list(ARMS))
def test_mjcf_mass_matrix_bias_and_hand_equal_the_toolkits(key):
    pytest.importorskip("mujoco")
    name, payload, armature = ARMS[key]
    model = load_model(name).with_payload(payload)
    if armature is not None:
        model = model.with_armature(armature)
    arm = build_mjcf(model, 5e-4, "full" if model.arm.friction else "none")
    got = dynamics_agreement(model, mujoco_model(arm), np.random.default_rng(1), states=50)
    assert got.inertia < 1e-9 and got.bias < 1e-9 and got.hand < 1e-9, got
    if name == "puma560":  # links 1 and 3 break the triangle inequality: proxies in the text
        assert arm.proxies == ("link1", "link3")
        assert "<!-- proxy inertial" in arm.xml
        G2 = np.square(model.gear_ratios())
        Jm = [model.arm.links[j].motor_inertia for j in model.arm.active]
        want = Jm * G2 if armature else np.zeros(model.n)
        np.testing.assert_allclose(arm.armature, want, rtol=1e-15)
        assert all(d > 0 for d in arm.damping) and all(f > 0 for f in arm.frictionloss)


def _exported(sim, method, environment, rate_hz, folder):
    from acm_design.outputs.export_c_ctypes import exported_controller

    if find_compiler() is None:
        pytest.skip("no C compiler: the exported C cannot be built")
    return exported_controller(sim, method, environment, rate_hz, folder)


def test_exported_c_around_mujoco_agrees_with_the_toolkit(tmp_path):
    pytest.importorskip("mujoco")
    sim = Simulator(settings=SimSettings(horizon=1.2))
    result = mujoco_check([("paper", sim, "ACM/L"), ("paper", sim, "CTM/L")], _exported, tmp_path)
    for case in result.cases:
        assert case.relative_difference is not None and case.within_target, case
        assert case.relative_difference < 1e-9  # same ODE, same RK4, same held torque
        for k in ("pe_1",):
            assert case.mujoco[k] == pytest.approx(case.toolkit[k], rel=1e-9)
        np.testing.assert_allclose(case.mujoco["tau_max"], case.toolkit["tau_max"], rtol=1e-9)
    data = result.to_json()
    assert [c["experiment"] for c in data["cases"]] == ["ACM/L", "CTM/L"]
    assert data["target"] == TARGET


def test_coulomb_friction_differs_only_by_the_friction_model(tmp_path):
    """frictionloss is not the smooth sign; MuJoCo with the smooth sign agrees again."""
    pytest.importorskip("mujoco")
    sim = Simulator(settings=SimSettings(horizon=0.6, friction="full"))
    (case,) = mujoco_check([("paper", sim, "CTM/L")], _exported, tmp_path).cases
    assert case.note and case.mujoco_smooth is not None
    assert case.relative_difference_smooth < 1e-9
    assert case.relative_difference > case.relative_difference_smooth


def test_without_mujoco_the_command_says_how_to_install_it(monkeypatch, capsys):
    monkeypatch.setattr(mjcf, "mujoco", None)
    assert main(["mujoco-check"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ['acm-design: error: mujoco-check needs MuJoCo: pip install ".[mujoco]"']
    with pytest.raises(RuntimeError, match=r'pip install "\.\[mujoco\]"'):
        mujoco_model(build_mjcf(load_model("puma560"), 5e-4))


def test_mjcf_refuses_a_bad_step():
    from acm_design.errors import InputError

    with pytest.raises(InputError, match="step"):
        build_mjcf(load_model("puma560"), 0.0)


def test_the_table_s_columns_line_up_with_a_design_file_s_path():
    """A case named by a long design-file path widens its column, not the row."""
    from conftest import unaligned_rows

    from acm_design.outputs.mujoco_check import format_mujoco_check

    def case(design, pe):
        return {
            "experiment": "ACM/L",
            "arm": "puma560",
            "design": design,
            "friction": "none",
            "toolkit": {"max_pe": pe},
            "mujoco": {"max_pe": pe * 1.0001},
            "relative_difference": 1e-4,
            "relative_difference_smooth": None,
            "dynamics": {"inertia": 3e-16, "bias": 2e-15},
            "note": "",
            "mapping": {"proxy_inertials": []},
        }

    data = {
        "mujoco_version": "3.1.0",
        "step": 0.0005,
        "target": 0.01,
        "cases": [case("paper", 1.28), case("/home/someone/designs/my_own_design.toml", 0.9)],
    }
    lines = format_mujoco_check(data).splitlines()
    table = [lines[1], *lines[3:5]]
    assert set(lines[2]) == {"-"} and unaligned_rows(table, left=3) == []
