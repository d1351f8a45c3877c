"""Sampled-data simulation: the controller run as a real-time target (and the exported C) runs it.

Every sampling period T = 1/rate (a whole number M of integration steps h):
the controller's discrete step (:func:`acm_design.controllers.discrete.discrete_step`,
the same Function the C export generates) is evaluated at ``t_k`` from the
sampled arm state; its torque is held (zero-order hold) while the true arm
(3.1) is integrated by RK4 over the M steps; its states jump to
``state_next`` at ``t_k + T`` (forward Euler or RK4 over the period).  The
``sampled`` delay mode of Section 4's delay environments is this with
T = the delay (0.05 s) and forward Euler.

Recorded signals, at the start of every integration step: ``t``, ``q``,
``qdot``, ``e``, ``edot``, ``hand_error`` of the arm; ``tau``, the
controller's states and diagnostics as held since the last sample.
"""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np

from acm_design.controllers.base import Field, Layout
from acm_design.controllers.discrete import discrete_step
from acm_design.controllers.hardware import hardware_step, io_size
from acm_design.errors import InputError
from acm_design.integrators import rk4_step
from acm_design.limits import check_number
from acm_design.model.dynamics import build_functions
from acm_design.model.friction import friction_function
from acm_design.model.trajectory_files import reference_function
from acm_design.simulation.closed_loop import LoopLayout, true_arm_acceleration
from acm_design.simulation.codegen import STORE, toolchain_key
from acm_design.simulation.metrics import SimResult, find_divergence, metrics
from acm_design.simulation.realism import Realism

ARM_SIGNALS = ("t", "q", "qdot", "e", "edot", "hand_error")
ARM_CHUNK = 10  # arm steps per compiled call at most (a divisor of the sampling period)
CALL_STEPS = 100  # integration steps per call of the periods Function (whole periods, >= 1)


def refuse_delayed(name: str, delay_s: float, without: list[str]) -> None:
    """Refuse a sampled-data run of an experiment with a computational delay (one line).

    The sampled-data loop has no delay of its own to add: the delay would be
    dropped silently.  ``without`` names the environments without a delay.
    """
    raise InputError(
        f"{name}: its environment has a computational delay (T = {delay_s:g} s) that a "
        f"sampled-data run does not model; run one without it ({', '.join(without)}), or the "
        "delay as the sampling period (simulate --delay-mode sampled, no --sample-rate)"
    )


def sample_steps(rate_hz: float, step: float, label: str = "--sample-rate") -> int:
    """M = (1 / rate) / h, checked to be a whole number >= 1 (one-line error naming both)."""
    rate = check_number(rate_hz, "sample_rate", label)
    m = 1.0 / (rate * step)
    if abs(m - round(m)) > 1e-9 * max(1.0, m) or round(m) < 1:
        raise InputError(
            f"{label} = {rate_hz!r} Hz: its period {1e3 / rate:.6g} ms is not a whole multiple "
            f"of the step h = {step * 1e3:g} ms (rates that fit: 1/(k h), e.g. "
            f"{', '.join(f'{1 / (k * step):g}' for k in (1, 2, 4, 10, 20, 100))} Hz)"
        )
    return int(round(m))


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


PERIOD_INPUTS = ("T", "params", "p_nom", "t0", "h", "p_true", "friction")
"""The inputs of one sampling period besides ``z`` and ``t_k`` (the same every period)."""


