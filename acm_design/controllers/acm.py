"""ACM -- the adaptive control method of Sections 2-3.

The nonlinear feedback (3.7) with the nominal model, the linear compensator
(3.9) with the filter (3.11), and the adaptive robust control
``u = -rho sat(eta)`` of (2.6), (2.8)-(2.10) with the adaptive law (2.7), the
bounding function phi of (3.21) and zeta of (3.20).  P is the solution of the
Lyapunov equation (2.5) for the design's A (3.17) and Q.

Notation: ``filter_pole`` is the paper's alpha of (3.11); ``alpha_vec`` is the
other alpha, B^T P x of (2.8); ``leakage`` is lambda of (2.7).
"""

from __future__ import annotations

import casadi as ca

from acm_design.analysis.uncertainty import P_THETA
from acm_design.controllers.base import ESTIMATE_STATE, Controller, Field
from acm_design.controllers.compensator_law import (
    COMPENSATOR_OPTIONS,
    compensator_fields,
    compensator_values,
    linear_compensator,
    nonlinear_feedback,
)

N_THETA = P_THETA  # p of Lemma 3.2: phi of (3.21) has three entries


def sat(xi):
    """(2.10): xi if ||xi|| <= 1, else xi / ||xi|| -- written without a division by zero."""
    return xi / ca.fmax(1.0, ca.norm_2(xi))


def adaptive_robust_control(x, e, ed, xf, zeta):
    """(2.4), (2.6)-(2.10), (3.21): u, rho and the adaptive law's theta_hat_dot.

    ``x`` holds eps, leakage, L, P, theta_hat, q_d-velocity; ``e``, ``ed``,
    ``xf`` the state of (3.16); ``zeta`` of (3.20).
    """
    n = e.shape[0]
    state = ca.vertcat(e, ed, xf)  # x of (3.16)
    alpha_vec = x["P"][n : 2 * n, :] @ state  # (2.8): B^T P x with B = [0; I; 0]
    phi = ca.vertcat(ca.sumsqr(x["qdot_d"] - ed), ca.norm_2(zeta), 1.0)  # (3.21)
    rho = ca.dot(x["theta_hat"], phi)  # (2.4): rho = theta_hat^T phi
    eta = rho * alpha_vec / x["eps"]  # (2.9)
    u = -rho * sat(eta)  # (2.6)
    theta_hat_dot = -x["leakage"] * x["theta_hat"] + x["L"] @ phi * ca.norm_2(alpha_vec)  # (2.7)
    return u, rho, theta_hat_dot


class ACM(Controller):
    """(3.7) + (3.9)-(3.11) + (2.6)-(2.10): tau = N_o + D_o (ubar_ddot), ubar with -u."""

    key = "acm"
    description = "adaptive control method (3.7), (3.9)-(3.11), (2.6)-(2.10)"
    design_options = COMPENSATOR_OPTIONS + ("eps", "leakage", "L", "Q", "theta0")
    theorem_2_1 = True  # (3.16) with (2.6)-(2.10): Theorem 3.1
    estimates = (ESTIMATE_STATE,)  # theta_hat of (2.7): p of Lemma 3.2, whatever the arm

    def state_fields(self):
        return [
            Field("xf", self.n, unit="rad_s", doc="filter state x_f of (3.11)"),
            Field("theta_hat", N_THETA, doc="estimate theta_hat of (2.7)"),
        ]

    def parameter_fields(self):
        n = self.n
        return [
            *compensator_fields(n),
            Field("eps", 1, doc="epsilon of (2.9)"),
            Field("leakage", 1, doc="lambda of (2.7)"),
            Field("L", N_THETA, N_THETA, doc="adaptation gain L of (2.7)"),
            Field("P", 3 * n, 3 * n, doc="P of the Lyapunov equation (2.5)"),
        ]

    def diagnostic_fields(self):
        return [
            Field("u", self.n, unit="rad_s2", doc="adaptive robust control u of (2.6)"),
            Field("rho", 1, unit="rad_s2", doc="rho = theta_hat^T phi of (2.4)"),
        ]

    def law(self, x, dyn):
        e, ed, v_lin, xf_dot, zeta = linear_compensator(x)  # (3.9)-(3.11), (3.20)
        u, rho, theta_hat_dot = adaptive_robust_control(x, e, ed, x["xf"], zeta)
        v = v_lin - u  # (3.9): ubar_ddot includes -u
        tau = nonlinear_feedback(dyn, x, v)  # (3.7)
        return {"tau": tau, "xf_dot": xf_dot, "theta_hat_dot": theta_hat_dot, "u": u, "rho": rho}

    def parameter_values(self, design, nominal):
        from acm_design.analysis.error_system import error_system_matrices, solve_lyapunov

        a = design.adaptive
        A, _ = error_system_matrices(design.gains)
        return {
            **compensator_values(design),
            "eps": a.eps,
            "leakage": a.leakage,
            "L": a.L,
            "P": solve_lyapunov(A, a.Q).P,  # (2.5) for this design's A and Q
        }

    def initial_state(self, design, nominal):
        return {"xf": [0.0] * self.n, "theta_hat": design.adaptive.theta0}
