"""The toolkit's arm as a MuJoCo model (MJCF), for a check in a second physics engine.

:func:`build_mjcf` writes the true arm of a run as MJCF text from the toolkit's
own model (:class:`~acm_design.model.robot.RobotModel`), one body per link:

* a standard-DH chain (the model files' arms): body i is frame i-1 turned by
  ``Rz(theta_i)`` (a hinge about its z axis, or fixed at the frozen angle);
  its child sits at ``Tz(d_i) Tx(a_i) Rx(alpha_i)``, so frame i is the child's
  frame before its own turn, and link i's inertial data (in frame i) are moved
  into body i's coordinates;
* a URDF chain (:class:`~acm_design.model.kinematics.JointChain`): body i is
  link i, placed by the joint's origin, with a hinge (or slide) along its axis;
* the inertial data are :meth:`RobotModel.links` of the true model (the payload
  already lumped into the hand's link by the parallel-axis theorem), mass, centre
  of mass and the full tensor (``fullinertia``);
* the reflected motor inertia ``Jm G^2`` (when the model's armature is on) is the
  joint's ``armature``, the viscous friction ``B G^2`` its ``damping``, the
  Coulomb friction the symmetric part ``|G| (Tc+ - Tc-) / 2`` its
  ``frictionloss`` (:func:`joint_friction`);
* RK4 at the toolkit's step h, the arm's gravity, contacts and joint limits off,
  no geometry (nothing collides), and a site ``hand`` at the hand point.

MuJoCo's compiler refuses an inertia that is not physical (an eigenvalue that is
not positive, or principal moments that break ``I1 + I2 >= I3``: the published
data of the PUMA 560's links 1 and 3 do) and a moving body without mass.  The
MJCF text then carries the nearest tensor MuJoCo accepts (``I + delta 1``, a
mass of :data:`PROXY_MASS`), marked by an XML comment, and
:func:`mujoco_model` writes the exact values into the compiled ``mjModel``
(``body_mass``, ``body_ipos``, ``body_iquat``, ``body_inertia``): the engine
needs no such check at run time, and the model equals the toolkit's D(q),
N(q, qdot) (``tests/test_mujoco_check.py``: 1e-9 relative).

MuJoCo (the ``mujoco`` package, ``pip install ".[mujoco]"``) is needed only by
:func:`mujoco_model`; :func:`build_mjcf` is plain text.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from acm_design.errors import InputError
from acm_design.model.friction import FrictionMode
from acm_design.model.robot import RobotModel

try:
    import mujoco
except ImportError:  # the optional extra: mujoco_model says how to install it
    mujoco = None

#: The one-line message without MuJoCo
MISSING = 'needs MuJoCo: pip install ".[mujoco]"'
#: Mass [kg] the MJCF text gives a moving body that has none (the exact 0 is set after compiling)
PROXY_MASS = 1e-9
#: Smallest principal moment [kg m^2] of a proxy inertia (MuJoCo wants them positive)
PROXY_MOMENT = 1e-9


@dataclass(frozen=True)
class MjcfBody:
    """One body of the MJCF arm.

    Attributes
    ----------
    name : str
        The body's name (``link1`` ...).
    pos, quat : tuple of float
        Its frame in the parent's (quat: w, x, y, z).
    joint : str or None
        ``"hinge"``, ``"slide"`` or None (a frozen joint: welded).
    axis : tuple of float
        The joint's axis in the body frame.
    mass : float
        [kg].
    com : tuple of float
        Centre of mass in the body frame [m].
    inertia : tuple of tuple of float
        Tensor about the centre of mass, body axes [kg m^2] (3x3).
    """

    name: str
    pos: tuple
    quat: tuple
    joint: str | None
    axis: tuple
    mass: float
    com: tuple
    inertia: tuple


@dataclass(frozen=True)
class MjcfArm:
    """The MJCF of a true arm and what was mapped (:func:`build_mjcf`).

    Attributes
    ----------
    xml : str
        The MJCF text.
    bodies : tuple of MjcfBody
        Base to tip, with the exact inertial data.
    joints : tuple of str
        The driven joints' names, in the order of q.
    armature, damping, frictionloss : tuple of float
        Per driven joint [kg m^2], [N m s/rad], [N m].
    coulomb_offset : tuple of float
        ``|G| (Tc+ + Tc-) / 2`` per joint [N m]: the asymmetric part of the
        Coulomb friction, which ``frictionloss`` cannot carry (0 without Coulomb).
    proxies : tuple of str
        Bodies whose MJCF inertial is a proxy (module doc).
    step : float
        The integrator's step h [s].
    friction : str
        The friction mode mapped.
    """

    xml: str
    bodies: tuple
    joints: tuple
    armature: tuple
    damping: tuple
    frictionloss: tuple
    coulomb_offset: tuple
    proxies: tuple
    step: float
    friction: str


def _rz(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(alpha: float) -> np.ndarray:
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def quaternion(R) -> tuple:
    """The unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    tr = np.trace(R)
    k = int(np.argmax([tr, R[0, 0], R[1, 1], R[2, 2]]))
    if k == 0:
        w = math.sqrt(1.0 + tr) / 2.0
        q = [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w)]
        q.append((R[1, 0] - R[0, 1]) / (4 * w))
    else:
        i = k - 1
        j, m = (i + 1) % 3, (i + 2) % 3
        r = math.sqrt(1.0 + R[i, i] - R[j, j] - R[m, m]) / 2.0
        v = [0.0, 0.0, 0.0]
        v[i] = r
        v[j] = (R[j, i] + R[i, j]) / (4 * r)
        v[m] = (R[m, i] + R[i, m]) / (4 * r)
        q = [(R[m, j] - R[j, m]) / (4 * r), *v]
    q = np.asarray(q) / np.linalg.norm(q)
    return tuple(float(x) for x in (q if q[0] >= 0 else -q))


