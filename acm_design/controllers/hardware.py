"""The controller's side of real hardware: torque saturation, a rate limit, anti-windup and a
velocity estimate from positions -- around the discrete step, as a real-time target runs it.

:func:`hardware_step` wraps the controller's discrete step
(:func:`acm_design.controllers.discrete.discrete_step`, the function the C export
generates) in what stands between it and the motors and encoders:

* **velocity estimate** (``velocity_cutoff_hz``): q̇ is not read but estimated from the
  sampled positions, a backward difference ``(q_k - q_(k-1)) / dt`` through a first-order
  low-pass filter of that cutoff, discretised exactly: ``v_k = v_(k-1) + a (d_k -
  v_(k-1))``, ``a = 1 - exp(-2 pi f_c dt)``, dt the time since the last sample the
  controller ran (T, or a multiple after dropped samples);
* **torque saturation** (``torque_limit``, N m per joint): the torque applied is the
  command clipped to ``[-limit, limit]`` (the arm's URDF effort limits, or given);
* **torque-rate limit** (``torque_rate``, N m/s per joint): the applied torque moves by at
  most ``rate dt`` from one sample to the next;
* **anti-windup** (``anti_windup``): ``"hold"`` -- while the applied torque differs from
  the command (a limit binds), the controller's states keep their values (conditional
  integration: the filter state x_f of (3.11), whose pole alpha = 0.01 makes it nearly
  an integrator, and the ACM's estimate theta_hat of (2.7) stop integrating an error the
  actuator cannot act on); ``"none"`` -- they integrate as if the command were applied.

The wrapper's own state ``io = [q_prev, v, tau_prev, t_prev]`` (3n + 1) holds the last
sampled position, the velocity estimate, the last applied torque and the time of that
sample (start with ``t_prev = t_0 - T``).  Everything off (no limit,
no estimate) is the discrete step unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from acm_design.errors import InputError


def io_size(n: int) -> int:
    """The size of the hardware's state ``io`` for n joints (module doc)."""
    return 3 * n + 1


#: the parts of the hardware's state ``io``, in order: (name, size in joints or 1, unit, doc)
IO_FIELDS = (
    ("q_prev", "n", "rad", "the last sampled position the controller ran on"),
    ("v_estimate", "n", "rad_s", "the velocity estimate"),
    ("tau_prev", "n", "Nm", "the last applied torque"),
    ("t_prev", 1, "s", "the time of that sample"),
)


def initial_io(q0, t0: float, T: float):
    """The hardware's state before the first sample: at rest at ``q0``, motors unpowered,
    the last sample one period before ``t0``."""
    n = len(q0)
    return [*map(float, q0), *([0.0] * n), *([0.0] * n), float(t0 - T)]


def with_hardware(disc: ca.Function, controller, hw: Hardware, name: str) -> ca.Function:
    """:func:`hardware_step` with ``io`` inside the state: ``state = [controller states, io]``
    -- the shape of a discrete step (inputs ``state`` and the others, outputs ``tau``,
    ``state_next``, then ``tau_command``, ``limited``, ``qdot_used`` and the diagnostics),
    as an export generates it."""
    hs = hardware_step(disc, controller, hw)
    nx = controller.states.size
    n = controller.n
    state = ca.MX.sym("state", nx + io_size(n))
    others = [k for k in hs.name_in() if k not in ("state", "io")]
    ins = {k: ca.MX.sym(k, hs.sparsity_in(k)) for k in others}
    out = hs.call({"state": state[:nx], "io": state[nx:], **ins})
    extra = ["tau_command", "limited", "qdot_used"]
    diagnostics = [k for k in hs.name_out() if k not in ("tau", "state_next", "io_next", *extra)]
    return ca.Function(
        name,
        [state, *ins.values()],
        [
            out["tau"],
            ca.vertcat(out["state_next"], out["io_next"]),
            *(out[k] for k in extra),
            *(out[d] for d in diagnostics),
        ],
        ["state", *others],
        ["tau", "state_next", *extra, *diagnostics],
    )


#: the anti-windup rules while a torque limit binds (module doc)
ANTI_WINDUP = ("hold", "none")


