"""The report's design variations: the proposed method with each design set of Table 1
(the ``sensitivity`` section) and the rounded and payload runs under each rounding rule and
armature choice (``what_if``), both around the design the report is of."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from acm_design.analysis.design import Design, load_design, matrix_text
from acm_design.simulation.experiments import Roles
from acm_design.simulation.simulate import Simulator
from acm_design.studies.report_sections import figures_of

#: the design sets of Table 1 (the sensitivity section's rows)
DESIGN_SETS = ("*", "+", "#")


def sensitivity_section(sim: Simulator, design: Design, roles: Roles, say) -> dict:
    """The proposed method's runs with each design set of Table 1 (the ``sensitivity`` section).

    The design's own gains, Q and theta_0 are kept; eps, lambda and L are the set's.
    A design whose eps, lambda and L are none of the sets' comes first, as ``yours``
    (its own values), so that the table starts from the design the report is of.
    """
    say("design-set sensitivity")
    sets = {name: load_design(design.source, design_set=name).adaptive for name in DESIGN_SETS}
    own = design.adaptive
    if not any(_same_set(own, a) for a in sets.values()):
        sets = {YOURS: own, **sets}
    sensitivity = {}
    for name, a in sets.items():
        a = replace(a, Q=own.Q, theta0=own.theta0)
        sensitivity[name] = {
            "eps": a.eps,
            "leakage": a.leakage,
            "L": _gain_value(a.L),
            "runs": {
                e.name: figures_of(sim.run(e, adaptive=a))
                for e in sim.suite.experiments([roles.proposed])
            },
        }
    return sensitivity


#: the sensitivity row of a design whose eps, lambda, L are none of Table 1's sets
YOURS = "yours"


def _same_set(a, b) -> bool:
    """The same eps, lambda and L (a design set of Table 1, with any gains and Q)."""
    return a.eps == b.eps and a.leakage == b.leakage and np.array_equal(a.L, b.L)


def _gain_value(L):
    """L as the report shows it: a number for L = l I, else its text (``diag(...)``)."""
    d = np.diag(L)
    if np.array_equal(L, d[0] * np.eye(len(d))):
        return float(d[0])
    return matrix_text(L)


def what_if_section(sim: Simulator, design: Design, roles: Roles, say) -> list:
    """The rounded and payload runs under each rounding rule and armature choice.

    Returns
    -------
    list of dict
        One per (digits, armature): the choices and the runs' figures (the
        ``what_if`` section).
    """
    say("what-if: rounding rule and armature inertia")
    what_if_names = [
        f"{m}/{env}"
        for env in (roles.rounded_env, roles.payload_env)
        for m in (roles.proposed, roles.baseline)
    ]
    what_if = []
    for digits in (2, 1):
        for armature in (True, False):
            d = replace(design, settings=replace(design.settings, digits=digits))
            w = Simulator(
                design=d,
                settings=sim.settings,
                model=design.true_arm().with_armature(armature),
            )
            what_if.append(
                {
                    "digits": digits,
                    "armature": armature,
                    "runs": {n: figures_of(w.run(n)) for n in what_if_names},
                }
            )
    return what_if
