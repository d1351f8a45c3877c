"""Newton-Euler dynamics of a standard-DH revolute chain with frozen joints (CasADi SX).

The recursion of the model files' arms (``[[link]]`` tables in standard DH,
:mod:`acm_design.model.params`): the equations of motion (3.1) are derived by
the recursive Newton-Euler algorithm in link coordinates (:func:`rne_bodies`,
on the DH kinematics of :mod:`acm_design.model.kinematics`) on the moving
bodies' parameters (:func:`lumped_vector`: a function of the runtime
parameters only, so a closed loop computes it once).  Frozen joints
(Section 4: joints 4-6) enter with constant angle and zero velocity and
acceleration, which is exactly the rigid lumping of their links onto the last
active link; only the torques of the active joints are returned.

:class:`DHDynamics` is this chain's side of the interface
:func:`acm_design.model.dynamics.build_functions` builds the named Functions
from (the URDF chains' is :class:`acm_design.model.joint_chain.JointChainDynamics`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from acm_design.model.kinematics import clean_trig, dh_transform, full_joint_vector, link_frames
from acm_design.model.params import PARAMS_PER_LINK
from acm_design.model.rigid_body import skew_inertia_shift, standard_body


def lumped_bodies(dh, active, frozen, params, body=standard_body):
    """Standard parameters of the moving bodies, the frozen tail lumped rigidly.

    Links after the last active joint do not move relative to it (their joints
    are frozen), so they form one rigid body with it: their mass, first
    moment and inertia are transformed into its frame and added.  Frozen
    joints between active joints are kept as separate bodies.

    Returns
    -------
    list of (link index, m, h, J)
        One entry per body in the recursion, in frame-of-link coordinates.
    """
    n = len(dh)
    last = max(active)
    bodies = []
    for i in range(last + 1):
        m, h, J = body(params[PARAMS_PER_LINK * i :])
        bodies.append([i, m, h, J])
    frozen_of = dict(zip([j for j in range(n) if j not in active], frozen, strict=True))
    T = ca.SX.eye(4)
    for i in range(last + 1, n):
        T = T @ dh_transform(*dh[i], frozen_of[i])
        R, o = T[:3, :3], T[:3, 3]
        m, h, J = body(params[PARAMS_PER_LINK * i :])
        h_in = R @ h  # first moment about frame-i origin, in last-active axes
        carrier = bodies[last]
        carrier[1] = carrier[1] + m
        carrier[2] = carrier[2] + m * o + h_in
        carrier[3] = carrier[3] + R @ J @ R.T + skew_inertia_shift(m, h_in, o)
    return bodies


def _rot_into(c, s, cos_alpha, sin_alpha, v):
    """``R^T v`` for ``R = Rz(theta) Rx(alpha)`` (frame i-1 -> frame i), with c, s of theta."""
    x = c * v[0] + s * v[1]
    y = -s * v[0] + c * v[1]
    return ca.vertcat(x, cos_alpha * y + sin_alpha * v[2], -sin_alpha * y + cos_alpha * v[2])


def _rot_out(c, s, cos_alpha, sin_alpha, v):
    """``R v`` for ``R = Rz(theta) Rx(alpha)`` (frame i -> frame i-1), with c, s of theta."""
    y = cos_alpha * v[1] - sin_alpha * v[2]
    z = sin_alpha * v[1] + cos_alpha * v[2]
    return ca.vertcat(c * v[0] - s * y, s * v[0] + c * y, z)


@dataclass(frozen=True)
class Chain:
    """The geometry the recursion needs: a standard-DH chain, its driven joints and gravity.

    Attributes
    ----------
    dh : sequence of (a, d, alpha)
        Standard DH geometry of all links.
    active : tuple of int
        0-based indices of the driven joints.
    frozen : tuple of float
        Angles of the other joints [rad] (zero velocity and acceleration).
    gravity : sequence of float
        Gravitational acceleration in the base frame [m/s^2].
    """

    dh: tuple
    active: tuple
    frozen: tuple
    gravity: tuple


def rne_bodies(chain: Chain, q, qd, qdd, bodies, armature):
    """Recursive Newton-Euler inverse dynamics in link coordinates, tau of (3.1).

    The recursion of Luh, Walker and Paul (J. Dyn. Sys. Meas. Control 1980) for
    standard DH: every vector of link i is kept in frame i, so moving between
    frames is the sparse rotation ``Rz(theta_i) Rx(alpha_i)`` (twists of 0 and
    +-pi/2 make ``Rx`` a signed permutation) and the inertia of a body is a
    constant of its own frame.  About a third of the operations of the same
    recursion in base-frame coordinates, where every inertia is rotated by the
    full rotation of its frame at every call.

    Parameters
    ----------
    chain : Chain
        The DH geometry, driven joints, frozen angles and gravity.
    q, qd, qdd : casadi.SX
        Active joint positions, velocities, accelerations (as :func:`rne`).
    bodies : list of (link index, m, h, J)
        The moving bodies (:func:`lumped_bodies`): mass, first moment ``h = m c``
        and inertia ``J`` about the frame origin, in the axes of the link's frame.
    armature : sequence
        Reflected motor inertia ``Jm G^2`` per active joint.

    Returns
    -------
    casadi.SX
        Joint torques of the active joints.
    """
    n = len(chain.dh)
    q_all = full_joint_vector(q, chain.active, chain.frozen, n)
    qd_all = full_joint_vector(qd, chain.active, [0.0] * len(chain.frozen), n)
    qdd_all = full_joint_vector(qdd, chain.active, [0.0] * len(chain.frozen), n)
    forces, moments, turns = _forward_recursion(chain, q_all, qd_all, qdd_all, bodies)
    tau_all = _backward_recursion(bodies, forces, moments, turns, n)
    return ca.vertcat(*[tau_all[j] + armature[k] * qdd[k] for k, j in enumerate(chain.active)])


def _forward_recursion(chain: Chain, q_all, qd_all, qdd_all, bodies):
    """Outward from the base: each body's force and moment (about its origin) in its frame.

    In frame i: angular velocity w, acceleration dw and origin acceleration
    acc (gravity entering as the base accelerating upwards), then force
    ``f = m acc + dw x h + w x (w x h)`` and moment ``J dw + w x (J w) + h x acc``.

    Returns
    -------
    forces, moments : list of casadi.SX
        Per body, in frame i.
    turns : list of ((cos theta, sin theta, cos alpha, sin alpha), r)
        Per body: the rotation into frame i and ``r = o_i - o_{i-1}`` in frame i.
    """
    z0 = ca.DM([0.0, 0.0, 1.0])  # joint i turns about z of frame i-1
    w = ca.SX.zeros(3)
    dw = ca.SX.zeros(3)
    acc = -ca.SX(ca.DM(chain.gravity))  # the base accelerates upwards: gravity enters as -g
    forces, moments, turns = [], [], []
    for i, m, h, J in bodies:
        a, d, alpha = chain.dh[i]
        turn = (
            ca.cos(q_all[i]),
            ca.sin(q_all[i]),
            clean_trig(math.cos(alpha)),
            clean_trig(math.sin(alpha)),
        )
        r = ca.DM([a, d * turn[3], d * turn[2]])  # o_i - o_{i-1} in frame i
        dw = _rot_into(*turn, dw + z0 * qdd_all[i] + ca.cross(w, z0 * qd_all[i]))
        w = _rot_into(*turn, w + z0 * qd_all[i])
        acc = _rot_into(*turn, acc) + ca.cross(dw, r) + ca.cross(w, ca.cross(w, r))
        forces.append(m * acc + ca.cross(dw, h) + ca.cross(w, ca.cross(w, h)))
        moments.append(J @ dw + ca.cross(w, J @ w) + ca.cross(h, acc))  # about o_i
        turns.append((turn, r))
    return forces, moments, turns


def _backward_recursion(bodies, forces, moments, turns, n: int) -> list:
    """Inward from the tip: the torque each joint transmits, tau_i = moment . z_{i-1}.

    The force and moment (about o_{i-1}) that joint i transmits, in frame i,
    are the body's own plus the outer joint's rotated back from frame i+1.

    Returns
    -------
    list
        Torque per link (None for links without a body: the frozen tail).
    """
    f = ca.SX.zeros(3)
    moment = ca.SX.zeros(3)
    tau_all = [None] * n
    outer = None
    for k in reversed(range(len(bodies))):
        i = bodies[k][0]
        turn, r = turns[k]
        f_out = _rot_out(*outer, f) if outer else ca.SX.zeros(3)
        n_out = _rot_out(*outer, moment) if outer else ca.SX.zeros(3)
        f = forces[k] + f_out
        moment = moments[k] + n_out + ca.cross(r, f)
        tau_all[i] = turn[3] * moment[1] + turn[2] * moment[2]  # moment . z_{i-1}
        outer = turn
    return tau_all


def rne(dh, active, frozen, gravity, q, qd, qdd, params, body=standard_body):
    """Recursive Newton-Euler inverse dynamics, tau = D(q) qdd + N(q, qd) of (3.1).

    The moving bodies come from the runtime parameters by
    :func:`lumped_bodies` (the frozen tail lumped onto the last active link)
    and the recursion is :func:`rne_bodies`: force
    ``f = m a_o + dw x h + w x (w x h)`` and moment about the frame origin
    ``n_o = J dw + w x (J w) + h x a_o`` per body.

    Parameters
    ----------
    dh : sequence of (a, d, alpha)
        Standard DH geometry of all links.
    active : tuple of int
        0-based indices of the driven joints.
    frozen : tuple of float
        Angles of the other joints [rad] (zero velocity and acceleration).
    gravity : sequence of float
        Gravitational acceleration in the base frame [m/s^2].
    q, qd, qdd : casadi.SX
        Active joint positions, velocities, accelerations.
    params : casadi.SX
        Runtime inertial parameters (10 per link, then Jm*G^2 per active joint).
    body : callable
        Maps a link's 10 parameters to (m, h, J about the origin):
        :func:`standard_body` (runtime layout, default) or
        :func:`barycentric_body` (``params`` is then the barycentric pi).

    Returns
    -------
    casadi.SX
        Joint torques of the active joints.
    """
    bodies = lumped_bodies(dh, active, frozen, params, body)
    armature = params[PARAMS_PER_LINK * len(dh) :]
    return rne_bodies(Chain(dh, active, frozen, gravity), q, qd, qdd, bodies, armature)


def lumped_vector(dh, active, frozen, params):
    """Runtime parameters -> the moving bodies' barycentric parameters, then the armature.

    Per moving body (:func:`lumped_bodies`: links up to the last active one,
    the frozen tail lumped onto it) the 10 entries of
    :func:`barycentric_body`'s layout ``(m, h, Jxx, Jyy, Jzz, Jxy, Jyz, Jxz)``,
    then ``Jm G^2`` per active joint.  It depends on the parameters only, so
    the closed loop computes it once per chunk and the recursion
    (:func:`rne_bodies`, via :func:`bodies_of`) no longer repeats it at every
    call.
    """
    out = []
    for _, m, h, J in lumped_bodies(dh, active, frozen, params):
        out += [m, h, J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[1, 2], J[0, 2]]
    return ca.vertcat(*out, params[PARAMS_PER_LINK * len(dh) :])


def potential_energy(dh, active, frozen, gravity, q, params):
    """Gravitational potential energy ``V(q) = -sum_i m_i g^T c_i(q)`` [J]."""
    n = len(dh)
    frames = link_frames(dh, full_joint_vector(q, active, frozen, n))
    g = ca.DM(gravity)
    energy = 0
    for i in range(n):
        m, h, _ = standard_body(params[PARAMS_PER_LINK * i :])
        R, o = frames[i + 1]
        energy = energy - ca.dot(g, m * o + R @ h)  # -m g^T c
    return energy


def hand_position(chain: Chain, hand_frame: int, tool_offset, q):
    """The hand's position in the base frame: frame ``hand_frame`` plus the tool offset."""
    frames = link_frames(chain.dh, full_joint_vector(q, chain.active, chain.frozen, len(chain.dh)))
    R, o = frames[hand_frame + 1]
    return o + R @ ca.DM(tool_offset)


