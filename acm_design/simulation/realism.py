"""Actuators and sensors of a real arm in the sampled-data loop: what the controller sees and
what the motors give.

A :class:`Realism` has two parts:

* the controller's side, :class:`~acm_design.controllers.hardware.Hardware` (torque
  saturation, a rate limit, anti-windup, the velocity estimate -- what the exported C
  would carry);
* the sensors', :class:`Sensors` (simulation only): encoder quantisation (counts per
  motor revolution through the joint's gear ratio G, so one count is ``2 pi / (counts
  |G|)`` rad of the joint; or counts per joint revolution, an encoder on the joint),
  Gaussian noise on the sampled q and q̇ (seeded, reproducible), dropped samples (with
  that probability the controller does not run at a sample: its torque and states are
  held one more period) and sample-time jitter
  (each sample taken late by ``delta_k``, uniform in ``[0, jitter T]``: the latency of a
  loop woken by a timer, which never runs early; the controller keeps its nominal clock
  ``t_k = k T``, so its velocity estimate and its states' update assume T, and the arm
  feels the old torque until the late sample -- :mod:`acm_design.simulation.sampled_realism`).

The sampled position is ``q_seen = r round((q + n_q) / r)`` (to the nearest count, r
the resolution), the velocity ``q̇ + n_qd`` (or the controller's estimate from q_seen).
Every setting is off by default; a run records them in its metadata
(``SimResult.sampling["realism"]``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from acm_design.controllers.hardware import Hardware
from acm_design.errors import InputError
from acm_design.model.trajectory_limits import joint_names, prismatic_joints


@dataclass(frozen=True)
class Sensors:
    """The sensor model (module doc); zero or None: off.

    Attributes
    ----------
    resolution : tuple of float or None
        One encoder count of each joint [rad].
    q_noise, qdot_noise : float
        Standard deviation of the noise on the sampled q [rad] and q̇ [rad/s].
    drop_probability : float
        Probability that a sample is dropped, in [0, 1).
    jitter : float
        Sample-time jitter as a fraction of the period T: each sample is taken
        ``delta_k`` late, uniform in ``[0, jitter T]`` (at most one integration step).
    seed : int
        Seed of the noise, the drops and the jitter.
    """

    resolution: tuple[float, ...] | None = None
    q_noise: float = 0.0
    qdot_noise: float = 0.0
    drop_probability: float = 0.0
    jitter: float = 0.0
    seed: int = 0

    @property
    def active(self) -> bool:
        """Whether the controller sees anything but the arm's exact state at every sample."""
        return bool(
            self.resolution is not None
            or self.q_noise
            or self.qdot_noise
            or self.drop_probability
            or self.jitter
        )

    def draws(self, n: int, first: int, count: int, period: float) -> dict[str, np.ndarray]:
        """Samples ``first .. first+count-1``'s draws: ``noise`` (2n x count), ``dropped``
        (1 x count) and, with jitter, ``delay`` (1 x count, [s]; ``period`` is T).

        The same sample always draws the same numbers (a generator per run, drawn in
        order: the noise, the drops, then the delays), whatever the calls' sizes.
        """
        rng = np.random.default_rng(self.seed)
        total = first + count
        noise = rng.standard_normal((total, 2 * n))[first:].T
        noise[:n] *= self.q_noise
        noise[n:] *= self.qdot_noise
        dropped = (rng.random(total) < self.drop_probability)[first:].astype(float)
        dropped[: max(0, 1 - first)] = 0.0  # the first sample is never dropped
        out = {"noise": noise, "dropped": dropped.reshape(1, -1)}
        if self.jitter:
            delay = rng.random(total)[first:] * (self.jitter * period)
            out["delay"] = delay.reshape(1, -1)
        return out


@dataclass(frozen=True)
class Realism:
    """Actuators and sensors of one sampled-data run (module doc)."""

    hardware: Hardware = field(default_factory=Hardware)
    sensors: Sensors = field(default_factory=Sensors)

    @property
    def active(self) -> bool:
        """Whether anything differs from the ideal sampled-data loop."""
        return self.hardware.active or self.sensors.active

    def to_json(self) -> dict:
        """The settings as plain JSON types."""
        s = self.sensors
        return {
            **self.hardware.to_json(),
            "encoder_resolution_rad": None if s.resolution is None else list(s.resolution),
            "q_noise": s.q_noise,
            "qdot_noise": s.qdot_noise,
            "drop_probability": s.drop_probability,
            "jitter": s.jitter,
            "seed": s.seed,
        }


#: a run whose torque a limit changed on more than this share of its samples fails: a loop
#: chattering between its motors' limits, held by them (the realism study, Monte Carlo)
LIMITED_SHARE = 0.1

