"""One sampling period of a realistic sampled-data loop: sensors, the controller's hardware,
dropped samples and sample-time jitter (:mod:`acm_design.simulation.realism`).

:func:`realistic_period` is :mod:`acm_design.simulation.sampled`'s period with the arm's
q and q̇ read through the sensors and the discrete step run inside the hardware
(:func:`~acm_design.controllers.hardware.hardware_step`).  With jitter, sample k is
taken ``delta_k`` late (``0 <= delta_k <= h``): the first integration step of the
period is split at the sample (:func:`~acm_design.simulation.sampled_arm.arm_substep_function`),
the torque held so far acting before it and the new one after it; the controller runs
on its nominal clock ``t_k`` (a fixed-rate loop does not know it woke late).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from acm_design.controllers.hardware import hardware_step, io_size
from acm_design.simulation.sampled_arm import PERIOD_INPUTS, hold_torque

#: the signals a realistic sampled-data run adds, held from each sample: the controller's
#: command before the limits, the position and velocity it used, whether a limit bound,
#: whether the sample was dropped, how late it was taken [s]
REALISM_SIGNALS = (
    ("tau_command", "n", "Nm"),
    ("q_seen", "n", "rad"),
    ("qdot_seen", "n", "rad_s"),
    ("limited", 1, "-"),
    ("dropped", 1, "-"),
    ("sample_delay", 1, "s"),
)


@dataclass(frozen=True)
class JitterArm:
    """The arm's Functions of a jittered period (:func:`realistic_period`).

    Attributes
    ----------
    substep : casadi.Function
        :func:`~acm_design.simulation.sampled_arm.arm_substep_function`'s (the split
        first step).
    rest : casadi.Function or None
        The held-torque arm of the period's other M - 1 steps (None when M = 1).
    rest_repeats : int
        Calls of ``rest`` per period.
    """

    substep: ca.Function
    rest: ca.Function | None
    rest_repeats: int


def per_sample_inputs(realism) -> tuple[str, ...]:
    """The inputs of a realistic period drawn anew at every sample (besides ``t_k``)."""
    return ("noise", "dropped", *(("delay",) if realism.sensors.jitter else ()))


def realistic_period(
    disc, arm, controller, repeats: int, realism, jitter: JitterArm | None = None
) -> ca.Function:
    """One sampling period with sensors and hardware (module doc).

    The arm's q and q̇ at the sample are read through the sensors, the discrete step runs
    inside the hardware, and the applied torque is held; a dropped sample runs nothing
    (the torque applied, the controller's and the hardware's states stay as they were).
    ``disc``, ``arm``, ``controller``, ``repeats`` as :mod:`acm_design.simulation.sampled`'s
    period (``arm`` called ``repeats`` times; with ``jitter``, :class:`JitterArm`'s
    instead).  Returns ``sampled_period``: inputs ``z`` (controller states, ``io``, step
    counter, q, q̇), ``t_k``, :func:`per_sample_inputs` (``noise`` 2n, ``dropped``, with
    jitter ``delay`` [s]) and :data:`PERIOD_INPUTS`; outputs ``z_next``, ``arm_signals``
    (one column per step) and ``held`` (tau, the states, the diagnostics, then
    :data:`REALISM_SIGNALS`).
    """
    n, nx = controller.n, controller.states.size
    sym = ca.MX.sym
    m = io_size(n)
    z, t_k = sym("z", nx + m + 1 + 2 * n), sym("t_k")
    noise, dropped, delay = sym("noise", 2 * n), sym("dropped"), sym("delay")
    fixed = {
        k: sym(k, disc.sparsity_in(k) if k in disc.name_in() else arm.sparsity_in(k))
        for k in PERIOD_INPUTS
    }
    x_c, io, acc = z[:nx], z[nx : nx + m], z[nx + m :]
    tau_prev = io[2 * n : 3 * n]  # the torque applied since the last sample
    parts = []
    if jitter is not None:  # the grid point (as arm_hold's time) to the late sample
        grid = fixed["t0"] + acc[0] * fixed["h"]
        x_sample, signals = _substep(jitter, acc[1:], grid, delay, tau_prev, fixed)
        parts.append(signals)
    else:
        x_sample = acc[1:]
    q_seen, qdot_seen = _sensed(x_sample, noise, realism.sensors, n)
    step = hardware_step(disc, controller, realism.hardware).call(
        {
            "state": x_c,
            "io": io,
            "t": t_k,  # the nominal clock
            "q": q_seen,
            "qdot": qdot_seen,
            **{k: fixed[k] for k in ("T", "params", "p_nom")},
        }
    )
    tau = ca.if_else(dropped, tau_prev, step["tau"])
    x_next = ca.if_else(dropped, x_c, step["state_next"])
    io_next = ca.if_else(dropped, io, step["io_next"])
    if jitter is not None:  # from the sample to the next grid point, under the new torque
        x_grid, _ = _substep(jitter, x_sample, fixed["t0"], fixed["h"] - delay, tau, fixed)
        acc = ca.vertcat(acc[0] + 1, x_grid)
        arm, repeats = jitter.rest, jitter.rest_repeats
    acc, blocks = hold_torque(arm, acc, tau, fixed, repeats)
    held = ca.vertcat(
        tau,
        x_c,
        *[ca.vec(step[d]) for d in controller.diagnostics.names],
        step["tau_command"],
        q_seen,
        step["qdot_used"],
        ca.if_else(dropped, 0, step["limited"]),
        dropped,
        delay if jitter is not None else ca.MX(0),
    )
    inputs = {"z": z, "t_k": t_k, "noise": noise, "dropped": dropped}
    if jitter is not None:
        inputs["delay"] = delay
    inputs.update(fixed)
    return ca.Function(
        "sampled_period",
        list(inputs.values()),
        [ca.vertcat(x_next, io_next, acc), ca.horzcat(*parts, *blocks), held],
        list(inputs),
        ["z_next", "arm_signals", "held"],
    )


def _substep(jitter: JitterArm, x, t, dt, tau, fixed: dict):
    """The arm from ``x`` over ``dt`` under ``tau`` (the split step): (state, signals at t)."""
    out = jitter.substep.call(
        {
            "x": x,
            "t": t,
            "dt": dt,
            "tau": tau,
            "p_true": fixed["p_true"],
            "friction": fixed["friction"],
        }
    )
    return out["x_next"], out["signals"]


def _sensed(x, noise, sensors, n: int):
    """q and q̇ as the sensors give them at the arm's state ``x``: noise added, then q to
    the encoder's nearest count (module doc of :mod:`acm_design.simulation.realism`)."""
    q_seen = x[:n] + noise[:n]
    if sensors.resolution is not None:
        r = ca.DM(sensors.resolution)
        q_seen = r * ca.floor(q_seen / r + 0.5)  # the encoder: to the nearest count
    return q_seen, x[n:] + noise[n:]
