"""trajectory_limits.py: a reference the arm cannot follow is refused, naming the joint and
the time; the torque is checked against a pendulum's closed form."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

from acm_design import InputError, load_model
from acm_design.cli import main
from acm_design.model.piecewise import via_points
from acm_design.model.trajectory_files import load_trajectory
from acm_design.model.trajectory_limits import check_reference

M, L, G = 2.0, 0.5, 9.81  # the pendulum: a point mass M at L from the axis


def pendulum(tmp_path, effort=30.0, velocity=100.0):
    """One revolute joint about -y, the bob (and the hand) at L along x:
    tau = M L^2 qdd + M G L cos(q)."""
    path = tmp_path / "pendulum.urdf"
    path.write_text(
        textwrap.dedent(f"""\
        <robot name="pendulum">
          <link name="base"/>
          <joint name="swing" type="revolute">
            <parent link="base"/><child link="arm"/><axis xyz="0 -1 0"/>
            <limit lower="-3" upper="3" effort="{effort}" velocity="{velocity}"/>
          </joint>
          <link name="arm">
            <inertial><origin xyz="{L} 0 0"/><mass value="{M}"/>
              <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial>
          </link>
          <joint name="to_tip" type="fixed">
            <parent link="arm"/><child link="tip"/><origin xyz="{L} 0 0"/>
          </joint>
          <link name="tip"><inertial><mass value="0"/>
            <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>
        </robot>
        """)
    )
    return path


def slider(tmp_path):
    """One prismatic joint along x carrying 1 kg: the hand is at q [m] along x."""
    path = tmp_path / "slider.urdf"
    path.write_text(
        textwrap.dedent("""\
        <robot name="slider">
          <link name="base"/>
          <joint name="slide" type="prismatic">
            <parent link="base"/><child link="cart"/><axis xyz="1 0 0"/>
            <limit lower="-1" upper="1" effort="100" velocity="2"/>
          </joint>
          <link name="cart">
            <inertial><mass value="1"/>
              <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
          </link>
        </robot>
        """)
    )
    return path


def closed_form_torque(tr, times):
    q, _qd, qdd = (np.asarray(v).ravel() for v in zip(*[tr(t) for t in times], strict=True))
    return M * L**2 * qdd + M * G * L * np.cos(q)


def test_effort_beyond_the_limit_names_joint_and_time(tmp_path):
    model = load_model(pendulum(tmp_path, effort=30.0))
    slow = via_points([0.0, 2.0], [[0.0], [1.0]], "quintic", source="slow.toml")
    check_reference(model, slow, "slow.toml")  # at most ~10 N m: passes
    fast = via_points([0.0, 0.25], [[0.0], [1.0]], "quintic", source="fast.toml")
    times = np.linspace(0, 0.25, 251)
    tau = closed_form_torque(fast, times)
    worst = times[np.argmax(np.abs(tau))]
    assert np.abs(tau).max() > 30.0
    with pytest.raises(InputError) as info:
        check_reference(model, fast, "fast.toml")
    text = str(info.value)
    assert (
        text.startswith("fast.toml: joint swing at t = ") and "beyond its effort limit 30" in text
    )
    said_t = float(text.split("t = ")[1].split(" s")[0])
    said_tau = float(text.split("needs ")[1].split(" N m")[0])
    assert abs(said_t - worst) <= 1.5e-3
    assert said_tau == pytest.approx(np.abs(tau).max(), rel=1e-3)


def test_payload_counts(tmp_path):
    """The check uses the arm it is given: a payload at the hand adds to the torque."""
    model = load_model(pendulum(tmp_path, effort=12.0))
    tr = via_points([0.0, 2.0], [[0.0], [1.0]], "quintic")
    check_reference(model, tr, "t.toml")
    with pytest.raises(InputError, match="payload 3 kg"):
        check_reference(model.with_payload(3.0), tr, "t.toml")


def test_position_and_velocity_limits(tmp_path):
    model = load_model(pendulum(tmp_path, velocity=1.0))
    with pytest.raises(
        InputError, match=r"joint swing at t = 2 s is at 3\.2 rad, beyond its upper"
    ):
        check_reference(model, via_points([0.0, 2.0], [[0.0], [3.2]], "quintic"), "t.toml")
    with pytest.raises(InputError, match=r"t = 0\.5 s moves at 1\.875 rad/s, beyond its velocity"):
        check_reference(model, via_points([0.0, 1.0], [[0.0], [1.0]], "quintic"), "t.toml")


def test_the_papers_arm_has_no_limits_to_check():
    check_reference(load_model("puma560").with_payload(5.0), load_trajectory(), "paper")


def test_a_prismatic_joint_needs_a_length(tmp_path):
    """The URDF's prismatic joint given in degrees is refused, in m accepted."""
    path = slider(tmp_path)
    deg = tmp_path / "deg.toml"
    deg.write_text('[trajectory]\nkind = "cubic"\ntimes = [0, 1]\npositions_deg = [[0], [10]]\n')
    mm = tmp_path / "mm.toml"
    mm.write_text(
        '[trajectory]\nkind = "cubic"\ntimes = [0, 1]\npositions = [[0], [100]]\nunits = "mm"\n'
    )
    model = load_model(path)
    with pytest.raises(InputError, match="joint slide is prismatic, its reference is in deg"):
        check_reference(model, load_trajectory(deg), "deg.toml")
    check_reference(model, load_trajectory(mm), "mm.toml")


