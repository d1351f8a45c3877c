"""The linear compensator (3.9), (3.11) and Remarks 3.4, 3.5.

Remark 3.4: with u = 0, the compensator maps E(s) to Ū(s) - s^2 Q_d(s) by

    G(s) = K1 s + K2 + K3 / (s + alpha)                             (3.23)
    K1 = Kv + gamma I,  K2 = Kp + beta gamma Kv,  K3 = beta gamma (Kp - alpha Kv)   (3.22)

-- a PD controller when gamma = 0 and a PID controller (K_D = K1, K_P = K2,
K_I = K3) when alpha = 0.  The check builds the compensator from (3.9) and
(3.11) as a python-control state-space system with inputs [e; edot] and
compares its frequency response, with edot = s e, to (3.23).

Remark 3.5: for diagonal gains with alpha = 0, beta = 1,
det(sI - A) = prod_i (s^2 + kv_i s + kp_i)(s + gamma).
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from acm_design.analysis.design import Gains, is_diagonal
from acm_design.analysis.error_system import error_system_matrices


def compensator_gains(gains: Gains) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K1, K2, K3 of (3.22)-(3.23)."""
    eye = np.eye(gains.n)
    bg = gains.beta * gains.gamma
    K1 = gains.kv + gains.gamma * eye  # (3.23): K1 = Kv + gamma I
    K2 = gains.kp + bg * gains.kv  # (3.23): K2 = Kp + beta gamma Kv
    K3 = bg * (gains.kp - gains.filter_pole * gains.kv)  # (3.23): K3 = beta gamma (Kp - alpha Kv)
    return K1, K2, K3


def compensator_system(gains: Gains) -> control.StateSpace:
    """(3.9) with u = 0 and the filter (3.11) as a StateSpace from [e; edot].

    State x_f; ``xf' = -alpha xf + Kv edot + Kp e`` (3.11) and output
    ``Ū - qdd_d = Kv edot + Kp e + gamma (edot + beta xf)`` (3.9).
    """
    n = gains.n
    eye = np.eye(n)
    A = -gains.filter_pole * eye  # (3.11)
    B = np.hstack([gains.kp, gains.kv])  # (3.11)
    C = gains.gamma * gains.beta * eye  # (3.9): gamma beta x_f
    D = np.hstack([gains.kp, gains.kv + gains.gamma * eye])  # (3.9): Kp e + (Kv + gamma I) edot
    return control.ss(A, B, C, D)


def compensator_response(gains: Gains, omega) -> np.ndarray:
    """G(j omega) (n x n each) of the system built from (3.9), (3.11), edot = s e."""
    sys = compensator_system(gains)
    n = gains.n
    s = 1j * np.atleast_1d(np.asarray(omega, dtype=float))
    H = np.asarray(sys(s, squeeze=False)).reshape(n, 2 * n, s.size)  # one vectorised evaluation
    return np.moveaxis(H[:, :n, :] + s * H[:, n:, :], 2, 0)  # E -> [E; sE]


def pid_form_response(K1, K2, K3, filter_pole: float, omega) -> np.ndarray:
    """(3.23) ``K1 s + K2 + K3 / (s + alpha)`` at s = j omega."""
    return np.array(
        [K1 * (1j * w) + K2 + K3 / (1j * w + filter_pole) for w in np.atleast_1d(omega)]
    )


@dataclass(frozen=True)
class Remark34:
    """Result of the Remark 3.4 check.

    Attributes
    ----------
    K1, K2, K3 : ndarray
        Gains of (3.23).
    max_relative_error : float
        Largest relative difference of the two frequency responses.
    gains_error : float
        Largest difference between (3.22)'s K1, K2, K3 and those read off the
        state-space system (direct feedthrough and residue at s = -alpha).
    holds : bool
        Both errors below the tolerance.
    pd_limit, pid_limit : dict
        The PD (gamma = 0) and PID (alpha = 0) gains.
    """

    K1: np.ndarray
    K2: np.ndarray
    K3: np.ndarray
    max_relative_error: float
    gains_error: float
    holds: bool
    pd_limit: dict
    pid_limit: dict


def remark_3_4_mismatch(gains: Gains, K1, K2, K3, omega) -> float:
    """Max relative difference between the built compensator and (3.23) with K1..K3."""
    G = compensator_response(gains, omega)
    F = pid_form_response(K1, K2, K3, gains.filter_pole, omega)
    scale = np.maximum(np.abs(G).max(axis=(1, 2)), 1e-300)
    return float((np.abs(G - F).max(axis=(1, 2)) / scale).max())


