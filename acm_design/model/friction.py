"""Joint friction of the true arm: viscous and Coulomb, referred to the link side.

Friction is *not* part of the paper's model (3.1): the nominal model the
controllers use never has it.  It is a property of the simulated (true) arm
only, off by default (mode ``none``); with it the true arm's torque equation
reads ``D(q) qddot + C(q, qdot) qdot + g(q) + tau_f(qdot) = tau``.

The ``[friction]`` table of a model file holds the motor-side coefficients of
the active joints (in joint order), as roboticstoolbox keeps them per link
(``B``, ``Tc = [Tc+, Tc-]``):

* ``B`` [N m s/rad] -- viscous friction at the motor;
* ``Tc_plus`` >= 0, ``Tc_minus`` <= 0 [N m] -- Coulomb friction at the motor
  for positive / negative joint velocity;
* ``v_s`` [rad/s] -- the velocity scale of the smooth sign (default
  :data:`DEFAULT_VS`);
* ``source`` -- a provenance note (text).

They are referred to the link side exactly as roboticstoolbox's
``Link.friction`` does (viscous by ``G^2``, Coulomb by ``|G|``), with
roboticstoolbox's sign flipped (it returns the torque *acting on* the joint,
``-tau_f``)::

    tau_f = B G^2 qdot + |G| [ (Tc+ - Tc-)/2 s + (Tc+ + Tc-)/2 s^2 ],   s = tanh(qdot / v_s)

The bracket is a smooth sign: it is ``Tc+`` for ``s -> 1``, ``Tc-`` for
``s -> -1`` and 0 at rest (no stiction), and ``tau_f qdot >= 0`` for every
qdot (friction only dissipates) when ``B >= 0``, ``Tc+ >= 0 >= Tc-``.  For
``|qdot| >= 20 v_s``, ``1 - |s| < 1e-17``: roboticstoolbox's discontinuous
value to rounding.

Modes (:data:`FRICTION_MODES`): ``none``, ``viscous`` (B only), ``coulomb``
(Tc only), ``full`` (both).  The runtime input of :func:`friction_function`
(:func:`friction_vector`) is, for n active joints::

    [B G^2 (n), |G| Tc+ (n), |G| Tc- (n), 1 / v_s]          (3 n + 1 entries)

with the coefficients a mode leaves out set to zero; mode ``none`` is all
zeros (so a caller that omits the input, which CasADi fills with zeros, gets
no friction), and then ``tau_f`` is exactly zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from functools import lru_cache

import casadi as ca
import numpy as np

from acm_design.errors import InputError
from acm_design.limits import check_number


class FrictionMode(str, Enum):
    """Joint friction of the true arm (never of the controllers' nominal model).

    ``none`` is the paper's (3.1); ``viscous`` the term B only, ``coulomb`` the
    term Tc only, ``full`` both.  A member equals its text (``FrictionMode.FULL ==
    "full"``), so files, options and JSON keep the text; :meth:`parse` is the one
    check of a mode given by a user.
    """

    NONE = "none"
    VISCOUS = "viscous"
    COULOMB = "coulomb"
    FULL = "full"

    @classmethod
    def parse(cls, value, label: str = "") -> FrictionMode:
        """The mode ``value`` names, else a one-line InputError (``label`` names the field)."""
        try:
            return cls(value)
        except ValueError:
            where = f"{label} = {value!r}: friction mode" if label else f"friction mode {value!r}"
            raise InputError(f"{where} unknown (known: {', '.join(FRICTION_MODES)})") from None

    @property
    def viscous(self) -> bool:
        """Whether the mode has the viscous term B G^2 qdot."""
        return self in (FrictionMode.VISCOUS, FrictionMode.FULL)

    @property
    def coulomb(self) -> bool:
        """Whether the mode has the Coulomb term (the one its v_s shapes)."""
        return self in (FrictionMode.COULOMB, FrictionMode.FULL)


FRICTION_MODES = tuple(m.value for m in FrictionMode)
FRICTION_FIELDS = ("B", "Tc_plus", "Tc_minus", "v_s", "source")
DEFAULT_VS = 0.01
"""rad/s: the smooth sign's velocity scale when the file gives none.

It trades fidelity for step size: the Coulomb term reaches 99.5 % of its
value at 3 v_s = 0.03 rad/s (1.3 % of the paper trajectory's peak joint speed,
2.3 rad/s), while its slope at rest, ``|G| (Tc+ - Tc-) / (2 v_s)``, keeps RK4 at
the default step h = 0.5 ms a factor 6 inside its stability limit (PUMA 560
along the paper's trajectory: h max eig(D^-1 S) = 0.46 of 2.785;
:func:`check_step` refuses v_s below ~1.7e-3 rad/s at that step).
"""
BOUND = 1e3  # |B| [N m s/rad] and |Tc| [N m] at the motor (PUMA 560: <= 0.44)
RK4_LIMIT = 2.785
"""h |lambda| of RK4's stability boundary on the negative real axis."""


@dataclass(frozen=True)
class FrictionData:
    """The ``[friction]`` table of a model file (motor side, active joints in order).

    Attributes
    ----------
    B : tuple of float
        Viscous friction at the motor [N m s/rad], >= 0.
    Tc_plus, Tc_minus : tuple of float
        Coulomb friction at the motor for qdot > 0 (>= 0) and qdot < 0 (<= 0) [N m].
    v_s : float
        Velocity scale of the smooth sign ``tanh(qdot / v_s)`` [rad/s].
    source : str
        Provenance note.
    """

    B: tuple[float, ...]
    Tc_plus: tuple[float, ...]
    Tc_minus: tuple[float, ...]
    v_s: float = DEFAULT_VS
    source: str = "-"


def _entries(table: dict, key: str, n: int, where: str, sign: int) -> tuple[float, ...]:
    """``n`` finite numbers of the given sign (+1: >= 0, -1: <= 0), else a one-line InputError."""
    label = f"{where}.{key}"
    if key not in table:
        raise InputError(f"{where}: missing field '{key}'")
    value = table[key]
    if (
        not isinstance(value, list)
        or len(value) != n
        or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in value)
    ):
        raise InputError(f"{label} = {value!r}: expected a list of {n} numbers (one per joint)")
    if not all(math.isfinite(x) for x in value):
        raise InputError(f"{label} = {value!r}: entries must be finite")
    if any(sign * x < 0 for x in value):
        raise InputError(f"{label} = {value!r}: entries must be {'>=' if sign > 0 else '<='} 0")
    if any(abs(x) > BOUND for x in value):
        raise InputError(f"{label} = {value!r}: |entries| must be <= {BOUND:g} (motor side)")
    return tuple(float(x) for x in value)


