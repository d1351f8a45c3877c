"""The tightest guarantee of Theorem 2.1 over the Q of the Lyapunov equation (2.5).

The paper leaves Q of (2.5) open ("for a given positive-definite matrix Q");
the design file uses Q = I.  Through P, Theorem 2.1's constants depend on Q:

    mu = 1/2 min{lambda_m(P^-1 Q), lambda}                            (2.12)
    d1 = [eps_bar / (mu lambda_m(P))]^(1/2)                           (2.15)

while eps_bar (2.13), c and theta do not.  :func:`optimize_q` searches Q for
the smallest ultimate bound d1 on ||x||.

Normalisation
-------------
Scaling Q by k > 0 scales P by k and d1 by k^(-1/2), so d1 has no minimum
over all Q.  (The scaling is not free: the control law (2.6)-(2.9) uses P
through alpha = B^T P x of (2.8), and Q -> k Q acts like eps -> eps/k,
L -> k L.)  Every Q here is therefore normalised so that **lambda_m(Q) = 1
exactly**; the d1 of a design's Q is compared at Q / lambda_m(Q).

Under this normalisation no Q does better than

    d1_floor = (2 eps_bar)^(1/2),

because Q - sigma P >= 0 for sigma = lambda_m(P^-1 Q) and P >= lambda_m(P) I
give 1 = lambda_m(Q) >= sigma lambda_m(P) >= 2 mu lambda_m(P).  The floor does
not depend on the gains K_p, K_v, alpha, beta, gamma.  Only d1 is minimised:
mu (the rate of (2.17)-(2.18)) and d2 = [l_M eps_bar / (c mu)]^(1/2) may get
worse (on the paper's design the diagonal optimum has mu ~ 6e-5 against 0.05
at Q = I).

Modes
-----
``"diagonal"``
    Q = diag(exp(s_i - min_j s_j)) with s in [0, log kappa_max]^3n: lambda_m(Q)
    = exp(0) = 1 exactly and kappa(Q) <= kappa_max.  SciPy's Nelder-Mead
    (fixed options, fixed initial simplex) minimises log d1 over s, each trial
    re-solving (2.5) with :func:`~acm_design.analysis.error_system.solve_lyapunov`
    (SciPy's Bartels-Stewart solver, as :func:`~acm_design.analysis.checks.analyze`)
    and re-evaluating :func:`~acm_design.analysis.bounds.theorem_bounds`; a
    trial whose bounds are not finite scores :data:`PENALTY`.  d1 is not
    smooth (minimum eigenvalues), so a gradient method stalls at Q = I.
    The search has converged when d1 over the final simplex agrees to
    :data:`CONVERGED_LOG_D1` (the value reached, not the simplex's path:
    another machine's round-off takes another path to the same d1, and on a
    degenerate optimum -- many Q with one d1 -- to another Q).
``"full"``
    Any symmetric Q.  Minimising d1 of (2.15) is the epigraph problem over
    P = P^T, with Q = -(A^T P + P A) of (2.5) a linear function of P:

        maximise  s p / lambda_m(Q)   subject to
        P - p I >= 0,  Q - s P >= 0,  s <= lambda,  kappa_max s p I - Q >= 0

    (then lambda_m(P) >= p, mu >= s/2 by (2.12), kappa(Q) <= kappa_max, and
    d1 <= [eps_bar / (s p / 2)]^(1/2) at lambda_m(Q) = 1, with equality at
    the optimum).  Each matrix inequality M >= 0 is written M = R R^T with a
    lower-triangular R; lambda_m(Q) is bounded above by w^T Q w with
    w^T w = 1.  The problem is invariant under P -> k P, so the scale is
    fixed, first by p = 1 (maximise log s - log w^T Q w), then -- only if d1
    has not reached the floor -- by w^T Q w <= 1 (maximise log s + log p).
    CasADi's ``nlpsol`` (IPOPT, fixed options) solves each from the design's
    Q; the Q found is normalised, (2.5) re-solved and the bounds recomputed
    exactly as in the diagonal mode.  When the design's Q is diagonal the
    diagonal search runs first and the best candidate is kept, so the full
    mode is never worse than the diagonal one.

Both modes start from the design's Q normalised and never return anything
worse than the start: if the optimiser ends higher the start is returned and
the message says so.  The uncertainty constants (c, theta; Assumptions 3.1,
3.2, Lemmas 3.1, 3.2) do not depend on Q: they are computed once through
:class:`~acm_design.analysis.environments.UncertaintyStore`, as
:func:`~acm_design.analysis.checks.analyze` does.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from acm_design.analysis.bounds import TheoremBounds, theorem_bounds
from acm_design.analysis.checks import analysed_models
from acm_design.analysis.design import SPD_FLOOR, Design, check_task, is_diagonal
from acm_design.analysis.environments import UncertaintyStore
from acm_design.analysis.error_system import (
    LyapunovSolution,
    error_system_matrices,
    require_hurwitz,
    solve_lyapunov,
)
from acm_design.analysis.q_epigraph import SCALINGS, epigraph_search
from acm_design.errors import InputError
from acm_design.model.trajectory_files import load_trajectory
from acm_design.options import OPTIMIZE_Q

MODES = OPTIMIZE_Q.choices  # --optimize-Q's, declared once (acm_design.options)
OBJECTIVES = ("d1",)
NORMALISATION = "lambda_min(Q) = 1"
#: largest condition number of Q allowed (kappa(Q) <= max_condition); the default
MAX_CONDITION = 1e6
#: log d1 given to a trial Q whose Theorem 2.1 bounds are not finite
PENALTY = 1e6
#: Nelder-Mead of the diagonal mode (fixed: the result is deterministic)
NELDER_MEAD_OPTIONS = {"maxfev": 6000, "xatol": 1e-9, "fatol": 1e-12, "adaptive": False}
#: the diagonal search has converged when log d1 over its final simplex spans at most this
#: (d1 within 1e-9 relative): a value every machine reaches, whatever path its round-off takes
CONVERGED_LOG_D1 = 1e-9
#: the diagonal search's end point is put on a bound of its box within this (in log Q_ii)
SNAP = 1e-4
#: d1 <= d1_floor (1 + FLOOR_RTOL): proven optimal (module doc), the full mode stops
FLOOR_RTOL = 1e-9


@dataclass(frozen=True)
class QOptimization:
    """Result of :func:`optimize_q`.

    Attributes
    ----------
    mode, objective : str
        ``"diagonal"`` or ``"full"``; ``"d1"`` (2.15).
    normalisation : str
        ``"lambda_min(Q) = 1"``: every Q compared (and ``Q_optimal``) has it.
    method : str
        The optimisers used.
    max_condition : float
        Bound on kappa(Q) of the search.
    Q_initial : ndarray
        The design's Q (as given, not normalised).
    Q_optimal, P_optimal : ndarray
        The Q found (lambda_m = 1) and P of (2.5) for it.
    bounds_initial : TheoremBounds
        Theorem 2.1 at the design's Q as given.
    bounds_optimal : TheoremBounds
        Theorem 2.1 at ``Q_optimal``.
    objective_initial : float
        d1 at the design's Q normalised (the start).
    objective_optimal : float
        d1 at ``Q_optimal`` (``bounds_optimal.d1``), <= ``objective_initial``.
    objective_identity : float
        d1 at Q = I, for comparison.
    d1_floor : float
        (2 eps_bar)^(1/2): no Q with lambda_m(Q) = 1 gives a smaller d1 (module doc).
    residual : float
        Relative residual ||A^T P + P A + Q|| / ||Q|| (spectral norms) of (2.5).
    condition : float
        kappa(Q_optimal) = lambda_M / lambda_m.
    lambda_min_P, lambda_min_PinvQ : float
        lambda_m(P) and lambda_m(P^-1 Q) at the optimum.
    success : bool
        Whether the optimiser reported convergence.
    message : str
        One line: the optimisers' messages and which candidate was kept.
    iterations : int
        Optimiser iterations (all stages).
    evaluations : int
        Trial Q's whose (2.5) was solved.
    seconds : float
        Wall time of :func:`optimize_q` (a measurement, not a result).
    design : Design
        The design with ``Q_optimal`` in place of its Q (validated).
    """

    mode: str
    objective: str
    normalisation: str
    method: str
    max_condition: float
    Q_initial: np.ndarray
    Q_optimal: np.ndarray
    P_optimal: np.ndarray
    bounds_initial: TheoremBounds
    bounds_optimal: TheoremBounds
    objective_initial: float
    objective_optimal: float
    objective_identity: float
    d1_floor: float
    residual: float
    condition: float
    lambda_min_P: float
    lambda_min_PinvQ: float
    success: bool
    message: str
    iterations: int
    evaluations: int
    seconds: float
    design: Design

    @property
    def improvement(self) -> float:
        """objective_initial / objective_optimal (>= 1)."""
        return self.objective_initial / self.objective_optimal

    def to_json(self) -> dict:
        """JSON-ready form: arrays as lists, bounds as dicts, the design by its file."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value = value.tolist()
            elif isinstance(value, TheoremBounds):
                value = value.to_json()
            if f.name == "design":
                out["design_source"] = Path(value.source).name  # not the machine's path
            else:
                out[f.name] = value
        out["improvement"] = self.improvement
        return out


