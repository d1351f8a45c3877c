"""What a run is judged by: divergence, Table 2's figures, torque statistics.

:class:`SimResult` is one simulated run.  A run diverges at the first
sample where a value is not finite, |qdot| > :data:`MAX_JOINT_SPEED` or
|e| > :data:`MAX_ERROR`; it is then reported as ``unstable at t = ...`` and
has no :class:`Metrics` (never NaN).  At the edge: :meth:`SimResult.to_json`
is the run's :class:`RunDocument` (no signals), :meth:`Metrics.to_json` its
figures; both read back with ``from_json``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from acm_design.errors import InputError
from acm_design.files import JsonDocument, finite

MAX_JOINT_SPEED = 100.0  # rad/s: beyond this a run is declared unstable
MAX_ERROR = math.pi  # rad
PAPER_TIMES = {"pe_1": 1.0, "pe_2": 2.0}  # Table 2's P_e(1), P_e(2) [s]


@dataclass(frozen=True)
class Metrics(JsonDocument):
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

    :meth:`to_json` is the documented JSON (these keys; lists for the tuples)
    and :meth:`from_json` reads it back: ``Metrics.from_json(m.to_json()) == m``.
    """

    max_pe: float
    pe_1: float | None
    pe_2: float | None
    horizon: float
    tau_max: tuple
    tau_rms: tuple
    final_states: dict = field(default_factory=dict)
    notes: tuple = ()

    def __post_init__(self):  # typed fields (tuples, lists of floats), not their JSON forms
        for name in ("tau_max", "tau_rms", "notes"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        states = {str(k): list(v) for k, v in self.final_states.items()}
        object.__setattr__(self, "final_states", states)

    def to_json(self) -> dict:
        """The documented JSON: one key per field in order (lists for tuples, plain numbers)."""
        return finite({f.name: getattr(self, f.name) for f in fields(self)})

    @classmethod
    def from_json(cls, data, where: str = "") -> Metrics:
        """The :class:`Metrics` of a document :meth:`to_json` wrote (one-line InputError otherwise).

        Parameters
        ----------
        data : dict
            The document (e.g. the ``metrics`` of ``simulate --json``, parsed).
        where : str
            What it came from, for messages.
        """
        if isinstance(data, dict):
            wrong = [name for name, ok in _metrics_types(data).items() if not ok]
            if wrong:
                raise InputError(
                    f"{where or cls.__name__}: not a Metrics document "
                    f"(wrong value of {', '.join(wrong)})"
                )
        return super().from_json(data, where)


def _metrics_types(data: dict) -> dict:
    """Whether each value of a Metrics document present in ``data`` has its documented type."""
    number = (int, float)
    checks = {
        "max_pe": lambda v: isinstance(v, number),
        "pe_1": lambda v: v is None or isinstance(v, number),
        "pe_2": lambda v: v is None or isinstance(v, number),
        "horizon": lambda v: isinstance(v, number),
        "tau_max": lambda v: isinstance(v, list) and all(isinstance(x, number) for x in v),
        "tau_rms": lambda v: isinstance(v, list) and all(isinstance(x, number) for x in v),
        "final_states": lambda v: (
            isinstance(v, dict) and all(isinstance(x, list) for x in v.values())
        ),
        "notes": lambda v: isinstance(v, list) and all(isinstance(x, str) for x in v),
    }
    return {
        k: ok(data[k]) and not isinstance(data[k], bool) for k, ok in checks.items() if k in data
    }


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


@dataclass(frozen=True)
class RunDocument(JsonDocument):
    """A run as documented JSON: what ``acm-design simulate --json`` reports of it.

    The keys that depend on the run alone (:meth:`SimResult.to_json`); the
    command adds its own around them (delay, step, horizon, design set, the
    paper's values, the continuous run).  A diverged run has ``metrics`` None
    and its time in ``status`` (never NaN).

    Attributes
    ----------
    experiment : str
        The run's name (``ACM/L``).
    status : str
        ``stable`` or ``unstable at t = ... s`` (the first diverged sample).
    delay_mode : str
        ``none`` without delay, ``model``, ``loop``, or ``sampled`` for a
        sampled-data controller.
    method : str
        The controller (``ACM``).
    metrics : dict or None
        :meth:`Metrics.to_json` of a stable run: ``max_pe``, ``pe_1``,
        ``pe_2`` [mm], ``horizon`` [s], ``tau_max``, ``tau_rms`` [N m] per
        joint, ``final_states``, ``notes``; None when unstable.
    friction : dict
        The true arm's joint friction: ``mode`` (``none``, ``viscous``,
        ``coulomb``, ``full``) and ``v_s`` [rad/s] (None without the Coulomb term).
    sampling : dict or None
        A sampled-data run's ``rate_hz`` [Hz], ``period_s`` [s] and
        ``discretization`` (``euler`` or ``rk4``); None for a continuous-time run.
    """

    experiment: str
    status: str
    delay_mode: str
    method: str
    metrics: dict | None
    friction: dict
    sampling: dict | None

    @classmethod
    def from_json(cls, data, where: str = "") -> RunDocument:
        """The document :meth:`SimResult.to_json` wrote (one-line InputError otherwise).

        Parameters
        ----------
        data : dict
            The document (e.g. ``json.loads`` of it).
        where : str
            What it came from, for messages.
        """
        doc = super().from_json(data, where)
        if doc.metrics is not None:  # a wrong metrics document fails here, not later
            Metrics.from_json(doc.metrics, f"{where or cls.__name__}: metrics")
        return doc


@dataclass(frozen=True)
class SimResult:
    """One simulated run (frozen; :meth:`to_json` is its :class:`RunDocument`).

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

    def to_document(self) -> RunDocument:
        """The run as its typed document (:class:`RunDocument`; no signals)."""
        return RunDocument(
            experiment=self.name,
            status=self.status,
            delay_mode=self.delay_mode,
            method=self.method,
            metrics=None if self.metrics is None else self.metrics.to_json(),
            friction=self.friction,
            sampling=self.sampling,
        )

    def to_json(self) -> dict:
        """The run's documented JSON (:class:`RunDocument`): status, metrics, delay mode,
        friction, sampling -- what ``simulate --json`` reports of the run itself."""
        return self.to_document().to_json()
