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

import casadi as ca
import numpy as np

from acm_design.controllers.base import Field, Layout
from acm_design.controllers.discrete import discrete_step
from acm_design.errors import InputError
from acm_design.limits import check_number
from acm_design.simulation.closed_loop import LoopLayout
from acm_design.simulation.codegen import STORE, toolchain_key
from acm_design.simulation.metrics import SimResult, find_divergence, metrics
from acm_design.simulation.realism import Realism
from acm_design.simulation.sampled_arm import (
    ARM_CHUNK,
    ARM_SIGNALS,
    PERIOD_INPUTS,
    arm_hold_function,
    arm_substep_function,
    hold_torque,
)
from acm_design.simulation.sampled_realism import (
    REALISM_SIGNALS,
    JitterArm,
    per_sample_inputs,
    realistic_period,
)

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


def periods_function(
    disc,
    arm,
    controller,
    repeats: int,
    periods: int,
    realism: Realism | None = None,
    jitter: JitterArm | None = None,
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
    ``noise`` (2n x periods), ``dropped`` (1 x periods) and, with jitter, ``delay``
    (1 x periods, [s]; ``jitter`` holds the arm's Functions of a jittered period) are
    each sample's draws, and ``held`` adds :data:`REALISM_SIGNALS`.
    """
    sym = ca.MX.sym
    if _active(realism):
        one = realistic_period(disc, arm, controller, repeats, realism, jitter)
        per_sample = ("t_k", *per_sample_inputs(realism))
    else:
        one = _sampled_period(disc, arm, controller, repeats)
        per_sample = ("t_k",)
    chain = one.mapaccum("sampled_periods_acc", periods, [0], [0])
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


def _active(realism) -> bool:
    return realism is not None and realism.active


def _sampled_period(disc, arm, controller, repeats: int) -> ca.Function:
    """One sampling period: the discrete step at t_k, then the arm under its held torque
    (the ideal loop; a realistic one's is
    :func:`~acm_design.simulation.sampled_realism.realistic_period`).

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

    Returns
    -------
    casadi.Function
        ``sampled_period``: inputs ``z``, ``t_k`` and :data:`PERIOD_INPUTS`, outputs
        ``z_next``, ``arm_signals`` (one column per step) and ``held`` (as
        :func:`periods_function`'s, for one period).
    """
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
    acc, parts = hold_torque(arm, acc, step["tau"], fixed, repeats)
    held = ca.vertcat(step["tau"], x_c, *[ca.vec(step[d]) for d in controller.diagnostics.names])
    return ca.Function(
        "sampled_period",
        [z, t_k, *fixed.values()],
        [ca.vertcat(step["state_next"], acc), ca.horzcat(*parts), held],
        ["z", "t_k", *PERIOD_INPUTS],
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
    check_jitter(realism, T, s.step)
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


def sampled_jobs(
    controller, trajectory, discretization: str, M: int, jitter: bool = False
) -> list[tuple]:
    """``(key, build)`` of the compiled Functions of a sampled run with a period of M steps.

    The discrete step (``T`` an input: one artifact per controller and
    discretization) and the held-torque arm (K = gcd(M, :data:`ARM_CHUNK`)
    steps per call); with ``jitter`` also the arm's split step
    (:func:`~acm_design.simulation.sampled_arm.arm_substep_function`) and the
    held-torque arm of the period's other M - 1 steps.  For the artifact store
    (:func:`_load_periods` loads them,
    :meth:`~acm_design.simulation.codegen.ArtifactStore.prefetch` compiles them
    ahead of the runs).
    """
    traj_key = trajectory.key()
    geometry, n_params = controller.geometry_key, controller.n_params
    jobs = [
        (
            ("discrete", controller, traj_key, discretization),
            lambda: discrete_step(controller, trajectory.function(), None, discretization),
        ),
        _arm_job(geometry, n_params, traj_key, M),
    ]
    if jitter:
        jobs.append(
            (
                ("arm_substep", geometry, n_params, traj_key),
                lambda: arm_substep_function(geometry, n_params, traj_key),
            )
        )
        if M > 1:
            jobs.append(_arm_job(geometry, n_params, traj_key, M - 1))
    return jobs


def _arm_job(geometry, n_params, traj_key, steps: int) -> tuple:
    """The held-torque arm of ``steps`` steps: K = gcd(steps, :data:`ARM_CHUNK`) per call."""
    K = math.gcd(steps, ARM_CHUNK)  # arm steps per compiled call: a divisor of ``steps``
    return (
        ("arm_hold", geometry, n_params, traj_key, K),
        lambda: arm_hold_function(geometry, n_params, traj_key, K),
    )


def check_jitter(realism, T: float, h: float) -> None:
    """Refuse a jitter whose latest sample falls past the period's first step (one line)."""
    jitter = 0.0 if realism is None else realism.sensors.jitter
    if jitter * T > h * (1 + 1e-12):
        raise InputError(
            f"--jitter = {jitter:g}: a sample up to {jitter * T * 1e3:g} ms late is past the "
            f"first integration step h = {h * 1e3:g} ms of its period "
            f"T = {T * 1e3:g} ms (modelled: jitter <= h / T = {h / T:g}; a smaller --step "
            "allows more)"
        )


def _load_periods(controller, trajectory, discretization, M, P, toolchain, progress, realism=None):
    """The periods Function of :func:`periods_function` around the compiled Functions.

    The discrete step (``T`` an input: one artifact per controller and
    discretization) and the held-torque arm (K = gcd(M, :data:`ARM_CHUNK`)
    steps per call, a divisor of the period of M steps) are loaded through the
    store (compiled with ``toolchain``; with jitter also the split step and the
    arm of the other M - 1 steps); the glue of ``P`` periods per call runs on the
    VM (with ``realism``: the sensors and the hardware too, keyed by them).
    """
    traj_key = trajectory.key()
    jittered = realism is not None and bool(realism.sensors.jitter)
    loaded = [
        STORE.load(key, build, toolchain, progress).function
        for key, build in sampled_jobs(controller, trajectory, discretization, M, jittered)
    ]
    disc, arm = loaded[:2]
    K = math.gcd(M, ARM_CHUNK)
    jitter = None
    if jittered:
        K1 = math.gcd(M - 1, ARM_CHUNK) if M > 1 else 1
        rest = loaded[3] if M > 1 else None
        jitter = JitterArm(substep=loaded[2], rest=rest, rest_repeats=(M - 1) // K1)
    key = ("sampled_periods", controller, traj_key, discretization, K, M, P)
    return STORE.load(  # the VM's glue around the compiled Functions: nothing to compile
        (*key, toolchain_key(toolchain), *(() if realism is None else (realism,))),
        lambda: periods_function(disc, arm, controller, M // K, P, realism, jitter),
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
        sample_draws = realism.sensors.draws(n, 0, calls * P, T)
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
            draws = {k: v[:, cols] for k, v in sample_draws.items()}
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
        "max_sample_delay_s": float(np.max(rows["sample_delay"][0][first], initial=0.0)),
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