@dataclass(frozen=True)
class _Trial:
    """A normalised Q with its P and bounds."""

    Q: np.ndarray
    lyapunov: LyapunovSolution
    bounds: TheoremBounds

    @property
    def d1(self) -> float:
        return self.bounds.d1


class _Theorem:
    """Theorem 2.1 as a function of Q: A, eps, lambda, L, c, theta fixed."""

    def __init__(self, design: Design, A: np.ndarray, c: float, theta: np.ndarray):
        self.A, self.c, self.theta = A, c, np.asarray(theta, float)
        a = design.adaptive
        self.eps, self.leakage, self.L = a.eps, a.leakage, a.L
        self.evaluations = 0

    def bounds(self, ly: LyapunovSolution) -> TheoremBounds:
        """(2.11)-(2.16) for the P of ``ly``."""
        a, c, theta = (self.eps, self.leakage, self.L), self.c, self.theta
        return theorem_bounds(*a, ly.lambda_min_P, ly.lambda_min_PinvQ, c, theta)

    def trial(self, Q: np.ndarray) -> _Trial | None:
        """The normalised Q with P of (2.5) and its bounds; None if not finite/valid."""
        self.evaluations += 1
        Q = 0.5 * (Q + Q.T)
        if not np.all(np.isfinite(Q)):
            return None
        eig = np.linalg.eigvalsh(Q)
        if eig[0] <= 0:
            return None
        Q = Q / eig[0]  # normalisation lambda_m(Q) = 1
        try:
            ly = solve_lyapunov(self.A, Q)  # (2.5) Lyapunov equation
        except (InputError, ValueError, np.linalg.LinAlgError):
            return None
        with np.errstate(all="ignore"):
            b = self.bounds(ly)
        if not np.all(np.isfinite([b.mu, b.d0, b.d1, b.d2])) or b.mu <= 0:
            return None
        return _Trial(Q=Q, lyapunov=ly, bounds=b)

    def log_d1(self, Q: np.ndarray) -> float:
        """log of (2.15) at Q normalised, or :data:`PENALTY`."""
        t = self.trial(Q)
        return PENALTY if t is None else float(np.log(t.d1))


