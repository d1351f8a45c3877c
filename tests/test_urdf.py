"""urdf.py / joint_chain.py / arm_files.py: arms from URDF against Pinocchio, and bad URDFs.

Pinocchio (the ``pin`` package) reads the same URDF files with its own parser and
computes D(q) by CRBA and N(q, qdot) by RNEA: an implementation that shares nothing
with the toolkit's (xml.etree parser, fixed joints merged by hand, CasADi recursion).
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from acm_design import InputError, load_model
from acm_design.analysis.design_files import load_design_file
from acm_design.cli import main
from acm_design.model.data_files import models_dir
from acm_design.model.urdf import locked_text, parse_locked

pin = pytest.importorskip("pinocchio")

N_STATES = 30
URDF_DIR = models_dir() / "urdf"
PANDA_FINGERS = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}


def pinocchio_model(path, locked=None):
    """Pinocchio's model of a URDF, the locked joints removed at their values."""
    model = pin.buildModelFromUrdf(str(path))
    if locked:
        q_ref = pin.neutral(model)
        for name, value in locked.items():
            q_ref[model.joints[model.getJointId(name)].idx_q] = value
        model = pin.buildReducedModel(model, [model.getJointId(n) for n in locked], q_ref)
    return model


def pinocchio_q(model, q):
    """Pinocchio's configuration of joint angles ``q``: a continuous joint is (cos, sin)."""
    out = []
    for joint, value in zip(list(model.joints)[1:], q, strict=True):
        out += [np.cos(value), np.sin(value)] if joint.nq == 2 else [value]
    return np.array(out)


def worst_errors(ours, model, rng, q_range=np.pi):
    """Largest relative errors of D (CRBA) and N (RNEA at qddot = 0) over random states."""
    data = model.createData()
    worst_d = worst_n = 0.0
    for _ in range(N_STATES):
        q = rng.uniform(-q_range, q_range, ours.n)
        qd = rng.uniform(-3, 3, ours.n)
        D = pin.crba(model, data, pinocchio_q(model, q))
        D = np.triu(D) + np.triu(D, 1).T  # CRBA fills the upper triangle
        N = pin.rnea(model, data, pinocchio_q(model, q), qd, np.zeros(ours.n))
        worst_d = max(worst_d, np.abs(ours.inertia(q) - D).max() / np.abs(D).max())
        worst_n = max(worst_n, np.abs(ours.bias(q, qd) - N).max() / np.abs(N).max())
    return worst_d, worst_n


@pytest.mark.parametrize(
    "name,urdf,locked",
    [
        ("ur5", "ur5_robot.urdf", None),
        ("panda", "panda.urdf", PANDA_FINGERS),
    ],
)
def test_shipped_arms_equal_pinocchio(name, urdf, locked, rng):
    ours = load_model(name)
    assert ours.n == pinocchio_model(URDF_DIR / urdf, locked).nq == {"ur5": 6, "panda": 7}[name]
    worst_d, worst_n = worst_errors(ours, pinocchio_model(URDF_DIR / urdf, locked), rng)
    assert worst_d < 1e-9 and worst_n < 1e-9, (worst_d, worst_n)


def test_locked_fingers_open_equal_pinocchio(rng):
    """Fingers locked open (0.03 m, 0.02 m): the locked prismatic joints' offsets count."""
    locked = {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.02}
    ours = load_model(URDF_DIR / "panda.urdf", locked=locked)
    worst_d, worst_n = worst_errors(ours, pinocchio_model(URDF_DIR / "panda.urdf", locked), rng)
    assert worst_d < 1e-9 and worst_n < 1e-9, (worst_d, worst_n)


@pytest.mark.parametrize("name,frame", [("ur5", "tool0"), ("panda", "panda_hand_tcp")])
def test_hand_point_is_the_named_link(name, frame, rng):
    ours = load_model(name)
    model = pinocchio_model(
        URDF_DIR / {"ur5": "ur5_robot.urdf", "panda": "panda.urdf"}[name],
        PANDA_FINGERS if name == "panda" else None,
    )
    data = model.createData()
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, ours.n)
        pin.framesForwardKinematics(model, data, q)
        want = data.oMf[model.getFrameId(frame)].translation
        np.testing.assert_allclose(ours.hand_position(q), want, rtol=0, atol=1e-12)


