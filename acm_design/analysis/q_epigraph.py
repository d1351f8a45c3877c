"""The full mode of the Q search (:mod:`acm_design.analysis.tighten`): d1 of (2.15) over
any symmetric Q as an epigraph NLP over P, solved by CasADi's ``nlpsol`` (IPOPT).

With Q = -(A^T P + P A) of (2.5) a linear function of P, minimising d1 is

    maximise  s p / lambda_m(Q)   subject to
    P - p I >= 0,  Q - s P >= 0,  s <= lambda,  kappa_max s p I - Q >= 0

(lambda_m(P) >= p, mu >= s/2 by (2.12), kappa(Q) <= kappa_max).  Each matrix
inequality M >= 0 is written M = R R^T with a lower-triangular R; lambda_m(Q) is
bounded above by w^T Q w with w^T w = 1.  The problem is invariant under
P -> k P, so the scale is fixed by one of :data:`SCALINGS`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from acm_design.analysis.error_system import solve_lyapunov

#: IPOPT of the full mode
IPOPT_Q_OPTIONS = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-10,
    "ipopt.acceptable_tol": 1e-8,
    "ipopt.max_iter": 3000,
    "print_time": False,
    "show_eval_warnings": False,
}
_LOG_RANGE = 50.0  # |log p|, |log s| <= 50 in the full mode's NLP
#: the full mode's two scalings of the NLP, tried in turn until d1 reaches the floor
SCALINGS = ("lambda_m(P) >= 1", "lambda_m(Q) <= 1")


def _lower(M, n):
    return ca.vertcat(*[M[i, j] for i in range(n) for j in range(i + 1)])


def _from_lower(v, n, symmetric: bool):
    M = ca.SX.zeros(n, n)
    k = 0
    for i in range(n):
        for j in range(i + 1):
            M[i, j] = v[k]
            if symmetric:
                M[j, i] = v[k]
            k += 1
    return M


def _factor(M: np.ndarray) -> np.ndarray:
    """Lower-triangular R with R R^T ~ M (M lifted to be positive definite)."""
    M = 0.5 * (M + M.T)
    eig = np.linalg.eigvalsh(M)
    lift = max(0.0, -eig[0]) + 1e-6 * max(1.0, abs(eig[-1]))
    R = np.linalg.cholesky(M + lift * np.eye(M.shape[0]))
    return R[np.tril_indices(M.shape[0])]


def epigraph_search(
    A: np.ndarray, leakage: float, Q0: np.ndarray, max_condition: float, scaling: str
):
    """IPOPT on the epigraph of d1 (module doc), from the Lyapunov P of Q0.

    ``A`` is (3.17), ``leakage`` the lambda of (2.7) (s <= lambda by (2.12)).

    ``scaling`` (one of :data:`SCALINGS`) fixes the scale P -> k P that the
    problem is invariant under: ``"lambda_m(P) >= 1"`` sets p = 1 and
    maximises log s - log(w^T Q w); ``"lambda_m(Q) <= 1"`` asks w^T Q w <= 1
    and maximises log s + log p.

    Returns
    -------
    Q : ndarray
        -(A^T P + P A) of the P found (not normalised).
    ok : bool
        IPOPT's success.
    message : str
        IPOPT's status.
    iterations : int
        IPOPT's iterations.
    """
    unit_p = scaling == SCALINGS[0]
    x, f, g, lbg, ubg = _epigraph_nlp(A, max_condition, unit_p)
    solver = ca.nlpsol("tighten_q", "ipopt", {"x": x, "f": f, "g": g}, IPOPT_Q_OPTIONS)
    x0 = _epigraph_start(A, leakage, Q0, max_condition, unit_p)
    lbx, ubx = _epigraph_box(x.shape[0], A.shape[0], leakage, unit_p)
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    stats = solver.stats()
    if stats["return_status"] == "NonIpopt_Exception_Thrown":
        raise KeyboardInterrupt  # CasADi catches a KeyboardInterrupt raised inside IPOPT
    Q_found = _q_of_solution(A, np.asarray(sol["x"], float).ravel())
    ok = stats["return_status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    message = f"IPOPT ({scaling}): {stats['return_status']}"
    return Q_found, ok, message, int(stats["iter_count"])


def _epigraph_nlp(A: np.ndarray, max_condition: float, unit_p: bool):
    """The NLP of the epigraph of d1 (module doc) in P, R1-R3, log s, w (and log p).

    Parameters
    ----------
    A : ndarray
        (3.17).
    max_condition : float
        kappa_max of kappa(Q) <= kappa_max.
    unit_p : bool
        p = 1 fixed (scaling ``"lambda_m(P) >= 1"``); else log p is a variable
        and w^T Q w <= 1.

    Returns
    -------
    x, f, g : casadi.SX
        Variables, objective (minimised) and constraints.
    lbg, ubg : ndarray
        Bounds of ``g`` (equalities, but w^T Q w <= 1).
    """
    n = A.shape[0]
    m = n * (n + 1) // 2
    Pv, R1, R2, R3 = (ca.SX.sym(name, m) for name in ("P", "R1", "R2", "R3"))
    log_s, w = ca.SX.sym("log_s"), ca.SX.sym("w", n)
    log_p = ca.SX.sym("log_p")  # a variable only when p is not fixed
    P = _from_lower(Pv, n, True)
    Q = -(A.T @ P + P @ A)  # (2.5) Lyapunov equation, Q as a function of P
    s, eye = ca.exp(log_s), ca.SX.eye(n)
    p = 1.0 if unit_p else ca.exp(log_p)
    r1, r2, r3 = (_from_lower(R, n, False) for R in (R1, R2, R3))
    wQw = ca.bilin(Q, w, w)  # >= lambda_m(Q) as w^T w = 1
    g = [
        _lower(P - p * eye - r1 @ r1.T, n),  # lambda_m(P) >= p
        _lower(Q - s * P - r2 @ r2.T, n),  # lambda_m(P^-1 Q) >= s, so (2.12) mu >= s / 2
        _lower(max_condition * s * p * eye - Q - r3 @ r3.T, n),  # kappa(Q) <= kappa_max
        ca.dot(w, w) - 1,
    ]
    # (2.15): d1^2 <= eps_bar lambda_m(Q) / (s p / 2) -- maximise log(s p / w^T Q w)
    if unit_p:  # a trial point with w^T Q w <= 0 gives NaN: IPOPT steps back
        x, f = ca.vertcat(Pv, R1, R2, R3, log_s, w), -(log_s - ca.log(wQw))
    else:
        g.append(wQw - 1)
        x, f = ca.vertcat(Pv, R1, R2, R3, log_s, w, log_p), -(log_s + log_p)
    g = ca.vertcat(*g)
    lbg, ubg = np.zeros(g.shape[0]), np.zeros(g.shape[0])
    if not unit_p:
        lbg[-1] = -np.inf  # w^T Q w <= 1
    return x, f, g, lbg, ubg


def _epigraph_start(
    A: np.ndarray, leakage: float, Q0: np.ndarray, max_condition: float, unit_p: bool
) -> np.ndarray:
    """IPOPT's start: P of (2.5) for Q0 (scaled to lambda_m(P) = 2 when p = 1), factors, s, w."""
    n = A.shape[0]
    ly0 = solve_lyapunov(A, Q0)  # (2.5) at the start
    k = 2.0 / ly0.lambda_min_P if unit_p else 1.0  # p = 1 fixed: start at lambda_m(P) = 2
    P0, Q0 = k * ly0.P, k * Q0
    p0 = 1.0 if unit_p else 0.5 * ly0.lambda_min_P
    s0 = 0.5 * min(ly0.lambda_min_PinvQ, leakage)
    x0 = [
        P0[np.tril_indices(n)],
        _factor(P0 - p0 * np.eye(n)),
        _factor(Q0 - s0 * P0),
        _factor(max_condition * s0 * p0 * np.eye(n) - Q0),
        [np.log(s0)],
        np.linalg.eigh(Q0)[1][:, 0],
    ]
    if not unit_p:
        x0.append([np.log(p0)])
    return np.concatenate(x0)


def _epigraph_box(size: int, n: int, leakage: float, unit_p: bool):
    """Bounds (lbx, ubx) of the NLP's variables: log s <= log lambda, |log p| bounded."""
    m = n * (n + 1) // 2
    lbx, ubx = np.full(size, -np.inf), np.full(size, np.inf)
    lbx[4 * m] = -_LOG_RANGE
    ubx[4 * m] = np.log(leakage)  # s <= lambda: (2.12) mu = min(sigma, lambda)/2 >= s/2
    if not unit_p:
        lbx[-1], ubx[-1] = -_LOG_RANGE, _LOG_RANGE
    return lbx, ubx


def _q_of_solution(A: np.ndarray, xs: np.ndarray) -> np.ndarray:
    """Q = -(A^T P + P A) of (2.5) for the P in the NLP's solution ``xs`` (symmetrised)."""
    n = A.shape[0]
    m = n * (n + 1) // 2
    il = np.tril_indices(n)
    P_found = np.zeros((n, n))
    P_found[il] = xs[:m]
    P_found = P_found + P_found.T - np.diag(np.diag(P_found))
    Q_found = -(A.T @ P_found + P_found @ A)  # (2.5): the Q of the P found
    return 0.5 * (Q_found + Q_found.T)