def periods_function(
    disc, arm, controller, repeats: int, periods: int, realism: Realism | None = None
) -> ca.Function:
    """``periods`` sampling periods in one call: the discrete step, then ``repeats``
    calls of the held-torque arm Function per period (``mapaccum``, on CasADi's VM).

    Inputs: ``z`` = [controller states; step counter; q; qdot] at the first sample,
    ``t_k`` (1 x periods: each sample's time), ``T``, ``params``, ``p_nom``, ``t0``,
    ``h``, ``p_true``, ``friction``.  Outputs: ``z_next`` (after the last period),
    ``arm_signals`` (:data:`ARM_SIGNALS` rows, one column per step) and ``held``
    (tau, the controller's states and its diagnostics at each sample, one column
    per period).  The same calls in the same order as one period at a time.

    With an active ``realism`` (:mod:`acm_design.simulation.realism`): ``z`` also
    holds the hardware's ``io`` state after the controller's states, the inputs
    ``noise`` (2n x periods) and ``dropped`` (1 x periods) are each sample's draws,
    and ``held`` adds :data:`REALISM_SIGNALS`.
    """
    sym = ca.MX.sym
    one = _sampled_period(disc, arm, controller, repeats, realism)
    chain = one.mapaccum("sampled_periods_acc", periods, [0], [0])
    per_sample = ("t_k", *(("noise", "dropped") if _active(realism) else ()))
    ins = {"z": sym("z", one.sparsity_in("z"))}
    ins.update({k: sym(k, one.sparsity_in(k).size1(), periods) for k in per_sample})
    ins.update({k: sym(k, one.sparsity_in(k)) for k in PERIOD_INPUTS})
    out = chain.call(
        {
            "z": ins["z"],
            **{k: ins[k] for k in per_sample},
            **{k: ca.repmat(ins[k], 1, periods) for k in PERIOD_INPUTS},
        }
    )
    return ca.Function(
        f"sampled_periods_{periods}",
        list(ins.values()),
        [out["z_next"][:, -1], out["arm_signals"], out["held"]],
        list(ins),
        ["z_next", "arm_signals", "held"],
    )


#: the signals a realistic sampled-data run adds, held from each sample: the controller's
#: command before the limits, the position and velocity it used, whether a limit bound,
#: whether the sample was dropped
REALISM_SIGNALS = (
    ("tau_command", "n", "Nm"),
    ("q_seen", "n", "rad"),
    ("qdot_seen", "n", "rad_s"),
    ("limited", 1, "-"),
    ("dropped", 1, "-"),
)


def _active(realism) -> bool:
    return realism is not None and realism.active


def _sampled_period(disc, arm, controller, repeats: int, realism=None) -> ca.Function:
    """One sampling period: the discrete step at t_k, then the arm under its held torque.

    Parameters
    ----------
    disc : casadi.Function
        The controller's discrete step (:func:`~acm_design.controllers.discrete.discrete_step`,
        ``T`` an input).
    arm : casadi.Function
        The held-torque arm (:func:`arm_hold_function`), called ``repeats`` times.
    controller : Controller
        The controller (joints n, its states' size, its diagnostics' names).
    repeats : int
        Calls of ``arm`` per period.
    realism : Realism, optional
        Sensors and hardware (:func:`periods_function`).

    Returns
    -------
    casadi.Function
        ``sampled_period``: inputs ``z``, ``t_k`` (with realism: ``noise``,
        ``dropped``) and :data:`PERIOD_INPUTS`, outputs ``z_next``, ``arm_signals``
        (one column per step) and ``held`` (as :func:`periods_function`'s, for one
        period).
    """
    if _active(realism):
        return _realistic_period(disc, arm, controller, repeats, realism)
    n, nx = controller.n, controller.states.size
    sym = ca.MX.sym
    z, t_k = sym("z", nx + 1 + 2 * n), sym("t_k")
    fixed = {
        k: sym(k, disc.sparsity_in(k) if k in disc.name_in() else arm.sparsity_in(k))
        for k in PERIOD_INPUTS
    }
    x_c, acc = z[:nx], z[nx:]
    step = disc.call(
        {
            "state": x_c,
            "t": t_k,
            "q": acc[1 : 1 + n],
            "qdot": acc[1 + n :],
            **{k: fixed[k] for k in ("T", "params", "p_nom")},
        }
    )
    acc, parts = _hold(arm, acc, step["tau"], fixed, repeats)
    held = ca.vertcat(step["tau"], x_c, *[ca.vec(step[d]) for d in controller.diagnostics.names])
    return ca.Function(
        "sampled_period",
        [z, t_k, *fixed.values()],
        [ca.vertcat(step["state_next"], acc), ca.horzcat(*parts), held],
        ["z", "t_k", *PERIOD_INPUTS],
        ["z_next", "arm_signals", "held"],
    )


