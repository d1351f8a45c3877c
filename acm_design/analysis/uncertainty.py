"""Uncertainty constants of Assumptions 3.1, 3.2 and Lemmas 3.1, 3.2.

For a true model (D, N) and the designer's nominal model (D_o, N_o) with
ΔD = D - D_o, ΔN = N - N_o of (3.3):

* c = 1 - max_q ||D^-1 ΔD||                                       (3.4)
* b1 <= ||D^-1(q)|| <= b2                                          (3.5)
* ||ΔN(q, qdot)|| <= b3 ||qdot||^2 + b4                            (3.6)
  with b3 = max ||ΔN(q, u) - ΔN(q, 0)|| over unit u (the part quadratic in
  qdot: Coriolis and centrifugal) and b4 = max ||ΔN(q, 0)|| (gravity);
* theta = [b2 b3 / c, (1 - c) / c, b2 b4 / c]                      (Lemma 3.2)
* Lemma 3.1 / Assumption 2.2: 1 + lambda_m(sym E) >= c, E = -D^-1 ΔD (3.14).

Each worst case is a global search over a joint-space box: dense sampling,
then local refinement with CasADi's ``nlpsol`` (IPOPT) from the best samples.
Only the joints that enter D and N are searched (for the PUMA q1 does not --
gravity is along joint 1's axis -- so the searches are over q2, q3); the other
joints are held at the middle of the box.  Every reported value is recomputed
with numpy at the configuration where it is attained, so it is a value the
function really takes: a lower bound of the true maximum (an upper bound of
the true minimum) that sampling plus refinement make tight.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from acm_design.errors import InputError
from acm_design.model.robot import RobotModel

#: p of Lemma 3.2: theta and phi of (3.19)-(3.21) have three entries
P_THETA = 3

IPOPT_OPTIONS = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-12,
    "ipopt.max_iter": 300,
    "print_time": False,
}


@dataclass(frozen=True)
class WorstCase:
    """One worst case: the value, where it is attained, and how it was found.

    Attributes
    ----------
    value : float
        The extreme value (recomputed at ``q``).
    q : ndarray
        Configuration of the active joints [rad].
    direction : ndarray or None
        Unit joint-velocity direction (for b3) or None.
    sampled : float
        Best value of the dense samples.
    refined : bool
        Whether IPOPT improved on the samples.
    """

    value: float
    q: np.ndarray
    direction: np.ndarray | None
    sampled: float
    refined: bool

    def as_dict(self) -> dict:
        """Plain-dict form (configuration in degrees)."""
        return {
            "value": self.value,
            "q_deg": np.degrees(self.q).tolist(),
            "direction": None if self.direction is None else self.direction.tolist(),
            "sampled": self.sampled,
            "refined": self.refined,
        }


@dataclass(frozen=True)
class UncertaintyConstants:
    """c, b1-b4, theta and the Lemma 3.1 check, with their worst cases.

    Attributes
    ----------
    c : float
        1 - max ||D^-1 ΔD|| (Assumption 3.1 holds iff 0 < c; c = 1 without uncertainty).
    b1, b2, b3, b4 : float
        Constants of Assumption 3.2.
    theta : ndarray (3,)
        Lemma 3.2.
    lemma_3_1_min : float
        min over the box of 1 + lambda_m(sym E); Assumption 2.2 holds with c
        when this is >= c.
    worst : dict of str to WorstCase
        ``"DinvdD"``, ``"Dinv_max"``, ``"Dinv_min"``, ``"b3"``, ``"b4"``, ``"lemma_3_1"``.
    box_deg : ndarray (n, 2)
        Searched box [deg].
    searched : tuple of int
        0-based joints that enter D and N (the others are held fixed).
    """

    c: float
    b1: float
    b2: float
    b3: float
    b4: float
    theta: np.ndarray
    lemma_3_1_min: float
    worst: dict = field(repr=False)
    box_deg: np.ndarray = field(repr=False)
    searched: tuple = ()

    @property
    def assumption_3_1(self) -> bool:
        """(3.4) with c in (0, 1] (c = 1: no inertia uncertainty)."""
        return 0 < self.c <= 1

    @property
    def assumption_2_2(self) -> bool:
        """(2.2) with the c of (3.4), checked through Lemma 3.1."""
        return self.lemma_3_1_min >= self.c - 1e-12


def trajectory_box(trajectory, margin_deg: float, samples: int = 2001) -> np.ndarray:
    """Box [rad] (n x 2) that the trajectory visits, widened by ``margin_deg``."""
    t = np.linspace(trajectory.times[0], trajectory.times[-1], samples)
    fn = trajectory.function().map(samples)
    q = np.asarray(fn(t.reshape(1, -1))[0])
    margin = np.radians(margin_deg)
    return np.column_stack([q.min(axis=1) - margin, q.max(axis=1) + margin])


def joint_limit_box(model: RobotModel) -> np.ndarray:
    """Box [rad] (n x 2) of the active joints' limits."""
    return np.radians([model.arm.links[j].qlim_deg for j in model.arm.active])


