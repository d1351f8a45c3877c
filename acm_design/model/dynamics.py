"""Symbolic rigid-body dynamics of an arm: the named CasADi Functions of (3.1).

Pure functions: geometry in, CasADi expressions or named ``ca.Function`` s out.
The inertial parameters are a *runtime input* (``params``, layout in
:mod:`acm_design.model.params`), so one Function serves the true, payload and
nominal variants and is compiled once.

The equations of motion (3.1), ``D(q) qdd + N(q, qd) = tau``, come from a
recursive Newton-Euler torque of the arm's chain: ``D`` is the Jacobian of the
torque with respect to ``qdd`` (the torque is linear in ``qdd``) and ``N`` is
the torque at ``qdd = 0``.  Two kinds of chain give that torque, each through
the same small interface (:func:`chain_dynamics`):

* a standard-DH revolute chain with frozen joints, the model files'
  ``[[link]]`` tables (:class:`acm_design.model.dh_chain.DHDynamics`);
* a chain of joints given by their origin and axis, the URDF convention
  (:class:`acm_design.model.joint_chain.JointChainDynamics`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca

from acm_design.model.dh_chain import Chain, DHDynamics
from acm_design.model.joint_chain import JointChain, JointChainDynamics
from acm_design.model.params import PARAMS_PER_LINK
from acm_design.model.rigid_body import barycentric_body, barycentric_vector, bodies_of

#: SX Functions merge their common subexpressions (CasADi's ``cse``): the same
#: numbers from fewer instructions (the trajectory's pieces share powers of t,
#: the ACM law its gain products)
SX_OPTIONS = {"cse": True}


def chain_dynamics(geometry_key) -> DHDynamics | JointChainDynamics:
    """The recursion of an arm's geometry: DH (a table of ``(a, d, alpha)``) or URDF joints.

    Parameters
    ----------
    geometry_key : tuple
        ``ArmData.geometry_key()``: the chain (a DH table or a
        :class:`~acm_design.model.joint_chain.JointChain`), gravity, active
        joints, frozen angles, hand frame and tool offset.
    """
    geometry, gravity, active, frozen, _, _ = geometry_key
    if isinstance(geometry, JointChain):
        return JointChainDynamics(geometry, gravity)
    return DHDynamics(Chain(geometry, active, frozen, gravity))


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
        the chain's ``lumped`` layout (the moving bodies, then the armature).
    """

    q: ca.SX
    qd: ca.SX
    qdd: ca.SX
    tau: ca.SX
    p: ca.SX
    lumped: ca.SX


def _function_symbols(n: int, n_bodies: int, n_params: int) -> _Symbols:
    """The symbols of :class:`_Symbols` for ``n`` driven joints and ``n_bodies`` moving bodies."""
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qdot", n)
    qdd = ca.SX.sym("qddot", n)
    tau = ca.SX.sym("tau", n)
    p = ca.SX.sym("params", n_params)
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
        (the chain's ``lumped``) with ``inverse_dynamics_lumped(q, qdot,
        qddot, bodies) -> tau`` and ``forward_dynamics_lumped(q, qdot, tau,
        bodies) -> qddot``, the same numbers without the per-call work on the
        parameters.
    """
    _, _, active, _, hand_frame, tool_offset = geometry_key
    chain = chain_dynamics(geometry_key)
    s = _function_symbols(len(active), chain.n_bodies, n_params)
    q, qd, qdd, tau, p = s.q, s.qd, s.qdd, s.tau, s.p

    bodies, armature = bodies_of(s.lumped, chain.n_bodies)
    tau_b = chain.torque_of_bodies(q, qd, qdd, bodies, armature)
    _, _, accel_b = equations_of_motion(tau_b, qdd, tau)
    tau_rne = chain.torque(q, qd, qdd, p)
    D, N, accel = equations_of_motion(tau_rne, qdd, tau)
    G = ca.substitute(N, qd, ca.SX.zeros(len(active)))  # (3.1): N at qdot = 0
    V = chain.potential_energy(q, p)
    T = 0.5 * ca.dot(qd, D @ qd)
    hand = chain.hand_position(hand_frame, tool_offset, q)

    functions = _dynamics_functions(s, tau_rne, D, N, G, accel)
    functions |= _lumped_functions(chain, s, tau_b, accel_b)
    functions |= _energy_functions(s, V, T, hand)
    return {name: _with_cse(f) for name, f in functions.items()}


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


def _lumped_functions(chain, s: _Symbols, tau_b, accel_b) -> dict[str, ca.Function]:
    """``lumped_parameters`` (the chain's ``lumped``) and the dynamics (3.1) of the bodies."""
    q, qd, qdd, tau, lumped = s.q, s.qd, s.qdd, s.tau, s.lumped
    return {
        "lumped_parameters": ca.Function(
            "lumped_parameters",
            [s.p],
            [chain.lumped(s.p)],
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
    chain = chain_dynamics(geometry_key)
    n = len(geometry_key[2])
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qdot", n)
    qd_r, qdd_r = ca.SX.sym("qdot_r", n), ca.SX.sym("qddot_r", n)
    pi = ca.SX.sym("pi", n_params)
    p = ca.SX.sym("params", n_params)
    zero = ca.SX.zeros(n)
    qdd = ca.SX.sym("qddot", n)
    D = ca.jacobian(chain.torque(q, zero, qdd, pi, barycentric_body), qdd)
    D = 0.5 * (D + D.T)  # (3.1): D = d tau / d qdd
    G = chain.torque(q, zero, zero, pi, barycentric_body)
    # C(q, qdot) qdot_r from the Christoffel symbols of D:
    # C_ij = sum_k 1/2 (dD_ij/dq_k + dD_ik/dq_j - dD_jk/dq_i) qdot_k
    dD = [ca.jacobian(D[:, j], q) for j in range(n)]  # dD[j][i, k] = dD_ij / dq_k
    C = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(n):
            C[i, j] = 0.5 * sum((dD[j][i, k] + dD[k][i, j] - dD[k][j, i]) * qd[k] for k in range(n))
    tau_r = D @ qdd_r + C @ qd_r + G
    Y = ca.jacobian(tau_r, pi)
    n_links = chain.n_links
    functions = {
        "regressor": ca.Function(
            "regressor", [q, qd, qd_r, qdd_r], [Y], ["q", "qdot", "qdot_r", "qddot_r"], ["Y"]
        ),
        "barycentric": ca.Function(
            "barycentric", [p], [barycentric_vector(p, n_links)], ["params"], ["pi"]
        ),
    }
    return {name: _with_cse(f) for name, f in functions.items()}