def _hold(arm, acc, tau, fixed: dict, repeats: int):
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


def _realistic_period(disc, arm, controller, repeats: int, realism) -> ca.Function:
    """:func:`_sampled_period` with sensors and hardware (:mod:`acm_design.simulation.realism`).

    The arm's q and q̇ at t_k are sampled through the sensors (noise, then the encoder's
    quantisation to the nearest count), the discrete step runs inside the hardware
    (:func:`~acm_design.controllers.hardware.hardware_step`), and the applied torque is
    held.  A dropped sample runs nothing: the torque applied, the controller's and the
    hardware's states stay as they were.
    """
    n, nx = controller.n, controller.states.size
    sym = ca.MX.sym
    m = io_size(n)
    z, t_k = sym("z", nx + m + 1 + 2 * n), sym("t_k")
    noise, dropped = sym("noise", 2 * n), sym("dropped")
    fixed = {
        k: sym(k, disc.sparsity_in(k) if k in disc.name_in() else arm.sparsity_in(k))
        for k in PERIOD_INPUTS
    }
    x_c, io, acc = z[:nx], z[nx : nx + m], z[nx + m :]
    q_seen = acc[1 : 1 + n] + noise[:n]
    if realism.sensors.resolution is not None:
        r = ca.DM(realism.sensors.resolution)
        q_seen = r * ca.floor(q_seen / r + 0.5)  # the encoder: to the nearest count
    qdot_seen = acc[1 + n :] + noise[n:]
    step = hardware_step(disc, controller, realism.hardware).call(
        {
            "state": x_c,
            "io": io,
            "t": t_k,
            "q": q_seen,
            "qdot": qdot_seen,
            **{k: fixed[k] for k in ("T", "params", "p_nom")},
        }
    )
    tau_prev = io[2 * n : 3 * n]
    tau = ca.if_else(dropped, tau_prev, step["tau"])
    x_next = ca.if_else(dropped, x_c, step["state_next"])
    io_next = ca.if_else(dropped, io, step["io_next"])
    acc, parts = _hold(arm, acc, tau, fixed, repeats)
    held = ca.vertcat(
        tau,
        x_c,
        *[ca.vec(step[d]) for d in controller.diagnostics.names],
        step["tau_command"],
        q_seen,
        step["qdot_used"],
        ca.if_else(dropped, 0, step["limited"]),
        dropped,
    )
    return ca.Function(
        "sampled_period",
        [z, t_k, noise, dropped, *fixed.values()],
        [ca.vertcat(x_next, io_next, acc), ca.horzcat(*parts), held],
        ["z", "t_k", "noise", "dropped", *PERIOD_INPUTS],
        ["z_next", "arm_signals", "held"],
    )