def _symbols(true: RobotModel, nominal: RobotModel):
    """SX expressions of D^-1, M = D^-1 ΔD, Δg, ΔN_c(q, u) for symbols q, u."""
    n = true.n
    q, u = ca.SX.sym("q", n), ca.SX.sym("u", n)
    D = true.inertia(q)
    dD = D - nominal.inertia(q)
    Dinv = ca.inv(D)
    M = ca.solve(D, dD)
    dg = true.gravity(q) - nominal.gravity(q)
    dNc = true.bias(q, u) - nominal.bias(q, u) - dg  # quadratic in u
    return q, u, D, Dinv, M, dg, dNc


def entering_joints(models, box: np.ndarray, trials: int = 8, seed: int = 0) -> tuple[int, ...]:
    """Joints whose angle changes D or N of any of the models (tested numerically).

    The symbolic expressions contain every angle structurally (the rotations
    of the RNE involve every joint's angle) even where it cancels -- q1 of the PUMA, whose
    axis is along gravity -- so the test is numeric: moving joint j alone at
    random states changes D or N by more than 1e-9 relative.
    """
    rng = np.random.default_rng(seed)
    n = box.shape[0]
    entering = []
    for j in range(n):
        for _ in range(trials):
            q = rng.uniform(box[:, 0], box[:, 1])
            qd = rng.uniform(-1, 1, n)
            q2 = q.copy()
            q2[j] += rng.uniform(0.3, 2.0)
            changed = False
            for m in models:
                a = np.r_[m.inertia(q).ravel(), m.bias(q, qd)]
                b = np.r_[m.inertia(q2).ravel(), m.bias(q2, qd)]
                if np.abs(a - b).max() > 1e-9 * max(1.0, np.abs(a).max()):
                    changed = True
            if changed:
                entering.append(j)
                break
    return tuple(entering)


def _random_unit(rng, count: int, n: int) -> np.ndarray:
    v = rng.standard_normal((count, n))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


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


