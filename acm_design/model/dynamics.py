"""Symbolic rigid-body dynamics of a standard-DH revolute chain (CasADi SX).

Pure functions: geometry in, CasADi expressions or named ``ca.Function`` s out.
The inertial parameters are a *runtime input* (``params``, layout in
:mod:`acm_design.model.params`), so one Function serves the true, payload and
nominal variants and is compiled once.

The equations of motion (3.1), ``D(q) qdd + N(q, qd) = tau``, are derived by
the recursive Newton-Euler algorithm in link coordinates (:func:`rne_bodies`),
on the moving bodies' parameters (:func:`lumped_vector`: a function of the
runtime parameters only, so a closed loop computes it once).  Frozen joints
(Section 4: joints 4-6) enter with constant angle and zero velocity and
acceleration, which is exactly the rigid lumping of their links onto the last
active link; only the torques of the active joints are returned.  ``D`` is the
Jacobian of the RNE torque with respect to ``qdd`` (the torque is linear in
``qdd``) and ``N`` is the RNE torque at ``qdd = 0``.
"""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca

from acm_design.model.params import PARAMS_PER_LINK

#: SX Functions merge their common subexpressions (CasADi's ``cse``): the same
#: numbers from fewer instructions (the trajectory's pieces share powers of t,
#: the ACM law its gain products)
SX_OPTIONS = {"cse": True}


def _clean(value: float) -> float:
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
    cal, sal = _clean(math.cos(alpha)), _clean(math.sin(alpha))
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


def rne_bodies(dh, active, frozen, gravity, q, qd, qdd, bodies, armature):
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
    dh, active, frozen, gravity, q, qd, qdd
        As :func:`rne`.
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
    n = len(dh)
    q_all = full_joint_vector(q, active, frozen, n)
    qd_all = full_joint_vector(qd, active, [0.0] * len(frozen), n)
    qdd_all = full_joint_vector(qdd, active, [0.0] * len(frozen), n)
    z0 = ca.DM([0.0, 0.0, 1.0])  # joint i turns about z of frame i-1

    # Forward recursion, frame i: angular velocity w, acceleration dw, origin acceleration acc.
    w = ca.SX.zeros(3)
    dw = ca.SX.zeros(3)
    acc = -ca.SX(ca.DM(gravity))  # the base accelerates upwards: gravity enters as -g
    forces, moments, turns = [], [], []
    for i, m, h, J in bodies:
        a, d, alpha = dh[i]
        turn = (
            ca.cos(q_all[i]),
            ca.sin(q_all[i]),
            _clean(math.cos(alpha)),
            _clean(math.sin(alpha)),
        )
        r = ca.DM([a, d * turn[3], d * turn[2]])  # o_i - o_{i-1} in frame i
        dw = _rot_into(*turn, dw + z0 * qdd_all[i] + ca.cross(w, z0 * qd_all[i]))
        w = _rot_into(*turn, w + z0 * qd_all[i])
        acc = _rot_into(*turn, acc) + ca.cross(dw, r) + ca.cross(w, ca.cross(w, r))
        forces.append(m * acc + ca.cross(dw, h) + ca.cross(w, ca.cross(w, h)))
        moments.append(J @ dw + ca.cross(w, J @ w) + ca.cross(h, acc))  # about o_i
        turns.append((turn, r))

    # Backward recursion: force and moment (about o_{i-1}) joint i transmits, in frame i.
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

    return ca.vertcat(*[tau_all[j] + armature[k] * qdd[k] for k, j in enumerate(active)])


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
    return rne_bodies(dh, active, frozen, gravity, q, qd, qdd, bodies, armature)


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
    n = len(active)
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qdot", n)
    qdd = ca.SX.sym("qddot", n)
    tau = ca.SX.sym("tau", n)
    p = ca.SX.sym("params", n_params)

    n_bodies = max(active) + 1
    lumped = ca.SX.sym("bodies", PARAMS_PER_LINK * n_bodies + n)
    bodies, armature = bodies_of(lumped, n_bodies)
    tau_b = rne_bodies(dh, active, frozen, gravity, q, qd, qdd, bodies, armature)
    _, _, accel_b = equations_of_motion(tau_b, qdd, tau)
    tau_rne = rne(dh, active, frozen, gravity, q, qd, qdd, p)
    D, N, accel = equations_of_motion(tau_rne, qdd, tau)
    G = ca.substitute(N, qd, ca.SX.zeros(n))
    V = potential_energy(dh, active, frozen, gravity, q, p)
    T = 0.5 * ca.dot(qd, D @ qd)

    frames = link_frames(dh, full_joint_vector(q, active, frozen, len(dh)))
    R, o = frames[hand_frame + 1]
    hand = o + R @ ca.DM(tool_offset)

    functions = {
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
        "lumped_parameters": ca.Function(
            "lumped_parameters",
            [p],
            [lumped_vector(dh, active, frozen, p)],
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
        "potential_energy": ca.Function("potential_energy", [q, p], [V], ["q", "params"], ["V"]),
        "kinetic_energy": ca.Function(
            "kinetic_energy", [q, qd, p], [T], ["q", "qdot", "params"], ["T"]
        ),
        "hand_position": ca.Function("hand_position", [q], [hand], ["q"], ["p"]),
    }
    return {name: _with_cse(f) for name, f in functions.items()}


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
