"""The closed loop as one fixed-step CasADi Function: plant + controller + delay.

The true plant of the environment (3.1), driven by the controller of
:mod:`acm_design.controllers` that uses the nominal model, integrated by the
classical fixed-step RK4 (:func:`acm_design.integrate.rk4_step`).  One step is
an SX Function; ``K`` steps are chained with ``mapaccum`` into the *chunk*
Function that is generated to C and compiled (:mod:`acm_design.codegen`).
Step size, delay, model parameters, gains, design parameters, the delay mode
and the initial state are runtime inputs; only the chunk length ``K`` is
structural.

State ``x = [q, qdot, x_f, theta_hat]`` (3n + 3 entries).

Computational time delay T (Section 4: 0.05 s, one sampling period) is a
delay-differential equation solved exactly on the integration grid (method of
steps, T = M h): every step returns its state and derivative, and the caller
(:mod:`acm_design.simulate`) keeps that history and feeds each step the grid
values at ``t - T`` and ``t + h - T``.  The delayed state at the RK4 stage time
``t + h/2 - T`` is the cubic Hermite interpolant of those two grid points
(fourth-order accurate, like RK4 itself).  Since a chunk of K steps needs the
history up to K steps back, M > K is required (a shorter delay uses a shorter
chunk).  Before t0 the history is the initial state at rest.  Delay modes (runtime input ``mode``):

* ``none`` (0): no delay.
* ``model`` (1): the model-based terms N_o, D_o of (3.7) are computed from the
  state T seconds old; the linear compensator (3.9)-(3.11) and the adaptive
  law (2.6)-(2.7) act on the current state.
* ``loop`` (2): the whole torque reaches the arm T late: tau(t) is the
  controller's output for the state and reference at t - T.
* ``sampled`` (3): sampled-data control with sampling period T: the
  controller is evaluated at t_k = k T from the state sampled then, its
  torque is held (zero-order hold) until t_k + T and its states x_f,
  theta_hat advance with the held derivatives (forward Euler over a period).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca

from acm_design.controllers import N_THETA, controller_functions
from acm_design.dynamics import build_functions
from acm_design.integrate import rk4_step

DELAY_MODES = {"none": 0, "model": 1, "loop": 2, "sampled": 3}
SIGNALS = (
    ("t", 1),
    ("q", 3),
    ("qdot", 3),
    ("e", 3),
    ("edot", 3),
    ("xf", 3),
    ("theta_hat", 3),
    ("tau", 3),
    ("u", 3),
    ("rho", 1),
    ("hand_error", 1),
)


@dataclass(frozen=True)
class LoopLayout:
    """Sizes of the closed-loop Function's inputs and outputs.

    Attributes
    ----------
    n : int
        Active joints.
    n_params : int
        Length of a model parameter vector.
    chunk : int
        Steps per call of the chunk Function.
    """

    n: int
    n_params: int
    chunk: int

    @property
    def nx(self) -> int:
        """Size of the closed-loop state."""
        return 3 * self.n + N_THETA

    @property
    def n_accum(self) -> int:
        """Accumulator: step counter and state."""
        return 1 + self.nx

    @property
    def n_delayed(self) -> int:
        """Per-step delayed input: states and derivatives at t - T and t + h - T,
        then the last sampling instant (``sampled`` mode)."""
        return 4 * self.nx + 1

    @property
    def n_gains(self) -> int:
        """kp, kv (n x n each), filter_pole, beta, gamma."""
        return 2 * self.n * self.n + 3

    @property
    def n_adaptive(self) -> int:
        """eps, leakage, L (3 x 3), P (3n x 3n)."""
        return 2 + N_THETA * N_THETA + 9 * self.n * self.n

    @property
    def n_signals(self) -> int:
        """Rows of the per-step output."""
        return sum(size for _, size in SIGNALS)


def _unpack_gains(g, n):
    kp = ca.reshape(g[0 : n * n], n, n)
    kv = ca.reshape(g[n * n : 2 * n * n], n, n)
    return kp, kv, g[2 * n * n], g[2 * n * n + 1], g[2 * n * n + 2]


def _unpack_adaptive(a, n):
    L = ca.reshape(a[2 : 2 + N_THETA * N_THETA], N_THETA, N_THETA)
    P = ca.reshape(a[2 + N_THETA * N_THETA :], 3 * n, 3 * n)
    return a[0], a[1], L, P


STEP_VARIANTS = ("plain", "loop", "sampled")


def step_function(geometry_key, n_params: int, trajectory_fn: ca.Function, variant: str):
    """One RK4 step of the closed loop (SX Function).

    Inputs: ``acc`` (step counter, state), ``delayed`` (state and derivative
    at ``t - T`` and at ``t + h - T``), ``t0``, ``h``, ``delay``, ``mode``,
    ``p_true``, ``p_nom``, ``gains``, ``adaptive``.  Outputs: ``acc_next``,
    ``signals`` (rows of :data:`SIGNALS`, at the start of the step) and
    ``history`` (state and derivative at the start of the step).  Variants:
    ``plain`` (modes ``none`` and ``model``: the model terms use the delayed
    state when ``mode`` is ``model``), ``loop`` (the torque is the controller's
    output at the delayed state) and ``sampled`` (the controller at the sampled
    state ``delayed[:nx]`` and instant ``delayed[-1]``, held over the step).
    Common subexpressions are eliminated.
    """
    if variant not in STEP_VARIANTS:
        raise ValueError(f"step variant {variant!r} unknown")
    dyn = build_functions(geometry_key, n_params)
    ctrl = controller_functions(geometry_key, n_params)["acm"]
    n = len(geometry_key[2])
    lay = LoopLayout(n, n_params, 1)
    nx = lay.nx
    acc = ca.SX.sym("acc", lay.n_accum)
    delayed_in = ca.SX.sym("delayed", lay.n_delayed)
    t0, h, delay, mode = ca.SX.sym("t0"), ca.SX.sym("h"), ca.SX.sym("delay"), ca.SX.sym("mode")
    p_true, p_nom = ca.SX.sym("p_true", n_params), ca.SX.sym("p_nom", n_params)
    gains, adaptive = ca.SX.sym("gains", lay.n_gains), ca.SX.sym("adaptive", lay.n_adaptive)
    kp, kv, filter_pole, beta, gamma = _unpack_gains(gains, n)
    eps, leakage, L, P = _unpack_adaptive(adaptive, n)

    k = acc[0]
    x = acc[1 : 1 + nx]
    x_del0, x_del1, f_del0, f_del1 = (delayed_in[i * nx : (i + 1) * nx] for i in range(4))
    t_sample = delayed_in[4 * nx]
    t = t0 + k * h

    def split(z):
        return z[0:n], z[n : 2 * n], z[2 * n : 3 * n], z[3 * n :]

    def controller(ts, z, z_model):
        q, qd, xf, th = split(z)
        qm, qdm, _, _ = split(z_model)
        qdes, qddes, qdddes = trajectory_fn(ts)
        return ctrl(
            ts,
            q,
            qd,
            xf,
            th,
            qm,
            qdm,
            qdes,
            qddes,
            qdddes,
            p_nom,
            kp,
            kv,
            filter_pole,
            beta,
            gamma,
            eps,
            leakage,
            L,
            P,
        )

    def rhs(ts, z, z_delayed):
        q, qd, _, _ = split(z)
        if variant == "loop":
            now = controller(ts, z, z)
            tau = controller(ts - delay, z_delayed, z_delayed)[0]  # torque T late
        elif variant == "sampled":
            now = controller(t_sample, x_del0, x_del0)  # evaluated at t_k, held (ZOH)
            tau = now[0]
        else:
            model_state = ca.if_else(mode == DELAY_MODES["model"], z_delayed, z)
            now = controller(ts, z, model_state)
            tau = now[0]
        qdd = dyn["forward_dynamics"](q, qd, tau, p_true)  # (3.1), true plant
        return ca.vertcat(qd, qdd, now[1], now[2]), tau, now

    # delayed states at t - T, t + h/2 - T (cubic Hermite midpoint), t + h - T
    x_delh = 0.5 * (x_del0 + x_del1) + h * (f_del0 - f_del1) / 8
    delayed = {0.0: x_del0, 0.5: x_delh, 1.0: x_del1}
    f_now, tau_now, now = rhs(t, x, x_del0)

    def stage(c, ts, z):
        return rhs(ts, z, delayed[c])[0]

    x_next = rk4_step(stage, t, x, h, k1=f_now)
    acc_next = ca.vertcat(k + 1, x_next)

    q, qd, xf, th = split(x)
    qdes = trajectory_fn(t)[0]
    hand_error = 1000 * ca.norm_2(dyn["hand_position"](qdes) - dyn["hand_position"](q))  # mm
    signals = ca.vertcat(t, q, qd, now[5], now[6], xf, th, tau_now, now[3], now[4], hand_error)
    outputs = ca.cse([acc_next, signals, ca.vertcat(x, f_now)])
    return ca.Function(
        f"closed_loop_step_{variant}",
        [acc, delayed_in, t0, h, delay, mode, p_true, p_nom, gains, adaptive],
        outputs,
        ["acc", "delayed", "t0", "h", "delay", "mode", "p_true", "p_nom", "gains", "adaptive"],
        ["acc_next", "signals", "history"],
    )


@lru_cache(maxsize=4)
def chunk_function(geometry_key, n_params: int, trajectory_key, chunk: int):
    """``chunk`` closed-loop steps as one Function (``mapaccum`` of the step).

    ``trajectory_key`` is ``(times, positions tuple)`` of the reference; the
    trajectory is built into the code.  Inputs as :func:`step_function`, with
    ``delayed`` one column per step; outputs ``acc_next`` (after ``chunk``
    steps), ``signals`` and ``history`` (one column per step).
    """
    from acm_design.trajectory import Trajectory

    times, positions, hold = trajectory_key
    traj = Trajectory(times=times, positions=positions, hold_until=hold).function()
    plain, looped, sampled = (step_function(geometry_key, n_params, traj, v) for v in STEP_VARIANTS)
    # evaluate only the branch of the delay mode (the loop branch costs twice as much)
    switch = ca.Function.conditional("closed_loop_switch", [plain, looped, sampled], plain)
    ins = [ca.MX.sym(plain.name_in(i), plain.sparsity_in(i)) for i in range(plain.n_in())]
    mode = ins[plain.index_in("mode")]
    branch = (mode == DELAY_MODES["loop"]) + 2 * (mode == DELAY_MODES["sampled"])
    step_out = switch(branch, *ins)
    step = ca.Function("closed_loop_step_any", ins, step_out, plain.name_in(), plain.name_out())
    acc_map = step.mapaccum("closed_loop_steps", chunk, [0], [0])
    ins[1] = ca.MX.sym("delayed", plain.sparsity_in(1).size1(), chunk)
    repeated = [ca.repmat(v, 1, chunk) for v in ins[2:]]
    acc_all, signals, history = acc_map(ins[0], ins[1], *repeated)
    return ca.Function(
        f"closed_loop_k{chunk}",
        ins,
        [acc_all[:, -1], signals, history],
        step.name_in(),
        ["acc_next", "signals", "history"],
    )