#: the keywords of :func:`realism_for` a study file may set (``[montecarlo.realism]``)
REALISM_KEYS = (
    "torque_limit",
    "torque_rate",
    "anti_windup",
    "encoder_counts",
    "encoder_side",
    "q_noise",
    "qdot_noise",
    "velocity_cutoff_hz",
    "drop_probability",
    "jitter",
)


def _per_joint(values, n: int, label: str) -> tuple[float, ...] | None:
    if values is None:
        return None
    values = tuple(float(x) for x in values)
    if len(values) == 1:
        values = values * n
    if len(values) != n:
        raise InputError(f"{label} = {list(values)}: expected one value or {n} (one per joint)")
    return values


def effort_limits(arm, label: str = "--torque-limit") -> tuple[float, ...]:
    """The driven joints' effort limits of the arm's file (URDF ``<limit effort>``)."""
    out = []
    for name, j in zip(joint_names(arm), arm.active, strict=True):
        lim = arm.links[j].limits
        if lim is None or lim.effort is None or not lim.effort > 0:
            raise InputError(
                f"{label} = effort: {arm.name} gives no effort limit for {name} "
                "(a URDF's <limit effort>); give the limits in N m per joint"
            )
        out.append(float(lim.effort))
    return tuple(out)


#: where an encoder sits: on the motor (its counts through the gear ratio G) or on the joint
ENCODER_SIDES = ("motor", "joint")


def encoder_resolution(
    arm, counts: int, label: str = "--encoder-counts", side: str = "motor"
) -> tuple[float, ...]:
    """One count of each driven joint [rad]: ``2 pi / (counts |G|)`` with ``counts`` per motor
    turn (``side = "motor"``), ``2 pi / counts`` with ``counts`` per joint turn (``"joint"``)."""
    if isinstance(counts, bool) or not isinstance(counts, int) or counts < 1:
        raise InputError(f"{label} = {counts!r}: expected a whole number of counts >= 1")
    if side not in ENCODER_SIDES:
        raise InputError(f"--encoder-side = {side!r}: expected one of {', '.join(ENCODER_SIDES)}")
    out = []
    for name, j, prismatic in zip(joint_names(arm), arm.active, prismatic_joints(arm), strict=True):
        if prismatic:
            raise InputError(
                f"{label}: joint {name} is prismatic (counts per turn need a lead; not modelled)"
            )
        gear = abs(arm.links[j].gear_ratio) if side == "motor" else 1.0
        out.append(2 * math.pi / (counts * gear))
    return tuple(out)


def realism_for(
    arm,
    torque_limit=None,
    torque_rate=None,
    encoder_counts=None,
    q_noise=0.0,
    qdot_noise=0.0,
    velocity_cutoff_hz=None,
    drop_probability=0.0,
    anti_windup="hold",
    seed=0,
    jitter=0.0,
    encoder_side="motor",
) -> Realism:
    """A :class:`Realism` for ``arm`` (its joints, gear ratios and effort limits).

    ``torque_limit``: ``"effort"`` (:func:`effort_limits`), one value or one per joint
    [N m]; ``torque_rate``: one or per joint [N m/s]; ``encoder_counts``: per motor
    revolution (``encoder_side = "motor"``) or per joint revolution (``"joint"``); the
    others as :class:`Sensors` and
    :class:`~acm_design.controllers.hardware.Hardware`.
    """
    n = arm.n_active
    if isinstance(torque_limit, str):
        if torque_limit != "effort":
            raise InputError(
                f"--torque-limit = {torque_limit!r}: expected 'effort' or N m per joint"
            )
        limit = effort_limits(arm)
    else:
        limit = _per_joint(torque_limit, n, "--torque-limit")
    if not 0 <= drop_probability < 1:
        raise InputError(f"--drop-probability = {drop_probability!r}: must be in [0, 1)")
    if not 0 <= jitter < 1:
        raise InputError(f"--jitter = {jitter!r}: a fraction of the period, in [0, 1)")
    for label, value in (("--q-noise", q_noise), ("--qdot-noise", qdot_noise)):
        if not (math.isfinite(value) and value >= 0):
            raise InputError(f"{label} = {value!r}: must be finite and >= 0")
    return Realism(
        hardware=Hardware(
            torque_limit=limit,
            torque_rate=_per_joint(torque_rate, n, "--torque-rate"),
            velocity_cutoff_hz=velocity_cutoff_hz,
            anti_windup=anti_windup,
        ),
        sensors=Sensors(
            resolution=None
            if encoder_counts is None
            else encoder_resolution(arm, encoder_counts, side=encoder_side),
            q_noise=float(q_noise),
            qdot_noise=float(qdot_noise),
            drop_probability=float(drop_probability),
            jitter=float(jitter),
            seed=int(seed),
        ),
    )
