"""The error system (3.16)-(3.17), its poles (Assumption 2.1) and P of (2.5).

The tracking-error state is ``x = [e, edot, x_f]`` (3n entries) and

    xdot = A x + B {[I + E] u + v}                                    (3.16)

with A, B of (3.17).  python-control checks A's poles; SciPy solves the
Lyapunov equation ``A^T P + P A = -Q`` (2.5) (the solver python-control's
``lyap`` uses without slycot).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from acm_design.analysis.design import Gains
from acm_design.errors import InputError


def error_system_matrices(gains: Gains) -> tuple[np.ndarray, np.ndarray]:
    """A and B of (3.17) for the gains of (3.9), (3.11).

    Parameters
    ----------
    gains : Gains
        K_p, K_v, filter pole alpha, beta and gamma.

    Returns
    -------
    A : ndarray (3n, 3n)
        ``[[0, I, 0], [-Kp, -(Kv + gamma I), -beta gamma I], [Kp, Kv, -alpha I]]``.
    B : ndarray (3n, n)
        ``[0; I; 0]``.
    """
    n = gains.n
    eye, zero = np.eye(n), np.zeros((n, n))
    g, b, a = gains.gamma, gains.beta, gains.filter_pole
    A = np.block(
        [
            [zero, eye, zero],
            [-gains.kp, -(gains.kv + g * eye), -b * g * eye],  # (3.17), row of (3.13)
            [gains.kp, gains.kv, -a * eye],  # (3.17), row of (3.11)
        ]
    )
    B = np.vstack([zero, eye, zero])  # (3.17)
    return A, B


def error_system(gains: Gains):
    """(3.16) as a ``control.StateSpace`` from u to the full state x."""
    import control  # here, not at import: a simulation needs none of python-control

    A, B = error_system_matrices(gains)
    return control.ss(A, B, np.eye(A.shape[0]), np.zeros(B.shape))


@dataclass(frozen=True)
class PoleCheck:
    """Assumption 2.1: every eigenvalue of A has a negative real part.

    Attributes
    ----------
    poles : ndarray
        Eigenvalues of A, sorted by real part then imaginary part.
    max_real : float
        Stability margin: the largest real part (negative when it holds).
    holds : bool
        Whether Assumption 2.1 holds.
    """

    poles: np.ndarray
    max_real: float
    holds: bool


def check_poles(gains: Gains) -> PoleCheck:
    """Poles of A with ``control.poles`` and the check of Assumption 2.1."""
    import control

    poles = np.asarray(control.poles(error_system(gains)), dtype=complex)
    # round-off imaginary parts of real poles (1e-13 for repeated roots) are noise
    noise = np.abs(poles.imag) <= 1e-9 * np.maximum(1.0, np.abs(poles.real))
    poles = np.where(noise, poles.real + 0j, poles)
    poles = poles[np.lexsort((poles.imag, poles.real))]
    max_real = float(poles.real.max())
    return PoleCheck(poles=poles, max_real=max_real, holds=max_real < 0)


def hurwitz_hints(gains: Gains) -> list[str]:
    """Why A may fail Assumption 2.1: the gain conditions of (3.9)-(3.11) that do not hold."""
    hints = []
    for name, mat in (("Kp", gains.kp), ("Kv", gains.kv)):
        sym = 0.5 * (mat + mat.T)
        if np.linalg.eigvalsh(sym).min() <= 0:
            hints.append(f"{name} must be positive definite")
    if gains.filter_pole == 0 and gains.beta * gains.gamma == 0:
        hints.append("alpha + beta*gamma must be > 0")
    return hints


def require_hurwitz(gains: Gains) -> PoleCheck:
    """:func:`check_poles`, raising a one-line InputError if Assumption 2.1 fails."""
    result = check_poles(gains)
    if not result.holds:
        hints = hurwitz_hints(gains)
        hint = f" ({'; '.join(hints)})" if hints else ""
        raise InputError(
            f"Assumption 2.1 fails: A has an eigenvalue with real part {result.max_real:+.4g}{hint}"
        )
    gains.check_positive_definite()
    return result


@dataclass(frozen=True)
class LyapunovSolution:
    """P of the Lyapunov equation (2.5) and the eigenvalues Theorem 2.1 uses.

    Attributes
    ----------
    P : ndarray
        Symmetric positive-definite solution of ``A^T P + P A = -Q``.
    residual : float
        ``||A^T P + P A + Q||`` (spectral norm).
    lambda_min_P, lambda_max_P : float
        lambda_m(P), lambda_M(P).
    lambda_min_PinvQ : float
        lambda_m(P^-1 Q) (smallest real part).
    """

    P: np.ndarray
    residual: float
    lambda_min_P: float
    lambda_max_P: float
    lambda_min_PinvQ: float


def lyapunov_p(A: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """P of (2.5) ``A^T P + P A = -Q`` from its Kronecker form, by NumPy's LU solve.

    With column-major ``vec``, ``vec(A^T P) = (I kron A^T) vec(P)`` and
    ``vec(P A) = (A^T kron I) vec(P)``, so (2.5) is the linear system
    ``(I kron A^T + A^T kron I) vec(P) = -vec(Q)`` of size (3n)^2; it is
    regular exactly when no two eigenvalues of A sum to zero, which a Hurwitz A
    (Assumption 2.1) guarantees.

    Parameters
    ----------
    A, Q : ndarray (m, m)
        A of (3.17) and Q of (2.5).

    Returns
    -------
    ndarray (m, m)
        P (symmetric to round-off).
    """
    A = np.ascontiguousarray(A, dtype=float)
    Q = np.ascontiguousarray(Q, dtype=float)
    return _kronecker_solution(A.shape, A.tobytes(), Q.tobytes()).copy()


@lru_cache(maxsize=64)
def _kronecker_solution(shape: tuple, a_bytes: bytes, q_bytes: bytes) -> np.ndarray:
    """:func:`lyapunov_p` of the bytes of A and Q, kept: the solve costs O((3n)^6).

    Every run of the ACM solves (2.5) for its parameter P
    (:meth:`~acm_design.controllers.acm.ACM.parameter_values`); for the 7-joint
    Panda the 441 x 441 solve took about 35 ms, more than the compiled run
    itself.  The same A and Q give the same P to the last bit, solved once.
    """
    m = shape[0]
    A = np.frombuffer(a_bytes, dtype=float).reshape(shape)
    Q = np.frombuffer(q_bytes, dtype=float).reshape(shape)
    eye = np.eye(m)
    kronecker = np.kron(eye, A.T) + np.kron(A.T, eye)
    vec_p = np.linalg.solve(kronecker, -Q.reshape(-1, order="F"))
    return vec_p.reshape(m, m, order="F")


def solve_lyapunov(A: np.ndarray, Q: np.ndarray) -> LyapunovSolution:
    """Solve (2.5) ``A^T P + P A = -Q`` for P (:func:`lyapunov_p`), checked.

    NumPy only, so that a simulation imports neither python-control nor SciPy
    (SciPy's import alone is ~0.3 s of a cold ``acm-design table``).  The
    residual is checked here, and the analysis' tests compare P with
    python-control's ``lyap`` (SciPy's Bartels-Stewart solver) to 1e-10.

    Raises
    ------
    InputError
        If A is not Hurwitz (Assumption 2.1) or the solution is not symmetric
        positive definite.
    """
    worst = float(np.linalg.eigvals(A).real.max())
    if worst >= 0:  # no P > 0 exists; SciPy would only warn and perturb A
        raise InputError(
            f"(2.5): A has an eigenvalue with real part {worst:+.4g}, so no P > 0 solves "
            "A^T P + P A = -Q -- Assumption 2.1 must hold (K_p, K_v positive definite)"
        )
    P = lyapunov_p(A, Q)  # (2.5): A^T P + P A = -Q
    P = 0.5 * (P + P.T)
    residual = float(np.linalg.norm(A.T @ P + P @ A + Q, 2))
    eig = np.linalg.eigvalsh(P)
    if eig.min() <= 0:
        raise InputError(
            f"(2.5): the Lyapunov solution P is not positive definite (eigenvalue {eig.min():.3g})"
            " -- Assumption 2.1 must hold"
        )
    pq = np.linalg.eigvals(np.linalg.solve(P, Q))
    return LyapunovSolution(
        P=P,
        residual=residual,
        lambda_min_P=float(eig.min()),
        lambda_max_P=float(eig.max()),
        lambda_min_PinvQ=float(pq.real.min()),
    )