@dataclass(frozen=True)
class Hardware:
    """The controller-side hardware settings (module doc); None: that part is off.

    Attributes
    ----------
    torque_limit : tuple of float or None
        Per joint [N m] (> 0).
    torque_rate : tuple of float or None
        Per joint [N m/s] (> 0).
    velocity_cutoff_hz : float or None
        Cutoff of the velocity estimate's low-pass filter [Hz] (> 0).
    anti_windup : str
        ``"hold"`` or ``"none"``.
    """

    torque_limit: tuple[float, ...] | None = None
    torque_rate: tuple[float, ...] | None = None
    velocity_cutoff_hz: float | None = None
    anti_windup: str = "hold"

    def __post_init__(self):
        if self.anti_windup not in ANTI_WINDUP:
            raise InputError(
                f"anti_windup = {self.anti_windup!r}: expected one of {', '.join(ANTI_WINDUP)}"
            )
        for name in ("torque_limit", "torque_rate"):
            value = getattr(self, name)
            if value is not None and not all(math.isfinite(x) and x > 0 for x in value):
                raise InputError(f"{name} = {list(value)}: every entry must be finite and > 0")
        cutoff = self.velocity_cutoff_hz
        if cutoff is not None and not (math.isfinite(cutoff) and cutoff > 0):
            raise InputError(f"velocity_cutoff_hz = {cutoff!r}: must be finite and > 0")

    @property
    def active(self) -> bool:
        """Whether anything stands between the discrete step and the arm."""
        return (
            self.torque_limit is not None
            or self.torque_rate is not None
            or self.velocity_cutoff_hz is not None
        )

    @property
    def limits_torque(self) -> bool:
        """Whether a limit may make the applied torque differ from the command."""
        return self.torque_limit is not None or self.torque_rate is not None

    def to_json(self) -> dict:
        """The settings as plain JSON types (a run's metadata)."""
        return {
            "torque_limit": None if self.torque_limit is None else list(self.torque_limit),
            "torque_rate": None if self.torque_rate is None else list(self.torque_rate),
            "velocity_cutoff_hz": self.velocity_cutoff_hz,
            "anti_windup": self.anti_windup if self.limits_torque else None,
        }


def _check_size(value, n: int, name: str):
    if value is not None and len(value) != n:
        raise InputError(f"{name} = {list(value)}: expected {n} entries (one per joint)")


def hardware_step(disc: ca.Function, controller, hw: Hardware) -> ca.Function:
    """The discrete step with the hardware of ``hw`` around it (module doc).

    Parameters
    ----------
    disc : casadi.Function
        The controller's discrete step: inputs ``state``, ``t``, ``q``, ``qdot`` and any
        others (``T``, ``params``, ``p_nom`` of the simulation's; the reference of an
        export's), passed through; outputs ``tau``, ``state_next`` and the diagnostics.
    controller : Controller
        Its controller (joints n).
    hw : Hardware
        The settings.

    Returns
    -------
    casadi.Function
        ``hardware_step``: inputs ``state``, ``io`` (3n + 1), then the discrete step's
        others (``t``, ``q``, ``qdot`` -- the sampled ones; ``qdot`` unused with a
        velocity estimate -- ...); outputs ``tau`` (applied), ``tau_command``, ``state_next``,
        ``io_next``, ``limited`` (1 when a limit made them differ), ``qdot_used`` and
        the discrete step's diagnostics.
    """
    n = controller.n
    _check_size(hw.torque_limit, n, "torque_limit")
    _check_size(hw.torque_rate, n, "torque_rate")
    sym = ca.MX.sym
    ins = {k: sym(k, disc.sparsity_in(k)) for k in disc.name_in()}
    io = sym("io", io_size(n))
    q_prev, v_prev, tau_prev, t_prev = io[:n], io[n : 2 * n], io[2 * n : 3 * n], io[3 * n]
    q, t = ins["q"], ins["t"]
    dt = t - t_prev  # T, or a multiple of it after dropped samples
    if hw.velocity_cutoff_hz is None:
        qdot, v = ins["qdot"], v_prev
    else:
        a = 1 - ca.exp(-2 * math.pi * hw.velocity_cutoff_hz * dt)  # the filter, exactly
        v = v_prev + a * ((q - q_prev) / dt - v_prev)
        qdot = v
    out = disc.call({**ins, "qdot": qdot})
    command = out["tau"]
    tau = command
    # each limit acts only where it binds, found by comparison (never by the round-off of
    # a difference): a torque no limit binds is the command bit for bit
    binds = ca.MX.zeros(n)
    if hw.torque_limit is not None:
        lim = ca.DM(hw.torque_limit)
        over = ca.fabs(tau) > lim
        tau = over * (ca.sign(tau) * lim) + (1 - over) * tau  # one term is exactly 0
        binds = ca.fmax(binds, over)
    if hw.torque_rate is not None:
        step = ca.DM(hw.torque_rate) * dt
        change = tau - tau_prev
        fast = ca.fabs(change) > step
        tau = fast * (tau_prev + ca.sign(change) * step) + (1 - fast) * tau
        binds = ca.fmax(binds, fast)
    limited = ca.mmax(binds) > 0 if hw.limits_torque else ca.MX(0)
    state_next = out["state_next"]
    if hw.limits_torque and hw.anti_windup == "hold":
        state_next = ca.if_else(limited, ins["state"], state_next)  # conditional integration
    diagnostics = [k for k in disc.name_out() if k not in ("tau", "state_next")]
    others = [k for k in disc.name_in() if k != "state"]  # t, q, qdot, then T, params, ...
    names_in = ["state", "io", *others]
    values_in = [ins["state"], io, *(ins[k] for k in others)]
    names_out = ["tau", "tau_command", "state_next", "io_next", "limited", "qdot_used"]
    values_out = [tau, command, state_next, ca.vertcat(q, v, tau, t), limited, qdot]
    return ca.Function(
        "hardware_step",
        values_in,
        values_out + [out[d] for d in diagnostics],
        names_in,
        names_out + diagnostics,
    )
