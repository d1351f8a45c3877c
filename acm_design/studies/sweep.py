"""Parameter sweeps of a design: ``acm-design sweep NAME=START:STOP:N [NAME2=...]``.

For every grid point (the product of the ranges) the design is analysed --
poles of A (3.17) and the slowest one, lambda_m(P) of (2.5), mu, d0, d1, d2 of
Theorem 2.1, the verdict of every check -- and one experiment is simulated
(max P_e, P_e(1), P_e(2), peak torque, stable or not).  The uncertainty
constants do not depend on the gains, so they are computed once per
(payload, digits) and reused.

:func:`sweep` computes (a :class:`Sweep`, the document of ``acm-design sweep
--json``); its text and figure are :mod:`acm_design.outputs.sweep`'s.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from acm_design.analysis.checks import analyze
from acm_design.analysis.design import OVERRIDES, load_design_options
from acm_design.analysis.design_files import merged_options, options_over
from acm_design.analysis.environments import UncertaintyStore
from acm_design.analysis.experiments_file import current_name
from acm_design.errors import InputError
from acm_design.files import JsonDocument
from acm_design.limits import check_number
from acm_design.options import DESIGN_FIELDS
from acm_design.simulation.surprises import why_unstable

#: parameters a sweep can vary: the scalar design options (matrices as a scalar x I)
SWEEPABLE = tuple(k for k in OVERRIDES if k not in ("theta0", "box", "refine_starts", "seed"))
#: the sweepable options that take whole numbers (their declared kind; digits: N or 'none')
WHOLE = tuple(o.name for o in DESIGN_FIELDS if o.kind == "int") + ("digits",)
MAX_POINTS = 400


def parse_range(text: str, log: bool = False) -> tuple[str, np.ndarray]:
    """``"gamma=0:100:11"`` -> ("gamma", 11 values from 0 to 100; log-spaced with ``log``)."""
    name, sep, spec = text.partition("=")
    name = current_name(name.strip(), f"sweep {text!r}")
    if not sep or name not in SWEEPABLE:
        raise InputError(
            f"sweep {text!r}: expected NAME=START:STOP:N with NAME one of {', '.join(SWEEPABLE)}"
        )
    parts = spec.split(":")
    if len(parts) != 3:
        raise InputError(f"sweep {text!r}: expected NAME=START:STOP:N (e.g. gamma=0:100:11)")
    try:
        start, stop, count = float(parts[0]), float(parts[1]), float(parts[2])
    except ValueError:
        raise InputError(f"sweep {text!r}: START, STOP and N must be numbers") from None
    for value, what in ((start, "START"), (stop, "STOP")):
        if not np.isfinite(value):
            raise InputError(f"sweep {text!r}: {what} = {value!r} must be finite")
    if count != int(count) or not 2 <= count <= MAX_POINTS:
        raise InputError(
            f"sweep {text!r}: N = {parts[2]!r} must be a whole number in [2, {MAX_POINTS}]"
        )
    if log and (start <= 0 or stop <= 0):
        raise InputError(f"sweep {text!r}: --log needs START and STOP > 0")
    values = np.geomspace(start, stop, int(count)) if log else np.linspace(start, stop, int(count))
    if name in WHOLE:
        values = np.unique(np.round(values))
    for v in (values[0], values[-1]):  # the same ranges as the options
        if name not in ("kp", "kv", "L", "Q"):  # matrices: their entries, by load_design
            check_number(int(v) if name in WHOLE else float(v), name, f"sweep {name}")
    return name, values


@dataclass(frozen=True)
class Sweep(JsonDocument):
    """The design analysed and simulated at every grid point (``acm-design sweep --json``).

    Each field is a top-level key of the document, in JSON form
    (:class:`~acm_design.files.JsonDocument`: ``to_json()``, ``from_json()``).

    Attributes
    ----------
    experiment : str
        ``METHOD/ENV`` simulated at every point.
    parameters : list of str
        The swept parameters, in the grid's order (the last one varies fastest).
    friction : str
        Friction of the true arm in the runs (``"none"``, ``"viscous"``, ...).
    rows : list of dict
        One per grid point, in grid order: ``values`` ({parameter: value}, in
        the option's unit), ``poles`` ([[Re, Im]] of A (3.17) [1/s]),
        ``slowest_pole`` (max Re [1/s]), ``lambda_min_P`` (lambda_m(P) of
        (2.5)), ``mu``, ``d0``, ``d1``, ``d2`` (Theorem 2.1, (2.12), (2.14)-(2.16);
        d1 bounds ||x|| and d2 ||theta_tilde|| ultimately, in x's and theta's
        units), ``passed`` and ``failure`` (every check; the first failing one
        or None), ``status`` of the run, ``max_pe``, ``pe_1``, ``pe_2`` [mm]
        and ``tau_max`` (peak |tau_i| [N m]); null where there is no Lyapunov
        solution, no bounds, or no stable run; ``why``: for a run that diverges
        although every check passes, the one-sentence reason
        (:func:`~acm_design.simulation.surprises.why_unstable`), else null.
    """

    experiment: str
    parameters: list
    friction: str
    rows: list


def sweep(sim, ranges: dict, experiment: str, base: dict | None = None) -> Sweep:
    """Analyse and simulate every grid point of ``ranges`` ({name: values}).

    Parameters
    ----------
    sim : Simulator
        For the experiments file, the model, the settings, and the design swept
        around: every field the sweep does not vary keeps its value.
    ranges : dict of str to ndarray
        The swept parameters and their values (they replace the simulator
        design's).
    experiment : str
        ``METHOD/ENV`` simulated at every point.
    base : dict, optional
        Design options applied over the simulator's design, fixed
        (:func:`~acm_design.analysis.design_files.options_over`: one that
        contradicts the simulator's design, or is also swept, is refused).

    Returns
    -------
    Sweep
        Every grid point's analysis and run.
    """
    points = int(np.prod([len(v) for v in ranges.values()]))
    if points > MAX_POINTS:
        raise InputError(f"sweep: {points} grid points, more than {MAX_POINTS}")
    sim.suite.get(experiment)  # a known experiment, or one line
    twice = sorted(set(ranges) & set(base or {}))
    if twice:
        raise InputError(f"sweep {twice[0]}: both swept and in base= (give it once)")
    fixed = options_over(sim.design, base, "sweep")
    store = UncertaintyStore()
    rows = []
    for combo in itertools.product(*ranges.values()):
        values = {
            k: (int(v) if k in WHOLE else float(v)) for k, v in zip(ranges, combo, strict=True)
        }
        design = point_design(sim, values, fixed)
        a = analyze(design, store=store)
        row = _analysis_row(values, a)
        row.update(_simulated_figures(sim, experiment, design, a))
        rows.append(row)
    return Sweep(
        experiment=experiment,
        parameters=list(ranges),
        friction=sim.settings.friction,
        rows=rows,
    )


def point_design(sim, values: dict, fixed: dict | None = None):
    """The design of one grid point: ``values`` over ``fixed`` (default: the simulator's
    design's own options, :func:`~acm_design.analysis.design_files.options_over`)."""
    fixed = options_over(sim.design, None, "sweep") if fixed is None else fixed
    return load_design_options(sim.design.source, merged_options(fixed, values))


#: how a sweep's best point is chosen (``sweep --save-design``), as its output states it
BEST_POINT = "the smallest max P_e among the points that pass every check with a stable run"


def best_point(data: Sweep) -> dict | None:
    """The grid point of :data:`BEST_POINT` (the first of equals), or None when no point
    passes every check with a stable run."""
    good = [r for r in data.rows if r["passed"] and r["max_pe"] is not None]
    return min(good, key=lambda r: r["max_pe"]) if good else None


def _analysis_row(values: dict, a) -> dict:
    """A grid point's analysis: poles, the slowest one, lambda_m(P), Theorem 2.1's constants.

    Parameters
    ----------
    values : dict
        The swept parameters' values at this point.
    a : Analysis
        The point's design analysed.

    Returns
    -------
    dict
        ``values``, ``poles``, ``slowest_pole``, ``lambda_min_P``, ``mu``,
        ``d0``, ``d1``, ``d2`` (None without a Lyapunov solution / bounds),
        ``passed``, ``failure``.
    """
    poles = a.poles.poles
    b = a.bounds
    return {
        "values": values,
        "poles": [[p.real, p.imag] for p in poles],
        "slowest_pole": float(poles.real.max()),
        "lambda_min_P": None if a.lyapunov is None else a.lyapunov.lambda_min_P,
        "mu": None if b is None else b.mu,
        "d0": None if b is None else b.d0,
        "d1": None if b is None else b.d1,
        "d2": None if b is None else b.d2,
        "passed": a.passed,
        "failure": a.failure(),
    }


def _simulated_figures(sim, experiment: str, design, a) -> dict:
    """A grid point's run of ``experiment``: status and figures (not run when A is not Hurwitz).

    Returns
    -------
    dict
        ``status``, ``max_pe``, ``pe_1``, ``pe_2``, ``tau_max`` (None when
        unstable or not simulated), ``why`` (a diverging run whose checks pass: why).
    """
    if not a.poles.holds:
        return {
            "status": "not simulated: A is not Hurwitz (Assumption 2.1)",
            "max_pe": None,
            "pe_1": None,
            "pe_2": None,
            "tau_max": None,
            "why": None,
        }
    res = sim.run(experiment, design=design)
    m = res.metrics
    return {
        "status": res.status,
        "max_pe": m and m.max_pe,
        "pe_1": m and m.pe_1,
        "pe_2": m and m.pe_2,
        "tau_max": None if m is None else list(m.tau_max),
        "why": why_unstable(sim, experiment, res, design) if a.passed else None,
    }