def execute_sampled(
    spec, trajectory, rate_hz: float, discretization: str, toolchain, progress=None, realism=None
):
    """Run ``spec`` as a sampled-data loop at ``rate_hz`` (module doc); returns a SimResult.

    Parameters
    ----------
    spec : RunSpec
        What to run (its delay settings are not used: the sampling is the delay).
    trajectory : Trajectory
        The reference (built into the discrete step and the arm's signals).
    rate_hz : float
        Sampling rate; its period must be a whole number of steps h.
    discretization : {"euler", "rk4"}
        How the controller's states advance over a period.
    toolchain : Toolchain or None
        Compiler, flags, cache (None: CasADi's VM).
    realism : Realism, optional
        Actuators and sensors (:mod:`acm_design.simulation.realism`; None or all off:
        the ideal loop, bit for bit as without).
    """
    s, controller = spec.settings, spec.controller
    realism = realism if _active(realism) else None
    M = sample_steps(rate_hz, s.step)
    T = M * s.step
    P = max(1, CALL_STEPS // M)  # sampling periods per call
    chain = _load_periods(
        controller, trajectory, discretization, M, P, toolchain, progress, realism
    )
    lay = sampled_layout(controller, realism)
    steps = s.n_steps + 1
    signals = _run_periods(chain, spec, lay, T, M, P, steps, realism)
    rows = lay.signals.unpack(signals[:, :steps])
    return _sampled_result(spec, lay, rows, T, discretization, realism)


def sampled_layout(controller, realism=None) -> LoopLayout:
    """The loop's layout, its signals with :data:`REALISM_SIGNALS` after them when
    ``realism`` is active."""
    lay = LoopLayout(controller)
    if realism is not None:
        n = controller.n
        extra = [
            Field(name, n if size == "n" else size, unit=u) for name, size, u in REALISM_SIGNALS
        ]
        lay.signals = Layout([*lay.signals.fields, *extra])
    return lay


def sampled_jobs(controller, trajectory, discretization: str, M: int) -> list[tuple]:
    """``(key, build)`` of the two compiled Functions of a sampled run with a period of M steps.

    The discrete step (``T`` an input: one artifact per controller and
    discretization) and the held-torque arm (K = gcd(M, :data:`ARM_CHUNK`)
    steps per call); for the artifact store (:func:`_load_periods` loads them,
    :meth:`~acm_design.simulation.codegen.ArtifactStore.prefetch` compiles
    them ahead of the runs).
    """
    traj_key = trajectory.key()
    K = math.gcd(M, ARM_CHUNK)  # arm steps per compiled call: a divisor of the period
    geometry, n_params = controller.geometry_key, controller.n_params
    return [
        (
            ("discrete", controller, traj_key, discretization),
            lambda: discrete_step(controller, trajectory.function(), None, discretization),
        ),
        (
            ("arm_hold", geometry, n_params, traj_key, K),
            lambda: arm_hold_function(geometry, n_params, traj_key, K),
        ),
    ]


def _load_periods(controller, trajectory, discretization, M, P, toolchain, progress, realism=None):
    """The periods Function of :func:`periods_function` around the two compiled Functions.

    The discrete step (``T`` an input: one artifact per controller and
    discretization) and the held-torque arm (K = gcd(M, :data:`ARM_CHUNK`)
    steps per call, a divisor of the period of M steps) are loaded through the
    store (compiled with ``toolchain``); the glue of ``P`` periods per call runs
    on the VM (with ``realism``: the sensors and the hardware too, keyed by them).
    """
    traj_key = trajectory.key()
    (disc_key, disc_build), (arm_key, arm_build) = sampled_jobs(
        controller, trajectory, discretization, M
    )
    disc = STORE.load(disc_key, disc_build, toolchain, progress).function
    arm = STORE.load(arm_key, arm_build, toolchain, progress).function
    K = math.gcd(M, ARM_CHUNK)
    key = ("sampled_periods", controller, traj_key, discretization, K, M, P)
    return STORE.load(  # the VM's glue around the two compiled Functions: nothing to compile
        (*key, toolchain_key(toolchain), *(() if realism is None else (realism,))),
        lambda: periods_function(disc, arm, controller, M // K, P, realism),
        None,
    ).function


def _run_periods(chain, spec, lay: LoopLayout, T: float, M: int, P: int, steps: int, realism=None):
    """Every step's signals of the run, ``P`` sampling periods of ``M`` steps per call.

    Returns
    -------
    numpy.ndarray
        Shape (size of :attr:`LoopLayout.signals`, whole calls of ``P * M``
        steps): at least ``steps`` columns; NaN after the call where the state
        stopped being finite.
    """
    s, controller = spec.settings, spec.controller
    periods = math.ceil(steps / M)
    calls = math.ceil(periods / P)
    signals = np.zeros((lay.signals.size, calls * P * M))
    held_rows = ["tau", *controller.states.names, *controller.diagnostics.names]
    params = controller.parameters.pack(spec.parameters)
    x_c = controller.states.pack({k: spec.initial_state[k] for k in controller.states.names})
    q0, qd0 = spec.initial_state["q"], spec.initial_state["qdot"]
    n = controller.n
    if realism is not None:
        held_rows += [name for name, _size, _unit in REALISM_SIGNALS]
        # the hardware's state: the last sampled position, the velocity estimate, the
        # last applied torque (the motors start at rest, unpowered), that sample's time
        x_c = np.r_[x_c, q0, np.zeros(n), np.zeros(n), spec.t0 - T]
        noise, dropped = realism.sensors.draws(n, 0, calls * P)
    z = np.r_[x_c, 0.0, q0, qd0]
    fixed = {
        "T": T,
        "params": params,
        "p_nom": spec.p_nom,
        "t0": spec.t0,
        "h": s.step,
        "p_true": spec.p_true,
        "friction": spec.friction_input,
    }
    for c in range(calls):
        j0 = c * P * M
        t_k = spec.t0 + (np.arange(c * P, (c + 1) * P) * M) * s.step
        draws = {}
        if realism is not None:
            cols = slice(c * P, (c + 1) * P)
            draws = {"noise": noise[:, cols], "dropped": dropped[:, cols]}
        out = chain(z=z, t_k=t_k.reshape(1, -1), **draws, **fixed)
        held = np.repeat(np.asarray(out["held"]), M, axis=1)  # each sample's, held M steps
        columns = slice(j0, j0 + P * M)
        _place_rows(signals, lay, ARM_SIGNALS, np.asarray(out["arm_signals"]), columns)
        _place_rows(signals, lay, held_rows, held, columns)
        z = np.asarray(out["z_next"]).ravel()
        if not np.all(np.isfinite(z)):
            signals[:, j0 + P * M :] = np.nan
            break
    return signals


def _realism_record(realism, rows: dict, T: float) -> dict:
    """The run's realism settings and what they did: samples whose torque a limit changed,
    samples dropped (each sample's flags are held over its period: one in every M steps)."""
    t = rows["t"][0]
    first = np.r_[True, np.diff(np.floor((t - t[0]) / T + 1e-9)) > 0]  # each sample's step
    return {
        **realism.to_json(),
        "samples": int(first.sum()),
        "samples_limited": int(rows["limited"][0][first].sum()),
        "samples_dropped": int(rows["dropped"][0][first].sum()),
    }


def _place_rows(signals, lay: LoopLayout, names, block, columns: slice) -> None:
    """Copy ``block``'s rows, the signals ``names`` stacked in order, into their rows of
    ``signals`` (:attr:`LoopLayout.signals`) at ``columns``."""
    i = 0
    for name in names:
        size = lay.signals[name].size
        signals[lay.signals.slice(name), columns] = block[i : i + size]
        i += size


def _sampled_result(spec, lay: LoopLayout, rows: dict, T: float, discretization: str, realism=None):
    """The SimResult of a sampled-data run's signals (those before a divergence only)."""
    controller = spec.controller
    bad = find_divergence(rows)
    unstable_at = None if bad is None else float(rows["t"][0, bad])
    if bad is not None:
        rows = {key: values[:, :bad] for key, values in rows.items()}
    return SimResult(
        name=spec.name,
        method=controller.name,
        signals=rows,
        unstable_at=unstable_at,
        metrics=None if bad is not None else metrics(rows, controller.states.names),
        delay_mode="sampled",
        units={f.name: f.unit for f in lay.signals.fields},
        sampling={
            "rate_hz": 1.0 / T,
            "period_s": T,
            "discretization": discretization,
            **({} if realism is None else {"realism": _realism_record(realism, rows, T)}),
        },
        friction=dict(spec.friction_info),
    )
