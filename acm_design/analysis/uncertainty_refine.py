"""IPOPT refinement of the worst cases of :mod:`acm_design.analysis.uncertainty`.

After the dense sampling, each worst case of (3.4)-(3.6) and (3.18) is refined
by CasADi's ``nlpsol`` (IPOPT) from the best samples, over x = [q_searched, v]:
the searched joints' angles and, where the measure is a matrix norm or an
eigenvalue, a unit vector v (``v^T v = 1``).  b1 = min ||D^-1|| of (3.5) is the
largest t with D(q) - t I = R R^T (:func:`_refine_dinv_min`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

IPOPT_OPTIONS = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-12,
    "ipopt.max_iter": 300,
    "print_time": False,
}


def _refine(objective, g, x, lbx, ubx, lbg, ubg, starts):
    """Minimise ``objective`` with IPOPT from each start; return the solutions found."""
    solver = ca.nlpsol("refine", "ipopt", {"x": x, "f": objective, "g": g}, IPOPT_OPTIONS)
    found = []
    for x0 in starts:
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        if solver.stats()["return_status"] == "NonIpopt_Exception_Thrown":
            # CasADi catches a KeyboardInterrupt raised inside IPOPT and returns: re-raise it
            raise KeyboardInterrupt
        if solver.stats()["success"]:
            found.append(np.asarray(sol["x"]).ravel())
    return found


@dataclass(frozen=True)
class Refinement:
    """The IPOPT refinement problems over x = [q_searched, v] (v a unit vector where used).

    Attributes
    ----------
    qv : casadi.SX
        Symbols of the searched joints (the others held at ``mid``).
    v : casadi.SX
        The unit-vector symbol (n entries).
    D : casadi.SX
        D(q) in ``qv``, for b1 (:func:`_refine_dinv_min`).
    problems : dict of str to (objective, constraint or None, start of v)
        Per measure but ``"Dinv_min"``: the objective minimised, ``v^T v`` or
        None, and where v starts (``"u"``: the sample's direction, ``"v"``:
        :func:`_start_direction`, None: no v).
    box, mid : ndarray
        The search box (n x 2) [rad] and its middle.
    searched : tuple of int
        The searched joints.
    """

    qv: ca.SX
    v: ca.SX
    D: ca.SX
    problems: dict
    box: np.ndarray
    mid: np.ndarray
    searched: tuple

    @property
    def k(self) -> int:
        """Number of searched joints."""
        return len(self.searched)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.box.shape[0]


def refinement_problems(sym, box: np.ndarray, mid: np.ndarray, searched) -> Refinement:
    """The refinement NLPs of (3.4)-(3.6) and (3.18), the held joints substituted.

    Parameters
    ----------
    sym
        The searches' expressions in the symbols ``q``, ``u``: attributes ``q, u,
        D, Dinv, M, dg, dNc`` (:func:`acm_design.analysis.uncertainty._symbols`).
    box : ndarray (n, 2)
        The search box [rad].
    mid : ndarray (n,)
        The angles of the joints not searched.
    searched : tuple of int
        The joints searched.
    """
    n, k = box.shape[0], len(searched)
    qv_sym = ca.SX.sym("qs", k)
    v = ca.SX.sym("v", n)
    q_full = ca.vertcat(*[qv_sym[searched.index(j)] if j in searched else mid[j] for j in range(n)])

    def sub(expr, with_u=False):
        e = ca.substitute(expr, sym.q, q_full)
        return ca.substitute(e, sym.u, v) if with_u else e

    M_q, Dinv_q, D_q = sub(sym.M), sub(sym.Dinv), sub(sym.D)
    unit = ca.dot(v, v)
    problems = {
        "DinvdD": (-ca.sumsqr(M_q @ v), unit, "v"),  # (3.4)
        "Dinv_max": (-ca.sumsqr(Dinv_q @ v), unit, "v"),  # (3.5)
        "b3": (-ca.sumsqr(sub(sym.dNc, with_u=True)), unit, "u"),  # (3.6)
        "b4": (-ca.sumsqr(sub(sym.dg)), None, None),  # (3.6)
        "lemma_3_1": (-ca.dot(v, M_q @ v), unit, "v"),  # min of v^T E v = -v^T M v
    }
    return Refinement(qv=qv_sym, v=v, D=D_q, problems=problems, box=box, mid=mid, searched=searched)


def refined_solutions(name, refinement: Refinement, qs, us, at, starts) -> list:
    """The IPOPT solutions of the refinement of the worst case ``name``.

    Parameters
    ----------
    name : str
        The worst case (a key of :attr:`Refinement.problems`, or ``"Dinv_min"``).
    refinement : Refinement
        The problems (:func:`refinement_problems`).
    qs, us : ndarray (samples, n)
        The sampled configurations and unit directions.
    at : callable
        ``at(q) -> [D^-1, M, dg, dNc]`` at one configuration (for the starts of v).
    starts : ndarray of int
        The samples IPOPT starts from.

    Returns
    -------
    list of ndarray
        The solutions x = [q_searched, v] (b1: q_searched) IPOPT reports successful.
    """
    box, searched, n = refinement.box, refinement.searched, refinement.n
    if name == "Dinv_min":
        return _refine_dinv_min(
            refinement.D, refinement.qv, box[list(searched)], qs[starts][:, searched], n
        )
    obj, g, aux = refinement.problems[name]
    x = ca.vertcat(refinement.qv, refinement.v) if g is not None else refinement.qv
    lbx = (
        np.r_[box[list(searched), 0], -np.ones(n) * 2] if g is not None else box[list(searched), 0]
    )
    ubx = np.r_[box[list(searched), 1], np.ones(n) * 2] if g is not None else box[list(searched), 1]
    x0s = _start_points(name, aux, qs, us, at, starts, searched)
    gg = g if g is not None else ca.SX(0, 1)
    lbg, ubg = ([1.0], [1.0]) if g is not None else ([], [])
    return _refine(obj, gg, x, lbx, ubx, lbg, ubg, x0s)


def _start_points(name, aux, qs, us, at, starts, searched) -> list:
    """IPOPT's starts: the samples' searched angles, then v (``aux``: "u", "v" or None)."""
    x0s = []
    for i in starts:
        q0 = qs[i, list(searched)]
        if aux is None:
            x0s.append(q0)
        else:
            aux0 = us[i] if aux == "u" else _start_direction(name, at(qs[i]))
            x0s.append(np.r_[q0, aux0])
    return x0s


def _start_direction(name: str, values) -> np.ndarray:
    """The maximising unit vector of the sampled matrix, as IPOPT's start."""
    Dinv, M = values[0], values[1]
    if name == "DinvdD":
        return np.linalg.svd(M)[2][0]
    if name == "Dinv_max":
        return np.linalg.eigh(0.5 * (Dinv + Dinv.T))[1][:, -1]
    return np.linalg.eigh(-0.5 * (M + M.T))[1][:, 0]  # lemma_3_1: smallest eigenvalue