def _nelder_mead(fun, s0: np.ndarray, top: float, step: float):
    """One Nelder-Mead search from ``s0`` in the box [0, top]^n, with a fixed initial
    simplex stepping ``step`` into the box along each coordinate."""
    simplex = [s0]
    for i in range(s0.size):
        v = s0.copy()
        v[i] = v[i] + step if v[i] + step <= top else v[i] - step
        simplex.append(v)
    return minimize(
        fun,
        s0,
        method="Nelder-Mead",
        bounds=[(0.0, top)] * s0.size,
        options=NELDER_MEAD_OPTIONS | {"initial_simplex": np.array(simplex)},
    )


#: Nelder-Mead searches at most, each restarted from the last one's point with a fresh
#: simplex: a simplex that collapsed on a ridge (where round-off of 1e-12 decides which
#: side it falls) starts again, so every machine ends at the same optimum
RESTARTS = 4


def _diagonal_search(theorem: _Theorem, Q0: np.ndarray, max_condition: float):
    """Nelder-Mead over s of Q = diag(exp(s - min s)), s in [0, log kappa_max], restarted
    from its end point until a restart improves log d1 by no more than CONVERGED_LOG_D1."""
    top = float(np.log(max_condition))
    s0 = np.log(np.diag(Q0) / np.diag(Q0).min())
    step = top / 4 if top > 0 else 0.0

    def fun(s):
        return theorem.log_d1(np.diag(np.exp(s - s.min())))

    res = _nelder_mead(fun, s0, top, step)
    iterations = int(res.nit)
    for _ in range(RESTARTS - 1):
        again = _nelder_mead(fun, res.x - res.x.min(), top, step)
        iterations += int(again.nit)
        improved = again.fun < res.fun - CONVERGED_LOG_D1
        if again.fun <= res.fun:
            res = again
        if not improved:
            break
    x = res.x - res.x.min()
    # a coordinate the simplex left within SNAP of a bound of the box is put on it, if d1 is
    # not worse there by more than CONVERGED_LOG_D1: an optimum on the box's edge
    # (kappa(Q) = kappa_max) is then the same Q on every machine, not wherever each one's
    # simplex happened to stop
    snapped = np.where(x <= SNAP, 0.0, np.where(x >= top - SNAP, top, x))
    if fun(snapped) <= res.fun + CONVERGED_LOG_D1:
        x = snapped
    Q = np.diag(np.exp(x))
    values = res.final_simplex[1]
    # converged by the value reached, not by the simplex's path (which round-off moves)
    valid = bool(np.all(np.isfinite(values)) and np.all(values < PENALTY))
    converged = valid and float(values.max() - values.min()) <= CONVERGED_LOG_D1
    message = (
        f"Nelder-Mead: converged (d1 over the final simplex within {CONVERGED_LOG_D1:.0e} relative)"
        if converged
        else f"Nelder-Mead: not converged ({res.message})"
    )
    return Q, converged, message, iterations


