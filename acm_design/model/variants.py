"""The paper's variants of an arm from its true data, (3.2)-(3.3).

* :func:`round_significant`, :func:`round_link` -- the nominal model's rounding
  rule (Section 4: each inertial parameter rounded in its second significant
  digit);
* :func:`lump_point_mass` -- a point-mass payload merged into a link;
* :func:`parameter_vector` -- the runtime parameter vector of the symbolic
  Functions (layout: :mod:`acm_design.model.params`).
"""

from __future__ import annotations

from dataclasses import replace
from decimal import ROUND_HALF_UP, Decimal

import numpy as np

from acm_design.errors import InputError
from acm_design.limits import check_number
from acm_design.model.params import Link


def round_significant(value: float, digits: int) -> float:
    """Round ``value`` to ``digits`` significant decimal digits, half away from zero.

    This is the nominal model's rounding rule (Section 4: "rounding off each
    value of the true inertial parameters in its second significant digit").
    It works on the shortest decimal representation of the float, so
    ``round_significant(0.0125, 2) == 0.013`` (not the binary-rounding 0.012).

    Parameters
    ----------
    value : float
        Number to round; zero stays zero.
    digits : int
        Significant digits to keep (>= 1).
    """
    if isinstance(digits, bool) or not isinstance(digits, int):
        raise InputError(f"digits = {digits!r}: expected a whole number of significant digits")
    check_number(digits, "digits")
    if value == 0.0:
        return 0.0
    dec = Decimal(repr(float(value)))
    quantum = Decimal(1).scaleb(dec.adjusted() - digits + 1)
    return float(dec.quantize(quantum, rounding=ROUND_HALF_UP))


def round_link(link: Link, digits: int) -> Link:
    """Round a link's inertial parameters (mass, com, inertia entries, Jm).

    Geometry (a, d, alpha), the gear ratio and the joint limits are kept.
    """
    r = lambda x: round_significant(x, digits)  # noqa: E731
    return replace(
        link,
        mass=r(link.mass),
        com=tuple(r(c) for c in link.com),
        inertia=tuple(tuple(r(x) for x in row) for row in link.inertia),
        motor_inertia=r(link.motor_inertia),
    )


def lump_point_mass(link: Link, mass: float, point) -> Link:
    """Merge a point mass rigidly into a link (parallel-axis theorem).

    Parameters
    ----------
    link : Link
        The carrying link.
    mass : float
        Point mass [kg], >= 0.
    point : array_like
        Its position in the link frame [m].

    Returns
    -------
    Link
        The composite body: total mass, combined centre of mass and the
        inertia about that centre of mass.
    """
    if mass == 0.0:
        return link
    p = np.asarray(point, dtype=float)
    c = np.asarray(link.com)
    total = link.mass + mass
    com = (link.mass * c + mass * p) / total

    def shift(m, r):
        return m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))

    inertia = np.asarray(link.inertia) + shift(link.mass, c - com) + shift(mass, p - com)
    return replace(
        link,
        mass=total,
        com=tuple(float(x) for x in com),
        inertia=tuple(tuple(float(x) for x in row) for row in inertia),
    )


def parameter_vector(links, active, armature: bool) -> np.ndarray:
    """The runtime parameter vector of the symbolic Functions (layout in module doc)."""
    arm = [links[j].motor_inertia * links[j].gear_ratio ** 2 if armature else 0.0 for j in active]
    return np.concatenate([np.concatenate([lk.vector() for lk in links]), np.asarray(arm)])
