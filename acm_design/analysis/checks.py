"""The design analysis that runs before any simulation.

:func:`analyze` checks every assumption the paper needs for a design and
computes what Theorem 2.1 guarantees:

1. error system (3.16)-(3.17) and Assumption 2.1 (poles of A), Theorem 3.1;
2. P of the Lyapunov equation (2.5) with its residual;
3. the uncertainty constants c, b1-b4, theta (Assumptions 3.1, 3.2, Lemmas 3.1,
   3.2) between the environment's true arm and the designer's nominal model;
4. the constants (2.11)-(2.16) of Theorem 2.1 (and (2.19)-(2.20) if they apply);
5. Remarks 3.4 and 3.5.

Bad input (a malformed or out-of-range value) stops with a one-line
:class:`~acm_design.errors.InputError`.  A design that fails an assumption is
*not* an error of the input: :func:`analyze` still computes every check it can
and returns them all; a check that cannot be computed because an earlier one
failed (P when A is not Hurwitz, the bounds when c <= 0) is reported as
"not computed" with the reason.  :attr:`Analysis.passed` tells whether all
checks pass and :meth:`Analysis.failure` gives the one-line summary that
``acm-design`` prints before exiting with status 1.  :func:`format_text`
(:mod:`acm_design.analysis.checks_text`) writes the analysis for a person.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from acm_design.analysis.bounds import TheoremBounds, theorem_bounds
from acm_design.analysis.checks_json import (
    jsonable,
    remark_3_4_dict,
    remark_3_5_dict,
    uncertainty_dict,
)
from acm_design.analysis.checks_text import format_text
from acm_design.analysis.compensator import Remark34, Remark35, check_remark_3_4, check_remark_3_5
from acm_design.analysis.design import Design, check_task, is_diagonal
from acm_design.analysis.environments import UncertaintyStore, environment_models
from acm_design.analysis.error_system import (
    LyapunovSolution,
    PoleCheck,
    check_poles,
    error_system_matrices,
    hurwitz_hints,
    solve_lyapunov,
)
from acm_design.analysis.stages import Stage, run_stage
from acm_design.analysis.uncertainty import UncertaintyConstants
from acm_design.errors import InputError
from acm_design.files import JsonDocument
from acm_design.model.robot import RobotModel
from acm_design.model.trajectory_files import load_trajectory

__all__ = [
    "Analysis",
    "AnalysisDocument",
    "analysed_models",
    "analyze",
    "format_text",
    "is_theorem_3_1_form",
]


@dataclass(frozen=True)
class AnalysisDocument(JsonDocument):
    """An analysis as documented JSON: ``acm-design analyze --json`` (:meth:`Analysis.to_json`).

    One field per top-level key, each in its JSON form; the report's
    ``results.json`` holds it as the section ``analysis``.
    ``AnalysisDocument.from_json(analysis.to_json()) == analysis.to_document()``.

    Attributes
    ----------
    design : dict
        What was analysed: ``gains`` (K_p [1/s^2], K_v [1/s] of (3.11),
        ``filter_pole (alpha)`` [1/s], beta [-] and gamma [1/s] of (3.9), as
        given), ``adaptive`` (design set, eps of (2.9), ``leakage (lambda)``
        [1/s] and L of (2.7), Q of (2.5), theta0), ``true_model`` and
        ``nominal_model`` (descriptions),
        ``box_deg`` (the searched box: [low, high] per joint [deg]),
        ``searched_joints`` (1-based joints that enter D and N), ``Q_note``.
    poles : dict
        Assumption 2.1 for A of (3.17): ``values`` (its eigenvalues as [re, im]
        [1/s]), ``max_real`` (the largest real part [1/s]), ``assumption_2_1``
        (``max_real < 0``).
    theorem_3_1 : bool or None
        True when K_v = 2 Lambda, K_p = Lambda^2 for a diagonal Lambda > 0
        (Theorem 3.1); None when the gains are not of that form.
    lyapunov : dict or None
        P = P^T > 0 solving (2.5) A^T P + P A = -Q: ``residual`` (spectral
        norm of A^T P + P A + Q), ``lambda_min_P``, ``lambda_max_P``,
        ``lambda_min_PinvQ`` (lambda_m(P^-1 Q) [1/s]); None when A is not
        Hurwitz or no such P exists.
    uncertainty : dict
        Assumptions 3.1, 3.2 on the search box: ``c`` = 1 - max ||D^-1 dD||
        of (3.4) [-], ``b1``, ``b2`` (bounds of ||D^-1|| of (3.5) [1/(kg m^2)]),
        ``b3`` [kg m^2], ``b4`` [N m] (||dN|| <= b3 ||qdot||^2 + b4 of (3.6)),
        ``theta`` (Lemma 3.2's [b2 b3 / c, (1 - c)/c, b2 b4 / c] of (3.21)
        [-, -, rad/s^2]) and ``theta_norm`` (None both unless Assumption 3.1
        holds), ``lemma_3_1_min`` (min of 1 + lambda_m(sym E) of (3.18) [-]),
        ``assumption_3_1``, ``assumption_2_2``, ``worst`` (per constant:
        ``value``, where it is reached ``q_deg`` [deg], ``direction`` (the unit
        joint-velocity direction of b3, else None), the best ``sampled`` value
        and whether IPOPT ``refined`` it).
    theorem_2_1 : dict or None
        Theorem 2.1's constants: ``l_min``, ``l_max`` (2.11), ``mu`` (2.12),
        ``eps_bar`` (2.13), ``d0``, ``d1``, ``d2`` (2.14)-(2.16: d1 bounds
        ||x|| of (3.16), d2 ||theta_hat - theta|| ultimately), ``simplified``
        (lambda_m(P^-1 Q) >= lambda) with ``d1_simplified``, ``d2_simplified``
        of (2.19)-(2.20) (None unless simplified); None when P or c > 0 is
        missing.
    passed : bool
        Whether every check passes.
    status : str
        ``"all checks pass"`` or the failing checks with their figures
        (:meth:`Analysis.failure`).
    remark_3_4 : dict
        The compensator (3.22)-(3.23): ``K1``, ``K2``, ``K3`` (per-joint
        matrices), ``max_relative_error`` of its frequency response [-],
        ``gains_error``, ``holds``, ``pid_limit`` (alpha = 0: ``K_D``,
        ``K_P``, ``K_I``), ``pd_limit`` (gamma = 0: ``K_D``, ``K_P``).
    remark_3_5 : dict or None
        Remark 3.5's characteristic polynomial at alpha = 0, beta = 1:
        ``coefficient_error``, ``pole_error``, ``pole_tolerance``, ``holds``;
        None for non-diagonal gains.
    checks : list of dict
        Every check in order: ``ref`` (the paper's equation or assumption),
        ``statement``, ``passed``, ``detail``.
    """

    design: dict
    poles: dict
    theorem_3_1: bool | None
    lyapunov: dict | None
    uncertainty: dict
    theorem_2_1: dict | None
    passed: bool
    status: str
    remark_3_4: dict
    remark_3_5: dict | None
    checks: list


@dataclass(frozen=True)
class Analysis:
    """Everything :func:`analyze` found.

    Attributes
    ----------
    design : Design
        The analysed design.
    true_model, nominal_model : RobotModel
        The environment's arm and the designer's model.
    A, B : ndarray
        (3.17).
    poles : PoleCheck
        Assumption 2.1.
    theorem_3_1 : bool or None
        Whether K_v = 2 Lambda, K_p = Lambda^2 for a diagonal Lambda > 0 (None: not of that form).
    lyapunov : LyapunovSolution or None
        (2.5); None when A is not Hurwitz (no positive-definite solution).
    uncertainty : UncertaintyConstants
        Assumptions 3.1, 3.2, Lemmas 3.1, 3.2.
    bounds : TheoremBounds or None
        Theorem 2.1; None when P or c is not available.
    gains_positive_definite : bool
        K_p and K_v symmetric positive definite, as (3.11) requires.
    remark_3_4, remark_3_5 : Remark34, Remark35 or None
        The compensator checks (3.5 only for diagonal gains).
    stages : tuple of Stage
        The wall time of each stage and what it did
        (:mod:`acm_design.analysis.stages`; never part of the document).
    """

    design: Design
    true_model: RobotModel
    nominal_model: RobotModel
    A: np.ndarray
    B: np.ndarray
    poles: PoleCheck
    theorem_3_1: bool | None
    lyapunov: LyapunovSolution | None
    uncertainty: UncertaintyConstants
    bounds: TheoremBounds | None
    remark_3_4: Remark34
    remark_3_5: Remark35 | None
    gains_positive_definite: bool = True
    stages: tuple = field(default=(), repr=False, compare=False)

    @property
    def passed(self) -> bool:
        """Whether every check passes."""
        return all(ok for _, _, ok, _ in self.checks())

    def failure(self) -> str | None:
        """One line naming the failing checks with their figures (None if all pass)."""
        bad = [f"{ref} fails ({detail})" for ref, _, ok, detail in self.checks() if not ok]
        return "; ".join(bad) if bad else None

    def checks(self) -> list[tuple[str, str, bool, str]]:
        """(reference, statement, passed, detail) of every check."""
        hints = hurwitz_hints(self.design.gains)
        out = [self._check_gains(hints), self._check_poles(hints)]
        if self.theorem_3_1 is not None:
            out.append(self._check_theorem_3_1())
        out += [
            self._check_lyapunov(),
            self._check_assumption_3_1(),
            self._check_assumption_3_2(),
            self._check_lemma_3_1(),
            self._check_remark_3_4(),
        ]
        if self.remark_3_5 is not None:
            out.append(self._check_remark_3_5())
        if self.bounds is not None and self.bounds.simplified:
            out.append(self._check_simplified_bounds())
        out.append(self._check_theorem_2_1())
        return out

    def _check_gains(self, hints: list[str]) -> tuple[str, str, bool, str]:
        """(3.11): K_p, K_v symmetric positive definite (``hints``: :func:`hurwitz_hints`)."""
        return (
            "(3.11)",
            "K_p, K_v symmetric positive definite",
            self.gains_positive_definite,
            "Kp, Kv positive definite"
            if self.gains_positive_definite
            else "; ".join(h for h in hints if "definite" in h) or "Kp or Kv is not symmetric",
        )

    def _check_poles(self, hints: list[str]) -> tuple[str, str, bool, str]:
        """Assumption 2.1: A of (3.17) Hurwitz, with ``hints`` when it is not."""
        pole_detail = f"max Re = {self.poles.max_real:.6g}"
        if not self.poles.holds and hints:
            pole_detail += "; hint: " + "; ".join(hints)
        return (
            "Assumption 2.1",
            "all eigenvalues of A have negative real part",
            self.poles.holds,
            pole_detail,
        )

    def _check_theorem_3_1(self) -> tuple[str, str, bool, str]:
        """Theorem 3.1: gains Kv = 2 Lambda, Kp = Lambda^2 give a stable A."""
        return (
            "Theorem 3.1",
            "Kv = 2 Lambda, Kp = Lambda^2 => A stable",
            self.theorem_3_1 and self.poles.holds,
            "gains of that form",
        )

    def _check_lyapunov(self) -> tuple[str, str, bool, str]:
        """(2.5): P = P^T > 0 solves the Lyapunov equation (residual relative to ||Q||)."""
        ly = self.lyapunov
        return (
            "(2.5)",
            "P = P^T > 0 solves A^T P + P A = -Q",
            ly is not None
            and ly.lambda_min_P > 0
            and ly.residual < 1e-9 * max(1.0, float(np.linalg.norm(self.design.adaptive.Q, 2))),
            "not computed: A is not Hurwitz (Assumption 2.1)"
            if ly is None
            else f"residual {ly.residual:.3g}, lambda_m(P) = {ly.lambda_min_P:.6g}",
        )

    def _check_assumption_3_1(self) -> tuple[str, str, bool, str]:
        """Assumption 3.1: c = 1 - max ||D^-1 dD|| of (3.4) in (0, 1], where it is reached."""
        u = self.uncertainty
        worst = u.worst["DinvdD"]
        where = ", ".join(f"{x:.1f}" for x in np.degrees(worst.q))
        c_detail = f"c = {u.c:.6g}, max ||D^-1 dD|| = {worst.value:.4g} at q = [{where}] deg"
        if not u.assumption_3_1:
            c_detail += "; hint: a smaller payload, more digits or --box trajectory"
        return ("Assumption 3.1", "c = 1 - max ||D^-1 dD|| in (0, 1)", u.assumption_3_1, c_detail)

    def _check_assumption_3_2(self) -> tuple[str, str, bool, str]:
        """Assumption 3.2: the bounds b1-b4 of (3.5)-(3.6) (they always exist on a box)."""
        u = self.uncertainty
        return (
            "Assumption 3.2",
            "b1 <= ||D^-1|| <= b2, ||dN|| <= b3 ||qdot||^2 + b4",
            True,
            f"b1..b4 = {u.b1:.4g}, {u.b2:.4g}, {u.b3:.4g}, {u.b4:.4g}",
        )

    def _check_lemma_3_1(self) -> tuple[str, str, bool, str]:
        """Lemma 3.1 / Assumption 2.2: 1 + lambda_m(sym E) >= c of (3.18)."""
        u = self.uncertainty
        return (
            "Lemma 3.1 / Assumption 2.2",
            "1 + lambda_m(sym E) >= c",
            u.assumption_2_2,
            f"min = {u.lemma_3_1_min:.6g} vs c = {u.c:.6g}",
        )

    def _check_remark_3_4(self) -> tuple[str, str, bool, str]:
        """Remark 3.4: the controller is the compensator (3.22)-(3.23)."""
        return (
            "Remark 3.4",
            "compensator = K1 s + K2 + K3/(s + alpha)",
            self.remark_3_4.holds,
            f"rel. error {self.remark_3_4.max_relative_error:.2g}",
        )

    def _check_remark_3_5(self) -> tuple[str, str, bool, str]:
        """Remark 3.5: the characteristic polynomial of A at alpha = 0, beta = 1."""
        return (
            "Remark 3.5",
            "det(sI - A) = prod(s^2 + kv s + kp)(s + gamma) at alpha=0, beta=1",
            self.remark_3_5.holds,
            f"coef. error {self.remark_3_5.coefficient_error:.2g}",
        )

    def _check_simplified_bounds(self) -> tuple[str, str, bool, str]:
        """(2.19)-(2.20), where they apply, equal (2.15)-(2.16) to 1e-9 relative."""
        b = self.bounds
        agree = (
            abs(b.d1 - b.d1_simplified) <= 1e-9 * b.d1
            and abs(b.d2 - b.d2_simplified) <= 1e-9 * b.d2
        )
        return ("(2.19)-(2.20)", "simplified bounds equal (2.15)-(2.16)", agree, "")

    def _check_theorem_2_1(self) -> tuple[str, str, bool, str]:
        """Theorem 2.1: finite ultimate bounds d0, d1, d2 of (2.14)-(2.16)."""
        b = self.bounds
        return (
            "Theorem 2.1",
            "ultimate bounds d0, d1, d2 of (2.14)-(2.16) exist",
            b is not None and all(np.isfinite([b.mu, b.eps_bar, b.d0, b.d1, b.d2])),
            f"d1 = {b.d1:.6g}, d2 = {b.d2:.6g}" if b is not None else self._why_no_bounds(),
        )

    def _why_no_bounds(self) -> str:
        """Why Theorem 2.1's bounds were not computed (no P of (2.5), or c <= 0 of (3.4))."""
        why = []
        if self.lyapunov is None:
            why.append("no P (Assumption 2.1)")
        if not self.uncertainty.assumption_3_1:
            why.append("c <= 0 (Assumption 3.1)")
        return "not computed: " + ", ".join(why)

    def to_document(self) -> AnalysisDocument:
        """The analysis as its typed document (``acm-design analyze --json``)."""
        ly = self.lyapunov
        return AnalysisDocument(
            design=self._design_dict(),
            poles={
                "values": [[p.real, p.imag] for p in self.poles.poles],
                "max_real": self.poles.max_real,
                "assumption_2_1": self.poles.holds,
            },
            theorem_3_1=self.theorem_3_1,
            lyapunov=None
            if ly is None
            else {
                "residual": ly.residual,
                "lambda_min_P": ly.lambda_min_P,
                "lambda_max_P": ly.lambda_max_P,
                "lambda_min_PinvQ": ly.lambda_min_PinvQ,
            },
            uncertainty=uncertainty_dict(self.uncertainty),
            theorem_2_1=None if self.bounds is None else self.bounds.to_json(),
            passed=self.passed,
            status="all checks pass" if self.passed else self.failure(),
            remark_3_4=remark_3_4_dict(self.remark_3_4),
            remark_3_5=None if self.remark_3_5 is None else remark_3_5_dict(self.remark_3_5),
            checks=[
                {"ref": ref, "statement": s, "passed": bool(ok), "detail": d}
                for ref, s, ok, d in self.checks()
            ],
        )

    def to_json(self) -> dict:
        """The documented JSON of :class:`AnalysisDocument` (``analyze --json``, the report's
        ``results.json`` section ``analysis``): plain JSON values, stable keys."""
        return self.to_document().to_json()

    def _design_dict(self) -> dict:
        """``to_json()["design"]``: gains (3.9)-(3.11), adaptive law, models, search box."""
        u, g = self.uncertainty, self.design.gains
        return {
            "gains": {k: jsonable(v) for k, v in g.describe().items()},
            "adaptive": {k: jsonable(v) for k, v in self.design.adaptive.describe().items()},
            "true_model": self.true_model.describe(),
            "nominal_model": self.nominal_model.describe(),
            "box_deg": u.box_deg.tolist(),
            "searched_joints": [j + 1 for j in u.searched],
            "Q_note": "the paper does not state Q; default identity",
        }


def analysed_models(design: Design, base: RobotModel | None = None):
    """The analysed environment's (true arm, nominal model): payload and rounding of the design.

    The environment with every uncertainty the settings name -- the payload of
    ``design.settings`` on the true arm and the nominal model rounded to its
    ``digits`` (the paper's "LP") -- through the one rule of
    :func:`acm_design.analysis.environments.environment_models`.
    """
    base = base or design.true_arm()
    return environment_models(base, payload=True, rounded=True, settings=design.settings)


def is_theorem_3_1_form(kp: np.ndarray, kv: np.ndarray) -> bool:
    """Whether Kv = 2 Lambda and Kp = Lambda^2 for a diagonal Lambda > 0."""
    if not is_diagonal(kv) or np.diag(kv).min() <= 0:
        return False
    lam = np.diag(kv) / 2
    return bool(np.allclose(kp, np.diag(lam**2), rtol=1e-12, atol=0))


def analyze(design: Design, progress=None, store: UncertaintyStore | None = None) -> Analysis:
    """Run the whole design analysis (module doc).

    Parameters
    ----------
    design : Design
        Gains, adaptive parameters and analysis settings.
    progress : callable, optional
        ``progress(message)`` is called before each long step.
    store : UncertaintyStore, optional
        Where the uncertainty constants are computed once and kept for other
        users of the same environment (the report's Theorem 2.1 checks).

    Returns
    -------
    Analysis
        Every check, passed or not (see :attr:`Analysis.passed`).

    Raises
    ------
    InputError
        When an input is invalid (a failing assumption is not an error).
    """
    say = progress or (lambda _msg: None)
    gains, adaptive = design.gains, design.adaptive
    stages: list[Stage] = []
    say("poles of A (Assumption 2.1)")
    poles, gains_pd, (A, B) = run_stage(
        stages, "error_system", "error system (3.17), poles of A", _error_system, gains
    )
    lyap = run_stage(
        stages, "lyapunov", "Lyapunov equation (2.5)", _lyapunov, A, adaptive.Q, poles, say
    )
    true, nominal, trajectory = run_stage(
        stages, "models", "true arm, nominal model, reference", _models, design
    )
    say("uncertainty constants (sampling + IPOPT)")
    unc = _uncertainty(
        store or UncertaintyStore(), design.settings, true, nominal, trajectory, stages
    )
    bounds = run_stage(
        stages, "bounds", "Theorem 2.1 constants (2.11)-(2.16)", _bounds, adaptive, lyap, unc
    )
    diagonal = is_diagonal(gains.kp) and is_diagonal(gains.kv)
    remarks = run_stage(stages, "remarks", "Remarks 3.4, 3.5", _remarks, gains, diagonal)
    return Analysis(
        design=design,
        true_model=true,
        nominal_model=nominal,
        A=A,
        B=B,
        poles=poles,
        theorem_3_1=is_theorem_3_1_form(gains.kp, gains.kv) or None,
        lyapunov=lyap,
        uncertainty=unc,
        bounds=bounds,
        remark_3_4=remarks[0],
        remark_3_5=remarks[1],
        gains_positive_definite=gains_pd,
        stages=tuple(stages),
    )


def _uncertainty(store, settings, true, nominal, trajectory, stages: list):
    """The uncertainty constants from ``store``, their stages appended to ``stages``."""
    margin = f", margin {settings.box_margin_deg:g} deg" if settings.box == "trajectory" else ""
    run_stage(
        stages,
        "box",
        "search box",
        store.box,
        settings,
        trajectory,
        true,
        detail=settings.box + margin,
    )
    kept = store.holds(true, nominal, settings, trajectory)
    unc = run_stage(
        stages,
        "uncertainty",
        "uncertainty constants (3.4)-(3.6)",
        store.constants,
        true,
        nominal,
        settings,
        trajectory,
        detail="kept from an earlier computation" if kept else "",
    )
    if not kept:
        stages += [replace(st, depth=st.depth + 1) for st in unc.stages]
    return unc


def _error_system(gains):
    """Assumption 2.1's poles, (3.11)'s definiteness and A, B of (3.17)."""
    return check_poles(gains), _gains_positive_definite(gains), error_system_matrices(gains)


def _models(design: Design):
    """The analysed (true arm, nominal model) and the reference, their sizes and the arm's
    limits along it checked."""
    true, nominal = analysed_models(design)
    trajectory = load_trajectory(design.trajectory)
    check_task(design, true, trajectory)
    return true, nominal, trajectory


def _remarks(gains, diagonal: bool):
    """Remark 3.4, and Remark 3.5 for diagonal gains (None otherwise)."""
    return check_remark_3_4(gains), check_remark_3_5(gains) if diagonal else None


def _gains_positive_definite(gains) -> bool:
    """Whether K_p and K_v are symmetric positive definite, as (3.11) requires."""
    try:
        gains.check_positive_definite()
    except InputError:
        return False
    return True


def _lyapunov(A: np.ndarray, Q: np.ndarray, poles: PoleCheck, say) -> LyapunovSolution | None:
    """P of the Lyapunov equation (2.5) for A of (3.17); None unless a P = P^T > 0 exists.

    Raises
    ------
    InputError
        If Q is not of the size of A.
    """
    if Q.shape != A.shape:
        raise InputError(f"Q is {Q.shape[0]}x{Q.shape[1]}: A is {A.shape[0]}x{A.shape[1]}")
    if not poles.holds:
        return None  # A is not Hurwitz (Assumption 2.1): no positive-definite solution
    say("Lyapunov equation (2.5)")
    try:
        return solve_lyapunov(A, Q)
    except InputError:
        return None  # (2.5) has no positive-definite solution: reported by the checks


def _bounds(adaptive, lyap: LyapunovSolution | None, unc: UncertaintyConstants):
    """Theorem 2.1's constants (2.11)-(2.16); None without P (2.5) or with c <= 0 (3.4)."""
    if lyap is None or not unc.assumption_3_1:
        return None
    return theorem_bounds(
        adaptive.eps,
        adaptive.leakage,
        adaptive.L,
        lyap.lambda_min_P,
        lyap.lambda_min_PinvQ,
        unc.c,
        unc.theta,
    )
