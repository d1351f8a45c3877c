"""Theorem 2.1: the constants (2.11)-(2.16) and the envelopes (2.17)-(2.20).

Given the design parameters (eps, leakage lambda, L), the Lyapunov data (P, Q)
and the uncertainty constants (c, theta), Theorem 2.1 bounds the error state x
and the parameter error theta_tilde = theta_hat - theta for all t >= t0.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from acm_design.errors import InputError


@dataclass(frozen=True)
class TheoremBounds:
    """Constants of Theorem 2.1.

    Attributes
    ----------
    l_min, l_max : float
        l_m, l_M of (2.11).
    mu : float
        (2.12).
    eps_bar : float
        epsilon-bar of (2.13).
    d0, d1, d2 : float
        (2.14)-(2.16): d1 bounds ||x|| and d2 bounds ||theta_tilde|| ultimately.
    simplified : bool
        Whether lambda_m(P^-1 Q) >= lambda, where (2.19)-(2.20) apply.
    d1_simplified, d2_simplified : float or None
        (2.19), (2.20) when ``simplified``.
    """

    l_min: float
    l_max: float
    mu: float
    eps_bar: float
    d0: float
    d1: float
    d2: float
    simplified: bool
    d1_simplified: float | None
    d2_simplified: float | None

    def to_json(self) -> dict:
        """Plain-dict form."""
        return asdict(self)


def theorem_bounds(
    eps: float,
    leakage: float,
    L: np.ndarray,
    lambda_min_P: float,
    lambda_min_PinvQ: float,
    c: float,
    theta,
) -> TheoremBounds:
    """Constants (2.11)-(2.16) and, when they apply, (2.19)-(2.20).

    Parameters
    ----------
    eps : float
        epsilon of (2.9), > 0.
    leakage : float
        lambda of (2.7), > 0.
    L : ndarray
        Adaptation gain of (2.7), positive definite.
    lambda_min_P, lambda_min_PinvQ : float
        lambda_m(P) and lambda_m(P^-1 Q) of the Lyapunov solution.
    c : float
        Constant of Assumptions 2.2 / 3.1, in (0, 1].
    theta : array_like
        Bound parameters of (2.4) / Lemma 3.2.
    """
    if eps <= 0 or leakage <= 0:
        raise InputError(f"eps = {eps!r}, leakage = {leakage!r}: both must be > 0 (Section 2)")
    if not 0 < c <= 1:
        raise InputError(f"c = {c!r}: Assumption 3.1 needs c in (0, 1)")
    l_eig = np.linalg.eigvalsh(np.asarray(L, float))
    l_min, l_max = float(l_eig.min()), float(l_eig.max())  # (2.11)
    th2 = float(np.dot(theta, theta))
    mu = 0.5 * min(lambda_min_PinvQ, leakage)  # (2.12)
    eps_bar = c * (eps / 4 + leakage * th2 / (2 * l_min))  # (2.13)
    d0 = np.sqrt(eps_bar / (mu * max(lambda_min_P, c / l_min)))  # (2.14)
    d1 = np.sqrt(eps_bar / (mu * lambda_min_P))  # (2.15)
    d2 = np.sqrt(l_max * eps_bar / (c * mu))  # (2.16)
    simplified = lambda_min_PinvQ >= leakage
    d1s = d2s = None
    if simplified:
        d1s = float(np.sqrt(c / lambda_min_P * (eps / (2 * leakage) + th2 / l_min)))  # (2.19)
        d2s = float(np.sqrt(eps * l_max / (2 * leakage) + l_max / l_min * th2))  # (2.20)
    return TheoremBounds(
        l_min=l_min,
        l_max=l_max,
        mu=float(mu),
        eps_bar=float(eps_bar),
        d0=float(d0),
        d1=float(d1),
        d2=float(d2),
        simplified=bool(simplified),
        d1_simplified=d1s,
        d2_simplified=d2s,
    )


def envelope(bound: float, d0: float, mu: float, z0_norm: float, t, t0: float = 0.0) -> np.ndarray:
    """The right-hand side of (2.17) (``bound = d1``) or (2.18) (``bound = d2``).

    Parameters
    ----------
    bound : float
        d1 for ||x(t)||, d2 for ||theta_tilde(t)||.
    d0, mu : float
        (2.14), (2.12).
    z0_norm : float
        ||z(t0)|| with z = [x; theta_tilde].
    t : array_like
        Times >= t0.
    """
    t = np.asarray(t, dtype=float)
    if z0_norm <= d0:
        return np.full_like(t, bound)  # (2.17)/(2.18), first case
    return bound * np.sqrt(1 + (z0_norm**2 / d0**2 - 1) * np.exp(-2 * mu * (t - t0)))  # second case