def _run_stages(theorem: _Theorem, start: _Trial, mode: str, max_condition: float, diagonal_start):
    """Run the searches of ``mode`` from ``start``.

    Returns
    -------
    found : list of (str, _Trial or None)
        Each stage's result (None: no valid Q).
    notes : list of str
        The optimisers' messages.
    success : bool
        Whether the optimiser converged (full mode: or d1 reached the floor).
    iterations : int
        Optimiser iterations, all stages.
    method : str
        The optimisers used.
    """
    found, notes, methods, iterations = [], [], [], 0
    success = True
    if diagonal_start:
        Q, success, msg, nit = _diagonal_search(theorem, start.Q, max_condition)
        found.append(("diagonal search", theorem.trial(Q)))
        notes.append(msg)
        methods.append("SciPy Nelder-Mead on log d1 over diagonal Q")
        iterations += nit
    if mode == "full":
        methods.append("CasADi nlpsol (IPOPT) on the epigraph of d1 over symmetric Q")
        floor = float(np.sqrt(2 * start.bounds.eps_bar)) * (1 + FLOOR_RTOL)
        converged = []
        for scaling in SCALINGS:
            if min((t.d1 for _, t in found if t is not None), default=np.inf) <= floor:
                notes.append(f"d1 at the floor (2 eps_bar)^(1/2): scaling {scaling} not tried")
                break
            theorem.evaluations += 1
            Q, ok, msg, nit = epigraph_search(
                theorem.A, theorem.leakage, start.Q, max_condition, scaling
            )
            t = theorem.trial(Q)
            if t is not None and _condition(t.Q) > max_condition * (1 + 1e-6):
                msg += f" (kappa(Q) = {_condition(t.Q):.4g} above max_condition: rejected)"
                t = None
            found.append((f"full search ({scaling})", t))
            notes.append(msg)
            converged.append(ok)
            iterations += nit
        at_floor = any(t is not None and t.d1 <= floor for _, t in found)
        success = at_floor or any(converged)
    return found, notes, success, iterations, "; ".join(methods)