def _refine_dinv_min(D_q, qv_sym, box_s, starts, n):
    """b1: maximise t s.t. D(q) - t I = R R^T (R lower triangular): max lambda_min(D)."""
    t = ca.SX.sym("t")
    R = ca.SX.zeros(n, n)
    entries = []
    for i in range(n):
        for j in range(i + 1):
            s = ca.SX.sym(f"r{i}{j}")
            R[i, j] = s
            entries.append(s)
    diff = D_q - t * ca.SX.eye(n) - R @ R.T
    g = ca.vertcat(*[diff[i, j] for i in range(n) for j in range(i + 1)])
    x = ca.vertcat(qv_sym, t, *entries)
    k = qv_sym.numel()
    f0 = ca.Function("D", [qv_sym], [D_q])
    x0s = []
    for s in starts:
        Dn = np.asarray(f0(s))
        t0 = 0.9 * np.linalg.eigvalsh(Dn).min()
        Rn = np.linalg.cholesky(Dn - t0 * np.eye(n))
        x0s.append(np.r_[s, t0, [Rn[i, j] for i in range(n) for j in range(i + 1)]])
    inf = np.inf
    lbx = np.r_[box_s[:, 0], -inf, -inf * np.ones(len(entries))]
    ubx = np.r_[box_s[:, 1], inf, inf * np.ones(len(entries))]
    zeros = np.zeros(g.numel())
    return [sol[:k] for sol in _refine(-t, g, x, lbx, ubx, zeros, zeros, x0s)]
