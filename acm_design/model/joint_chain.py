"""Newton-Euler dynamics of a chain of URDF joints (CasADi SX), tau of (3.1).

An arm read from a URDF (:mod:`acm_design.model.urdf`) is a serial chain of
driven joints, each an :class:`~acm_design.model.kinematics.OriginJoint`: a
fixed origin in its parent link's frame, then a rotation about (revolute,
continuous) or a translation along (prismatic) its axis.  Fixed and locked
joints were merged into their parent body when the file was read, so every
link here moves with its own joint and carries the runtime parameters of
:mod:`acm_design.model.params` (10 per link, in the link's frame, then the
armature per joint).

The recursion is that of :mod:`acm_design.model.dh_chain` (Luh, Walker and
Paul 1980, every vector of link i kept in frame i) with the URDF's order of
motions: the joint axis is a constant of the child's frame, and moving a
vector between frames is the constant origin rotation (its zero entries add
no term) followed by the rotation about the axis (two coordinates for a
principal axis).

:class:`JointChainDynamics` is this chain's side of the interface
:func:`acm_design.model.dynamics.build_functions` builds the named Functions from.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from acm_design.model.kinematics import (
    JointChain,
    OriginJoint,
    axis_rotate,
    constant_rotate,
    origin_frames,
)
from acm_design.model.params import PARAMS_PER_LINK
from acm_design.model.rigid_body import standard_body


def _into(joint: OriginJoint, c, s, v):
    """``R^T v``: a vector of the parent's frame in the child's, ``R = R_origin Rot(axis, q)``."""
    u = constant_rotate(joint.rotation, v, transpose=True)
    return u if joint.prismatic else axis_rotate(joint.axis, c, -s, u)


def _out(joint: OriginJoint, c, s, v):
    """``R v``: a vector of the child's frame in the parent's."""
    u = v if joint.prismatic else axis_rotate(joint.axis, c, s, v)
    return constant_rotate(joint.rotation, u)


def _offset(joint: OriginJoint, q):
    """The child's origin in the parent's frame (plus ``R_origin axis q`` if prismatic)."""
    t = ca.DM(joint.translation)
    if joint.prismatic:
        return t + constant_rotate(joint.rotation, ca.DM(joint.axis)) * q
    return t


def rne_joints(chain: JointChain, gravity, q, qd, qdd, bodies, armature):
    """Recursive Newton-Euler inverse dynamics of a URDF chain, tau of (3.1).

    Outwards, in frame i: angular velocity ``w``, acceleration ``dw`` and the
    origin's acceleration ``acc`` (gravity entering as the base accelerating
    upwards); a revolute joint adds ``a qd`` to ``w`` and ``a qdd + w_p x a qd``
    to ``dw``, a prismatic one ``a qdd + 2 w x a qd`` to ``acc``.  Per body the
    force ``f = m acc + dw x h + w x (w x h)`` and the moment about its origin
    ``J dw + w x (J w) + h x acc``.  Inwards: each joint transmits its body's
    force and moment plus its child's (moved to the parent's frame and
    origin), and its torque is the moment (revolute) or force (prismatic)
    along its axis.

    Parameters
    ----------
    chain : JointChain
        The driven joints.
    gravity : sequence of float
        Gravitational acceleration in the base frame [m/s^2].
    q, qd, qdd : casadi.SX
        Joint positions, velocities, accelerations (n each).
    bodies : list of (link index, m, h, J)
        Per link: mass, first moment ``h = m c`` and inertia ``J`` about the
        link frame's origin, link axes.
    armature : sequence
        Reflected motor inertia per joint (added to D's diagonal).

    Returns
    -------
    casadi.SX
        Joint torques [N m] (forces [N] of prismatic joints).
    """
    joints = chain.joints
    w = ca.SX.zeros(3)
    dw = ca.SX.zeros(3)
    acc = -ca.SX(ca.DM(gravity))  # the base accelerates upwards: gravity enters as -g
    trig, offsets, forces, moments = [], [], [], []
    for i, joint in enumerate(joints):
        a = ca.DM(joint.axis)
        c, s = (None, None) if joint.prismatic else (ca.cos(q[i]), ca.sin(q[i]))
        p = _offset(joint, q[i])
        acc_origin = acc + ca.cross(dw, p) + ca.cross(w, ca.cross(w, p))  # parent's frame
        w_in, dw_in = _into(joint, c, s, w), _into(joint, c, s, dw)
        acc = _into(joint, c, s, acc_origin)
        if joint.prismatic:
            w, dw = w_in, dw_in
            acc = acc + 2 * ca.cross(w, a * qd[i]) + a * qdd[i]
        else:
            w = w_in + a * qd[i]
            dw = dw_in + a * qdd[i] + ca.cross(w_in, a * qd[i])
        _, m, h, J = bodies[i]
        forces.append(m * acc + ca.cross(dw, h) + ca.cross(w, ca.cross(w, h)))
        moments.append(J @ dw + ca.cross(w, J @ w) + ca.cross(h, acc))  # about o_i
        trig.append((c, s))
        offsets.append(p)
    tau = [None] * len(joints)
    f = moment = None
    for i in reversed(range(len(joints))):
        joint = joints[i]
        if f is None:
            f, moment = forces[i], moments[i]
        else:
            child = joints[i + 1]
            f_child = _out(child, *trig[i + 1], f)
            moment = (
                moments[i] + _out(child, *trig[i + 1], moment) + ca.cross(offsets[i + 1], f_child)
            )
            f = forces[i] + f_child
        along = f if joint.prismatic else moment
        tau[i] = ca.dot(ca.DM(joint.axis), along) + armature[i] * qdd[i]
    return ca.vertcat(*tau)


@dataclass(frozen=True)
class JointChainDynamics:
    """The dynamics interface of a URDF chain (see :mod:`acm_design.model.dynamics`).

    Attributes
    ----------
    chain : JointChain
        The driven joints.
    gravity : tuple of float
        Gravitational acceleration in the base frame [m/s^2].
    """

    chain: JointChain
    gravity: tuple

    @property
    def n_links(self) -> int:
        """Links of the runtime parameter vector (one per joint)."""
        return len(self.chain.joints)

    @property
    def n_bodies(self) -> int:
        """Moving bodies of :meth:`lumped`: every link."""
        return self.n_links

    def _bodies(self, params, body):
        return [(i, *body(params[PARAMS_PER_LINK * i :])) for i in range(self.n_links)]

    def torque(self, q, qd, qdd, params, body=standard_body):
        """tau of (3.1) from the runtime parameters (or barycentric ones, ``body``)."""
        armature = params[PARAMS_PER_LINK * self.n_links :]
        bodies = self._bodies(params, body)
        return rne_joints(self.chain, self.gravity, q, qd, qdd, bodies, armature)

    def torque_of_bodies(self, q, qd, qdd, bodies, armature):
        """tau of (3.1) from the bodies' barycentric parameters (:func:`rne_joints`)."""
        return rne_joints(self.chain, self.gravity, q, qd, qdd, bodies, armature)

    def lumped(self, params):
        """Per link ``(m, h, Jxx, Jyy, Jzz, Jxy, Jyz, Jxz)`` about its origin, then the armature."""
        out = []
        for _, m, h, J in self._bodies(params, standard_body):
            out += [m, h, J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[1, 2], J[0, 2]]
        return ca.vertcat(*out, params[PARAMS_PER_LINK * self.n_links :])

    def potential_energy(self, q, params):
        """Gravitational potential energy ``V(q) = -sum_i m_i g^T c_i(q)`` [J]."""
        frames = origin_frames(self.chain.joints, q)
        g = ca.DM(self.gravity)
        energy = 0
        for i in range(self.n_links):
            m, h, _ = standard_body(params[PARAMS_PER_LINK * i :])
            R, o = frames[i + 1]
            energy = energy - ca.dot(g, m * o + R @ h)  # -m g^T c
        return energy

    def hand_position(self, hand_frame: int, tool_offset, q):
        """The hand point in the base frame [m]: link ``hand_frame``'s origin plus the offset."""
        R, o = origin_frames(self.chain.joints, q)[hand_frame + 1]
        return o + R @ ca.DM(tool_offset)
