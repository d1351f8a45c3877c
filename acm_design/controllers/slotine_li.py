"""SL -- the adaptive manipulator controller of Slotine and Li (IJRR 1987).

Sign conventions (Slotine and Li's): the tracking error is ``q~ = q - q_d``
(the opposite of the paper's e of (3.10)), ``s = q~_dot + Lambda q~``, the
reference velocity ``qdot_r = qdot_d + Lambda (q_d - q)`` and acceleration
``qddot_r = qddot_d - Lambda q~_dot``; then

``tau = Y(q, qdot, qdot_r, qddot_r) a_hat - K_D s``  and
``a_hat_dot = -Gamma Y^T s``,

where ``Y a = D(q) qddot_r + C(q, qdot) qdot_r + G(q)`` is the regressor of the
arm's symbolic model in its barycentric parameters a (link masses, first
moments, inertias about the link origins, armatures:
:func:`acm_design.model.dynamics.regressor_functions`) and ``a_hat(0)`` is the
designer's nominal model.  ``Gamma`` is diagonal, one gain per parameter.

The defaults (``[methods.SL]`` of the experiments file) were chosen so that
SL needs no more peak torque than the ACM on ACM/L; see docs/results.md ("Baselines").
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from acm_design.analysis.design import as_matrix, check_spd
from acm_design.controllers.base import Controller, Field
from acm_design.limits import check_number


class SlotineLi(Controller):
    """tau = Y a_hat - K_D s, a_hat_dot = -Gamma Y^T s (module doc)."""

    key = "slotine_li"
    description = "Slotine-Li adaptive control: tau = Y a_hat - K_D s, a_hat_dot = -Gamma Y^T s"
    entry_fields = ("Lambda", "KD", "Gamma")
    estimates = ("a_hat",)  # one per column of the regressor Y

    def state_fields(self):
        return [Field("a_hat", self.n_params, doc="estimate of the barycentric parameters")]

    def parameter_fields(self):
        n = self.n
        return [
            Field("Lambda", n, n, doc="Lambda of s = q~_dot + Lambda q~"),
            Field("KD", n, n, doc="K_D of tau = Y a_hat - K_D s [N m s/rad]"),
            Field("Gamma", self.n_params, doc="diagonal of the adaptation gain Gamma"),
        ]

    def diagnostic_fields(self):
        return [
            Field("a_error", 1, doc="||a_hat - a_nominal|| (how far the estimate moved)"),
            Field("s", self.n, unit="rad_s", doc="sliding variable s = q~_dot + Lambda q~"),
        ]

    def law(self, x, dyn):
        from acm_design.model.dynamics import regressor_functions

        reg = regressor_functions(self.geometry_key, self.n_params)
        lam = x["Lambda"]
        err = x["q"] - x["q_d"]  # q~ (Slotine-Li sign)
        err_dot = x["qdot"] - x["qdot_d"]
        s = err_dot + lam @ err
        qdot_r = x["qdot_d"] - lam @ err  # = qdot_d + Lambda (q_d - q)
        qddot_r = x["qddot_d"] - lam @ err_dot
        Y = reg["regressor"](x["q_model"], x["qdot_model"], qdot_r, qddot_r)
        tau = Y @ x["a_hat"] - x["KD"] @ s
        a_hat_dot = -x["Gamma"] * (Y.T @ s)  # Gamma diagonal
        a_nominal = reg["barycentric"](x["p_nom"])
        return {
            "tau": tau,
            "a_hat_dot": a_hat_dot,
            "a_error": ca.norm_2(x["a_hat"] - a_nominal),
            "s": s,
        }

    def parameter_values(self, design, nominal):
        where = f"methods.{self.name}"
        values = {}
        for key, why in (("Lambda", "s = q~_dot + Lambda q~"), ("KD", "the damping K_D")):
            if key not in self.entry:
                raise_missing(where, key)
            mat = as_matrix(self.entry[key], self.n, f"{where}.{key}", limit="sl_gain")
            check_spd(mat, f"{where}.{key}", f"Slotine-Li: {why} must be positive definite")
            values[key] = mat
        if "Gamma" not in self.entry:
            raise_missing(where, "Gamma")
        gamma = check_number(self.entry["Gamma"], "sl_adaptation", f"{where}.Gamma")
        values["Gamma"] = np.full(self.n_params, gamma)
        return values

    def initial_state(self, design, nominal):
        from acm_design.model.dynamics import regressor_functions

        reg = regressor_functions(self.geometry_key, self.n_params)
        return {"a_hat": np.asarray(reg["barycentric"](nominal.parameters())).ravel()}


def raise_missing(where: str, key: str):
    from acm_design.errors import InputError

    raise InputError(f"{where}: missing field '{key}'")
