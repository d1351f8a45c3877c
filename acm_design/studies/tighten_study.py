"""The tightest guarantee, simulated: ``acm-design analyze --optimize-Q MODE``.

:func:`~acm_design.analysis.tighten.optimize_q` chooses Q of (2.5) (normalised
to lambda_m(Q) = 1) for the smallest ultimate bound d1 of Theorem 2.1.  P
enters the controller through alpha = B^T P x of (2.8), so another Q is another
closed loop: :func:`tighten_study` simulates the proposed method in the payload
environment with the design's Q and with the optimised one, and reports for
both the bound d1, the simulated max ||x||, their ratio (the conservatism of
the guarantee) and the tracking error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acm_design.analysis.design import is_diagonal
from acm_design.analysis.environments import UncertaintyStore
from acm_design.analysis.tighten import MAX_CONDITION, optimize_q
from acm_design.errors import InputError
from acm_design.files import JsonDocument
from acm_design.simulation.guarantees import theorem_check
from acm_design.simulation.surprises import why_envelope_far

#: a diverging run is retried once with the step divided by this (a stiff loop, not an unstable one)
STIFF_RETRY = 5


@dataclass(frozen=True)
class TightenStudy(JsonDocument):
    """The design's Q and the optimised one, each simulated (``analyze --optimize-Q --json``'s
    ``optimize_q``, the report's ``tightest_guarantee``).

    Each field is a top-level key of the document, in JSON form
    (:class:`~acm_design.files.JsonDocument`: ``to_json()``, ``from_json()``).

    Attributes
    ----------
    optimization : dict
        The search (:meth:`~acm_design.analysis.tighten.QOptimization.to_json`):
        mode, normalisation, kappa(Q) bound, Q and P found, d1 before and
        after, the floor sqrt(2 eps_bar), ``seconds`` [s] of the search ...
    experiment : str
        ``METHOD/ENV`` simulated: the proposed method in the payload environment.
    before, after : dict
        The run with the design's Q and with the optimised one: ``status``,
        ``step`` (h of the run [s]), ``max_pe``, ``pe_2`` [mm] (None when
        unstable) and, for a stable run, Theorem 2.1 along it: ``d1``, ``mu``,
        ``d2`` (with the environment's constants), ``max_x_norm`` (max ||x||),
        ``conservatism`` (d1 / max ||x||, dimensionless), ``envelope_holds``,
        ``why`` (d1 far above max ||x||: why, in a sentence; else null).
        ``after`` may add ``stiff`` (``step`` [s], ``status``: the run at the
        setting's step diverged, the finer one did not) or ``also_at`` (the
        finer step diverged too).
    """

    optimization: dict
    experiment: str
    before: dict
    after: dict


def tighten_study(sim, mode: str = "diagonal", store=None, max_condition=None) -> TightenStudy:
    """Before/after of :func:`optimize_q` on ``sim``'s design (module doc).

    Returns
    -------
    TightenStudy
        The search and both runs.
    """
    store = store or UncertaintyStore()
    kappa = MAX_CONDITION if max_condition is None else max_condition
    opt = optimize_q(sim.design, mode=mode, store=store, max_condition=kappa)
    suite = sim.suite
    name = f"{suite.proposed}/{suite.environment(payload=True, rounded=False, delay=False).name}"
    out = {"optimization": opt.to_json(), "experiment": name}
    for key, design in (("before", sim.design), ("after", opt.design)):
        res = sim.run(name, design=design)
        row = {"status": res.status, "max_pe": None, "pe_2": None, "step": sim.settings.step}
        if res.metrics is None and key == "after":  # a large P: B^T P x can make it stiff
            h = sim.settings.step / STIFF_RETRY
            finer = sim.run(name, design=design, step=h)
            if finer.metrics is not None:  # stable with a finer step: stiff, not unstable
                row["stiff"] = {"step": sim.settings.step, "status": res.status}
                res, row["step"], row["status"] = finer, h, finer.status
            else:
                row["also_at"] = {"step": h, "status": finer.status}
        if res.metrics is not None:
            chk = theorem_check(sim, name, res, store=store, design=design)
            x_max = float(chk.x_norm.max())
            row.update(
                max_pe=res.metrics.max_pe,
                pe_2=res.metrics.pe_2,
                d1=chk.bounds.d1,
                mu=chk.bounds.mu,
                d2=chk.bounds.d2,
                max_x_norm=x_max,
                conservatism=chk.bounds.d1 / x_max,
                envelope_holds=chk.holds,
                why=why_envelope_far(
                    chk.bounds,
                    x_max,
                    design.adaptive.leakage,
                    chk.constants.c,
                    chk.constants.theta,
                    name,
                ),
            )
        out[key] = row
    return TightenStudy(**out)


def tightest_for_report(sim, store, max_condition: float) -> dict:
    """:func:`tighten_study` for any design: the search starts from the design's own Q.

    A diagonal Q is searched over diagonal Q's, any other over full ones; the
    bound on kappa(Q) is ``max_condition`` or the design's own kappa(Q) if larger.
    A design the search cannot start from gives ``{"not_applicable": reason}``.

    Returns
    -------
    dict
        The report's ``tightest_guarantee`` section: :meth:`TightenStudy.to_json`
        (or the reason).
    """
    Q = sim.design.adaptive.Q
    try:
        study = tighten_study(
            sim,
            "diagonal" if is_diagonal(Q) else "full",
            store=store,
            max_condition=max(max_condition, float(np.linalg.cond(Q))),
        )
    except InputError as exc:
        return {"not_applicable": str(exc)}
    return study.to_json()
