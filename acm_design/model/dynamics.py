"""Symbolic rigid-body dynamics of a standard-DH revolute chain (CasADi SX).

Pure functions: geometry in, CasADi expressions or named ``ca.Function`` s out.
The inertial parameters are a *runtime input* (``params``, layout in
:mod:`acm_design.model.params`), so one Function serves the true, payload and
nominal variants and is compiled once.

The equations of motion (3.1), ``D(q) qdd + N(q, qd) = tau``, are derived by
the recursive Newton-Euler algorithm in link coordinates (:func:`rne_bodies`,
on the DH kinematics of :mod:`acm_design.model.kinematics`) on the moving
bodies' parameters (:func:`lumped_vector`: a function of the runtime
parameters only, so a closed loop computes it once).  Frozen joints
(Section 4: joints 4-6) enter with constant angle and zero velocity and
acceleration, which is exactly the rigid lumping of their links onto the last
active link; only the torques of the active joints are returned.  ``D`` is the
Jacobian of the RNE torque with respect to ``qdd`` (the torque is linear in
``qdd``) and ``N`` is the RNE torque at ``qdd = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca

from acm_design.model.kinematics import clean_trig, dh_transform, full_joint_vector, link_frames
from acm_design.model.params import PARAMS_PER_LINK

#: SX Functions merge their common subexpressions (CasADi's ``cse``): the same
#: numbers from fewer instructions (the trajectory's pieces share powers of t,
#: the ACM law its gain products)
SX_OPTIONS = {"cse": True}


def _skew_inertia_shift(m, h, o):
    """Inertia change when the reference point moves from o to the origin.

    For a body of mass m with first moment h about o (both in the same axes),
    J_origin = J_o + m (|o|^2 I - o o^T) + 2 (o . h) I - o h^T - h o^T.
    """
    eye = ca.SX.eye(3)
    return m * (ca.dot(o, o) * eye - o @ o.T) + 2 * ca.dot(o, h) * eye - o @ h.T - h @ o.T


def standard_body(p):
    """One link's 10 runtime parameters -> (m, h = m c, J about the frame origin).

    The runtime layout is (m, c, I about the centre of mass); the recursion uses
    the standard form, which is linear in the parameters and needs no division.
    """
    m, cx, cy, cz, ixx, iyy, izz, ixy, iyz, ixz = (p[k] for k in range(PARAMS_PER_LINK))
    c = ca.vertcat(cx, cy, cz)
    inertia_c = ca.vertcat(
        ca.horzcat(ixx, ixy, ixz),
        ca.horzcat(ixy, iyy, iyz),
        ca.horzcat(ixz, iyz, izz),
    )
    return m, m * c, inertia_c + m * (ca.dot(c, c) * ca.SX.eye(3) - c @ c.T)


def barycentric_body(p):
    """One link's 10 barycentric parameters -> (m, h, J about the frame origin).

    Layout ``(m, hx, hy, hz, Jxx, Jyy, Jzz, Jxy, Jyz, Jxz)`` with ``h = m c``
    and ``J`` the inertia about the link-frame origin: the parameters the
    dynamics are linear in (:func:`barycentric_vector`).
    """
    m, hx, hy, hz, jxx, jyy, jzz, jxy, jyz, jxz = (p[k] for k in range(PARAMS_PER_LINK))
    J = ca.vertcat(
        ca.horzcat(jxx, jxy, jxz),
        ca.horzcat(jxy, jyy, jyz),
        ca.horzcat(jxz, jyz, jzz),
    )
    return m, ca.vertcat(hx, hy, hz), J


def barycentric_vector(params, n_links: int):
    """Runtime parameters (m, c, I about the centre of mass) -> barycentric pi.

    Per link ``(m, m c, J_o)`` with ``J_o = I_c + m (|c|^2 I - c c^T)`` about the
    frame origin (:func:`barycentric_body`'s layout), then the armature
    entries unchanged.  The RNE torque is linear in pi, so the regressor of
    Slotine and Li is ``Y = d tau / d pi`` (:func:`regressor_functions`).
    """
    out = []
    for i in range(n_links):
        m, h, J = standard_body(params[PARAMS_PER_LINK * i :])
        out += [m, h, J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[1, 2], J[0, 2]]
    return ca.vertcat(*out, params[PARAMS_PER_LINK * n_links :])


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
        carrier[3] = carrier[3] + R @ J @ R.T + _skew_inertia_shift(m, h_in, o)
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


def bodies_of(vector, n_bodies: int):
    """:func:`lumped_vector`'s layout -> (bodies for :func:`rne_bodies`, armature)."""
    bodies = [(i, *barycentric_body(vector[PARAMS_PER_LINK * i :])) for i in range(n_bodies)]
    return bodies, vector[PARAMS_PER_LINK * n_bodies :]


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


def equations_of_motion(tau_rne, qdd, tau):
    """D, N of (3.1) from an RNE torque ``tau_rne(q, qdot, qdd)``, and qdd for a torque ``tau``.

    The torque is linear in qdd: ``D = d tau / d qdd`` (symmetrised: equal
    entries up to round-off) and ``N`` the torque at qdd = 0 (Coriolis,
    centrifugal and gravity); (3.1) solved for qdd is ``D^-1 (tau - N)``.
    """
    D = ca.jacobian(tau_rne, qdd)  # (3.1): D = d tau / d qdd
    D = 0.5 * (D + D.T)
    N = ca.substitute(tau_rne, qdd, ca.SX.zeros(qdd.shape[0]))  # (3.1): N(q, qdot)
    return D, N, ca.solve(D, tau - N)  # (3.1) solved for qdd


@dataclass(frozen=True)
class _Symbols:
    """The inputs of the Functions of :func:`build_functions`.

    Attributes
    ----------
    q, qd, qdd, tau : casadi.SX
        Joint positions, velocities, accelerations and torques (n each).
    p : casadi.SX
        The runtime parameter vector.
    lumped : casadi.SX
        :func:`lumped_vector`'s layout (the moving bodies, then the armature).
    """

    q: ca.SX
    qd: ca.SX
    qdd: ca.SX
    tau: ca.SX
    p: ca.SX
    lumped: ca.SX


def _function_symbols(active, n_params: int) -> _Symbols:
    """The symbols of :class:`_Symbols` for ``len(active)`` driven joints."""
    n = len(active)
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qdot", n)
    qdd = ca.SX.sym("qddot", n)
    tau = ca.SX.sym("tau", n)
    p = ca.SX.sym("params", n_params)
    n_bodies = max(active) + 1
    lumped = ca.SX.sym("bodies", PARAMS_PER_LINK * n_bodies + n)
    return _Symbols(q=q, qd=qd, qdd=qdd, tau=tau, p=p, lumped=lumped)


@lru_cache(maxsize=16)
def build_functions(geometry_key, n_params: int) -> dict[str, ca.Function]:
    """Named CasADi Functions of one arm geometry (cached per geometry).

    Parameters
    ----------
    geometry_key : tuple
        ``ArmData.geometry_key()``: DH table, gravity, active joints, frozen
        angles, hand frame and tool offset.
    n_params : int
        Length of the runtime parameter vector.

    Returns
    -------
    dict of str to casadi.Function
        ``inverse_dynamics(q, qdot, qddot, params) -> tau``,
        ``inertia(q, params) -> D``, ``bias(q, qdot, params) -> N``,
        ``gravity(q, params) -> G``, ``forward_dynamics(q, qdot, tau, params) ->
        qddot``, ``potential_energy(q, params) -> V``,
        ``kinetic_energy(q, qdot, params) -> T`` and ``hand_position(q) -> p``;
        and for callers that evaluate the dynamics of one parameter vector
        many times (the closed loop), ``lumped_parameters(params) -> bodies``
        (:func:`lumped_vector`) with ``inverse_dynamics_lumped(q, qdot,
        qddot, bodies) -> tau`` and ``forward_dynamics_lumped(q, qdot, tau,
        bodies) -> qddot``, the same numbers without the per-call work on the
        parameters.
    """
    dh, gravity, active, frozen, hand_frame, tool_offset = geometry_key
    chain = Chain(dh, active, frozen, gravity)
    s = _function_symbols(active, n_params)
    q, qd, qdd, tau, p = s.q, s.qd, s.qdd, s.tau, s.p

    bodies, armature = bodies_of(s.lumped, max(active) + 1)
    tau_b = rne_bodies(chain, q, qd, qdd, bodies, armature)
    _, _, accel_b = equations_of_motion(tau_b, qdd, tau)
    tau_rne = rne(dh, active, frozen, gravity, q, qd, qdd, p)
    D, N, accel = equations_of_motion(tau_rne, qdd, tau)
    G = ca.substitute(N, qd, ca.SX.zeros(len(active)))  # (3.1): N at qdot = 0
    V = potential_energy(dh, active, frozen, gravity, q, p)
    T = 0.5 * ca.dot(qd, D @ qd)
    hand = hand_position(chain, hand_frame, tool_offset, q)

    functions = _dynamics_functions(s, tau_rne, D, N, G, accel)
    functions |= _lumped_functions(chain, s, tau_b, accel_b)
    functions |= _energy_functions(s, V, T, hand)
    return {name: _with_cse(f) for name, f in functions.items()}


def hand_position(chain: Chain, hand_frame: int, tool_offset, q):
    """The hand's position in the base frame: frame ``hand_frame`` plus the tool offset."""
    frames = link_frames(chain.dh, full_joint_vector(q, chain.active, chain.frozen, len(chain.dh)))
    R, o = frames[hand_frame + 1]
    return o + R @ ca.DM(tool_offset)


def _dynamics_functions(s: _Symbols, tau_rne, D, N, G, accel) -> dict[str, ca.Function]:
    """The Functions of (3.1) on the runtime parameters: tau, D, N, G and qddot."""
    q, qd, qdd, tau, p = s.q, s.qd, s.qdd, s.tau, s.p
    return {
        "inverse_dynamics": ca.Function(
            "inverse_dynamics",
            [q, qd, qdd, p],
            [tau_rne],
            ["q", "qdot", "qddot", "params"],
            ["tau"],
        ),
        "inertia": ca.Function("inertia", [q, p], [D], ["q", "params"], ["D"]),
        "bias": ca.Function("bias", [q, qd, p], [N], ["q", "qdot", "params"], ["N"]),
        "gravity": ca.Function("gravity", [q, p], [G], ["q", "params"], ["G"]),
        "forward_dynamics": ca.Function(
            "forward_dynamics",
            [q, qd, tau, p],
            [accel],
            ["q", "qdot", "tau", "params"],
            ["qddot"],
        ),
    }


def _lumped_functions(chain: Chain, s: _Symbols, tau_b, accel_b) -> dict[str, ca.Function]:
    """``lumped_parameters`` (:func:`lumped_vector`) and the dynamics (3.1) of the bodies."""
    q, qd, qdd, tau, lumped = s.q, s.qd, s.qdd, s.tau, s.lumped
    return {
        "lumped_parameters": ca.Function(
            "lumped_parameters",
            [s.p],
            [lumped_vector(chain.dh, chain.active, chain.frozen, s.p)],
            ["params"],
            ["bodies"],
        ),
        "inverse_dynamics_lumped": ca.Function(
            "inverse_dynamics_lumped",
            [q, qd, qdd, lumped],
            [tau_b],
            ["q", "qdot", "qddot", "bodies"],
            ["tau"],
        ),
        "forward_dynamics_lumped": ca.Function(
            "forward_dynamics_lumped",
            [q, qd, tau, lumped],
            [accel_b],
            ["q", "qdot", "tau", "bodies"],
            ["qddot"],
        ),
    }


def _energy_functions(s: _Symbols, V, T, hand) -> dict[str, ca.Function]:
    """``potential_energy``, ``kinetic_energy`` and ``hand_position``."""
    q, qd, p = s.q, s.qd, s.p
    return {
        "potential_energy": ca.Function("potential_energy", [q, p], [V], ["q", "params"], ["V"]),
        "kinetic_energy": ca.Function(
            "kinetic_energy", [q, qd, p], [T], ["q", "qdot", "params"], ["T"]
        ),
        "hand_position": ca.Function("hand_position", [q], [hand], ["q"], ["p"]),
    }


def _with_cse(f: ca.Function) -> ca.Function:
    """``f`` rebuilt with :data:`SX_OPTIONS` (same names, inputs and outputs)."""
    ins = f.sx_in()
    return ca.Function(f.name(), ins, f.call(ins), f.name_in(), f.name_out(), SX_OPTIONS)


@lru_cache(maxsize=16)
def regressor_functions(geometry_key, n_params: int) -> dict[str, ca.Function]:
    """The linear parametrisation of the dynamics (Slotine and Li, IJRR 1987).

    With D, C (Christoffel symbols of D) and G written in the barycentric
    parameters pi (:func:`barycentric_vector`),
    ``D(q) qdd_r + C(q, qdot) qdot_r + G(q) = Y(q, qdot, qdot_r, qdd_r) pi``,
    and ``Y = d(...)/d pi`` is taken symbolically (never written by hand);
    with ``qdot_r = qdot``, ``qdd_r = qddot`` it is the RNE torque of (3.1).

    Returns
    -------
    dict of str to casadi.Function
        ``regressor(q, qdot, qdot_r, qddot_r) -> Y`` (n x n_params) and
        ``barycentric(params) -> pi`` (n_params).
    """
    dh, gravity, active, frozen, _, _ = geometry_key
    n = len(active)
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qdot", n)
    qd_r, qdd_r = ca.SX.sym("qdot_r", n), ca.SX.sym("qddot_r", n)
    pi = ca.SX.sym("pi", n_params)
    p = ca.SX.sym("params", n_params)
    zero = ca.SX.zeros(n)
    qdd = ca.SX.sym("qddot", n)
    D = ca.jacobian(rne(dh, active, frozen, gravity, q, zero, qdd, pi, barycentric_body), qdd)
    D = 0.5 * (D + D.T)  # (3.1): D = d tau / d qdd
    G = rne(dh, active, frozen, gravity, q, zero, zero, pi, barycentric_body)
    # C(q, qdot) qdot_r from the Christoffel symbols of D:
    # C_ij = sum_k 1/2 (dD_ij/dq_k + dD_ik/dq_j - dD_jk/dq_i) qdot_k
    dD = [ca.jacobian(D[:, j], q) for j in range(n)]  # dD[j][i, k] = dD_ij / dq_k
    C = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(n):
            C[i, j] = 0.5 * sum((dD[j][i, k] + dD[k][i, j] - dD[k][j, i]) * qd[k] for k in range(n))
    tau_r = D @ qdd_r + C @ qd_r + G
    Y = ca.jacobian(tau_r, pi)
    n_links = len(dh)
    functions = {
        "regressor": ca.Function(
            "regressor", [q, qd, qd_r, qdd_r], [Y], ["q", "qdot", "qdot_r", "qddot_r"], ["Y"]
        ),
        "barycentric": ca.Function(
            "barycentric", [p], [barycentric_vector(p, n_links)], ["params"], ["pi"]
        ),
    }
    return {name: _with_cse(f) for name, f in functions.items()}
