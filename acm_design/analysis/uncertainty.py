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
then local refinement with CasADi's ``nlpsol`` (IPOPT) from the best samples
(:mod:`acm_design.analysis.uncertainty_refine`).
Only the joints that enter D and N are searched (for the PUMA q1 does not --
gravity is along joint 1's axis -- so the searches are over q2, q3); the other
joints are held at the middle of the box.  Every reported value is recomputed
with numpy at the configuration where it is attained, so it is a value the
function really takes: a lower bound of the true maximum (an upper bound of
the true minimum) that sampling plus refinement make tight.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from acm_design.analysis.stages import Stage, run_stage
from acm_design.analysis.uncertainty_refine import (
    Refinement,
    refined_solutions,
    refinement_problems,
)
from acm_design.errors import InputError
from acm_design.model.robot import RobotModel

#: p of Lemma 3.2: theta and phi of (3.19)-(3.21) have three entries
P_THETA = 3
#: the worst cases searched, in the order of the text: (label, equation)
WORST_CASES = {
    "DinvdD": ("max ||D^-1 dD|| = 1 - c", "(3.4)"),
    "Dinv_min": ("b1 = min ||D^-1||", "(3.5)"),
    "Dinv_max": ("b2 = max ||D^-1||", "(3.5)"),
    "b3": ("b3 (Coriolis part)", "(3.6)"),
    "b4": ("b4 (gravity part)", "(3.6)"),
    "lemma_3_1": ("min 1 + lambda_m(sym E)", "(3.18)"),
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

    def to_json(self) -> dict:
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
    stages : tuple of Stage
        How long each stage of the search took and what it did
        (:mod:`acm_design.analysis.stages`; not compared, never in a document).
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
    stages: tuple = field(default=(), repr=False, compare=False)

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


@dataclass(frozen=True)
class _Symbols:
    """SX expressions of the searches in the symbols ``q`` (angles) and ``u`` (a velocity).

    Attributes
    ----------
    q, u : casadi.SX
        The symbols (n entries each).
    D, Dinv : casadi.SX
        D(q) of the true arm and its inverse, the matrix of (3.5).
    M : casadi.SX
        D^-1 ΔD of (3.4); E = -M of (3.14).
    dg : casadi.SX
        Δg(q) = ΔN(q, 0), the gravity part b4 of (3.6).
    dNc : casadi.SX
        ΔN(q, u) - ΔN(q, 0), the part b3 of (3.6) quadratic in u.
    """

    q: ca.SX
    u: ca.SX
    D: ca.SX
    Dinv: ca.SX
    M: ca.SX
    dg: ca.SX
    dNc: ca.SX


def _symbols(true: RobotModel, nominal: RobotModel) -> _Symbols:
    """SX expressions of D^-1, M = D^-1 ΔD, Δg, ΔN_c(q, u) for symbols q, u."""
    n = true.n
    q, u = ca.SX.sym("q", n), ca.SX.sym("u", n)
    D = true.inertia(q)
    dD = D - nominal.inertia(q)  # ΔD of (3.3)
    Dinv = ca.inv(D)
    M = ca.solve(D, dD)  # D^-1 ΔD of (3.4)
    dg = true.gravity(q) - nominal.gravity(q)
    dNc = true.bias(q, u) - nominal.bias(q, u) - dg  # quadratic in u (3.6)
    return _Symbols(q=q, u=u, D=D, Dinv=Dinv, M=M, dg=dg, dNc=dNc)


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
    box = _checked_box(box, true.n)
    stages = []
    what = f"D, D^-1, D^-1 dD, dg, dN_c of {true.n} joints in q, u"
    sym = run_stage(
        stages, "uncertainty_expressions", "expressions (SX)", _symbols, true, nominal, detail=what
    )
    searched = run_stage(
        stages,
        "uncertainty_joints",
        "joints that enter D, N",
        _searched_joints,
        [true, nominal],
        box,
        detail=lambda s: _joints_detail(s, true.n),
    )
    mid = box.mean(axis=1)
    what = f"{samples} samples of the {len(searched)}-D box, {len(WORST_CASES)} worst cases"
    qs, us, at, measures = run_stage(
        stages,
        "uncertainty_sampling",
        "global sampling",
        _global_sampling,
        sym,
        box,
        mid,
        searched,
        samples,
        seed,
        detail=what,
    )
    worst, refined = _refined_worst_cases(
        sym, box, mid, searched, (qs, us, at, measures), refine_starts
    )
    constants = _constants(worst, box, searched, strict)
    return replace(constants, stages=(*stages, *refined))


def _joints_detail(searched, n: int) -> str:
    """:attr:`Stage.detail` of the joints searched: how many, and those held."""
    held = [f"q{j + 1}" for j in range(n) if j not in searched]
    return f"{len(searched)} of {n} searched" + (f" ({', '.join(held)} held)" if held else "")


def _global_sampling(sym, box, mid, searched, samples: int, seed: int):
    """The dense samples, every measure at each of them, and the exact evaluator.

    Returns
    -------
    tuple
        ``(qs, us, at, measures)``: :func:`_sample_states`, :func:`_exact_values`,
        :func:`_measures`.
    """
    qs, us = _sample_states(box, mid, searched, samples, seed)
    sampled = _sampled_values(sym, qs, us)
    at = _exact_values(sym)
    return qs, us, at, _measures(at, *sampled)


def _refined_worst_cases(sym, box, mid, searched, sampling, refine_starts: int):
    """Each worst case from its best samples, refined by IPOPT; and the refinement's stages.

    Parameters
    ----------
    sym : _Symbols
        The searches' expressions.
    box, mid : ndarray
        The box [rad] and the held joints' angles.
    searched : tuple of int
        The searched joints.
    sampling : tuple
        :func:`_global_sampling`'s ``(qs, us, at, measures)``.
    refine_starts : int
        IPOPT starts per worst case.

    Returns
    -------
    tuple
        ``(worst, stages)``: {name: WorstCase}, and the refinement's
        :class:`~acm_design.analysis.stages.Stage` followed by one per worst case.
    """
    qs, us, at, measures = sampling
    start = time.perf_counter()
    refinement = refinement_problems(sym, box, mid, searched)
    worst, parts = {}, []
    for name, measure in measures.items():
        worst[name] = run_stage(
            parts,
            f"refine_{name}",
            WORST_CASES[name][0],
            _worst_case,
            name,
            measure,
            qs,
            us,
            at,
            refinement,
            refine_starts,
            detail=_refined_detail,
        )
    better = [WORST_CASES[k][0] for k, w in worst.items() if w.refined]
    detail = (
        f"IPOPT from the {refine_starts} best samples of each worst case; better than the "
        f"samples: {len(better)} of {len(worst)}"
        if refine_starts and refinement.k
        else "none (sampling only)"
    )
    total = Stage(
        "uncertainty_refinement", "refinement (IPOPT)", time.perf_counter() - start, detail
    )
    return worst, [total, *(replace(p, depth=1) for p in parts)]


def _refined_detail(w: WorstCase) -> str:
    """:attr:`Stage.detail` of one worst case: the best sample, and what IPOPT made of it."""
    if w.refined:
        return f"sampled {w.sampled:.6g}, refined to {w.value:.6g}"
    return f"sampled {w.sampled:.6g}, kept (IPOPT found no better point)"


def _checked_box(box, n: int) -> np.ndarray:
    """The search box as floats (n x 2), refused unless finite with low <= high.

    Raises
    ------
    InputError
        If the box has the wrong shape, a non-finite entry or a low above its high.
    """
    box = np.asarray(box, dtype=float)
    if box.shape != (n, 2) or not np.all(np.isfinite(box)) or np.any(box[:, 0] > box[:, 1]):
        raise InputError(
            f"box = {np.degrees(box).tolist()} deg: expected {n} rows [low, high] of finite angles"
        )
    return box


def _searched_joints(models, box: np.ndarray) -> tuple[int, ...]:
    """The joints searched: those entering D and N (:func:`entering_joints`), of nonzero width.

    Raises
    ------
    InputError
        If a joint that enters D and N has a box of width 0 (Assumptions 3.1-3.2
        must hold over the joints' range).
    """
    searched = entering_joints(models, box)
    flat = [j for j in searched if box[j, 1] - box[j, 0] <= 0]
    if flat:
        j = flat[0]
        raise InputError(
            f"search box is degenerate: q{j + 1} in [{np.degrees(box[j, 0]):.4g}, "
            f"{np.degrees(box[j, 1]):.4g}] deg has width 0 although q{j + 1} enters D and N "
            "(widen --box-margin; Assumptions 3.1-3.2 must hold over the joints' range)"
        )
    return searched


def _sample_states(box: np.ndarray, mid: np.ndarray, searched, samples: int, seed: int):
    """The dense samples: configurations (held joints at ``mid``) and unit directions.

    Returns
    -------
    qs : ndarray (samples, n)
        Configurations, uniform over the box in the searched joints.
    us : ndarray (samples, n)
        Unit joint-velocity directions (for b3 of (3.6)).
    """
    n = box.shape[0]
    rng = np.random.default_rng(seed)
    qs = np.tile(mid, (samples, 1))
    for j in searched:
        qs[:, j] = rng.uniform(box[j, 0], box[j, 1], samples)
    us = _random_unit(rng, samples, n)
    return qs, us


def _sampled_values(sym: _Symbols, qs: np.ndarray, us: np.ndarray):
    """D^-1, M = D^-1 ΔD, Δg and ΔN_c at every sample, by one mapped CasADi Function.

    Returns
    -------
    Dinv, M : ndarray (samples, n, n)
    dg, dNc : ndarray (samples, n)
    """
    samples, n = qs.shape
    q, u = sym.q, sym.u
    batch = ca.Function("batch", [q, u], [ca.vec(sym.Dinv), ca.vec(sym.M), sym.dg, sym.dNc])
    batch = batch.map(samples)
    Dinv_s, M_s, dg_s, dNc_s = (np.asarray(x) for x in batch(qs.T, us.T))
    Dinv_s = Dinv_s.T.reshape(samples, n, n).transpose(0, 2, 1)  # column-major vec
    M_s = M_s.T.reshape(samples, n, n).transpose(0, 2, 1)
    dg_s, dNc_s = dg_s.T, dNc_s.T
    return Dinv_s, M_s, dg_s, dNc_s


def _exact_values(sym: _Symbols):
    """``at(q, u=None) -> [D^-1, M, Δg, ΔN_c]`` with numpy: the values reported.

    Every reported number is recomputed at the configuration where it is
    attained (module doc); ``u`` defaults to zero (no velocity).
    """
    n = sym.q.numel()
    eval_fn = ca.Function("at", [sym.q, sym.u], [sym.Dinv, sym.M, sym.dg, sym.dNc])

    def at(qv, uv=None):
        uv = np.zeros(n) if uv is None else uv
        return [np.asarray(x) for x in eval_fn(qv, uv)]

    return at


def _measures(at, Dinv_s, M_s, dg_s, dNc_s) -> dict:
    """The six worst cases searched: name -> (exact value, sampled values, sense).

    ``exact(q, u)`` is the measure at one configuration (with :func:`_exact_values`),
    the sampled values are the same measure at every sample and ``sense`` is
    +1 for a maximum, -1 for a minimum.
    """
    return {
        "DinvdD": (  # max ||D^-1 ΔD|| = 1 - c of (3.4)
            lambda qv, uv: np.linalg.norm(at(qv)[1], 2),
            np.linalg.norm(M_s, 2, axis=(1, 2)),
            +1,
        ),
        "Dinv_max": (  # b2 = max ||D^-1|| of (3.5)
            lambda qv, uv: np.linalg.norm(at(qv)[0], 2),
            np.linalg.norm(Dinv_s, 2, axis=(1, 2)),
            +1,
        ),
        "Dinv_min": (  # b1 = min ||D^-1|| of (3.5)
            lambda qv, uv: np.linalg.norm(at(qv)[0], 2),
            np.linalg.norm(Dinv_s, 2, axis=(1, 2)),
            -1,
        ),
        "b3": (lambda qv, uv: np.linalg.norm(at(qv, uv)[3]), np.linalg.norm(dNc_s, axis=1), +1),
        "b4": (lambda qv, uv: np.linalg.norm(at(qv)[2]), np.linalg.norm(dg_s, axis=1), +1),
        "lemma_3_1": (  # min 1 + lambda_m(sym E) of (3.18)
            lambda qv, uv: 1 + _min_sym_eig(-at(qv)[1]),
            1 + np.linalg.eigvalsh(-0.5 * (M_s + M_s.transpose(0, 2, 1))).min(axis=1),
            -1,
        ),
    }


def _worst_case(name, measure, qs, us, at, refinement: Refinement, refine_starts) -> WorstCase:
    """One worst case: the best sample, then IPOPT from the ``refine_starts`` best samples."""
    exact, values, sense = measure
    order = np.argsort(-sense * values, kind="stable")
    best_i = int(order[0])
    best = WorstCase(
        value=float(exact(qs[best_i], us[best_i])),
        q=qs[best_i].copy(),
        direction=us[best_i].copy() if name == "b3" else None,
        sampled=float(values[best_i]),
        refined=False,
    )
    if refine_starts and values[best_i] != 0 and refinement.k:
        found = refined_solutions(name, refinement, qs, us, at, order[:refine_starts])
        best = _best_refined(name, exact, sense, best, found, refinement)
    return best


def _best_refined(name, exact, sense, best: WorstCase, found, refinement: Refinement):
    """``best`` replaced by the best IPOPT solution that beats it (recomputed exactly)."""
    k, sel, box = refinement.k, list(refinement.searched), refinement.box
    for sol in found:
        qf = refinement.mid.copy()
        qf[sel] = np.clip(sol[:k], box[sel, 0], box[sel, 1])
        uf = None
        if name == "b3":
            uf = sol[k:] / np.linalg.norm(sol[k:])
        val = float(exact(qf, uf))
        if sense * val > sense * best.value + 1e-15:
            best = WorstCase(val, qf, uf, best.sampled, True)
    return best


def _constants(worst: dict, box: np.ndarray, searched, strict: bool) -> UncertaintyConstants:
    """c (3.4), b1, b2 (3.5), b3, b4 (3.6) and theta (Lemma 3.2) from the worst cases.

    Raises
    ------
    InputError
        If ``strict`` and c <= 0 (Assumption 3.1 fails).
    """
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
