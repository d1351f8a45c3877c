"""PID -- the ACM without its adaptive robust term (u = 0).

The nonlinear feedback (3.7) with the linear compensator (3.9) and the filter
(3.11) at u = 0: the PID-like limit of Remark 3.4 (exactly PID for alpha = 0,
(3.23)), with the ACM's gains.  Comparing it with the ACM isolates what the
adaptive robust control (2.6)-(2.10) adds.
"""

from __future__ import annotations

from acm_design.controllers.base import Controller, Field
from acm_design.controllers.compensator_law import (
    COMPENSATOR_OPTIONS,
    compensator_fields,
    compensator_values,
    linear_compensator,
    nonlinear_feedback,
)


class PID(Controller):
    """(3.7) + (3.9), (3.11) with u = 0."""

    key = "pid"
    description = "(3.7) with the compensator (3.9), (3.11) and u = 0 (Remark 3.4)"
    design_options = COMPENSATOR_OPTIONS

    def state_fields(self):
        return [Field("xf", self.n, unit="rad_s", doc="filter state x_f of (3.11)")]

    def parameter_fields(self):
        return compensator_fields(self.n)

    def law(self, x, dyn):
        _, _, v, xf_dot, _ = linear_compensator(x)  # (3.9) with u = 0, (3.11)
        return {"tau": nonlinear_feedback(dyn, x, v), "xf_dot": xf_dot}  # (3.7)

    def parameter_values(self, design, nominal):
        return compensator_values(design)