def parse_friction(table: dict, where: str, n: int) -> FrictionData | None:
    """Validate a model file's ``[friction]`` table (its keys are checked by the caller).

    Parameters
    ----------
    table : dict
        The table (empty: the file has none).
    where : str
        Prefix of messages (``"puma560.toml: friction"``).
    n : int
        Number of active joints (the length of every list).

    Returns
    -------
    FrictionData or None
        None for an empty table.

    Raises
    ------
    InputError
        One line naming the field and the value.
    """
    if not table:
        return None
    source = table.get("source", "-")
    if not isinstance(source, str) or not source.strip():
        raise InputError(f"{where}.source = {source!r}: expected a provenance note (text)")
    return FrictionData(
        B=_entries(table, "B", n, where, +1),
        Tc_plus=_entries(table, "Tc_plus", n, where, +1),
        Tc_minus=_entries(table, "Tc_minus", n, where, -1),
        v_s=check_number(table.get("v_s", DEFAULT_VS), "friction_vs", f"{where}.v_s"),
        source=source,
    )


def check_mode(mode, label: str = "") -> str:
    """``mode`` if it is one of :data:`FRICTION_MODES`, else a one-line InputError
    (:meth:`FrictionMode.parse`); the text, as files and JSON keep it."""
    return FrictionMode.parse(mode, label).value


