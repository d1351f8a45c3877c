"""What every reference trajectory does with its CasADi Function: numbers at a time or many.

A reference (the 4-3-4 of :mod:`acm_design.model.trajectory`, the piecewise
polynomials of :mod:`acm_design.model.piecewise`) defines ``function()``,
``trajectory(t) -> (q_d, qdot_d, qddot_d)``; :class:`ReferenceCalls` gives it
the numeric calls, on one Function built once per reference.
"""

from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np

from acm_design.errors import InputError


class ReferenceCalls:
    """``reference(t)`` and ``reference.positions_at(times)`` from its ``function()``."""

    def function(self) -> ca.Function:  # pragma: no cover - every reference defines it
        raise NotImplementedError

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Numeric q_d(t), qdot_d(t), qddot_d(t) [rad, rad/s, rad/s^2; m for a length]."""
        if (
            isinstance(t, bool)
            or not isinstance(t, (int, float, np.floating))
            or not np.isfinite(t)
        ):
            raise InputError(f"t = {t!r}: expected a finite time in seconds")
        return tuple(np.asarray(v).reshape(-1) for v in self._function(float(t)))

    def positions_at(self, times) -> np.ndarray:
        """q_d at each of ``times``, n x len(times): one mapped call."""
        times = np.asarray(times, dtype=float).reshape(-1)
        if not np.all(np.isfinite(times)):
            raise InputError(f"times = {times!r}: expected finite times in seconds")
        return np.asarray(self._function.map(times.size)(times.reshape(1, -1))[0])

    @cached_property
    def _function(self) -> ca.Function:
        return self.function()
