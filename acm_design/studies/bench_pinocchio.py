"""Pinocchio's ``rnea`` + ``aba`` on the same arm: the scaling benchmark's reference per RHS.

One right-hand side of the closed loop is the controller's model-based torque
(an inverse dynamics of the nominal model) plus the arm's forward dynamics;
what a C++ rigid-body library does for it is one ``rnea`` and one ``aba``.
:func:`pinocchio_arm` builds Pinocchio's model of a :class:`RobotModel`
independently of this toolkit's recursions:

* an arm read from URDF: Pinocchio's own URDF parser on the same file, the
  same joints locked (``pinocchio.buildReducedModel`` at their values);
* a standard-DH model file (the PUMA 560): one revolute-z joint per link
  placed by the DH transforms, each link's inertia in its DH frame, the
  frozen joints locked at their angles, the reflected motor inertia
  ``Jm G^2`` as Pinocchio's ``armature``.

:func:`agreement` compares both dynamics at random states (they must agree
before anything is timed) and :func:`rnea_aba_seconds` times one ``rnea`` +
``aba`` call pair from Python (its call overhead included, as the compiled
loop's per-RHS time includes its own).  Pinocchio is optional
(:data:`PINOCCHIO_MISSING`).
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np

from acm_design.model.data_files import read_toml
from acm_design.model.robot import RobotModel

#: why the Pinocchio figures are skipped when the package is missing
PINOCCHIO_MISSING = "Pinocchio is not installed (pip install pin)"
#: relative agreement of D^-1 (tau - N) and of the inverse dynamics required before timing
AGREEMENT = 1e-9
#: rnea + aba call pairs per timed batch, and batches (the median is reported)
CALLS, BATCHES = 5000, 5


def import_pinocchio():
    """Pinocchio, or the reason it cannot be used.

    Returns
    -------
    tuple
        ``(module, None)``, or ``(None, reason)`` when it is not installed
        (:data:`PINOCCHIO_MISSING`) or fails to import.
    """
    try:  # lazy: an optional dependency, only the benchmark's
        import pinocchio
    except ImportError:
        return None, PINOCCHIO_MISSING
    except Exception as exc:  # a broken installation: skip, never a traceback
        return None, f"Pinocchio does not import ({type(exc).__name__}: {exc})"
    return pinocchio, None


def urdf_source(model: RobotModel) -> tuple[Path, dict]:
    """The URDF file of an arm read from URDF and the joints its model file locks.

    Parameters
    ----------
    model : RobotModel
        An arm whose ``arm.chain`` is set (read from URDF).

    Returns
    -------
    tuple
        ``(URDF path, {joint: value})``: the model file's ``[joints] locked``
        (none when ``arm.path`` is the URDF itself).
    """
    path = Path(model.arm.path)
    if path.suffix.lower() == ".urdf":
        return path, {}
    data = read_toml(path)
    return path.parent / data["urdf"], dict(data.get("joints", {}).get("locked", {}))


def _reduced(pin, full, locked: dict):
    """``full`` with the ``locked`` joints removed at their values."""
    if not locked:
        return full
    q_ref = pin.neutral(full)
    for name, value in locked.items():
        q_ref[full.joints[full.getJointId(name)].idx_q] = value
    return pin.buildReducedModel(full, [full.getJointId(name) for name in locked], q_ref)


def _dh_model(pin, model: RobotModel):
    """Pinocchio's model of a standard-DH arm: frames ``Rz(q) Tz(d) Tx(a) Rx(alpha)``."""
    arm = model.arm
    full = pin.Model()
    full.gravity = pin.Motion(np.r_[arm.gravity, 0.0, 0.0, 0.0])
    parent, placement = 0, pin.SE3.Identity()
    for i, link in enumerate(model.links()):
        joint = full.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
        full.addJointFrame(joint)  # buildReducedModel walks the frames
        c, s = np.cos(link.alpha), np.sin(link.alpha)
        frame = pin.SE3(np.array([[1, 0, 0], [0, c, -s], [0, s, c]]), np.r_[link.a, 0.0, link.d])
        inertia = pin.Inertia(link.mass, np.asarray(link.com), np.asarray(link.inertia))
        full.appendBodyToJoint(joint, frame.act(inertia), pin.SE3.Identity())
        parent, placement = joint, frame
    frozen = [j for j in range(arm.n_links) if j not in arm.active]
    reduced = _reduced(
        pin, full, {f"joint{j + 1}": q for j, q in zip(frozen, arm.frozen_rad, strict=True)}
    )
    if model.armature:
        reduced.armature = np.array(
            [arm.links[j].motor_inertia * arm.links[j].gear_ratio ** 2 for j in arm.active]
        )
    return reduced