def _condition(Q: np.ndarray) -> float:
    eig = np.linalg.eigvalsh(Q)
    return float(eig[-1] / eig[0])


def _theorem_data(design: Design, store: UncertaintyStore | None):
    """A of (3.17) and the uncertainty constants, with Theorem 2.1's preconditions."""
    gains = design.gains
    require_hurwitz(gains)  # Assumption 2.1 (and K_p, K_v > 0 of (3.11))
    A, _B = error_system_matrices(gains)  # (3.17)
    Q = design.adaptive.Q
    if Q.shape != A.shape:
        raise InputError(f"Q is {Q.shape[0]}x{Q.shape[1]}: A is {A.shape[0]}x{A.shape[1]}")
    true, nominal = analysed_models(design)
    trajectory = load_trajectory(design.trajectory)
    check_task(design, true, trajectory)
    unc = (store or UncertaintyStore()).constants(true, nominal, design.settings, trajectory)
    if not unc.assumption_3_1:
        raise InputError(
            f"Assumption 3.1 fails: c = {unc.c:.6g} is not in (0, 1] (Theorem 2.1 needs it)"
        )
    if not unc.assumption_2_2:
        raise InputError(
            f"Assumption 2.2 fails: min 1 + lambda_m(sym E) = {unc.lemma_3_1_min:.6g} "
            f"< c = {unc.c:.6g} (Lemma 3.1)"
        )
    return A, unc


def _check_options(mode, objective, max_condition) -> float:
    if mode not in MODES:
        raise InputError(f"mode = {mode!r}: expected one of {', '.join(MODES)}")
    if objective not in OBJECTIVES:
        raise InputError(f"objective = {objective!r}: expected one of {', '.join(OBJECTIVES)}")
    if isinstance(max_condition, bool) or not isinstance(max_condition, (int, float, np.number)):
        raise InputError(f"max_condition = {max_condition!r}: expected a number")
    top = 0.1 / SPD_FLOOR
    if not np.isfinite(max_condition) or not 1 <= max_condition <= top:
        raise InputError(f"max_condition = {max_condition!r}: expected a number in [1, {top:g}]")
    return float(max_condition)


def optimize_q(
    design: Design,
    mode: str = "diagonal",
    objective: str = "d1",
    store: UncertaintyStore | None = None,
    max_condition: float = MAX_CONDITION,
) -> QOptimization:
    """The Q of (2.5) with the smallest ultimate bound d1 (2.15) (module doc).

    Parameters
    ----------
    design : Design
        Gains, adaptive parameters (its Q is the start) and analysis settings.
    mode : {"diagonal", "full"}
        Search diagonal Q's only, or every symmetric positive-definite Q.
    objective : {"d1"}
        The bound minimised: d1 of (2.15), the ultimate bound on ||x||.
    store : UncertaintyStore, optional
        Where the uncertainty constants are computed once (as for
        :func:`~acm_design.analysis.checks.analyze`); pass the same store to
        reuse them.
    max_condition : float
        kappa(Q) <= max_condition for every Q searched, in [1, 1e8].  In the
        diagonal mode d1 keeps decreasing (slowly) as kappa grows: the result
        depends on this bound.

    Returns
    -------
    QOptimization
        Never worse than the start (the design's Q normalised).

    Raises
    ------
    InputError
        A bad ``mode``, ``objective`` or ``max_condition``; a non-diagonal
        design Q in the diagonal mode, or one whose kappa exceeds
        ``max_condition``; a design that fails a precondition of Theorem 2.1
        (Assumption 2.1: A Hurwitz; (3.11); Assumptions 3.1, 2.2).
    """
    started = time.perf_counter()
    max_condition = _check_options(mode, objective, max_condition)
    Q_design = design.adaptive.Q
    _check_design_q(Q_design, mode, max_condition)
    A, unc = _theorem_data(design, store)
    theorem = _Theorem(design, A, unc.c, unc.theta)
    bounds_initial, start, identity = _starting_trials(theorem, Q_design)
    found, notes, success, iterations, method = _run_stages(
        theorem, start, mode, max_condition, diagonal_start=is_diagonal(Q_design)
    )
    best, note = _kept_trial(found, start)
    notes.append(note)
    return QOptimization(
        mode=mode,
        objective=objective,
        normalisation=NORMALISATION,
        method=method,
        max_condition=max_condition,
        Q_initial=Q_design.copy(),
        bounds_initial=bounds_initial,
        objective_initial=start.d1,
        objective_identity=identity.d1,
        success=success,
        message="; ".join(notes),
        iterations=iterations,
        evaluations=theorem.evaluations,
        seconds=time.perf_counter() - started,
        **_optimum(design, best),
    )


