"""The two controllers of Section 4 as named CasADi Functions.

* ACM -- the adaptive control method: the nonlinear feedback (3.7), the linear
  compensator (3.9) with the filter (3.11), and the adaptive robust control
  u = -rho sat(eta) of (2.6), (2.8)-(2.10) with the adaptive law (2.7), the
  bounding function phi of (3.21) and zeta of (3.20).
* CTM -- the computed torque method: tau = N_o + D_o (qdd_d + Kv edot + Kp e),
  i.e. (3.7) with (3.9) for gamma = 0 and u = 0.

Every model parameter, gain and design parameter is a runtime input, so one
Function (and one compiled artifact) serves every experiment.  The CTM is also
exactly the ACM Function with gamma = 0, L = 0 and theta_hat(t0) = 0 (then
theta_hat stays 0, rho = 0 and u = 0); the closed loop uses that to run both
methods from one artifact.

Notation: ``filter_pole`` is the paper's alpha of (3.11); ``alpha_vec`` is the
other alpha, B^T P x of (2.8); ``leakage`` is lambda of (2.7).
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca

from acm_design.dynamics import build_functions

N_THETA = 3  # p = 3 of Lemma 3.2

GAIN_NAMES = ("kp", "kv", "filter_pole", "beta", "gamma")
ADAPTIVE_NAMES = ("eps", "leakage", "L", "P")


def sat(xi):
    """(2.10): xi if ||xi|| <= 1, else xi / ||xi|| -- written without a division by zero."""
    return xi / ca.fmax(1.0, ca.norm_2(xi))


def acm_expressions(
    dyn,
    n,
    t,
    q,
    qd,
    xf,
    theta_hat,
    q_model,
    qd_model,
    q_des,
    qd_des,
    qdd_des,
    p_nom,
    kp,
    kv,
    filter_pole,
    beta,
    gamma,
    eps,
    leakage,
    L,
    P,
):
    """Symbolic ACM control law; returns a dict of named expressions.

    Implements e of (3.10), x of (3.16), alpha_vec = B^T P x (2.8), zeta (3.20),
    phi (3.21), rho = theta_hat^T phi (2.4), eta (2.9), sat (2.10),
    u = -rho sat(eta) (2.6), the adaptive law (2.7), the compensator (3.9),
    the filter (3.11) and the nonlinear feedback (3.7).  ``q_model,
    qd_model`` is the state at which the model terms D_o, N_o of (3.7) are
    evaluated (the current state, or a delayed one).
    """
    eye = ca.DM.eye(n)
    e = q_des - q  # (3.10)
    ed = qd_des - qd
    x = ca.vertcat(e, ed, xf)  # state of (3.16)
    alpha_vec = P[n : 2 * n, :] @ x  # (2.8): B^T P x with B = [0; I; 0]
    zeta = qdd_des + (kv + gamma * eye) @ ed + kp @ e + beta * gamma * xf  # (3.20)
    phi = ca.vertcat(ca.sumsqr(qd_des - ed), ca.norm_2(zeta), 1.0)  # (3.21)
    rho = ca.dot(theta_hat, phi)  # (2.4): rho = theta_hat^T phi
    eta = rho * alpha_vec / eps  # (2.9)
    u = -rho * sat(eta)  # (2.6)
    theta_hat_dot = -leakage * theta_hat + L @ phi * ca.norm_2(alpha_vec)  # (2.7) adaptive law
    v_ctrl = qdd_des + kv @ ed + kp @ e + gamma * (ed + beta * xf) - u  # (3.9): u-bar-dot-dot
    xf_dot = -filter_pole * xf + kv @ ed + kp @ e  # (3.11)
    D_o = dyn["inertia"](q_model, p_nom)
    N_o = dyn["bias"](q_model, qd_model, p_nom)
    tau = N_o + D_o @ v_ctrl  # (3.7)
    return {
        "tau": tau,
        "xf_dot": xf_dot,
        "theta_hat_dot": theta_hat_dot,
        "u": u,
        "rho": rho,
        "e": e,
        "edot": ed,
        "phi": phi,
        "zeta": zeta,
        "alpha_vec": alpha_vec,
    }


@lru_cache(maxsize=8)
def controller_functions(geometry_key, n_params: int) -> dict[str, ca.Function]:
    """``{"acm": Function, "ctm": Function}`` for one arm geometry.

    ACM inputs: t, q, qdot, xf, theta_hat, q_model, qdot_model, q_d, qdot_d,
    qddot_d, p_nom, kp, kv, filter_pole, beta, gamma, eps, leakage, L, P;
    outputs: tau, xf_dot, theta_hat_dot, u, rho, e, edot, phi, zeta, alpha_vec.
    CTM inputs: t, q, qdot, q_d, qdot_d, qddot_d, p_nom, kp, kv; output tau.
    """
    dyn = build_functions(geometry_key, n_params)
    n = len(geometry_key[2])
    sym = ca.SX.sym
    ins = {
        "t": sym("t"),
        "q": sym("q", n),
        "qdot": sym("qdot", n),
        "xf": sym("xf", n),
        "theta_hat": sym("theta_hat", N_THETA),
        "q_model": sym("q_model", n),
        "qdot_model": sym("qdot_model", n),
        "q_d": sym("q_d", n),
        "qdot_d": sym("qdot_d", n),
        "qddot_d": sym("qddot_d", n),
        "p_nom": sym("p_nom", n_params),
        "kp": sym("kp", n, n),
        "kv": sym("kv", n, n),
        "filter_pole": sym("filter_pole"),
        "beta": sym("beta"),
        "gamma": sym("gamma"),
        "eps": sym("eps"),
        "leakage": sym("leakage"),
        "L": sym("L", N_THETA, N_THETA),
        "P": sym("P", 3 * n, 3 * n),
    }
    out = acm_expressions(dyn, n, *ins.values())
    acm = ca.Function(
        "acm_controller", list(ins.values()), list(out.values()), list(ins), list(out)
    )
    q, qd, qdes, qddes, qdddes = ins["q"], ins["qdot"], ins["q_d"], ins["qdot_d"], ins["qddot_d"]
    e, ed = qdes - q, qddes - qd  # (3.10)
    tau_ctm = dyn["bias"](q, qd, ins["p_nom"]) + dyn["inertia"](q, ins["p_nom"]) @ (
        qdddes + ins["kv"] @ ed + ins["kp"] @ e
    )  # (3.7) with (3.9), gamma = 0, u = 0
    ctm_names = ["t", "q", "qdot", "q_d", "qdot_d", "qddot_d", "p_nom", "kp", "kv"]
    ctm = ca.Function("ctm_controller", [ins[k] for k in ctm_names], [tau_ctm], ctm_names, ["tau"])
    return {"acm": acm, "ctm": ctm}
