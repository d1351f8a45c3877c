"""A reference trajectory as a piecewise polynomial: through via points, or fitted to samples.

The user's own task, for any number of joints, besides the paper's 4-3-4
(:mod:`acm_design.model.trajectory`):

* :func:`via_points` -- a quintic (C4) or cubic (C2) spline through via points
  with their times, at rest at the first and the last (zero velocity, and zero
  acceleration for the quintic): SciPy's :func:`~scipy.interpolate.make_interp_spline`
  with those end conditions;
* :func:`fitted_samples` -- samples ``t, q1..qn`` (a CSV file's rows, a logged
  or planned motion) smoothed into a quintic B-spline by least squares, with
  knots every ``knot_spacing`` seconds and zero velocity at both ends imposed
  exactly (a constrained least-squares solve).  How far the curve
  departs from the samples is checked: a fit that misses a sample by more
  than ``tolerance`` (samples too rough for the knot spacing, or a motion that
  does not start or end at rest) is refused, naming the joint and the time.

Both give a :class:`PiecewiseTrajectory`: its pieces' coefficients in local
time, built into a CasADi Function the compiled loops evaluate at every step.
Before the first time it rests at the first point; after the last it holds
the last point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
from scipy.interpolate import BSpline, make_interp_spline

from acm_design.errors import InputError
from acm_design.model.dynamics import SX_OPTIONS
from acm_design.model.reference import ReferenceCalls

#: the spline kinds of a via-point file and their degree
DEGREES = {"quintic": 5, "cubic": 3}
#: the shortest interval between two via points or two knots [s]
MIN_SPACING = 1e-3
#: the most pieces a reference may have: each piece is evaluated at every RK4 stage
MAX_PIECES = 400


@dataclass(frozen=True)
class PiecewiseTrajectory(ReferenceCalls):
    """A reference q_d(t) of n joints made of polynomial pieces.

    Attributes
    ----------
    breaks : tuple of float
        Piece boundaries ``t_0 < t_1 < ... < t_m`` [s]; the motion is on
        ``[t_0, t_m]``.
    coefficients : ndarray, shape (m, n, degree + 1)
        Piece k of joint j is ``sum_p c[k, j, p] (t - t_k)^p`` (lowest power first).
    hold_until : float
        End of the experiment horizon [s]; the last point is held after ``t_m``.
    source : str
        Where the data came from.
    kind : str
        ``"quintic"``, ``"cubic"`` or ``"fitted"`` (how the pieces were made).
    units : tuple of str
        Each joint's unit in the file (``"deg"``, ``"rad"``, ``"m"``, ``"mm"``;
        empty: not from a file); the pieces are in rad or m whatever it was.
    """

    breaks: tuple[float, ...]
    coefficients: np.ndarray
    hold_until: float
    source: str = "-"
    kind: str = "quintic"
    units: tuple[str, ...] = ()

    def __post_init__(self):
        c = np.asarray(self.coefficients, dtype=float)
        b = np.asarray(self.breaks, dtype=float)
        if c.ndim != 3 or c.shape[0] != b.size - 1 or b.size < 2:
            raise InputError("piecewise trajectory: coefficients must be (pieces, n, degree+1)")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(b))):
            raise InputError(f"{self.source}: the trajectory's pieces are not finite")
        if not np.isfinite(self.hold_until) or self.hold_until < b[-1]:
            raise InputError(
                f"{self.source}: trajectory hold_until = {self.hold_until!r}: must be >= the "
                f"final time {b[-1]:g}"
            )
        object.__setattr__(self, "coefficients", c)
        object.__setattr__(self, "breaks", tuple(float(x) for x in b))

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.coefficients.shape[1]

    @property
    def times(self) -> tuple[float, ...]:
        """The piece boundaries [s] (the first is the start, the last the end of the motion)."""
        return self.breaks

    @property
    def positions(self) -> np.ndarray:
        """q_d at the piece boundaries [rad or m], one row per boundary."""
        return self.positions_at(self.breaks).T

    def key(self) -> tuple:
        """Everything a compiled reference depends on (its first entry names the kind)."""
        return (
            "piecewise",
            self.breaks,
            tuple(self.coefficients.ravel().tolist()),
            self.coefficients.shape,
            self.hold_until,
        )

    def function(self) -> ca.Function:
        """``trajectory(t) -> (q_d, qdot_d, qddot_d)`` as a named CasADi Function."""
        return piecewise_function(self.key())


@lru_cache(maxsize=32)
def piecewise_function(key: tuple) -> ca.Function:
    """The CasADi reference of a :meth:`PiecewiseTrajectory.key`.

    The piece containing t is selected by indicator sums (SX evaluates every
    branch of an ``if_else`` anyway): the local time and each joint's
    coefficients are ``sum_k [t in piece k] (...)_k``, selected once; the
    derivatives' coefficients follow by constant factors, then one Horner per
    joint and derivative.  Before ``t_0`` it rests at the first point, after
    ``t_m`` it holds the last.
    """
    _kind, breaks, flat, shape, _hold = key
    c = np.asarray(flat, dtype=float).reshape(shape)
    m, n, _ = shape
    t = ca.SX.sym("t")
    b = np.asarray(breaks)
    inside = [
        (t >= b[k]) * (t < b[k + 1]) if k < m - 1 else (t >= b[k]) * (t <= b[k + 1])
        for k in range(m)
    ]
    local = t - sum(float(b[k]) * inside[k] for k in range(m))
    before, after = t < b[0], t > b[-1]
    start = [float(np.polyval(c[0, j, ::-1], 0.0)) for j in range(n)]
    end = [float(np.polyval(c[-1, j, ::-1], b[-1] - b[-2])) for j in range(n)]
    # each joint's coefficients selected once; its derivatives' follow by constant factors
    selected = [
        [sum(float(c[k, j, p]) * inside[k] for k in range(m)) for p in range(c.shape[-1])]
        for j in range(n)
    ]
    out = []
    for derivative in (0, 1, 2):
        rows = []
        for j in range(n):
            coefs = selected[j]
            for _ in range(derivative):
                coefs = [coefs[p] * p for p in range(1, len(coefs))]
            value = 0
            for coef in reversed(coefs):  # Horner in the local time
                value = value * local + coef
            rest0 = start[j] if derivative == 0 else 0.0
            restf = end[j] if derivative == 0 else 0.0
            rows.append(ca.if_else(before, rest0, ca.if_else(after, restf, value)))
        out.append(ca.vertcat(*rows))
    return ca.Function("trajectory", [t], out, ["t"], ["q_d", "qdot_d", "qddot_d"], SX_OPTIONS)


def _pieces(spline: BSpline) -> tuple[np.ndarray, np.ndarray]:
    """(breaks, coefficients (m, n, k+1), lowest power first) of a B-spline.

    The breaks are its distinct knots; piece k's coefficients are the Taylor
    coefficients ``f^(p)(t_k) / p!`` at its left end (a B-spline is a
    polynomial of degree k on each knot interval).
    """
    breaks = np.unique(spline.t[spline.k : spline.t.size - spline.k])
    left = breaks[:-1]
    taylor = [
        spline.derivative(p)(left) / math.factorial(p) if p else spline(left)
        for p in range(spline.k + 1)
    ]  # each (m, n)
    return breaks, np.stack(taylor, axis=-1)


def _check_times(times: np.ndarray, where: str, spacing: float) -> None:
    """At least two finite times, each at least ``spacing`` after the previous (0: increasing)."""
    if times.ndim != 1 or times.size < 2 or not np.all(np.isfinite(times)):
        raise InputError(f"{where}: expected at least 2 finite times [s]")
    gaps = np.diff(times)
    if np.any(gaps <= 0) or np.any(gaps < spacing):
        i = int(np.argmax((gaps <= 0) | (gaps < spacing)))
        need = f"by at least {spacing} s" if spacing else "strictly"
        raise InputError(f"{where}: times {times[i]:g} and {times[i + 1]:g} s must increase {need}")


def via_points(times, positions, kind: str = "quintic", hold_until=None, source="-"):
    """A spline through via points, at rest at the first and the last.

    Parameters
    ----------
    times : array_like, shape (m,)
        Increasing times of the via points [s], m >= 2.
    positions : array_like, shape (m, n)
        Joint positions at those times [rad, or m for a prismatic joint].
    kind : str
        ``"quintic"`` (C4; zero velocity and acceleration at both ends) or
        ``"cubic"`` (C2; zero velocity at both ends).
    hold_until : float, optional
        End of the horizon [s] (default: the last time).
    source : str
        Where the data came from (messages).

    Returns
    -------
    PiecewiseTrajectory
    """
    if kind not in DEGREES:
        raise InputError(f"{source}: kind = {kind!r}: expected one of {', '.join(DEGREES)}, 4-3-4")
    t = np.asarray(times, dtype=float)
    _check_times(t, f"{source}: times", MIN_SPACING)
    q = np.asarray(positions, dtype=float)
    if q.ndim != 2 or q.shape[0] != t.size or q.shape[1] < 1 or not np.all(np.isfinite(q)):
        raise InputError(
            f"{source}: positions: expected {t.size} rows (one per time) of finite joint values"
        )
    rest = [(1, np.zeros(q.shape[1]))] + ([(2, np.zeros(q.shape[1]))] if kind == "quintic" else [])
    spline = make_interp_spline(t, q, k=DEGREES[kind], bc_type=(rest, rest))
    breaks, coeffs = _pieces(spline)
    hold = float(t[-1] if hold_until is None else hold_until)
    return PiecewiseTrajectory(tuple(breaks), coeffs, hold, source=source, kind=kind)


def _knots(t0: float, tf: float, spacing: float, degree: int) -> np.ndarray:
    """A clamped knot vector on [t0, tf] with interior knots about ``spacing`` apart."""
    pieces = max(1, int(round((tf - t0) / spacing)))
    inner = np.linspace(t0, tf, pieces + 1)
    return np.concatenate([[t0] * degree, inner, [tf] * degree])


def fitted_samples(
    samples_t,
    samples_q,
    knot_spacing: float,
    tolerance,
    hold_until=None,
    source="-",
    names=None,
    shown=None,
):
    """Samples smoothed into a quintic B-spline, zero velocity at both ends (module doc).

    Parameters
    ----------
    samples_t : array_like, shape (s,)
        Increasing sample times [s].
    samples_q : array_like, shape (s, n)
        Joint positions at those times [rad or m].
    knot_spacing : float
        About how far apart the spline's knots are [s]: the smoothing (larger
        is smoother; at least a few samples per knot interval).
    tolerance : array_like, shape (n,)
        The largest departure of the curve from a sample accepted, per joint
        (same unit as the samples).
    hold_until : float, optional
        End of the horizon [s] (default: the last sample's time).
    source : str
        The file (messages).
    names : sequence of str, optional
        The joints' column names (messages; default ``q1..qn``).
    shown : tuple, optional
        ``(factors, units)``: each joint's unit in its file and its factor to SI,
        so that a message shows the file's values (default: SI, no unit named).

    Raises
    ------
    InputError
        Too few samples for the knots, or a sample missed by more than the
        tolerance (naming the joint, the time and both values).
    """
    t = np.asarray(samples_t, dtype=float)
    q = np.asarray(samples_q, dtype=float)
    _check_times(t, f"{source}: t", 0.0)
    n = q.shape[1]
    names = list(names or [f"q{j + 1}" for j in range(n)])
    degree = 5
    if not np.isfinite(knot_spacing) or knot_spacing < MIN_SPACING:
        raise InputError(f"{source}: knot_spacing = {knot_spacing!r} s: must be >= {MIN_SPACING}")
    knots = _knots(t[0], t[-1], knot_spacing, degree)
    n_coef = knots.size - degree - 1
    if n_coef - degree > MAX_PIECES:
        raise InputError(
            f"{source}: knot_spacing = {knot_spacing:g} s gives {n_coef - degree} pieces "
            f"(at most {MAX_PIECES}: a larger spacing)"
        )
    if t.size < n_coef:
        raise InputError(
            f"{source}: {t.size} samples for {n_coef} spline coefficients (knot_spacing = "
            f"{knot_spacing:g} s): give more samples or a larger knot_spacing"
        )
    basis = BSpline(knots, np.eye(n_coef), degree)
    B = basis(t)  # (s, n_coef)
    # at rest at both ends, exactly: zero velocity (the run starts at rest; the
    # acceleration may step there, as a torque can)
    C = np.vstack([basis.derivative(1)(x) for x in (t[0], t[-1])])
    kkt = np.block([[B.T @ B, C.T], [C, np.zeros((C.shape[0], C.shape[0]))]])
    rhs = np.vstack([B.T @ q, np.zeros((C.shape[0], n))])
    try:
        coef = np.linalg.solve(kkt, rhs)[:n_coef]
    except np.linalg.LinAlgError:
        raise InputError(
            f"{source}: the samples do not fix the spline (knot_spacing = {knot_spacing:g} s): "
            "give a larger knot_spacing"
        ) from None
    spline = BSpline(knots, coef, degree)
    miss = np.abs(spline(t) - q)
    tol = np.broadcast_to(np.asarray(tolerance, dtype=float), (n,))
    bad = miss > tol
    if np.any(bad):
        i, j = np.unravel_index(np.argmax(np.where(bad, miss / tol, -1.0)), miss.shape)
        factors, units = shown if shown is not None else (np.ones(n), [""] * n)
        f, u = float(factors[j]), f" {units[j]}" if units[j] else ""
        raise InputError(
            f"{source}: {names[j]} at t = {t[i]:g} s: the smoothed reference is "
            f"{spline(t[i])[j] / f:.6g}{u}, the sample {q[i, j] / f:.6g}{u} (off by "
            f"{miss[i, j] / f:.3g} > tolerance {tol[j] / f:.3g}{u}): the samples must start "
            f"and end at rest and be smooth on the scale of knot_spacing = {knot_spacing:g} s"
        )
    breaks, coeffs = _pieces(spline)
    hold = float(t[-1] if hold_until is None else hold_until)
    return PiecewiseTrajectory(tuple(breaks), coeffs, hold, source=source, kind="fitted")