def _check_design_q(Q_design: np.ndarray, mode: str, max_condition: float) -> None:
    """The design's Q must suit the search: diagonal for ``"diagonal"``, kappa(Q) in bound.

    Raises
    ------
    InputError
        A non-diagonal Q in the diagonal mode, or kappa(Q) above ``max_condition``.
    """
    if mode == "diagonal" and not is_diagonal(Q_design):
        raise InputError(
            f"Q = {Q_design.tolist()}: not diagonal, the diagonal mode starts from it "
            "(use mode='full', acm-design analyze --optimize-Q full)"
        )
    kappa0 = _condition(Q_design)
    if kappa0 > max_condition * (1 + 1e-12):
        raise InputError(
            f"max_condition = {max_condition:g}: below kappa(Q) = {kappa0:.6g} of the design's Q"
        )


def _starting_trials(theorem: _Theorem, Q_design: np.ndarray):
    """Theorem 2.1 at the design's Q as given, at it normalised (the start) and at Q = I.

    Returns
    -------
    bounds_initial : TheoremBounds
        (2.11)-(2.16) with P of (2.5) for the design's Q as given.
    start, identity : _Trial
        The design's Q and the identity, normalised, with their P and bounds.

    Raises
    ------
    InputError
        If the bounds at the design's Q are not finite.
    """
    ly_design = solve_lyapunov(theorem.A, Q_design)  # (2.5) at the design's Q as given
    bounds_initial = theorem.bounds(ly_design)
    start = theorem.trial(Q_design)
    identity = theorem.trial(np.eye(theorem.A.shape[0]))
    if start is None or identity is None:
        raise InputError("Theorem 2.1: the bounds (2.14)-(2.16) at the design's Q are not finite")
    return bounds_initial, start, identity


def _kept_trial(found, start: _Trial) -> tuple[_Trial, str]:
    """The stage result with the smallest d1 (2.15), or the start if none does better.

    Returns
    -------
    best : _Trial
        The Q kept, never worse than ``start``.
    note : str
        Which candidate was kept (or why the start was).
    """
    valid = [(name, t) for name, t in found if t is not None]
    best_name, best = min(valid, key=lambda nt: nt[1].d1, default=(None, None))
    if best is None or best.d1 > start.d1:
        ended = "no valid Q" if best is None else f"d1 = {best.d1:.6g}"
        note = (
            f"the optimiser ended at {ended}, above the start d1 = {start.d1:.6g}: "
            "returning the start"
        )
        return start, note
    return best, f"kept the {best_name} (d1 {start.d1:.6g} -> {best.d1:.6g})"


def _optimum(design: Design, best: _Trial) -> dict:
    """The :class:`QOptimization` fields of the Q kept: Q, P of (2.5), bounds, figures."""
    Q_opt, ly = best.Q, best.lyapunov
    return {
        "Q_optimal": Q_opt,
        "P_optimal": ly.P,
        "bounds_optimal": best.bounds,
        "objective_optimal": best.d1,
        "d1_floor": float(np.sqrt(2 * best.bounds.eps_bar)),  # (2 eps_bar)^(1/2)
        "residual": ly.residual / float(np.linalg.norm(Q_opt, 2)),  # relative, of (2.5)
        "condition": _condition(Q_opt),
        "lambda_min_P": ly.lambda_min_P,
        "lambda_min_PinvQ": ly.lambda_min_PinvQ,
        "design": replace(design, adaptive=replace(design.adaptive, Q=Q_opt)),
    }