def system_gains(gains: Gains) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K1, K2, K3 read off the state-space compensator.

    G(s) = D_e + D_ed s + C (s + alpha)^-1 (B_e + B_ed s); with
    (s + alpha)^-1 s = 1 - alpha (s + alpha)^-1 this is
    K1 = D_ed, K2 = D_e + C B_ed, K3 = C (B_e - alpha B_ed).
    """
    sys = compensator_system(gains)
    n = gains.n
    B, C, D = np.asarray(sys.B), np.asarray(sys.C), np.asarray(sys.D)
    Be, Bed, De, Ded = B[:, :n], B[:, n:], D[:, :n], D[:, n:]
    return Ded, De + C @ Bed, C @ (Be - gains.filter_pole * Bed)


def check_remark_3_4(gains: Gains, omega=None, tol: float = 1e-9) -> Remark34:
    """Verify Remark 3.4 for these gains (frequency responses and gains)."""
    omega = np.logspace(-3, 4, 60) if omega is None else omega
    K1, K2, K3 = compensator_gains(gains)
    err = remark_3_4_mismatch(gains, K1, K2, K3, omega)
    S1, S2, S3 = system_gains(gains)
    scale = max(np.abs(K1).max(), np.abs(K2).max(), np.abs(K3).max(), 1e-300)
    gerr = max(np.abs(S1 - K1).max(), np.abs(S2 - K2).max(), np.abs(S3 - K3).max()) / scale
    pd = {"K_D": gains.kv, "K_P": gains.kp}  # gamma = 0: K1 = Kv, K2 = Kp, K3 = 0
    eye = np.eye(gains.n)
    bg = gains.beta * gains.gamma
    pid = {
        "K_D": gains.kv + gains.gamma * eye,
        "K_P": gains.kp + bg * gains.kv,
        "K_I": bg * gains.kp,
    }
    return Remark34(K1, K2, K3, err, float(gerr), bool(err < tol and gerr < tol), pd, pid)


@dataclass(frozen=True)
class Remark35:
    """Result of the Remark 3.5 check (alpha = 0, beta = 1, diagonal gains).

    Attributes
    ----------
    coefficients, expected : ndarray
        Characteristic polynomial of A and prod (s^2 + kv_i s + kp_i)(s + gamma).
    coefficient_error, pole_error : float
        Max relative coefficient difference and max pole distance (relative).
    pole_tolerance : float
        Tolerance of the pole comparison (looser for repeated poles).
    holds : bool
        Both below tolerance.
    """

    coefficients: np.ndarray
    expected: np.ndarray
    coefficient_error: float
    pole_error: float
    pole_tolerance: float
    holds: bool


def remark_3_5_polynomial(kv_diag, kp_diag, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """prod_i (s^2 + kv_i s + kp_i)(s + gamma): coefficients (highest power first) and roots.

    The roots come from the factors in closed form (quadratic formula), so
    repeated roots are exact.
    """
    poly = np.array([1.0])
    roots = []
    for kv, kp in zip(kv_diag, kp_diag, strict=True):
        poly = np.polymul(poly, np.polymul([1.0, kv, kp], [1.0, gamma]))
        disc = np.sqrt(complex(kv * kv - 4 * kp))
        roots += [(-kv + disc) / 2, (-kv - disc) / 2, -gamma]
    return poly, np.array(roots, dtype=complex)


def check_remark_3_5(gains: Gains, tol: float = 1e-9) -> Remark35:
    """Verify Remark 3.5 for the diagonal gains, with alpha = 0 and beta = 1 put into A."""
    kp, kv = gains.kp, gains.kv
    if not (is_diagonal(kp) and is_diagonal(kv)):
        raise ValueError("Remark 3.5 is stated for diagonal Kp and Kv")
    g = Gains(kp=kp, kv=kv, filter_pole=0.0, beta=1.0, gamma=gains.gamma)
    A, _ = error_system_matrices(g)
    poly, roots = remark_3_5_polynomial(np.diag(kv), np.diag(kp), gains.gamma)
    return compare_characteristic(A, poly, roots, tol)


def _sorted(z: np.ndarray) -> np.ndarray:
    return z[np.lexsort((np.round(z.imag, 6), np.round(z.real, 6)))]


def compare_characteristic(A: np.ndarray, poly, roots, tol: float = 1e-9) -> Remark35:
    """Compare det(sI - A) with a polynomial by coefficients and by sorted poles.

    Poles of multiplicity m are computed to about eps^(1/m) only, so the pole
    tolerance is ``max(tol, 10 eps^(1/m))`` (relative); the coefficients are
    compared to ``tol``.
    """
    coeffs = np.poly(A)
    scale = np.maximum(np.abs(poly), 1.0)
    coeff_err = float((np.abs(coeffs - poly) / scale).max())
    ss = control.ss(A, np.zeros((A.shape[0], 1)), np.zeros((1, A.shape[0])), 0)
    p, r = _sorted(np.asarray(control.poles(ss))), _sorted(np.asarray(roots))
    mult = max(int(np.sum(np.abs(r - z) <= 1e-9 * max(1.0, abs(z)))) for z in r)
    pole_tol = max(tol, 10 * np.finfo(float).eps ** (1.0 / mult))
    pole_err = float((np.abs(p - r) / np.maximum(np.abs(r), 1.0)).max())
    return Remark35(
        coeffs, poly, coeff_err, pole_err, pole_tol, bool(coeff_err < tol and pole_err < pole_tol)
    )
