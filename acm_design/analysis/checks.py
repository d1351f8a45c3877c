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
``acm-design`` prints before exiting with status 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acm_design.analysis.bounds import TheoremBounds, theorem_bounds
from acm_design.analysis.compensator import Remark34, Remark35, check_remark_3_4, check_remark_3_5
from acm_design.analysis.design import Design, check_dimensions, is_diagonal
from acm_design.analysis.environments import UncertaintyStore, environment_models
from acm_design.analysis.error_system import (
    LyapunovSolution,
    PoleCheck,
    check_poles,
    error_system_matrices,
    hurwitz_hints,
    solve_lyapunov,
)
from acm_design.analysis.uncertainty import UncertaintyConstants
from acm_design.errors import InputError
from acm_design.model.robot import RobotModel, load_model
from acm_design.model.trajectory import load_trajectory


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
        u, ly, b = self.uncertainty, self.lyapunov, self.bounds
        hints = hurwitz_hints(self.design.gains)
        pole_detail = f"max Re = {self.poles.max_real:.6g}"
        if not self.poles.holds and hints:
            pole_detail += "; hint: " + "; ".join(hints)
        worst = u.worst["DinvdD"]
        where = ", ".join(f"{x:.1f}" for x in np.degrees(worst.q))
        c_detail = f"c = {u.c:.6g}, max ||D^-1 dD|| = {worst.value:.4g} at q = [{where}] deg"
        if not u.assumption_3_1:
            c_detail += "; hint: a smaller payload, more digits or --box trajectory"
        out = [
            (
                "(3.11)",
                "K_p, K_v symmetric positive definite",
                self.gains_positive_definite,
                "Kp, Kv positive definite"
                if self.gains_positive_definite
                else "; ".join(h for h in hints if "definite" in h) or "Kp or Kv is not symmetric",
            ),
            (
                "Assumption 2.1",
                "all eigenvalues of A have negative real part",
                self.poles.holds,
                pole_detail,
            ),
            (
                "(2.5)",
                "P = P^T > 0 solves A^T P + P A = -Q",
                ly is not None
                and ly.lambda_min_P > 0
                and ly.residual < 1e-9 * max(1.0, float(np.linalg.norm(self.design.adaptive.Q, 2))),
                "not computed: A is not Hurwitz (Assumption 2.1)"
                if ly is None
                else f"residual {ly.residual:.3g}, lambda_m(P) = {ly.lambda_min_P:.6g}",
            ),
            (
                "Assumption 3.1",
                "c = 1 - max ||D^-1 dD|| in (0, 1)",
                u.assumption_3_1,
                c_detail,
            ),
            (
                "Assumption 3.2",
                "b1 <= ||D^-1|| <= b2, ||dN|| <= b3 ||qdot||^2 + b4",
                True,
                f"b1..b4 = {u.b1:.4g}, {u.b2:.4g}, {u.b3:.4g}, {u.b4:.4g}",
            ),
            (
                "Lemma 3.1 / Assumption 2.2",
                "1 + lambda_m(sym E) >= c",
                u.assumption_2_2,
                f"min = {u.lemma_3_1_min:.6g} vs c = {u.c:.6g}",
            ),
            (
                "Remark 3.4",
                "compensator = K1 s + K2 + K3/(s + alpha)",
                self.remark_3_4.holds,
                f"rel. error {self.remark_3_4.max_relative_error:.2g}",
            ),
        ]
        if self.theorem_3_1 is not None:
            out.insert(
                2,
                (
                    "Theorem 3.1",
                    "Kv = 2 Lambda, Kp = Lambda^2 => A stable",
                    self.theorem_3_1 and self.poles.holds,
                    "gains of that form",
                ),
            )
        if self.remark_3_5 is not None:
            out.append(
                (
                    "Remark 3.5",
                    "det(sI - A) = prod(s^2 + kv s + kp)(s + gamma) at alpha=0, beta=1",
                    self.remark_3_5.holds,
                    f"coef. error {self.remark_3_5.coefficient_error:.2g}",
                )
            )
        if b is not None and b.simplified:
            agree = (
                abs(b.d1 - b.d1_simplified) <= 1e-9 * b.d1
                and abs(b.d2 - b.d2_simplified) <= 1e-9 * b.d2
            )
            out.append(("(2.19)-(2.20)", "simplified bounds equal (2.15)-(2.16)", agree, ""))
        out.append(
            (
                "Theorem 2.1",
                "ultimate bounds d0, d1, d2 of (2.14)-(2.16) exist",
                b is not None and all(np.isfinite([b.mu, b.eps_bar, b.d0, b.d1, b.d2])),
                f"d1 = {b.d1:.6g}, d2 = {b.d2:.6g}" if b is not None else self._why_no_bounds(),
            )
        )
        return out

    def _why_no_bounds(self) -> str:
        why = []
        if self.lyapunov is None:
            why.append("no P (Assumption 2.1)")
        if not self.uncertainty.assumption_3_1:
            why.append("c <= 0 (Assumption 3.1)")
        return "not computed: " + ", ".join(why)

    def as_dict(self) -> dict:
        """JSON-ready results with stable keys."""
        u, ly, g = self.uncertainty, self.lyapunov, self.design.gains
        r4 = self.remark_3_4
        return {
            "design": {
                "gains": {k: _jsonable(v) for k, v in g.describe().items()},
                "adaptive": {k: _jsonable(v) for k, v in self.design.adaptive.describe().items()},
                "true_model": self.true_model.describe(),
                "nominal_model": self.nominal_model.describe(),
                "box_deg": u.box_deg.tolist(),
                "searched_joints": [j + 1 for j in u.searched],
                "Q_note": "the paper does not state Q; default identity",
            },
            "poles": {
                "values": [[p.real, p.imag] for p in self.poles.poles],
                "max_real": self.poles.max_real,
                "assumption_2_1": self.poles.holds,
            },
            "theorem_3_1": self.theorem_3_1,
            "lyapunov": None
            if ly is None
            else {
                "residual": ly.residual,
                "lambda_min_P": ly.lambda_min_P,
                "lambda_max_P": ly.lambda_max_P,
                "lambda_min_PinvQ": ly.lambda_min_PinvQ,
            },
            "uncertainty": {
                "c": u.c,
                "b1": u.b1,
                "b2": u.b2,
                "b3": u.b3,
                "b4": u.b4,
                "theta": u.theta.tolist() if u.assumption_3_1 else None,
                "theta_norm": float(np.linalg.norm(u.theta)) if u.assumption_3_1 else None,
                "lemma_3_1_min": u.lemma_3_1_min,
                "assumption_3_1": u.assumption_3_1,
                "assumption_2_2": u.assumption_2_2,
                "worst": {k: w.as_dict() for k, w in u.worst.items()},
            },
            "theorem_2_1": None if self.bounds is None else self.bounds.as_dict(),
            "passed": self.passed,
            "status": "all checks pass" if self.passed else self.failure(),
            "remark_3_4": {
                "K1": r4.K1.tolist(),
                "K2": r4.K2.tolist(),
                "K3": r4.K3.tolist(),
                "max_relative_error": r4.max_relative_error,
                "gains_error": r4.gains_error,
                "holds": r4.holds,
                "pid_limit": {k: v.tolist() for k, v in r4.pid_limit.items()},
                "pd_limit": {k: v.tolist() for k, v in r4.pd_limit.items()},
            },
            "remark_3_5": None
            if self.remark_3_5 is None
            else {
                "coefficient_error": self.remark_3_5.coefficient_error,
                "pole_error": self.remark_3_5.pole_error,
                "pole_tolerance": self.remark_3_5.pole_tolerance,
                "holds": self.remark_3_5.holds,
            },
            "checks": [
                {"ref": ref, "statement": s, "passed": bool(ok), "detail": d}
                for ref, s, ok, d in self.checks()
            ],
        }


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def analysed_models(design: Design, base: RobotModel | None = None):
    """The analysed environment's (true arm, nominal model): payload and rounding of the design.

    The environment with every uncertainty the settings name -- the payload of
    ``design.settings`` on the true arm and the nominal model rounded to its
    ``digits`` (the paper's "LP") -- through the one rule of
    :func:`acm_design.analysis.environments.environment_models`.
    """
    base = base or load_model(design.model)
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
    gains, adaptive, s = design.gains, design.adaptive, design.settings
    say("poles of A (Assumption 2.1)")
    poles = check_poles(gains)
    try:
        gains.check_positive_definite()
        gains_pd = True
    except InputError:
        gains_pd = False
    A, B = error_system_matrices(gains)
    if adaptive.Q.shape != A.shape:
        raise InputError(
            f"Q is {adaptive.Q.shape[0]}x{adaptive.Q.shape[1]}: A is {A.shape[0]}x{A.shape[1]}"
        )
    lyap = None
    if poles.holds:
        say("Lyapunov equation (2.5)")
        try:
            lyap = solve_lyapunov(A, adaptive.Q)
        except InputError:
            lyap = None  # (2.5) has no positive-definite solution: reported by the checks
    true, nominal = analysed_models(design)
    trajectory = load_trajectory(design.trajectory)
    check_dimensions(design, true, trajectory)
    say("uncertainty constants (sampling + IPOPT)")
    store = store or UncertaintyStore()
    unc = store.constants(true, nominal, s, trajectory)
    bounds = None
    if lyap is not None and unc.assumption_3_1:
        bounds = theorem_bounds(
            adaptive.eps,
            adaptive.leakage,
            adaptive.L,
            lyap.lambda_min_P,
            lyap.lambda_min_PinvQ,
            unc.c,
            unc.theta,
        )
    diagonal = is_diagonal(gains.kp) and is_diagonal(gains.kv)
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
        remark_3_4=check_remark_3_4(gains),
        remark_3_5=check_remark_3_5(gains) if diagonal else None,
        gains_positive_definite=gains_pd,
    )