@dataclass(frozen=True)
class DHDynamics:
    """The dynamics interface of a standard-DH chain (see :mod:`acm_design.model.dynamics`).

    Attributes
    ----------
    chain : Chain
        The DH geometry, driven joints, frozen angles and gravity.
    """

    chain: Chain

    @property
    def n_links(self) -> int:
        """Links of the runtime parameter vector."""
        return len(self.chain.dh)

    @property
    def n_bodies(self) -> int:
        """Moving bodies of :meth:`lumped` (links up to the last active one)."""
        return max(self.chain.active) + 1

    def torque(self, q, qd, qdd, params, body=standard_body):
        """tau of (3.1) from the runtime parameters (:func:`rne`)."""
        c = self.chain
        return rne(c.dh, c.active, c.frozen, c.gravity, q, qd, qdd, params, body)

    def torque_of_bodies(self, q, qd, qdd, bodies, armature):
        """tau of (3.1) from the moving bodies (:func:`rne_bodies`)."""
        return rne_bodies(self.chain, q, qd, qdd, bodies, armature)

    def lumped(self, params):
        """The moving bodies' barycentric parameters, then the armature (:func:`lumped_vector`)."""
        c = self.chain
        return lumped_vector(c.dh, c.active, c.frozen, params)

    def potential_energy(self, q, params):
        """Gravitational potential energy [J] (:func:`potential_energy`)."""
        c = self.chain
        return potential_energy(c.dh, c.active, c.frozen, c.gravity, q, params)

    def hand_position(self, hand_frame: int, tool_offset, q):
        """The hand point in the base frame [m] (:func:`hand_position`)."""
        return hand_position(self.chain, hand_frame, tool_offset, q)
