"""The sections of the report's ``results.json`` built from live results (JSON-ready dicts).

:func:`acm_design.studies.report_results.compute_results` runs the studies and
calls these in order; each returns one section (or one entry of it) as the
documented schema has it (:mod:`acm_design.outputs.report`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from acm_design.analysis.design import Design
from acm_design.analysis.design_files import files_in_use
from acm_design.model.data_files import shown_path
from acm_design.simulation.experiments import Roles
from acm_design.simulation.simulate import Simulator
from acm_design.simulation.surprises import why_envelope_far
from acm_design.studies.reproduce import Reproduction
from acm_design.studies.table import method_ratios

FIT_TOP = 5  # interpretations listed in the report


def figures_of(res, verdict=None) -> dict:
    """Status and Table 2 figures of a run (null figures when unstable).

    With a :class:`~acm_design.simulation.verdict.Verdict` the status is the
    verdict (``marginal`` too) with its margin, and only a stable verdict has figures.
    """
    m = res.metrics
    out = {"status": "stable" if m else "unstable", "unstable_at": res.unstable_at}
    if verdict is not None:
        out = {
            "status": verdict.verdict,
            **verdict.to_json(),
            "unstable_at": verdict.unstable_at if verdict.verdict == "unstable" else None,
        }
        m = m if verdict.verdict == "stable" else None
    return {**out, "max_pe": m and m.max_pe, "pe_1": m and m.pe_1, "pe_2": m and m.pe_2}


def theorem_section(chk, leakage: float, name: str) -> dict:
    """A run's check of Theorem 2.1 (:func:`~acm_design.simulation.guarantees.theorem_check`)
    as the ``theorem_check`` section's entry: the bounds, the constants, the peaks, and
    ``why`` the envelope is far above the error when it is
    (:func:`~acm_design.simulation.surprises.why_envelope_far`; ``leakage``: lambda of (2.7),
    ``name``: the run)."""
    c, theta = chk.constants.c, chk.constants.theta
    why = why_envelope_far(chk.bounds, float(chk.x_norm.max()), leakage, c, theta, name)
    return {
        "holds": chk.holds,
        "conservatism": chk.conservatism,
        "d0": chk.bounds.d0,
        "d1": chk.bounds.d1,
        "d2": chk.bounds.d2,
        "mu": chk.bounds.mu,
        "c": chk.constants.c,
        "theta": chk.constants.theta.tolist(),
        "theta_norm": float(np.linalg.norm(chk.constants.theta)),
        "max_x_norm": float(chk.x_norm.max()),
        "max_theta_error": float(chk.theta_error_norm.max()),
        "why": why,
    }


def fit_section(fit: Reproduction) -> dict:
    """The report's part of a :func:`~acm_design.studies.reproduce.reproduce` grid."""
    rows = fit.interpretations
    keep = ("rank", "label", "distance", "unstable", "claims")
    return {
        "count": len(rows),
        "penalty": fit.penalty,
        "figures": fit.figures,
        "top": [{k: r[k] for k in keep} for r in rows[:FIT_TOP]],
        "best_rows": rows[0]["rows"],
        "default": fit.default,
        "grid": sorted({r["label"].split(", delay")[0] for r in rows}),
    }


def design_section(design: Design, papers: bool) -> dict:
    """The ``design`` section: gains, adaptive parameters, settings, experiments file."""
    return {
        "gains": design.gains.describe(),
        "adaptive": {
            k: (v.tolist() if isinstance(v, np.ndarray) else v)
            for k, v in design.adaptive.describe().items()
        },
        "settings": {k: getattr(design.settings, k) for k in design.settings.__dataclass_fields__},
        "experiments_file": Path(design.source).name,
        "input_files": files_in_use(design),
        "is_papers_design": papers,
    }


def simulation_section(
    sim: Simulator, roles: Roles, rows: list[dict], friction: dict, papers_runs: dict | None
) -> dict:
    """The ``simulation`` section: the settings, Table 2's rows and the methods' ratios."""
    return {
        "step": sim.settings.step,
        "horizon": sim.settings.horizon,
        "delay_mode": sim.settings.delay_mode,
        "delay_seconds": sim.suite.delay_seconds,
        "integrator": "classical RK4, fixed step",
        "friction": friction,
        "rows": rows,
        "ratio": method_ratios(rows, roles.proposed, roles.baseline),
        "papers_design": papers_runs,
    }


def baselines_results(rows: list[dict], roles: Roles, sim: Simulator) -> dict:
    """Every method on every environment, and each method's max P_e relative to the proposed."""
    by = {(r["method"], r["environment"]): r for r in rows}
    relative = {}
    for method in roles.methods:
        relative[method] = {}
        for env in sim.suite.environments:
            ours, theirs = by[(method, env)]["max_pe"], by[(roles.proposed, env)]["max_pe"]
            relative[method][env] = None if ours is None or theirs is None else ours / theirs
    return {
        "methods": {
            m: {
                "controller": sim.suite.methods[m]["controller"],
                "description": sim.controller(m).description,
            }
            for m in roles.methods
        },
        "rows": rows,
        "relative_max_pe": relative,
    }


def model_section(sim: Simulator, analysis) -> dict:
    """Parameter source, variants and the deliberate choices."""
    arm = sim.model.arm
    worst = analysis.uncertainty.worst["DinvdD"]
    return {
        "name": arm.name,
        "description": arm.description,
        "n_driven": arm.n_active,
        "urdf": arm.chain is not None,
        "file": Path(arm.path).name,
        "path": shown_path(arm.path),
        "source": arm.source,
        "variants": {
            "true": sim.model.describe(),
            "payload": sim.model.with_payload(sim.design.settings.payload).describe(),
            "nominal": (
                sim.model.rounded(sim.design.settings.digits).describe()
                if sim.design.settings.digits
                else sim.model.describe()
            ),
        },
        "payload_kg": sim.design.settings.payload,
        "rounding": {
            "digits": sim.design.settings.digits,
            "rule": "significant digits, half away from zero on the decimal value; "
            "masses, centres of mass, inertia entries, motor inertias",
        },
        "armature": sim.model.armature,
        "hand_point": {"frame": arm.hand_frame + 1, "tool_offset_m": list(arm.tool_offset)},
        "frozen_joints_rad": list(arm.frozen_rad),
        "frozen_joints": [j + 1 for j in range(arm.n_links) if j not in arm.active],
        "max_DinvdD": worst.value,
        "max_DinvdD_q_deg": np.degrees(worst.q).tolist(),
    }
