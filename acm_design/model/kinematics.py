"""Kinematics of the arm's chain (CasADi SX): link transforms and frames.

The geometry the recursions of :mod:`acm_design.model.dh_chain` and
:mod:`acm_design.model.joint_chain` build the equations of motion (3.1) on:

* a standard-DH revolute chain: the DH link transform, the frames of every
  link in the base frame, and the joint vector of a chain with driven and
  frozen joints;
* a chain of joints in the URDF convention (:class:`OriginJoint`: a fixed
  origin, then a rotation about or a translation along the joint's axis),
  the frames of its links, and the rotations the recursion applies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np


def clean_trig(value: float) -> float:
    """Exact 0/+-1 for the cosines and sines of twists like pi/2 (6e-17 -> 0).

    Deliberate: the float ``cos(pi/2)`` is 6.1e-17, not 0; keeping it would
    change nothing measurable but would stop CasADi from dropping the zero
    terms, making every generated expression larger.
    """
    for exact in (0.0, 1.0, -1.0):
        if abs(value - exact) < 1e-12:
            return exact
    return value


def dh_transform(a: float, d: float, alpha: float, theta) -> ca.SX:
    """Standard DH link transform ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` (4x4)."""
    ct, st = ca.cos(theta), ca.sin(theta)
    cal, sal = clean_trig(math.cos(alpha)), clean_trig(math.sin(alpha))
    return ca.vertcat(
        ca.horzcat(ct, -st * cal, st * sal, a * ct),
        ca.horzcat(st, ct * cal, -ct * sal, a * st),
        ca.horzcat(0, sal, cal, d),
        ca.horzcat(0, 0, 0, 1),
    )


def full_joint_vector(q, active, frozen, n_links):
    """Place the active joint values and the frozen angles in one n_links vector."""
    frozen_iter = iter(frozen)
    entries = []
    for j in range(n_links):
        entries.append(q[active.index(j)] if j in active else next(frozen_iter))
    return entries


def link_frames(dh, q_all):
    """Rotations and origins of frames 0..n in the base frame.

    Parameters
    ----------
    dh : sequence of (a, d, alpha)
        Standard DH parameters per link.
    q_all : sequence
        Joint angles of every link (symbolic or numeric).

    Returns
    -------
    list of (R, o)
        ``R`` (3x3) and ``o`` (3x1) of frame i, i = 0..n (frame 0 is the base).
    """
    T = ca.SX.eye(4)
    frames = [(T[:3, :3], T[:3, 3])]
    for (a, d, alpha), theta in zip(dh, q_all, strict=True):
        T = T @ dh_transform(a, d, alpha, theta)
        frames.append((T[:3, :3], T[:3, 3]))
    return frames


def rpy_matrix(rpy) -> np.ndarray:
    """URDF's ``<origin rpy>``: roll, pitch, yaw about the fixed x, y, z axes, ``Rz Ry Rx``."""
    r, p, y = (float(a) for a in rpy)
    cr, sr = math.cos(r), math.sin(r)
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


@dataclass(frozen=True)
class OriginJoint:
    """One joint of a chain in the URDF convention, ``T = T_origin * motion(q)``.

    The child link's frame is the parent link's frame moved by the fixed
    origin (``rotation``, ``translation``), then rotated about (revolute) or
    translated along (prismatic) the unit ``axis`` by ``q``; the axis has the
    same coordinates in the joint frame before and after the motion.

    Attributes
    ----------
    name : str
        The joint's name (the URDF's).
    rotation : tuple of tuple of float
        The origin's rotation, parent link axes <- joint axes (3x3, rows).
    translation : tuple of float
        The origin's position in the parent link's frame [m].
    axis : tuple of float
        Unit axis of the motion, joint frame.
    prismatic : bool
        A translation along the axis (q in m) instead of a rotation (q in rad).
    """

    name: str
    rotation: tuple[tuple[float, float, float], ...]
    translation: tuple[float, float, float]
    axis: tuple[float, float, float]
    prismatic: bool = False


@dataclass(frozen=True)
class JointChain:
    """The geometry of a URDF arm: its driven joints, base to tip.

    Attributes
    ----------
    joints : tuple of OriginJoint
        One per driven joint; link i is the child of joint i.
    """

    joints: tuple[OriginJoint, ...]


def _principal(axis) -> tuple[int, float] | None:
    """``(k, sign)`` if ``axis`` is exactly ``sign * e_k``, else None."""
    nonzero = [k for k in range(3) if axis[k] != 0.0]
    if len(nonzero) == 1 and abs(axis[nonzero[0]]) == 1.0:
        return nonzero[0], float(axis[nonzero[0]])
    return None


def axis_rotate(axis, c, s, v):
    """``Rot(axis, theta) v`` with ``c, s`` = cos, sin of theta (Rodrigues' formula).

    For a principal axis (``+-e_k``, the common case) only the two other
    coordinates turn, so no zero term enters the expression; pass ``-s`` for
    the inverse rotation.
    """
    principal = _principal(axis)
    if principal is not None:
        k, sign = principal
        i, j = (k + 1) % 3, (k + 2) % 3
        s = sign * s
        out = [None, None, None]
        out[k] = v[k]
        out[i] = c * v[i] - s * v[j]
        out[j] = s * v[i] + c * v[j]
        return ca.vertcat(*out)
    a = ca.DM(axis)
    return c * v + s * ca.cross(a, v) + (1 - c) * ca.dot(a, v) * a


def constant_rotate(rotation, v, transpose: bool = False):
    """``R v`` (or ``R^T v``) for a numeric 3x3 ``R``; zero entries add no term, +-1 no product."""
    R = np.asarray(rotation, dtype=float)
    if transpose:
        R = R.T
    out = []
    for row in R:
        terms = []
        for r, x in zip(row, (v[0], v[1], v[2]), strict=True):
            r = clean_trig(float(r))
            if r == 0.0:
                continue
            terms.append(x if r == 1.0 else -x if r == -1.0 else r * x)
        out.append(sum(terms[1:], terms[0]) if terms else ca.SX(0))
    return ca.vertcat(*out)


def origin_frames(joints, q):
    """Rotations and origins of the base frame and of each link of an :class:`OriginJoint` chain.

    Returns
    -------
    list of (R, o)
        ``R`` (3x3) and ``o`` (3x1) of link i's frame in the base frame, i = 0..n
        (0: the base).
    """
    R = ca.SX.eye(3)
    o = ca.SX.zeros(3)
    frames = [(R, o)]
    for joint, qi in zip(joints, [q[k] for k in range(len(joints))], strict=True):
        R0 = ca.SX(ca.DM(np.vectorize(clean_trig)(np.asarray(joint.rotation, dtype=float))))
        t = ca.DM(joint.translation)
        if joint.prismatic:
            t = t + R0 @ ca.DM(joint.axis) * qi
            motion = ca.SX.eye(3)
        else:
            c, s = ca.cos(qi), ca.sin(qi)
            columns = [axis_rotate(joint.axis, c, s, ca.DM.eye(3)[:, k]) for k in range(3)]
            motion = ca.horzcat(*columns)
        o = o + R @ t
        R = R @ R0 @ motion
        frames.append((R, o))
    return frames