# ----------------------------------------------------------------- every element, one file
#: A chain that reads every element the parser handles: rpy origins, an axis that is not a
#: principal one, a joint with no <axis> (x), a continuous and a prismatic driven joint, a
#: locked revolute joint in the middle, a fixed child with its own (rotated) inertial, a
#: fixed side branch, a <dynamics> and <limit> (kept), a massless fixed frame, a world link.
EVERY_ELEMENT = textwrap.dedent(
    """\
    <?xml version="1.0"?>
    <robot name="every_element">
      <link name="world"/>
      <joint name="to_base" type="fixed">
        <parent link="world"/><child link="base"/>
        <origin xyz="0.1 0 0.2" rpy="0 0 0.3"/>
      </joint>
      <link name="base">
        <inertial><mass value="2"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/>
        </inertial>
      </link>
      <joint name="j1" type="revolute">
        <parent link="base"/><child link="l1"/>
        <origin xyz="0 0 0.3" rpy="0.1 -0.2 0.3"/>
        <axis xyz="0 0.6 0.8"/>
        <limit lower="-2" upper="2.5" effort="80" velocity="2"/>
        <dynamics damping="0.5" friction="1.5"/>
      </joint>
      <link name="l1">
        <inertial>
          <origin xyz="0.05 0.02 0.1" rpy="0.4 0.1 -0.2"/>
          <mass value="3.0"/>
          <inertia ixx="0.05" iyy="0.06" izz="0.02" ixy="0.001" ixz="-0.002" iyz="0.003"/>
        </inertial>
      </link>
      <joint name="side" type="fixed">
        <parent link="l1"/><child link="side_link"/>
        <origin xyz="0 0.2 0" rpy="1.0 0 0"/>
      </joint>
      <link name="side_link">
        <inertial><origin xyz="0.01 0 0.03"/><mass value="0.7"/>
          <inertia ixx="0.002" iyy="0.003" izz="0.004" ixy="0" ixz="0" iyz="0"/></inertial>
      </link>
      <joint name="j2" type="continuous">
        <parent link="l1"/><child link="l2"/>
        <origin xyz="0.4 0 0" rpy="1.5707963267948966 0 0"/>
        <axis xyz="0 0 -1"/>
      </joint>
      <link name="l2">
        <inertial><origin xyz="0.2 0 0"/><mass value="2.0"/>
          <inertia ixx="0.01" iyy="0.04" izz="0.04" ixy="0" ixz="0" iyz="0"/></inertial>
      </link>
      <joint name="lock_me" type="revolute">
        <parent link="l2"/><child link="l3"/>
        <origin xyz="0.4 0 0"/>
        <axis xyz="0 1 0"/>
        <limit lower="-1" upper="1" effort="10" velocity="1"/>
      </joint>
      <link name="l3">
        <inertial><origin xyz="0.1 0.01 0"/><mass value="1.0"/>
          <inertia ixx="0.003" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
      </link>
      <joint name="j3" type="prismatic">
        <parent link="l3"/><child link="l4"/>
        <origin xyz="0.2 0 0" rpy="0 0.3 0"/>
        <axis xyz="1 0 0"/>
        <limit lower="-0.1" upper="0.3" effort="200" velocity="0.5"/>
      </joint>
      <link name="l4">
        <inertial><origin xyz="0 0 0.05"/><mass value="0.8"/>
          <inertia ixx="0.002" iyy="0.002" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
      </link>
      <joint name="j4" type="revolute">
        <parent link="l4"/><child link="l5"/>
        <origin xyz="0 0 0.1"/>
        <limit lower="-3" upper="3" effort="20" velocity="3"/>
      </joint>
      <link name="l5">
        <inertial><origin xyz="0.03 0 0"/><mass value="0.5"/>
          <inertia ixx="0.001" iyy="0.002" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial>
      </link>
      <joint name="flange" type="fixed">
        <parent link="l5"/><child link="tip"/>
        <origin xyz="0.08 0 0" rpy="0 0 0.5"/>
      </joint>
      <link name="tip">
        <inertial><origin xyz="0.02 0 0.01" rpy="0.3 0.2 0.1"/><mass value="0.4"/>
          <inertia ixx="0.0004" iyy="0.0005" izz="0.0006" ixy="0.00001" ixz="0" iyz="0"/>
        </inertial>
      </link>
      <joint name="tcp_joint" type="fixed">
        <parent link="tip"/><child link="tcp"/><origin xyz="0 0 0.05"/>
      </joint>
      <link name="tcp"><inertial><mass value="0"/>
        <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial>
      </link>
    </robot>
    """
)