def friction_vector(
    data: FrictionData | None, gear_ratios, mode: str, v_s: float | None = None
) -> np.ndarray:
    """The runtime input of :func:`friction_function` for a mode (layout in the module doc).

    Parameters
    ----------
    data : FrictionData or None
        The model file's coefficients (None: the file has no ``[friction]``).
    gear_ratios : sequence of float
        G of the active joints (the sign is a direction convention: ``|G|`` is used).
    mode : str
        One of :data:`FRICTION_MODES`.
    v_s : float, optional
        Velocity scale of the smooth sign [rad/s] (default: the file's).

    Raises
    ------
    InputError
        Unknown mode, a bad v_s, or friction asked of a file without ``[friction]``.
    """
    mode = FrictionMode.parse(mode)
    gear = np.abs(np.asarray(gear_ratios, dtype=float))
    n = gear.size
    if v_s is not None:
        v_s = check_number(v_s, "friction_vs", "friction v_s")
    out = np.zeros(3 * n + 1)
    if mode is FrictionMode.NONE:
        return out
    if data is None:
        raise InputError(
            f"friction mode {mode.value!r}: the model file has no [friction] table "
            "(B, Tc_plus, Tc_minus)"
        )
    if mode.viscous:
        out[:n] = np.asarray(data.B) * gear**2
    if mode.coulomb:
        out[n : 2 * n] = np.asarray(data.Tc_plus) * gear
        out[2 * n : 3 * n] = np.asarray(data.Tc_minus) * gear
        out[3 * n] = 1.0 / (data.v_s if v_s is None else v_s)
    return out


@lru_cache(maxsize=8)
def friction_function(n: int) -> ca.Function:
    """``joint_friction(qdot, friction) -> tau_f`` [N m] (SX; formula in the module doc).

    ``friction`` is the (3 n + 1)-vector of :func:`friction_vector`; call by
    name: ``friction_function(3)(qdot=qd, friction=f)["tau_f"]``.
    """
    qd = ca.SX.sym("qdot", n)
    f = ca.SX.sym("friction", 3 * n + 1)
    viscous, plus, minus, inv_vs = f[:n], f[n : 2 * n], f[2 * n : 3 * n], f[3 * n]
    s = ca.tanh(qd * inv_vs)
    coulomb = 0.5 * (plus - minus) * s + 0.5 * (plus + minus) * s**2
    return ca.Function(
        "joint_friction", [qd, f], [viscous * qd + coulomb], ["qdot", "friction"], ["tau_f"]
    )


def rest_slope(vector) -> np.ndarray:
    """d tau_f / d qdot at qdot = 0 per joint [N m s/rad]: ``B G^2 + |G| (Tc+ - Tc-) / (2 v_s)``."""
    f = np.asarray(vector, dtype=float)
    n = (f.size - 1) // 3
    return f[:n] + 0.5 * (f[n : 2 * n] - f[2 * n : 3 * n]) * f[3 * n]


def check_step(vector, inertias, step: float, v_s: float | None) -> None:
    """Refuse a friction that makes the fixed-step RK4 unstable at rest (one-line InputError).

    At rest the friction acts as the damping ``qddot = -D(q)^-1 S qdot`` with
    ``S = diag(`` :func:`rest_slope` ``)``; RK4 is unstable once
    ``h max eig(D^-1 S)`` exceeds :data:`RK4_LIMIT`, whatever the controller
    does (a false "unstable at t = ..." of the closed loop).

    Parameters
    ----------
    vector : array_like
        The friction input (:func:`friction_vector`).
    inertias : sequence of ndarray
        D(q) at the configurations the arm passes (e.g. along the reference).
    step : float
        RK4 step h [s].
    v_s : float or None
        The smooth sign's velocity scale in effect (for the message).
    """
    slope = rest_slope(vector)
    if not slope.any():
        return
    stacked = np.asarray(inertias, dtype=float)  # (configurations, n, n): one batched solve
    rate = float(np.max(np.linalg.eigvals(np.linalg.solve(stacked, np.diag(slope))).real))
    if step * rate > RK4_LIMIT:
        larger = "" if v_s is None else f" or v_s >= ~{v_s * step * rate / RK4_LIMIT:.2g} rad/s"
        raise InputError(
            f"friction (v_s = {v_s} rad/s) is too stiff for the step h = {step:g} s: RK4 "
            f"is unstable at rest unless h <= {RK4_LIMIT / rate:.3g} s{larger}"
        )
