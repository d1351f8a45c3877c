"""CTM -- the computed torque method, the paper's baseline.

``tau = N_o(q, qdot) + D_o(q) (qdd_d + K_v edot + K_p e)``: the nonlinear
feedback (3.7) with the compensator (3.9) at gamma = 0 and u = 0, e of (3.10).
"""

from __future__ import annotations

from acm_design.controllers.base import Controller, Field
from acm_design.controllers.compensator_law import nonlinear_feedback


class CTM(Controller):
    """(3.7) with (3.9), gamma = 0, u = 0."""

    key = "ctm"
    description = "computed torque method: (3.7) with (3.9) at gamma = 0, u = 0"
    design_options = ("kp", "kv", "Lambda")  # K_p, K_v of (3.9) only

    def parameter_fields(self):
        n = self.n
        return [Field("kp", n, n, doc="K_p of (3.9)"), Field("kv", n, n, doc="K_v of (3.9)")]

    def law(self, x, dyn):
        e = x["q_d"] - x["q"]  # (3.10)
        ed = x["qdot_d"] - x["qdot"]
        v = x["qddot_d"] + x["kv"] @ ed + x["kp"] @ e  # (3.9) with gamma = 0, u = 0
        return {"tau": nonlinear_feedback(dyn, x, v)}  # (3.7)

    def parameter_values(self, design, nominal):
        return {"kp": design.gains.kp, "kv": design.gains.kv}
