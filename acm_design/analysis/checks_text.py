"""The analysis of :mod:`acm_design.analysis.checks` as aligned text for a person.

:func:`format_text` writes one section per step of
:func:`~acm_design.analysis.checks.analyze` -- the design, the poles of A
(3.17), the Lyapunov P of (2.5), the uncertainty constants (3.4)-(3.6),
(3.18), the constants of Theorem 2.1, Remark 3.4 -- then every check and the
verdict; :func:`format_stages` the wall time of each stage (``analyze`` prints it after).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from acm_design.analysis.design import is_diagonal
from acm_design.analysis.uncertainty import WORST_CASES

if TYPE_CHECKING:
    from acm_design.analysis.checks import Analysis
    from acm_design.analysis.compensator import Remark34
    from acm_design.analysis.error_system import LyapunovSolution, PoleCheck
    from acm_design.analysis.uncertainty import UncertaintyConstants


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
    lines = ["acm-design analyze: design analysis before simulation"]
    for section in (
        _design_text(result),
        _poles_text(result.poles),
        _lyapunov_text(result.lyapunov),
        _uncertainty_text(result.uncertainty),
        _bounds_text(result),
        _remark_3_4_text(result.remark_3_4),
        _checks_text(result),
    ):
        lines += ["", *section]
    return "\n".join(lines)


def _design_text(result: Analysis) -> list[str]:
    """The arms, the gains (3.9)-(3.11), the adaptive law (2.6)-(2.10) and Q of (2.5)."""
    d = result.design
    lines = [f"  true arm (environment): {result.true_model.describe()}"]
    lines.append(f"  nominal model (designer): {result.nominal_model.describe()}")
    lines.append(f"  reference q_d (3.10): {result.design.trajectory}")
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
    return lines


def _poles_text(poles: PoleCheck) -> list[str]:
    """The poles of A (3.17) and the stability margin (Assumption 2.1)."""
    lines = ["Poles of A (3.17), Assumption 2.1"]
    for i, p in enumerate(poles.poles):
        lines.append(f"  {i + 1:2d}  {p.real:14.6f} {p.imag:+14.6f}j")
    lines.append(f"  stability margin: max Re = {poles.max_real:.6g}")
    return lines


def _lyapunov_text(ly: LyapunovSolution | None) -> list[str]:
    """The eigenvalues of P of (2.5) and its residual."""
    lines = ["Lyapunov equation (2.5): A^T P + P A = -Q"]
    if ly is None:
        lines.append("  not computed: A is not Hurwitz (Assumption 2.1), no positive-definite P")
    else:
        lines.append(f"  lambda_m(P) = {ly.lambda_min_P:.6g}   lambda_M(P) = {ly.lambda_max_P:.6g}")
        lines.append(
            f"  lambda_m(P^-1 Q) = {ly.lambda_min_PinvQ:.6g}   residual = {ly.residual:.3g}"
        )
    return lines


def _uncertainty_text(u: UncertaintyConstants) -> list[str]:
    """The worst cases of (3.4)-(3.6) and (3.18) over the box, c and theta (Lemma 3.2)."""
    box = "  ".join(
        f"q{j + 1} in [{u.box_deg[j, 0]:.1f}, {u.box_deg[j, 1]:.1f}]" for j in range(len(u.box_deg))
    )
    held = [j + 1 for j in range(len(u.box_deg)) if j not in u.searched]
    lines = [f"Uncertainty constants over {box} deg"]
    if held:
        lines.append(f"  (joints {held} do not enter D, N: the search is {len(u.searched)}-D)")
    lines.append(
        f"  {'quantity':28s} {'eq.':7s} {'value':>12s} {'sampled':>12s}  attained at q [deg]"
    )
    for key, (label, eq) in WORST_CASES.items():
        w = u.worst[key]
        where = ", ".join(f"{x:.2f}" for x in np.degrees(w.q))
        lines.append(f"  {label:28s} {eq:7s} {w.value:12.6g} {w.sampled:12.6g}  [{where}]")
    if u.assumption_3_1:
        theta = ", ".join(f"{x:.6g}" for x in u.theta)
        lines.append(f"  c = {u.c:.6g}; theta (Lemma 3.2) = [{theta}]")
    else:
        lines.append(f"  c = {u.c:.6g} <= 0: Assumption 3.1 fails, theta (Lemma 3.2) not defined")
    return lines


def _bounds_text(result: Analysis) -> list[str]:
    """Theorem 2.1's constants (2.11)-(2.16), and (2.19)-(2.20) where they apply."""
    b = result.bounds
    lines = ["Theorem 2.1 constants (2.11)-(2.16)"]
    if b is None:
        lines.append("  " + result._why_no_bounds())
        return lines
    for key in ("l_min", "l_max", "mu", "eps_bar", "d0", "d1", "d2"):
        lines.append(f"  {key:8s} = {getattr(b, key):.6g}")
    if b.simplified:
        lines.append(f"  (2.19) d1 = {b.d1_simplified:.6g}   (2.20) d2 = {b.d2_simplified:.6g}")
    else:
        lines.append("  (2.19)-(2.20) do not apply: lambda_m(P^-1 Q) < lambda")
    return lines


def _remark_3_4_text(r4: Remark34) -> list[str]:
    """K1-K3 of the compensator (3.22)-(3.23) and its PID and PD limits (Remark 3.4)."""
    lines = ["Remark 3.4: compensator = K1 s + K2 + K3/(s + alpha)   (3.22)-(3.23)"]
    lines.append(f"  K1 = {_mat_text(r4.K1)}   K2 = {_mat_text(r4.K2)}   K3 = {_mat_text(r4.K3)}")
    pid = r4.pid_limit
    lines.append(
        f"  PID limit (alpha = 0): K_D = {_mat_text(pid['K_D'])}, K_P = {_mat_text(pid['K_P'])}, "
        f"K_I = {_mat_text(pid['K_I'])};  PD limit (gamma = 0): K_D = Kv, K_P = Kp"
    )
    return lines


def _checks_text(result: Analysis) -> list[str]:
    """Every check as PASS/FAIL with its figures, then the verdict."""
    lines = ["Checks"]
    for ref, statement, ok, detail in result.checks():
        lines.append(f"  [{'PASS' if ok else 'FAIL'}] {ref:27s} {statement}  ({detail})")
    lines.append("")
    lines.append(
        "verdict: " + ("all checks pass" if result.passed else "FAIL: " + result.failure())
    )
    return lines


def format_stages(result: Analysis) -> str:
    """The wall time of each stage of the analysis and what it did (``analyze``'s last section).

    Parameters
    ----------
    result : Analysis
        An analysis whose :attr:`~acm_design.analysis.checks.Analysis.stages` were timed.

    Returns
    -------
    str
        One line per stage (the refinement's worst cases indented below it), then the total.
    """
    lines = ["Stage times (wall clock; `analyze --json`: stages)"]
    for st in result.stages:
        label = ("  " * st.depth + st.label)[:40]
        lines.append(f"  {label:40s} {st.seconds:8.3f} s  {st.detail}".rstrip())
    total = sum(st.seconds for st in result.stages if st.depth == 0)
    lines.append(f"  {'total':40s} {total:8.3f} s")
    return "\n".join(lines)
