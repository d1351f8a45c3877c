"""The 4-3-4 joint-interpolated reference trajectory of Section 4.

Each joint follows three polynomial pieces through four points
``t0 < t1 < t2 < tf`` (start, lift-off, set-down, end):

* h1 on [t0, t1]: quartic (lift-off),
* h2 on [t1, t2]: cubic (travel),
* h3 on [t2, tf]: quartic (set-down),

14 coefficients per joint fixed by 14 conditions: the positions at the four
points (h1, h2 and h3 at their ends: 6), zero velocity and acceleration at t0
and tf (4), and continuity of velocity and acceleration at t1 and t2 (4).
Before t0 the trajectory rests at the start point, after tf it holds the end
point (the paper holds until 2 s).  The data -- points and times -- live in
``models/paper_trajectory.toml`` (read by :mod:`acm_design.model.trajectory_files`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from acm_design.errors import InputError
from acm_design.model.dynamics import SX_OPTIONS
from acm_design.model.reference import ReferenceCalls

# polynomial degree of the three pieces
DEGREES = (4, 3, 4)
MIN_SPACING = 1e-3  # s between via points: closer ones make the 14-condition solve singular


def _row(s: float, degree: int, derivative: int) -> np.ndarray:
    """Coefficients of d^k/ds^k sum_j c_j s^j at s (local time), length degree+1."""
    row = np.zeros(degree + 1)
    for j in range(derivative, degree + 1):
        factor = 1.0
        for k in range(derivative):
            factor *= j - k
        row[j] = factor * s ** (j - derivative)
    return row


def solve_434(times, positions) -> list[np.ndarray]:
    """Coefficients of the 4-3-4 pieces for every joint.

    Parameters
    ----------
    times : array_like, shape (4,)
        t0 < t1 < t2 < tf [s].
    positions : array_like, shape (4, n)
        Joint positions at those times (any unit; the pieces share it).

    Returns
    -------
    list of ndarray
        Per piece an array (n, degree+1) of coefficients in the piece's local
        time ``s = t - t_start`` (lowest power first).
    """
    t = np.asarray(times, dtype=float)
    pos = np.asarray(positions, dtype=float)
    durations = np.diff(t)
    offsets = np.cumsum([0] + [d + 1 for d in DEGREES])  # column offset of each piece
    A = np.zeros((14, 14))
    rhs_rows = []  # (row index, which point) for the position conditions
    r = 0

    def put(piece, s, derivative):
        nonlocal r
        A[r, offsets[piece] : offsets[piece + 1]] += _row(s, DEGREES[piece], derivative)

    # positions: each piece at both of its ends (6 conditions)
    for piece in range(3):
        for end, point in ((0.0, piece), (durations[piece], piece + 1)):
            put(piece, end, 0)
            rhs_rows.append((r, point))
            r += 1
    # rest at the start and at the end (4 conditions)
    for derivative in (1, 2):
        put(0, 0.0, derivative)
        r += 1
        put(2, durations[2], derivative)
        r += 1
    # continuity of velocity and acceleration at t1 and t2 (4 conditions)
    for junction in (0, 1):
        for derivative in (1, 2):
            put(junction, durations[junction], derivative)
            A[r, offsets[junction + 1] : offsets[junction + 2]] -= _row(
                0.0, DEGREES[junction + 1], derivative
            )
            r += 1
    rhs = np.zeros((14, pos.shape[1]))
    for row, point in rhs_rows:
        rhs[row] = pos[point]
    coeffs = np.linalg.solve(A, rhs).T  # (n, 14)
    return [coeffs[:, offsets[k] : offsets[k + 1]] for k in range(3)]


def _poly(c, s, derivative):
    """Evaluate the derivative of sum_j c_j s^j symbolically (Horner on derivative coefficients)."""
    degree = len(c) - 1
    value = 0
    for j in range(degree, derivative - 1, -1):
        factor = 1.0
        for k in range(derivative):
            factor *= j - k
        value = value * s + factor * float(c[j])
    return value


@dataclass(frozen=True)
class Trajectory(ReferenceCalls):
    """A 4-3-4 trajectory for n joints.

    Attributes
    ----------
    times : tuple of float
        t0, t1 (lift-off), t2 (set-down), tf [s].
    positions : ndarray, shape (4, n)
        Joint positions at those times [rad].
    hold_until : float
        End of the experiment horizon [s]; the end point is held after tf.
    source : str
        Where the data came from.
    units : tuple of str
        Each joint's unit in the file (``"deg"``, ``"rad"``, ``"m"``, ``"mm"``;
        empty: not from a file); the positions are in rad or m whatever it was.
    """

    times: tuple[float, float, float, float]
    positions: np.ndarray
    hold_until: float
    source: str = "-"
    units: tuple[str, ...] = ()

    def __post_init__(self):
        where = "trajectory" if self.source == "-" else f"{Path(self.source).name}: trajectory"
        t = np.asarray(self.times, dtype=float)
        if t.shape != (4,) or not np.all(np.isfinite(t)):
            raise InputError(f"{where} times = {list(self.times)}: expected 4 finite numbers")
        if np.any(np.diff(t) < MIN_SPACING):
            raise InputError(
                f"{where} times = {t.tolist()}: must increase by at least {MIN_SPACING} s "
                "from point to point"
            )
        pos = np.asarray(self.positions, dtype=float)
        if pos.ndim != 2 or pos.shape[0] != 4 or not np.all(np.isfinite(pos)):
            raise InputError(
                f"{where} positions: expected 4 rows (one per point) of finite numbers"
            )
        if not np.isfinite(self.hold_until) or self.hold_until < t[-1]:
            raise InputError(
                f"{where} hold_until = {self.hold_until!r}: must be >= the final time {t[-1]}"
            )
        object.__setattr__(self, "positions", pos)

    def key(self) -> tuple:
        """``(times, positions, hold_until)``: everything a compiled reference depends on."""
        return (self.times, tuple(map(tuple, self.positions.tolist())), self.hold_until)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.positions.shape[1]

    @property
    def kind(self) -> str:
        """``"4-3-4"``: how the pieces are made (as a trajectory file's ``kind``)."""
        return "4-3-4"

    @property
    def coefficients(self) -> list[np.ndarray]:
        """Per-piece coefficient arrays (see :func:`solve_434`)."""
        return solve_434(self.times, self.positions)

    def function(self) -> ca.Function:
        """``trajectory(t) -> (q_d, qdot_d, qddot_d)`` as a named CasADi Function.

        Before t0 it rests at the start point; after tf it holds the end point.
        Built once per :meth:`key` in a process (a Function is immutable: every
        caller may share it).
        """
        return reference_434(self.key())


@lru_cache(maxsize=32)
def reference_434(key: tuple) -> ca.Function:
    """:meth:`Trajectory.function` of a :meth:`Trajectory.key` (the piecewise (4-3-4) reference)."""
    times, positions, _hold = key
    positions = np.array(positions, dtype=float)
    n = positions.shape[1]
    t = ca.SX.sym("t")
    pieces = solve_434(times, positions)
    t0, t1, t2, tf = times
    starts = (t0, t1, t2)
    out = []
    for derivative in (0, 1, 2):
        rows = []
        for j in range(n):
            vals = [_poly(pieces[k][j], t - starts[k], derivative) for k in range(3)]
            rest0 = float(positions[0, j]) if derivative == 0 else 0.0
            restf = float(positions[3, j]) if derivative == 0 else 0.0
            expr = ca.if_else(
                t < t0,
                rest0,
                ca.if_else(
                    t < t1,
                    vals[0],
                    ca.if_else(t < t2, vals[1], ca.if_else(t <= tf, vals[2], restf)),
                ),
            )
            rows.append(expr)
        out.append(ca.vertcat(*rows))
    names = ["q_d", "qdot_d", "qddot_d"]
    return ca.Function("trajectory", [t], out, ["t"], names, SX_OPTIONS)