def _body(name, R, t, joint, axis, link, Rf=None, tf=None) -> MjcfBody:
    """A body at ``(R, t)`` in its parent; the link's data in frame ``Rf x + tf`` of the body."""
    com = np.asarray(link.com, dtype=float)
    Rf = np.eye(com.size) if Rf is None else Rf
    tf = np.zeros_like(com) if tf is None else tf
    inertia = Rf @ np.asarray(link.inertia, dtype=float) @ Rf.T
    return MjcfBody(
        name=name,
        pos=tuple(float(x) for x in t),
        quat=quaternion(R),
        joint=joint,
        axis=tuple(float(x) for x in axis),
        mass=float(link.mass),
        com=tuple(float(x) for x in Rf @ com + tf),
        inertia=tuple(tuple(float(x) for x in row) for row in (inertia + inertia.T) / 2),
    )


def _dh_bodies(model: RobotModel) -> tuple[list, np.ndarray]:
    """Bodies of a standard-DH chain and the hand point in the hand body's frame."""
    arm, links = model.arm, model.links()
    frozen = dict(
        zip([i for i in range(arm.n_links) if i not in arm.active], arm.frozen_rad, strict=True)
    )
    bodies, R_prev = [], _rx(0.0)  # F_{i-1}: (Rx(alpha), (a, 0, d)); the base: identity
    t_prev = np.zeros_like(arm.tool_offset, dtype=float)
    hand = None
    for i, link in enumerate(links):
        driven = i in arm.active
        R = R_prev if driven else R_prev @ _rz(frozen[i])
        Rf, tf = _rx(link.alpha), np.array([link.a, 0.0, link.d])
        kind = "hinge" if driven else None
        bodies.append(_body(f"link{i + 1}", R, t_prev, kind, (0.0, 0.0, 1.0), link, Rf, tf))
        if i == arm.hand_frame:
            hand = Rf @ np.asarray(arm.tool_offset, dtype=float) + tf
        R_prev, t_prev = Rf, tf
    return bodies, hand


def _chain_bodies(model: RobotModel) -> tuple[list, np.ndarray]:
    """Bodies of a URDF chain (one driven joint per link) and the hand point."""
    bodies = []
    for i, (joint, link) in enumerate(zip(model.arm.chain.joints, model.links(), strict=True)):
        kind = "slide" if joint.prismatic else "hinge"
        R, t = np.asarray(joint.rotation, dtype=float), np.asarray(joint.translation, dtype=float)
        bodies.append(_body(f"link{i + 1}", R, t, kind, joint.axis, link))
    return bodies, np.asarray(model.arm.tool_offset, dtype=float)


def joint_friction(model: RobotModel, friction: str) -> dict:
    """The true arm's friction as MuJoCo joint attributes, link side (module doc).

    Returns
    -------
    dict
        ``damping`` ``B G^2``, ``frictionloss`` ``|G| (Tc+ - Tc-) / 2`` and
        ``coulomb_offset`` ``|G| (Tc+ + Tc-) / 2``, tuples per driven joint
        (zeros for the terms the mode leaves out, or an arm without ``[friction]``).
    """
    mode = FrictionMode.parse(friction, "friction")
    n, data = model.n, model.arm.friction
    zeros = (0.0,) * n
    if data is None or mode == FrictionMode.NONE:
        return {"damping": zeros, "frictionloss": zeros, "coulomb_offset": zeros}
    G = np.abs(np.asarray(model.gear_ratios(), dtype=float))
    B, tp, tm = (np.asarray(v, dtype=float) for v in (data.B, data.Tc_plus, data.Tc_minus))
    damping = B * G**2 if mode.viscous else np.zeros(n)
    loss = G * (tp - tm) / 2 if mode.coulomb else np.zeros(n)
    offset = G * (tp + tm) / 2 if mode.coulomb else np.zeros(n)
    return {
        k: tuple(float(x) for x in v)
        for k, v in (("damping", damping), ("frictionloss", loss), ("coulomb_offset", offset))
    }


