"""Symbolic rigid-body dynamics of a standard-DH revolute chain (CasADi SX).

Pure functions: geometry in, CasADi expressions or named ``ca.Function`` s out.
The inertial parameters are a *runtime input* (``params``, layout in
:mod:`acm_design.params`), so one Function serves the true, payload and
nominal variants and is compiled once.

The equations of motion (3.1), ``D(q) qdd + N(q, qd) = tau``, are derived by
the recursive Newton-Euler algorithm in base-frame coordinates.  Frozen joints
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

from acm_design.params import PARAMS_PER_LINK


def dh_transform(a: float, d: float, alpha: float, theta) -> ca.SX:
    """Standard DH link transform ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` (4x4)."""
    ct, st = ca.cos(theta), ca.sin(theta)
    cal, sal = math.cos(alpha), math.sin(alpha)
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


def _link_inertia(p):
    """Split one link's 10 parameters into mass, com and inertia tensor."""
    m, cx, cy, cz, ixx, iyy, izz, ixy, iyz, ixz = (p[k] for k in range(PARAMS_PER_LINK))
    inertia = ca.vertcat(
        ca.horzcat(ixx, ixy, ixz),
        ca.horzcat(ixy, iyy, iyz),
        ca.horzcat(ixz, iyz, izz),
    )
    return m, ca.vertcat(cx, cy, cz), inertia


def rne(dh, active, frozen, gravity, q, qd, qdd, params):
    """Recursive Newton-Euler inverse dynamics, tau = D(q) qdd + N(q, qd) of (3.1).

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

    Returns
    -------
    casadi.SX
        Joint torques of the active joints.
    """
    n = len(dh)
    q_all = full_joint_vector(q, active, frozen, n)
    qd_all = full_joint_vector(qd, active, [0.0] * len(frozen), n)
    qdd_all = full_joint_vector(qdd, active, [0.0] * len(frozen), n)
    frames = link_frames(dh, q_all)

    # Forward recursion: angular velocity/acceleration, linear acceleration.
    w = ca.SX.zeros(3)
    dw = ca.SX.zeros(3)
    acc = -ca.DM(gravity)  # base accelerates upwards: gravity enters as -g
    forces, moments, coms = [], [], []
    for i in range(n):
        z_prev = frames[i][0][:, 2]
        o_prev, (R, o) = frames[i][1], frames[i + 1]
        dw = dw + z_prev * qdd_all[i] + ca.cross(w, z_prev * qd_all[i])
        w = w + z_prev * qd_all[i]
        r = o - o_prev
        acc = acc + ca.cross(dw, r) + ca.cross(w, ca.cross(w, r))
        m, c_local, inertia_local = _link_inertia(params[PARAMS_PER_LINK * i :])
        rc = R @ c_local
        acc_c = acc + ca.cross(dw, rc) + ca.cross(w, ca.cross(w, rc))
        inertia = R @ inertia_local @ R.T
        forces.append(m * acc_c)
        moments.append(inertia @ dw + ca.cross(w, inertia @ w))
        coms.append(o + rc)

    # Backward recursion: force and moment (about o_{i-1}) transmitted by joint i.
    f_next = ca.SX.zeros(3)
    n_next = ca.SX.zeros(3)
    tau_all = [None] * n
    for i in reversed(range(n)):
        o_prev, o = frames[i][1], frames[i + 1][1]
        n_i = (
            moments[i]
            + n_next
            + ca.cross(coms[i] - o_prev, forces[i])
            + ca.cross(o - o_prev, f_next)
        )
        f_next = forces[i] + f_next
        n_next = n_i
        tau_all[i] = ca.dot(n_i, frames[i][0][:, 2])

    arm0 = PARAMS_PER_LINK * n
    return ca.vertcat(*[tau_all[j] + params[arm0 + k] * qdd[k] for k, j in enumerate(active)])


def potential_energy(dh, active, frozen, gravity, q, params):
    """Gravitational potential energy ``V(q) = -sum_i m_i g^T c_i(q)`` [J]."""
    n = len(dh)
    frames = link_frames(dh, full_joint_vector(q, active, frozen, n))
    g = ca.DM(gravity)
    energy = 0
    for i in range(n):
        m, c_local, _ = _link_inertia(params[PARAMS_PER_LINK * i :])
        R, o = frames[i + 1]
        energy = energy - m * ca.dot(g, o + R @ c_local)
    return energy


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
        ``kinetic_energy(q, qdot, params) -> T`` and ``hand_position(q) -> p``.
    """
    dh, gravity, active, frozen, hand_frame, tool_offset = geometry_key
    n = len(active)
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qdot", n)
    qdd = ca.SX.sym("qddot", n)
    tau = ca.SX.sym("tau", n)
    p = ca.SX.sym("params", n_params)

    tau_rne = rne(dh, active, frozen, gravity, q, qd, qdd, p)
    D = ca.jacobian(tau_rne, qdd)  # (3.1): tau is linear in qdd, D = d tau / d qdd
    D = 0.5 * (D + D.T)  # exact symmetry (equal entries up to round-off)
    N = ca.substitute(tau_rne, qdd, ca.SX.zeros(n))  # (3.1): Coriolis + centrifugal + gravity
    G = ca.substitute(N, qd, ca.SX.zeros(n))
    accel = ca.solve(D, tau - N)  # (3.1) solved for qdd
    V = potential_energy(dh, active, frozen, gravity, q, p)
    T = 0.5 * ca.dot(qd, D @ qd)

    frames = link_frames(dh, full_joint_vector(q, active, frozen, len(dh)))
    R, o = frames[hand_frame + 1]
    hand = o + R @ ca.DM(tool_offset)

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
        "potential_energy": ca.Function("potential_energy", [q, p], [V], ["q", "params"], ["V"]),
        "kinetic_energy": ca.Function(
            "kinetic_energy", [q, qd, p], [T], ["q", "qdot", "params"], ["T"]
        ),
        "hand_position": ca.Function("hand_position", [q], [hand], ["q"], ["p"]),
    }