@pytest.fixture()
def every_element(tmp_path):
    path = tmp_path / "every_element.urdf"
    path.write_text(EVERY_ELEMENT)
    return path


def test_every_element_equals_pinocchio(every_element, rng):
    locked = {"lock_me": 0.4}
    ours = load_model(every_element, locked=locked)
    assert ours.n == 4  # j1 (revolute), j2 (continuous), j3 (prismatic), j4 (no <axis>: x)
    worst_d, worst_n = worst_errors(ours, pinocchio_model(every_element, locked), rng, 0.3)
    assert worst_d < 1e-9 and worst_n < 1e-9, (worst_d, worst_n)
    # the hand point: the deepest link reached from the last joint through fixed joints
    model = pinocchio_model(every_element, locked)
    data = model.createData()
    q = np.array([0.2, -0.4, 0.1, 0.7])
    pin.framesForwardKinematics(model, data, pinocchio_q(model, q))
    want = data.oMf[model.getFrameId("tcp")].translation
    np.testing.assert_allclose(ours.hand_position(q), want, rtol=0, atol=1e-12)
    assert ours.arm.source["hand_link"] == "tcp"


def test_every_element_kept(every_element):
    """Limits, dynamics and masses are read as written (not only what the dynamics use)."""
    arm = load_model(every_element, locked={"lock_me": 0.4}).arm
    j1, j2, j3, j4 = (lk.limits for lk in arm.links)
    assert (j1.lower, j1.upper, j1.effort, j1.velocity) == (-2.0, 2.5, 80.0, 2.0)
    assert (j2.lower, j2.effort) == (None, None)  # continuous, no <limit>
    assert arm.links[1].qlim_deg == (-180.0, 180.0)  # one turn covers every configuration
    assert arm.links[0].qlim_deg == pytest.approx((np.degrees(-2.0), np.degrees(2.5)))
    assert (j3.lower, j3.upper, j4.effort) == (-0.1, 0.3, 20.0)
    assert arm.chain.joints[2].prismatic and not arm.chain.joints[0].prismatic
    assert arm.chain.joints[3].axis == (1.0, 0.0, 0.0)  # no <axis>: x
    np.testing.assert_allclose(arm.chain.joints[0].axis, [0.0, 0.6, 0.8])
    # the fixed side branch and the locked joint's link are merged: all mass but the base's
    assert sum(lk.mass for lk in arm.links) == pytest.approx(
        3.0 + 0.7 + 2.0 + 1.0 + 0.8 + 0.5 + 0.4
    )
    assert arm.friction.B == (0.5, 0.0, 0.0, 0.0)
    assert arm.friction.Tc_plus == (1.5, 0.0, 0.0, 0.0)
    assert arm.friction.Tc_minus == (-1.5, 0.0, 0.0, 0.0)
    assert arm.gravity == (0.0, 0.0, -9.81) and arm.armature is False
    assert arm.source["locked"] == "lock_me=0.4"


def test_free_fall_conserves_energy(every_element):
    """Physics invariant: with tau = 0 the total energy of the URDF arm stays constant."""
    model = load_model(every_element, locked={"lock_me": 0.4})
    n = model.n

    def rhs(_, x):
        return np.r_[x[n:], model.forward_dynamics(x[:n], x[n:], np.zeros(n))]

    x0 = np.r_[0.3, -0.2, 0.05, 0.4, 0.5, -0.3, 0.1, 0.2]
    sol = solve_ivp(rhs, (0.0, 0.5), x0, rtol=1e-11, atol=1e-12)
    energy = [model.kinetic_energy(x[:n], x[n:]) + model.potential_energy(x[:n]) for x in sol.y.T]
    assert np.ptp(energy) < 1e-7 * max(1.0, abs(energy[0]))


# ------------------------------------------------------------------------ bad URDF files
def _replace(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new, 1)


