"""What a run is judged by: divergence, Table 2's figures, torque statistics.

:class:`SimResult` is one simulated run.  A run diverges at the first
sample where a value is not finite, |qdot| > :data:`MAX_JOINT_SPEED` or
|e| > :data:`MAX_ERROR`; it is then reported as ``unstable at t = ...`` and
has no :class:`Metrics` (never NaN).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

MAX_JOINT_SPEED = 100.0  # rad/s: beyond this a run is declared unstable
MAX_ERROR = math.pi  # rad
PAPER_TIMES = {"pe_1": 1.0, "pe_2": 2.0}  # Table 2's P_e(1), P_e(2) [s]


@dataclass(frozen=True)
class Metrics:
    """Table 2 figures and torque statistics of a stable run.

    Attributes
    ----------
    max_pe : float
        max over [0, horizon] of P_e = |hand(q_d) - hand(q)| [mm].
    pe_1, pe_2 : float or None
        P_e at t = 1 s and 2 s [mm] (linear between grid points); None when
        the run ends earlier (then ``notes`` says so).
    horizon : float
        Last simulated time [s].
    tau_max, tau_rms : tuple of float
        Peak |tau_i| and RMS tau_i per joint [N m].
    final_states : dict of str to list
        The controller's states at the end (e.g. ``theta_hat`` of the ACM).
    notes : tuple of str
        Why a figure is missing.
    """

    max_pe: float
    pe_1: float | None
    pe_2: float | None
    horizon: float
    tau_max: tuple
    tau_rms: tuple
    final_states: dict = field(default_factory=dict)
    notes: tuple = ()

    def as_dict(self) -> dict:
        """JSON-ready form (lists for tuples)."""
        out = asdict(self)
        out["tau_max"], out["tau_rms"] = list(self.tau_max), list(self.tau_rms)
        out["notes"] = list(self.notes)
        return out


def value_at(t: np.ndarray, values: np.ndarray, when: float) -> float | None:
    """``values`` at time ``when`` (linear between grid points), or None past the run's end."""
    if when > t[-1] + 1e-9 * max(1.0, abs(when)):
        return None
    return float(np.interp(when, t, values))


def metrics(signals: dict, state_names=()) -> Metrics:
    """The :class:`Metrics` of a stable run's signals (``t``, ``hand_error``, ``tau``, states)."""
    t, pe, tau = signals["t"][0], signals["hand_error"][0], signals["tau"]
    at = {key: value_at(t, pe, when) for key, when in PAPER_TIMES.items()}
    notes = tuple(
        f"P_e({PAPER_TIMES[key]:g}) not reached: the run ends at t = {t[-1]:g} s"
        for key, value in at.items()
        if value is None
    )
    return Metrics(
        max_pe=float(pe.max()),
        pe_1=at["pe_1"],
        pe_2=at["pe_2"],
        horizon=float(t[-1]),
        tau_max=tuple(np.abs(tau).max(axis=1).tolist()),
        tau_rms=tuple(np.sqrt((tau**2).mean(axis=1)).tolist()),
        final_states={name: signals[name][:, -1].tolist() for name in state_names},
        notes=notes,
    )


def find_divergence(signals: dict) -> int | None:
    """Index of the first diverged sample, or None (module doc)."""
    bad = np.zeros(signals["t"].shape[1], dtype=bool)
    for rows in signals.values():
        bad |= ~np.all(np.isfinite(rows), axis=0)
    bad |= np.abs(signals["qdot"]).max(axis=0) > MAX_JOINT_SPEED
    bad |= np.abs(signals["e"]).max(axis=0) > MAX_ERROR
    hits = np.flatnonzero(bad)
    return int(hits[0]) if hits.size else None


@dataclass
class SimResult:
    """One simulated run.

    Attributes
    ----------
    name : str
        Run name (``ACM/L``).
    method : str
        Method name (``ACM``).
    signals : dict of str to ndarray
        Per-step rows (``closed_loop.LoopLayout.signals``): t, q, qdot, e, edot,
        tau, hand_error (mm), the controller's states and diagnostics; arrays of
        shape (size, steps + 1) -- for a diverged run only the samples before
        ``unstable_at`` (all finite).
    unstable_at : float or None
        Time the run diverged, or None.
    metrics : Metrics or None
        None when unstable.
    delay_mode : str
        Delay mode used ("none" without delay).
    units : dict of str to str
        Unit of each signal (``"rad_s"``, ``"Nm"``; empty when it has none).
    sampling : dict or None
        Sampled-data runs: ``rate_hz``, ``period_s``, ``discretization``.
    friction : dict
        The true arm's joint friction: ``mode`` (``none``, ``viscous``,
        ``coulomb``, ``full``) and ``v_s`` [rad/s] of the Coulomb term's smooth
        sign (None when the Coulomb term is off).
    """

    name: str
    method: str
    signals: dict
    unstable_at: float | None
    metrics: Metrics | None
    delay_mode: str
    units: dict = field(default_factory=dict)
    sampling: dict | None = None
    friction: dict = field(default_factory=lambda: {"mode": "none", "v_s": None})

    @property
    def status(self) -> str:
        """``stable`` or ``unstable at t = ... s``."""
        return "stable" if self.unstable_at is None else f"unstable at t = {self.unstable_at:.4f} s"