def uncertainty_constants(
    true: RobotModel,
    nominal: RobotModel,
    box: np.ndarray,
    samples: int = 10000,
    refine_starts: int = 6,
    seed: int = 1,
    strict: bool = True,
) -> UncertaintyConstants:
    """Worst-case constants over a joint-space box (module doc for the definitions).

    Parameters
    ----------
    true, nominal : RobotModel
        The arm of the environment and the designer's model.
    box : ndarray (n, 2)
        Lower and upper joint bounds [rad].
    samples : int
        Dense samples per search.
    refine_starts : int
        IPOPT refinements started from the best samples (0: sampling only).
    seed : int
        Seed of the sampling.
    strict : bool
        Raise InputError when Assumption 3.1 fails (c <= 0).

    Raises
    ------
    InputError
        If ``strict`` and max ||D^-1 ΔD|| >= 1 (Assumption 3.1 fails).
    """
    n = true.n
    box = np.asarray(box, dtype=float)
    if box.shape != (n, 2) or not np.all(np.isfinite(box)) or np.any(box[:, 0] > box[:, 1]):
        raise InputError(
            f"box = {np.degrees(box).tolist()} deg: expected {n} rows [low, high] of finite angles"
        )
    q, u, D, Dinv, M, dg, dNc = _symbols(true, nominal)
    searched = entering_joints([true, nominal], box)
    flat = [j for j in searched if box[j, 1] - box[j, 0] <= 0]
    if flat:
        j = flat[0]
        raise InputError(
            f"search box is degenerate: q{j + 1} in [{np.degrees(box[j, 0]):.4g}, "
            f"{np.degrees(box[j, 1]):.4g}] deg has width 0 although q{j + 1} enters D and N "
            "(widen --box-margin; Assumptions 3.1-3.2 must hold over the joints' range)"
        )
    mid = box.mean(axis=1)
    rng = np.random.default_rng(seed)
    qs = np.tile(mid, (samples, 1))
    for j in searched:
        qs[:, j] = rng.uniform(box[j, 0], box[j, 1], samples)
    us = _random_unit(rng, samples, n)

    batch = ca.Function("batch", [q, u], [ca.vec(Dinv), ca.vec(M), dg, dNc]).map(samples)
    Dinv_s, M_s, dg_s, dNc_s = (np.asarray(x) for x in batch(qs.T, us.T))
    Dinv_s = Dinv_s.T.reshape(samples, n, n).transpose(0, 2, 1)  # column-major vec
    M_s = M_s.T.reshape(samples, n, n).transpose(0, 2, 1)
    dg_s, dNc_s = dg_s.T, dNc_s.T

    # Exact values at a configuration, with numpy (the reported numbers).
    eval_fn = ca.Function("at", [q, u], [Dinv, M, dg, dNc])

    def at(qv, uv=None):
        uv = np.zeros(n) if uv is None else uv
        return [np.asarray(x) for x in eval_fn(qv, uv)]

    measures = {
        "DinvdD": (
            lambda qv, uv: np.linalg.norm(at(qv)[1], 2),
            np.linalg.norm(M_s, 2, axis=(1, 2)),
            +1,
        ),
        "Dinv_max": (
            lambda qv, uv: np.linalg.norm(at(qv)[0], 2),
            np.linalg.norm(Dinv_s, 2, axis=(1, 2)),
            +1,
        ),
        "Dinv_min": (
            lambda qv, uv: np.linalg.norm(at(qv)[0], 2),
            np.linalg.norm(Dinv_s, 2, axis=(1, 2)),
            -1,
        ),
        "b3": (lambda qv, uv: np.linalg.norm(at(qv, uv)[3]), np.linalg.norm(dNc_s, axis=1), +1),
        "b4": (lambda qv, uv: np.linalg.norm(at(qv)[2]), np.linalg.norm(dg_s, axis=1), +1),
        "lemma_3_1": (
            lambda qv, uv: 1 + _min_sym_eig(-at(qv)[1]),
            1 + np.linalg.eigvalsh(-0.5 * (M_s + M_s.transpose(0, 2, 1))).min(axis=1),
            -1,
        ),
    }

    # Refinement problems over x = [q_searched, v] (v a unit vector where used).
    k = len(searched)
    qv_sym = ca.SX.sym("qs", k)
    v = ca.SX.sym("v", n)
    q_full = ca.vertcat(*[qv_sym[searched.index(j)] if j in searched else mid[j] for j in range(n)])

    def sub(expr, with_u=False):
        e = ca.substitute(expr, q, q_full)
        return ca.substitute(e, u, v) if with_u else e

    M_q, Dinv_q, D_q = sub(M), sub(Dinv), sub(D)
    unit = ca.dot(v, v)
    problems = {
        "DinvdD": (-ca.sumsqr(M_q @ v), unit, "v"),
        "Dinv_max": (-ca.sumsqr(Dinv_q @ v), unit, "v"),
        "b3": (-ca.sumsqr(sub(dNc, with_u=True)), unit, "u"),
        "b4": (-ca.sumsqr(sub(dg)), None, None),
        "lemma_3_1": (-ca.dot(v, M_q @ v), unit, "v"),  # min of v^T E v = -v^T M v
    }

    worst = {}
    for name, (exact, values, sense) in measures.items():
        order = np.argsort(-sense * values, kind="stable")
        best_i = int(order[0])
        best = WorstCase(
            value=float(exact(qs[best_i], us[best_i])),
            q=qs[best_i].copy(),
            direction=us[best_i].copy() if name == "b3" else None,
            sampled=float(values[best_i]),
            refined=False,
        )
        if refine_starts and values[best_i] != 0 and k:
            starts = order[:refine_starts]
            if name == "Dinv_min":
                found = _refine_dinv_min(
                    D_q, qv_sym, box[list(searched)], qs[starts][:, searched], n
                )
            else:
                obj, g, aux = problems[name]
                x = ca.vertcat(qv_sym, v) if g is not None else qv_sym
                lbx = (
                    np.r_[box[list(searched), 0], -np.ones(n) * 2]
                    if g is not None
                    else box[list(searched), 0]
                )
                ubx = (
                    np.r_[box[list(searched), 1], np.ones(n) * 2]
                    if g is not None
                    else box[list(searched), 1]
                )
                x0s = []
                for i in starts:
                    if aux == "u":
                        aux0 = us[i]
                    elif aux == "v":
                        aux0 = _start_direction(name, at(qs[i]))
                    x0s.append(
                        np.r_[qs[i, list(searched)], aux0]
                        if g is not None
                        else qs[i, list(searched)]
                    )
                gg = g if g is not None else ca.SX(0, 1)
                lbg, ubg = ([1.0], [1.0]) if g is not None else ([], [])
                found = _refine(obj, gg, x, lbx, ubx, lbg, ubg, x0s)
            for sol in found:
                qf = mid.copy()
                qf[list(searched)] = np.clip(
                    sol[:k], box[list(searched), 0], box[list(searched), 1]
                )
                uf = None
                if name == "b3":
                    uf = sol[k:] / np.linalg.norm(sol[k:])
                val = float(exact(qf, uf))
                if sense * val > sense * best.value + 1e-15:
                    best = WorstCase(val, qf, uf, best.sampled, True)
        worst[name] = best

    max_m = worst["DinvdD"].value
    c = 1.0 - max_m  # (3.4)
    if strict and c <= 0:
        raise InputError(
            f"Assumption 3.1 fails: ||D^-1 dD|| reaches {max_m:.3g} at q = "
            f"{np.round(np.degrees(worst['DinvdD'].q), 2).tolist()} deg (it must stay below 1)"
        )
    b1, b2 = worst["Dinv_min"].value, worst["Dinv_max"].value  # (3.5)
    b3, b4 = worst["b3"].value, worst["b4"].value  # (3.6)
    if c > 0:
        theta = np.array([b2 * b3 / c, (1 - c) / c, b2 * b4 / c])  # Lemma 3.2
    else:
        theta = np.full(3, np.inf)
    return UncertaintyConstants(
        c=c,
        b1=b1,
        b2=b2,
        b3=b3,
        b4=b4,
        theta=theta,
        lemma_3_1_min=worst["lemma_3_1"].value,
        worst=worst,
        box_deg=np.degrees(box),
        searched=searched,
    )


def _min_sym_eig(E: np.ndarray) -> float:
    """lambda_m(0.5 (E + E^T)) of Lemma 3.1 (3.18)."""
    return float(np.linalg.eigvalsh(0.5 * (E + E.T)).min())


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