BAD = {
    "missing inertial": (
        lambda t: _replace(
            t,
            '<inertial><origin xyz="0.03 0 0"/><mass value="0.5"/>\n      <inertia ixx="0.001" '
            'iyy="0.002" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial>',
            "",
        ),
        "link 'l5' moves with joint 'j4' but has no <inertial>",
    ),
    "loop": (
        lambda t: _replace(
            t,
            "</robot>",
            '<joint name="back" type="fixed"><parent link="l5"/><child link="l1"/></joint>\n'
            "</robot>",
        ),
        "link 'l1' is the child of joints 'j1' and 'back': a closed loop",
    ),
    "unknown type": (
        lambda t: _replace(t, 'name="j2" type="continuous"', 'name="j2" type="floating"'),
        "joint 'j2': type = 'floating': not supported",
    ),
    "non-physical inertia": (
        lambda t: _replace(
            t,
            'ixx="0.01" iyy="0.04" izz="0.04"',
            'ixx="0.1" iyy="0.04" izz="0.04"',
        ),
        "violate the triangle inequality",
    ),
    "negative inertia": (
        lambda t: _replace(t, 'ixx="0.003" iyy="0.01"', 'ixx="-0.003" iyy="0.01"'),
        "positive semi-definite",
    ),
    "no such link": (
        lambda t: _replace(t, '<child link="l5"/>', '<child link="l55"/>'),
        "joint 'j4' <child link='l55'>: no such link",
    ),
    "branch of driven joints": (
        lambda t: _replace(
            t, '<joint name="side" type="fixed">', '<joint name="side" type="continuous">'
        ),
        "are on different branches",
    ),
    "bad number": (
        lambda t: _replace(t, '<origin xyz="0.4 0 0"/>', '<origin xyz="0.4 zero 0"/>'),
        "<origin>: xyz = '0.4 zero 0': expected 3 finite number(s)",
    ),
    "not XML": (lambda t: t[:200], "not valid XML"),
    "inertia attribute missing": (
        lambda t: _replace(
            t, 'ixx="0.002" iyy="0.003" izz="0.004" ixy="0"', 'ixx="0.002" iyy="0.003" izz="0.004"'
        ),
        "<inertia>: missing attribute 'ixy'",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_urdf_one_line_error(case, tmp_path, capsys):
    edit, message = BAD[case]
    path = tmp_path / "bad.urdf"
    path.write_text(edit(EVERY_ELEMENT))
    with pytest.raises(InputError, match=None) as info:
        load_model(path, locked={"lock_me": 0.4})
    text = str(info.value)
    assert message in text and "\n" not in text and text.startswith("bad.urdf"), text
    # the command line: the same line, exit 2, no traceback
    code = main(["analyze", "--arm", str(path), "--locked", "lock_me=0.4"])
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err


@pytest.mark.parametrize(
    "locked,message",
    [
        ({"nope": 0.0}, "--locked: nope = 0: every_element.urdf has no joint 'nope'"),
        ({"lock_me": 2.0}, "--locked: lock_me = 2: outside the joint's <limit> [-1, 1]"),
        ({"flange": 0.0}, "joint 'flange' of every_element.urdf is fixed (nothing to lock)"),
    ],
)
def test_bad_locked_names_the_joint(every_element, locked, message):
    with pytest.raises(InputError) as info:
        load_model(every_element, locked={"lock_me": 0.4, **locked})
    assert message in str(info.value)


def test_locked_text_round_trip():
    locked = parse_locked("panda_finger_joint1 = 0.0, panda_finger_joint2=0.04")
    assert locked == {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.04}
    assert parse_locked(locked_text(locked)) == locked
    for bad in ("a", "a=x", "a=nan", 3):
        with pytest.raises(InputError, match="--locked"):
            parse_locked(bad)
    with pytest.raises(InputError, match="--locked: elbow is given twice"):
        parse_locked("elbow=0,elbow=1.5")


def test_design_file_locks_joints(tmp_path):
    """``locked = {name = value}`` in a design file, the URDF given by path."""
    path = tmp_path / "mine.toml"
    path.write_text(
        f'arm = "{URDF_DIR / "panda.urdf"}"\n'
        'reference = "panda_trajectory"\n'
        "payload = 0.1\n"
        "locked = { panda_finger_joint1 = 0.0, panda_finger_joint2 = 0.0 }\n"
    )
    design = load_design_file(path)
    assert design.locked == "panda_finger_joint1=0.0,panda_finger_joint2=0.0"
    model = design.true_arm()
    assert model.n == 7 and design.gains.n == 7


def test_shipped_provenance():
    """Each shipped URDF arm names its source and licence, and the licence files ship."""
    for name in ("ur5", "panda"):
        arm = load_model(name).arm
        assert "example-robot-data 39aa9437" in arm.source["urdf"], name
        assert "BSD" in arm.source["upstream"] or "Apache" in arm.source["upstream"], name
    for licence in ("LICENSE-example-robot-data", "LICENSE-panda_description"):
        assert (URDF_DIR / licence).is_file()