def _mat_text(mat: np.ndarray) -> str:
    n = mat.shape[0]
    if is_diagonal(mat):
        d = np.diag(mat)
        return (
            f"{d[0]:.6g} I"
            if np.all(d == d[0])
            else "diag(" + ", ".join(f"{x:.6g}" for x in d) + ")"
        )
    return "[" + "; ".join(" ".join(f"{x:.6g}" for x in mat[i]) for i in range(n)) + "]"


def format_text(result: Analysis) -> str:
    """The analysis as aligned text for a person."""
    d, u, ly, b = result.design, result.uncertainty, result.lyapunov, result.bounds
    lines = ["acm-design analyze: design analysis before simulation", ""]
    lines.append(f"  true arm (environment): {result.true_model.describe()}")
    lines.append(f"  nominal model (designer): {result.nominal_model.describe()}")
    g = d.gains.describe()
    lines.append(
        f"  gains (3.9)-(3.11): Kp = {g['Kp']}, Kv = {g['Kv']}, alpha (filter pole) = "
        f"{d.gains.filter_pole:g}, beta = {d.gains.beta:g}, gamma = {d.gains.gamma:g}"
    )
    a = d.adaptive
    lines.append(
        f"  adaptive law (2.6)-(2.10): design set {a.name}: eps = {a.eps:g}, "
        f"lambda (leakage) = {a.leakage:g}, L = {_mat_text(a.L)}"
    )
    lines.append(
        f"  Q of (2.5) = {_mat_text(a.Q)}   (the paper does not state Q; default identity)"
    )
    lines += ["", "Poles of A (3.17), Assumption 2.1"]
    for i, p in enumerate(result.poles.poles):
        lines.append(f"  {i + 1:2d}  {p.real:14.6f} {p.imag:+14.6f}j")
    lines.append(f"  stability margin: max Re = {result.poles.max_real:.6g}")
    lines += ["", "Lyapunov equation (2.5): A^T P + P A = -Q"]
    if ly is None:
        lines.append("  not computed: A is not Hurwitz (Assumption 2.1), no positive-definite P")
    else:
        lines.append(f"  lambda_m(P) = {ly.lambda_min_P:.6g}   lambda_M(P) = {ly.lambda_max_P:.6g}")
        lines.append(
            f"  lambda_m(P^-1 Q) = {ly.lambda_min_PinvQ:.6g}   residual = {ly.residual:.3g}"
        )
    box = "  ".join(
        f"q{j + 1} in [{u.box_deg[j, 0]:.1f}, {u.box_deg[j, 1]:.1f}]" for j in range(len(u.box_deg))
    )
    held = [j + 1 for j in range(len(u.box_deg)) if j not in u.searched]
    lines += ["", f"Uncertainty constants over {box} deg"]
    if held:
        lines.append(f"  (joints {held} do not enter D, N: the search is {len(u.searched)}-D)")
    labels = {
        "DinvdD": ("max ||D^-1 dD|| = 1 - c", "(3.4)"),
        "Dinv_min": ("b1 = min ||D^-1||", "(3.5)"),
        "Dinv_max": ("b2 = max ||D^-1||", "(3.5)"),
        "b3": ("b3 (Coriolis part)", "(3.6)"),
        "b4": ("b4 (gravity part)", "(3.6)"),
        "lemma_3_1": ("min 1 + lambda_m(sym E)", "(3.18)"),
    }
    lines.append(
        f"  {'quantity':28s} {'eq.':7s} {'value':>12s} {'sampled':>12s}  attained at q [deg]"
    )
    for key, (label, eq) in labels.items():
        w = u.worst[key]
        where = ", ".join(f"{x:.2f}" for x in np.degrees(w.q))
        lines.append(f"  {label:28s} {eq:7s} {w.value:12.6g} {w.sampled:12.6g}  [{where}]")
    if u.assumption_3_1:
        theta = ", ".join(f"{x:.6g}" for x in u.theta)
        lines.append(f"  c = {u.c:.6g}; theta (Lemma 3.2) = [{theta}]")
    else:
        lines.append(f"  c = {u.c:.6g} <= 0: Assumption 3.1 fails, theta (Lemma 3.2) not defined")
    lines += ["", "Theorem 2.1 constants (2.11)-(2.16)"]
    if b is None:
        lines.append("  " + result._why_no_bounds())
    else:
        for key in ("l_min", "l_max", "mu", "eps_bar", "d0", "d1", "d2"):
            lines.append(f"  {key:8s} = {getattr(b, key):.6g}")
    if b is None:
        pass
    elif b.simplified:
        lines.append(f"  (2.19) d1 = {b.d1_simplified:.6g}   (2.20) d2 = {b.d2_simplified:.6g}")
    else:
        lines.append("  (2.19)-(2.20) do not apply: lambda_m(P^-1 Q) < lambda")
    r4 = result.remark_3_4
    lines += ["", "Remark 3.4: compensator = K1 s + K2 + K3/(s + alpha)   (3.22)-(3.23)"]
    lines.append(f"  K1 = {_mat_text(r4.K1)}   K2 = {_mat_text(r4.K2)}   K3 = {_mat_text(r4.K3)}")
    pid = r4.pid_limit
    lines.append(
        f"  PID limit (alpha = 0): K_D = {_mat_text(pid['K_D'])}, K_P = {_mat_text(pid['K_P'])}, "
        f"K_I = {_mat_text(pid['K_I'])};  PD limit (gamma = 0): K_D = Kv, K_P = Kp"
    )
    lines += ["", "Checks"]
    for ref, statement, ok, detail in result.checks():
        lines.append(f"  [{'PASS' if ok else 'FAIL'}] {ref:27s} {statement}  ({detail})")
    lines.append("")
    lines.append(
        "verdict: " + ("all checks pass" if result.passed else "FAIL: " + result.failure())
    )
    return "\n".join(lines)