def _proxy(body: MjcfBody) -> tuple[float, np.ndarray, bool]:
    """Mass and inertia MuJoCo's compiler accepts (module doc); True if they differ."""
    inertia = np.asarray(body.inertia)
    lam = np.linalg.eigvalsh(inertia)
    delta = max(lam[2] - lam[0] - lam[1], PROXY_MOMENT - lam[0], 0.0)
    delta = delta + PROXY_MOMENT if delta > 0 else 0.0
    mass = body.mass if body.mass > 0 else PROXY_MASS
    return mass, inertia + delta * np.eye(len(inertia)), bool(delta > 0 or mass != body.mass)


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def build_mjcf(model: RobotModel, step: float, friction: str = "none") -> MjcfArm:
    """The MJCF of ``model`` (the true arm of a run) integrated by RK4 at ``step`` (module doc).

    Parameters
    ----------
    model : RobotModel
        The true arm (payload, armature choice as the run's).
    step : float
        h [s], MuJoCo's ``timestep``.
    friction : {"none", "viscous", "coulomb", "full"}
        The true arm's friction to map (:func:`joint_friction`).

    Returns
    -------
    MjcfArm
    """
    if not (step > 0 and math.isfinite(step)):
        raise InputError(f"step = {step!r}: must be positive and finite")
    bodies, hand = (_dh_bodies if model.arm.chain is None else _chain_bodies)(model)
    fr = joint_friction(model, friction)
    G2 = [g * g for g in model.gear_ratios()]
    jm = [model.arm.links[j].motor_inertia for j in model.arm.active]
    armature = tuple(float(m * g) if model.armature else 0.0 for m, g in zip(jm, G2, strict=True))
    names = tuple(f"joint{k + 1}" for k in range(model.n))
    lines, proxies = _body_lines(bodies, names, armature, fr, model.arm.hand_frame, hand)
    xml = "\n".join(
        [
            f"<mujoco model={quoteattr(model.arm.name)}>",
            f"  <!-- {model.describe()}; friction {friction} (acm-design) -->",
            '  <compiler angle="radian" autolimits="false"/>',
            f'  <option timestep="{step!r}" integrator="RK4" gravity="{_fmt(model.arm.gravity)}">',
            '    <flag contact="disable" limit="disable"/>',
            "  </option>",
            "  <worldbody>",
            *lines,
            "  </worldbody>",
            "</mujoco>",
            "",
        ]
    )
    return MjcfArm(
        xml=xml,
        bodies=tuple(bodies),
        joints=names,
        armature=armature,
        damping=fr["damping"],
        frictionloss=fr["frictionloss"],
        coulomb_offset=fr["coulomb_offset"],
        proxies=tuple(proxies),
        step=float(step),
        friction=str(FrictionMode.parse(friction).value),
    )


def _body_lines(bodies, names, armature, fr, hand_frame: int, hand) -> tuple[list, list]:
    """The nested ``<body>`` elements of the MJCF and the bodies given a proxy inertial."""
    lines, proxies, k = [], [], 0
    for depth, body in enumerate(bodies):
        pad = "  " * (depth + 2)
        lines.append(
            f'{pad}<body name="{body.name}" pos="{_fmt(body.pos)}" quat="{_fmt(body.quat)}">'
        )
        if body.joint is not None:
            lines.append(
                f'{pad}  <joint name="{names[k]}" type="{body.joint}" axis="{_fmt(body.axis)}" '
                f'limited="false" armature="{armature[k]!r}" damping="{fr["damping"][k]!r}" '
                f'frictionloss="{fr["frictionloss"][k]!r}"/>'
            )
            k += 1
        mass, inertia, proxy = _proxy(body)
        if proxy:
            proxies.append(body.name)
            lines.append(f"{pad}  <!-- proxy inertial: the exact one is set in mjModel -->")
        full = (
            inertia[0, 0],
            inertia[1, 1],
            inertia[2, 2],
            inertia[0, 1],
            inertia[0, 2],
            inertia[1, 2],
        )
        lines.append(
            f'{pad}  <inertial pos="{_fmt(body.com)}" mass="{mass!r}" fullinertia="{_fmt(full)}"/>'
        )
        if depth == hand_frame:
            lines.append(f'{pad}  <site name="hand" pos="{_fmt(hand)}"/>')
    for depth in reversed(range(len(bodies))):
        lines.append("  " * (depth + 2) + "</body>")
    return lines, proxies


def require_mujoco():
    """The ``mujoco`` module, else RuntimeError(:data:`MISSING`)."""
    if mujoco is None:
        raise RuntimeError(MISSING)
    return mujoco


def mujoco_model(arm: MjcfArm):
    """The compiled ``mujoco.MjModel`` of ``arm`` with the exact inertial data (module doc)."""
    mj = require_mujoco()
    model = mj.MjModel.from_xml_string(arm.xml)
    for body in arm.bodies:
        b = mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, body.name)
        lam, V = np.linalg.eigh(np.asarray(body.inertia))
        if np.linalg.det(V) < 0:
            V[:, 2] = -V[:, 2]
        model.body_mass[b] = body.mass
        model.body_ipos[b] = body.com
        model.body_iquat[b] = quaternion(V)
        model.body_inertia[b] = np.maximum(lam, 0.0)
    data = mj.MjData(model)
    mj.mj_setConst(model, data)
    return model