def pinocchio_arm(pin, model: RobotModel, locked: dict | None = None):
    """Pinocchio's model of ``model`` (module doc), without its payload.

    Parameters
    ----------
    pin : module
        Pinocchio.
    model : RobotModel
        The arm (a URDF arm or a standard-DH model file; its payload is ignored).
    locked : dict, optional
        URDF joints held fixed beyond the model file's ({name: value}, rad or m).
    """
    if model.arm.chain is None:
        return _dh_model(pin, model.without_payload())
    urdf, file_locked = urdf_source(model)
    return _reduced(pin, pin.buildModelFromUrdf(str(urdf)), {**file_locked, **(locked or {})})


def configuration(pin_model, q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration of joint angles ``q``: a continuous joint is (cos, sin)."""
    out = []
    for joint, value in zip(list(pin_model.joints)[1:], q, strict=True):
        out += [np.cos(value), np.sin(value)] if joint.nq == 2 else [value]
    return np.array(out)


def _random_states(n: int, count: int, seed: int):
    """``count`` random (q, qdot, qddot, tau) of ``n`` joints (angles in +-pi)."""
    rng = np.random.default_rng(seed)
    return [
        (
            rng.uniform(-np.pi, np.pi, n),
            *(rng.uniform(-3, 3, n) for _ in range(2)),
            rng.uniform(-20, 20, n),
        )
        for _ in range(count)
    ]


def agreement(pin, pin_model, model: RobotModel, states: int = 20, seed: int = 0) -> dict:
    """Largest relative differences of the two dynamics over random states.

    Parameters
    ----------
    pin : module
        Pinocchio.
    pin_model : pinocchio.Model
        :func:`pinocchio_arm` of ``model``.
    model : RobotModel
        The arm (without payload: the Pinocchio model has none).
    states : int
        Random states compared.
    seed : int
        Their seed.

    Returns
    -------
    dict
        ``forward`` (qddot: ``aba`` against D^-1 (tau - N)), ``inverse``
        (tau: ``rnea`` against D qddot + N), each max |difference| over max
        |value|, and ``agrees``: both below :data:`AGREEMENT`.
    """
    data = pin_model.createData()
    worst = {"forward": 0.0, "inverse": 0.0}
    for q, qd, qdd, tau in _random_states(model.n, states, seed):
        qp = configuration(pin_model, q)
        pairs = {
            "forward": (model.forward_dynamics(q, qd, tau), pin.aba(pin_model, data, qp, qd, tau)),
            "inverse": (model.inverse_dynamics(q, qd, qdd), pin.rnea(pin_model, data, qp, qd, qdd)),
        }
        for key, (ours, theirs) in pairs.items():
            error = np.abs(np.ravel(ours) - theirs).max() / max(np.abs(theirs).max(), 1e-300)
            worst[key] = max(worst[key], float(error))
    return {**worst, "agrees": max(worst.values()) < AGREEMENT}


def rnea_aba_seconds(pin, pin_model, calls: int = CALLS, batches: int = BATCHES) -> float:
    """Median time [s] of one ``rnea`` + ``aba`` call pair from Python, warm.

    Parameters
    ----------
    pin : module
        Pinocchio.
    pin_model : pinocchio.Model
        The arm.
    calls, batches : int
        Call pairs per timed batch, and batches.
    """
    data = pin_model.createData()
    n = pin_model.nv
    q, qd, qdd, tau = _random_states(n, 1, 1)[0]
    qp = configuration(pin_model, q)
    rnea, aba = pin.rnea, pin.aba
    for _ in range(calls // 10):  # warm-up
        rnea(pin_model, data, qp, qd, qdd)
        aba(pin_model, data, qp, qd, tau)
    times = []
    for _ in range(max(1, batches)):
        start = time.perf_counter()
        for _ in range(calls):
            rnea(pin_model, data, qp, qd, qdd)
            aba(pin_model, data, qp, qd, tau)
        times.append((time.perf_counter() - start) / calls)
    return statistics.median(times)