def test_analyze_refuses_in_one_line(tmp_path, capsys):
    urdf = pendulum(tmp_path, effort=30.0)
    fast = tmp_path / "fast.toml"
    fast.write_text(
        '[trajectory]\nkind = "quintic"\ntimes = [0, 0.25]\npositions = [[0], [1]]\n'
        'units = "rad"\nhold_until = 1.0\n'
    )
    code = main(
        [
            "analyze",
            "--arm",
            str(urdf),
            "--reference",
            str(fast),
            "--kp",
            "400",
            "--kv",
            "40",
            "--Q",
            "1",
            "--payload",
            "0",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "fast.toml: joint swing at t = " in err and "Traceback" not in err
    assert err.count("\n") == 1


def test_a_long_reference_is_checked_in_bounded_memory(tmp_path, monkeypatch):
    """A 1000 s reference: at most MAX_SAMPLES points, evaluated CHUNK at a time (a small
    chunk here: the chunks' seams must not change the verdict or the torque found)."""
    import acm_design.model.trajectory_limits as limits

    model = load_model(pendulum(tmp_path, effort=30.0))
    long = via_points([0.0, 1000.0], [[0.0], [1.0]], "quintic")
    assert limits.sample_times(long.times).size <= limits.MAX_SAMPLES
    check_reference(model, long, "long.toml")
    fast = via_points([0.0, 0.25], [[0.0], [1.0]], "quintic")
    with pytest.raises(InputError) as whole:
        check_reference(model, fast, "fast.toml")
    limits._first_problem.cache_clear()
    monkeypatch.setattr(limits, "CHUNK", 7)
    with pytest.raises(InputError) as chunked:
        check_reference(model, fast, "fast.toml")
    assert str(chunked.value) == str(whole.value)


def test_model_reads_a_prismatic_joint_in_metres(tmp_path, capsys):
    """``model --q``: a prismatic joint's entry is its position in m (the hand moves by it)."""
    path = slider(tmp_path)
    assert main(["model", "--model", str(path), "--q", "0.25", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["hand_position_m"][0] == pytest.approx(0.25, abs=1e-12)
    assert main(["model", "--model", str(path), "--q", "0.25"]) == 0
    assert "q    [deg; joint 1 in m]" in capsys.readouterr().out


def test_task_files_are_never_unused_options(capsys):
    """--reference and --true-arm change every run: no "does not apply" note for them."""
    code = main(
        [
            "simulate",
            "ACM/L",
            "--horizon",
            "0.01",
            "--reference",
            "paper_trajectory",
            "--true-arm",
            "puma560",
        ]
    )
    err = capsys.readouterr().err
    assert code == 0 and "does not apply" not in err
