"""The true arm's side of the sampled-data loop: RK4 steps under a held torque.

Functions of the true arm (3.1) that :mod:`acm_design.simulation.sampled` strings
between the controller's samples: :func:`arm_hold_function` (whole steps h under a
zero-order-held torque, compiled), :func:`arm_substep_function` (one RK4 step of any
length, for a sample taken between two grid points: the sample-time jitter of
:mod:`acm_design.simulation.realism`) and :func:`hold_torque` (the calls of one
period).  Signals are recorded at the start of every integration step h.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca

from acm_design.integrators import rk4_step
from acm_design.model.dynamics import build_functions
from acm_design.model.friction import friction_function
from acm_design.model.trajectory_files import reference_function
from acm_design.simulation.closed_loop import true_arm_acceleration

ARM_SIGNALS = ("t", "q", "qdot", "e", "edot", "hand_error")
ARM_CHUNK = 10  # arm steps per compiled call at most (a divisor of the sampling period)

PERIOD_INPUTS = ("T", "params", "p_nom", "t0", "h", "p_true", "friction")
"""The inputs of one sampling period besides ``z`` and ``t_k`` (the same every period)."""


@lru_cache(maxsize=16)
def arm_hold_function(geometry_key, n_params: int, trajectory_key, steps: int) -> ca.Function:
    """``steps`` RK4 steps of the true arm (3.1) under a held torque (``mapaccum``).

    Inputs: ``acc`` ([step counter, q, qdot]), ``t0``, ``h``, ``tau``,
    ``p_true``, ``friction`` (the true arm's joint friction,
    :func:`~acm_design.model.friction.friction_vector`); outputs ``acc_next``
    and ``signals`` (:data:`ARM_SIGNALS` rows, one column per step, at the
    start of each step).
    """
    traj = reference_function(trajectory_key)
    dyn = build_functions(geometry_key, n_params)
    lumped = dyn["lumped_parameters"]
    step_fn = _arm_hold_step(dyn, traj, len(geometry_key[2]))
    chain = step_fn.mapaccum("arm_hold_steps", steps, [0], [0])
    names = ("acc", "t0", "h", "tau", "p_true", "friction")
    ins = {name: ca.MX.sym(name, step_fn.sparsity_in(i)) for i, name in enumerate(names)}
    ins["p_true"] = ca.MX.sym("p_true", n_params)
    # the true arm's lumped parameters once per call, not at every RK4 stage
    per_step = {k: v for k, v in ins.items() if k not in ("acc", "p_true")}
    per_step["bodies_true"] = lumped(params=ins["p_true"])["bodies"]
    out = chain.call(
        {"acc": ins["acc"], **{k: ca.repmat(v, 1, steps) for k, v in per_step.items()}}
    )
    return ca.Function(
        f"arm_hold_k{steps}",
        list(ins.values()),
        [out["acc_next"][:, -1], out["signals"]],
        list(ins),
        ["acc_next", "signals"],
    )


def _arm_hold_step(dyn, traj: ca.Function, n: int) -> ca.Function:
    """One RK4 step of the true arm (3.1) under a held torque, and its signals (SX).

    Parameters
    ----------
    dyn : dict
        The arm's Functions (:func:`~acm_design.model.dynamics.build_functions`).
    traj : casadi.Function
        The reference ``trajectory(t) -> (q_d, qdot_d, qddot_d)``.
    n : int
        Joints.

    Returns
    -------
    casadi.Function
        ``arm_hold_step``: inputs ``acc`` ([step counter, q, qdot]), ``t0``,
        ``h``, ``tau``, ``bodies_true`` (the true arm's lumped parameters),
        ``friction``; outputs ``acc_next`` and ``signals`` (:func:`_arm_signals`,
        at the start of the step).
    """
    acc = ca.SX.sym("acc", 1 + 2 * n)
    t0, h, tau, bodies_true, friction = (
        ca.SX.sym("t0"),
        ca.SX.sym("h"),
        ca.SX.sym("tau", n),
        ca.SX.sym("bodies_true", dyn["lumped_parameters"].sparsity_out("bodies")),
        ca.SX.sym("friction", 3 * n + 1),
    )
    tau_friction = friction_function(n)
    k, x = acc[0], acc[1:]
    t = t0 + k * h

    def stage(_c, _ts, z):
        q, qd = z[:n], z[n:]
        qdd = true_arm_acceleration(dyn, tau_friction, q, qd, tau, friction, bodies_true)
        return ca.vertcat(qd, qdd)  # (3.1) with the true arm's friction

    x_next = rk4_step(stage, t, x, h)
    return ca.Function(
        "arm_hold_step",
        [acc, t0, h, tau, bodies_true, friction],
        [ca.vertcat(k + 1, x_next), _arm_signals(dyn["hand_position"], traj, t, x, n)],
        ["acc", "t0", "h", "tau", "bodies_true", "friction"],
        ["acc_next", "signals"],
    )


def _arm_signals(hand: ca.Function, traj: ca.Function, t, x, n: int):
    """The arm's :data:`ARM_SIGNALS` at time t and state x = [q, qdot], stacked.

    ``hand``: the arm's hand position Function; ``traj``: the reference's.
    """
    q, qd = x[:n], x[n:]
    ref = traj(t=t)
    return ca.vertcat(
        t,
        q,
        qd,
        ref["q_d"] - q,  # (3.10)
        ref["qdot_d"] - qd,
        1000 * ca.norm_2(hand(ref["q_d"]) - hand(q)),  # P_e [mm]
    )


@lru_cache(maxsize=16)
def arm_substep_function(geometry_key, n_params: int, trajectory_key) -> ca.Function:
    """One RK4 step of the true arm (3.1) of any length under a held torque.

    For a sample taken between two grid points (sample-time jitter): the step from the
    grid point to the sample under the torque held so far, then from the sample to the
    next grid point under the new torque.

    Inputs: ``x`` ([q, qdot]), ``t`` (the time of the signals), ``dt`` (the step's
    length, >= 0), ``tau``, ``p_true``, ``friction``; outputs ``x_next`` (after
    ``dt``) and ``signals`` (:data:`ARM_SIGNALS` at ``t`` and ``x``).
    """
    traj = reference_function(trajectory_key)
    dyn = build_functions(geometry_key, n_params)
    n = len(geometry_key[2])
    x, t, dt, tau = ca.SX.sym("x", 2 * n), ca.SX.sym("t"), ca.SX.sym("dt"), ca.SX.sym("tau", n)
    p_true, friction = ca.SX.sym("p_true", n_params), ca.SX.sym("friction", 3 * n + 1)
    bodies = dyn["lumped_parameters"](params=p_true)["bodies"]
    tau_friction = friction_function(n)

    def stage(_c, _ts, z):
        q, qd = z[:n], z[n:]
        qdd = true_arm_acceleration(dyn, tau_friction, q, qd, tau, friction, bodies)
        return ca.vertcat(qd, qdd)  # (3.1) with the true arm's friction

    return ca.Function(
        "arm_substep",
        [x, t, dt, tau, p_true, friction],
        [rk4_step(stage, t, x, dt), _arm_signals(dyn["hand_position"], traj, t, x, n)],
        ["x", "t", "dt", "tau", "p_true", "friction"],
        ["x_next", "signals"],
    )


def hold_torque(arm, acc, tau, fixed: dict, repeats: int):
    """The arm over one period under the held ``tau``: (accumulator after it, signal blocks)."""
    parts = []
    for _ in range(repeats):
        res = arm.call(
            {
                "acc": acc,
                "tau": tau,  # held over the period (zero-order hold)
                **{k: fixed[k] for k in ("t0", "h", "p_true", "friction")},
            }
        )
        parts.append(res["signals"])
        acc = res["acc_next"]
    return acc, parts
