"""The linear compensator (3.9) with the filter (3.11), and the nonlinear feedback (3.7).

Shared by ACM, PID and CTM.

``ubar_ddot = qdd_d + K_v edot + K_p e + gamma (edot + beta x_f) - u``  (3.9)
``x_f_dot = -alpha x_f + K_v edot + K_p e``                              (3.11)
with ``e = q_d - q`` (3.10); zeta of (3.20) is the same sum written as
``qdd_d + (K_v + gamma I) edot + K_p e + beta gamma x_f``.
"""

from __future__ import annotations

import casadi as ca

from acm_design.controllers.base import Field


def compensator_fields(n: int) -> list[Field]:
    """K_p, K_v (n x n), alpha (filter pole), beta, gamma of (3.9)-(3.11)."""
    return [
        Field("kp", n, n, doc="K_p of (3.9), (3.11)"),
        Field("kv", n, n, doc="K_v of (3.9), (3.11)"),
        Field("filter_pole", 1, doc="alpha of the filter (3.11)"),
        Field("beta", 1, doc="beta of (3.9)"),
        Field("gamma", 1, doc="gamma of (3.9)"),
    ]


def linear_compensator(x: dict):
    """e, edot, the compensator's ubar_ddot without -u, x_f_dot and zeta.

    Implements (3.10), (3.9) (the part without u), (3.11) and (3.20).
    """
    n = x["q"].shape[0]
    eye = ca.DM.eye(n)
    kp, kv, gamma, beta = x["kp"], x["kv"], x["gamma"], x["beta"]
    e = x["q_d"] - x["q"]  # (3.10)
    ed = x["qdot_d"] - x["qdot"]
    xf = x["xf"]
    zeta = x["qddot_d"] + (kv + gamma * eye) @ ed + kp @ e + beta * gamma * xf  # (3.20)
    v_lin = x["qddot_d"] + kv @ ed + kp @ e + gamma * (ed + beta * xf)  # (3.9), u = 0
    xf_dot = -x["filter_pole"] * xf + kv @ ed + kp @ e  # (3.11)
    return e, ed, v_lin, xf_dot, zeta


def nonlinear_feedback(dyn: dict, x: dict, v):
    """(3.7): tau = N_o(q, qdot) + D_o(q) v, as one inverse-dynamics (RNE) pass at qddot = v.

    The model terms use ``q_model``, ``qdot_model`` (the delayed state in the
    ``model`` delay mode) and the nominal model's lumped parameters
    ``bodies_nom``; one RNE pass costs about half of evaluating D_o and N_o
    separately and gives the same torque to round-off.
    """
    args = {"q": x["q_model"], "qdot": x["qdot_model"], "qddot": v, "bodies": x["bodies_nom"]}
    return dyn["inverse_dynamics_lumped"](**args)["tau"]


#: the design options the compensator (3.9), (3.11) reads (K_p, K_v or Lambda, alpha, beta,
#: gamma): a controller built on it declares them (``Controller.design_options``)
COMPENSATOR_OPTIONS = ("kp", "kv", "Lambda", "filter_pole", "beta", "gamma")


def compensator_values(design) -> dict:
    """K_p, K_v, alpha, beta, gamma of a design."""
    g = design.gains
    return {
        "kp": g.kp,
        "kv": g.kv,
        "filter_pole": g.filter_pole,
        "beta": g.beta,
        "gamma": g.gamma,
    }
