"""Everything the design report shows, computed: :func:`compute_results`.

The design analysis runs first (a design that fails an assumption is not
simulated), then the paper's comparison on every environment, the baselines,
Theorem 2.1 along the no-delay runs of the proposed method, the delay
interpretations, the design-set sensitivity and a what-if study of the model
choices.  Which experiments play which part -- the proposed method and its
baseline, the environment of Figs. 1-3 -- comes from the experiments file
(:class:`~acm_design.simulation.experiments.Roles`); no experiment name is
written here.  The JSON-ready results are a dict laid out as documented in
:mod:`acm_design.outputs.report`; the live objects the figures need are in
:class:`ReportRuns`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import partial

from acm_design.analysis import analyze
from acm_design.analysis.design import Design
from acm_design.analysis.design_files import is_papers_design, papers_design_beside
from acm_design.analysis.environments import UncertaintyStore
from acm_design.errors import CheckFailed
from acm_design.files import JsonDocument
from acm_design.simulation.codegen import STORE
from acm_design.simulation.experiments import Roles
from acm_design.simulation.guarantees import theorem_check
from acm_design.simulation.simulate import Simulator
from acm_design.studies.claims import claims
from acm_design.studies.delay_sweep import DelaySweep, delay_sweep, delay_sweep_jobs
from acm_design.studies.joint_scaling import (
    default_designs,
    joint_scaling,
    joint_scaling_jobs,
    simulators,
)
from acm_design.studies.montecarlo import local_study_jobs, make_context, run_study
from acm_design.studies.montecarlo_stats import summary_document
from acm_design.studies.montecarlo_study import load_study, study_with
from acm_design.studies.mujoco_check import report_section as mujoco_report_section
from acm_design.studies.rate_sweep import RateSweep, rate_sweep, rate_sweep_jobs
from acm_design.studies.realism_study import start_studies
from acm_design.studies.report_sections import (
    baselines_results,
    design_section,
    figures_of,
    fit_section,
    model_section,
    simulation_section,
    theorem_section,
)
from acm_design.studies.report_variations import sensitivity_section, what_if_section
from acm_design.studies.reproduce import Interpretation, Reproduction, parse_grid, reproduce
from acm_design.studies.table import table_rows
from acm_design.studies.tighten_study import tightest_for_report

DELAY_MODES_SHOWN = ("none", "model", "loop", "sampled")
REPORT_RATES = (20.0, 50.0, 100.0, 200.0, 500.0, 1000.0)  # Hz: the paper's 20 Hz up to 1 kHz
REPORT_DELAYS = (0.002, 0.004, 0.01, 0.05)  # s: the delay claim over T
#: drawn arms of the report's robustness study: one batch of the command's default size
REPORT_MC_SAMPLES = 100
#: noise seeds of the report's actuator-and-sensor Monte Carlo (acm-design realism: 50)
REPORT_REALISM_SEEDS = 20
REPORT_MAX_CONDITION = 10.0  # kappa(Q) of the report's optimised Q: the loop stays non-stiff


@dataclass(frozen=True)
class ReportResults(JsonDocument):
    """Every number the report shows, section by section (the ``results.json`` schema).

    Each field is one top-level section of ``results.json`` as documented in
    :mod:`acm_design.outputs.report`, JSON-ready; :meth:`to_json` gives the
    document that is serialised (with ``schema``, ``figures`` and ``environment``
    added by the writer), :meth:`from_json` reads those sections back.
    """

    design: dict
    roles: dict
    model: dict
    analysis: dict
    theorem_check: dict
    simulation: dict
    baselines: dict
    implementation: dict
    delay_modes: dict
    sensitivity: dict
    what_if: list
    claims: list
    interpretations: dict | None
    delay_sweep: dict | None
    tightest_guarantee: dict
    robustness: dict
    joint_scaling: dict | None = None
    second_engine: dict | None = None
    realism: dict | None = None
    realism_urdf: dict | None = None


@dataclass
class ReportRuns:
    """The live objects behind the results (for the figures; never serialised)."""

    results: dict
    baselines: dict
    checks: dict
    delay: dict
    analysis: object
    artifact: object
    timings: dict
    simulator: Simulator
    roles: Roles
    robustness: object = None
    # the studies whose to_json() the results hold (the last two: None for your design)
    rate_sweep: RateSweep | None = None
    delay_sweep: DelaySweep | None = None
    reproduction: Reproduction | None = None
    # the libraries compiled: ahead (STORE.prefetch: a count), on demand (their names)
    builds: dict | None = None


def robustness_context(sim):
    """The report's Monte Carlo study: the default study file, :data:`REPORT_MC_SAMPLES` arms,
    with the report's friction of the true arm when it has one (a ``StudyContext``)."""
    study = study_with(
        load_study(),
        samples=REPORT_MC_SAMPLES,
        methods=(sim.suite.proposed, sim.suite.baseline),
        friction=None if sim.settings.friction == "none" else sim.settings.friction,
        friction_vs=None if sim.settings.friction == "none" else sim.settings.friction_vs,
    )
    return make_context(study, sim.design, sim.suite, sim.model, sim.toolchain)


def robustness_study(sim):
    """:func:`robustness_context` run on the local engine, one batch."""
    return run_study(robustness_context(sim), engine="local", batch=REPORT_MC_SAMPLES)


def report_jobs(sim: Simulator, roles: Roles, papers: bool, scaling: bool = False) -> list[tuple]:
    """``(key, build)`` of every compiled Function the report runs, in the order it needs them
    (``scaling``: also the runs of the joint-scaling study, last).  The actuator-and-sensor
    studies compile theirs in their own process
    (:func:`~acm_design.studies.realism_study.start_studies`).

    :func:`compute_results` hands them to
    :meth:`~acm_design.simulation.codegen.ArtifactStore.prefetch` first, so the
    compilers run beside the report's computations (one per CPU) instead of
    one after another as each section asks; a Function missing here is still
    compiled when asked (``STORE.built_on_demand`` names it; a test checks
    there is none).
    """
    jobs = [job for exp in sim.suite.experiments(roles.methods) for job in sim.jobs(exp)]
    delayed = [f"{m}/{roles.delay_env}" for m in (roles.proposed, roles.baseline)]
    for mode in DELAY_MODES_SHOWN:
        jobs += [job for name in delayed for job in sim.jobs(name, delay_mode=mode)]
    if papers:
        jobs += delay_sweep_jobs(sim, REPORT_DELAYS)
    jobs += local_study_jobs(robustness_context(sim), batch=REPORT_MC_SAMPLES)
    methods = [roles.proposed, roles.baseline]
    jobs += rate_sweep_jobs(sim, roles.payload_env, methods, REPORT_RATES, "euler")
    if scaling:
        sims = simulators(
            default_designs(), compile=sim.toolchain is not None, toolchain=sim.toolchain
        )
        jobs += joint_scaling_jobs(sims)
    return jobs


def compute_results(
    design: Design,
    progress=None,
    settings=None,
    scaling: bool = False,
    engine=None,
    realism_urdf: bool = False,
):
    """Everything the report shows, as (:class:`ReportResults`, :class:`ReportRuns`).

    Each section's results come from a function of its own, in the report's order
    (the design analysis first; the joint-scaling study's counts only, unless
    ``scaling``: every method's run on each reference arm too; ``realism_urdf``: the
    actuator-and-sensor study on a URDF arm too).  ``engine``: the exported-C loader of
    the second physics engine's check (:func:`acm_design.studies.mujoco_check.report_section`;
    None: that section says it was not run).  Raises CheckFailed before any simulation
    if a check of the paper's assumptions fails.
    """
    say = progress or (lambda _m: None)
    timings = {}
    start = time.perf_counter()
    store = UncertaintyStore()  # the analysis' constants, reused by the theorem checks
    analysis = _design_analysis(design, store, say)
    timings["analysis_s"] = time.perf_counter() - start

    sim = Simulator(design=design, settings=settings, progress=say)
    roles = Roles.of(sim.suite)
    t0 = time.perf_counter()
    papers = is_papers_design(design)
    on_demand, logged = len(STORE.built_on_demand), len(STORE.compile_log)
    # the actuator-and-sensor studies (the design's arm, a URDF arm) in a process of their
    # own, beside the other sections (stopped on an error or a signal)
    with start_studies(sim, REPORT_REALISM_SEEDS, realism_urdf) as worker:
        jobs = report_jobs(sim, roles, papers, scaling)
        ahead = STORE.prefetch(jobs, sim.toolchain, say)  # in the background
        artifact = _build_artifacts(sim, roles)
        timings["build_s"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        comparison = _comparison_runs(sim, roles, say)
        timings["simulations_s"] = time.perf_counter() - t0

        timed = partial(_timed, timings)  # every phase's wall time goes to run.json
        checks, check_objects = timed(
            "theorem_checks_s", _theorem_checks, sim, roles, comparison.by_name, store, say
        )
        papers_runs = timed("papers_design_s", _papers_design_runs, sim, design, papers, say)
        delay, delay_runs = timed("delay_modes_s", _delay_modes, sim, roles, say)
        sensitivity = timed("sensitivity_s", sensitivity_section, sim, design, roles, say)
        what_if = timed("what_if_s", what_if_section, sim, design, roles, say)
        fit, delays = (
            timed("papers_choices_s", _papers_choices, sim, say) if papers else (None, None)
        )
        robust, robust_result = _robustness(sim, say, timings)
        tight = _tightest_guarantee(sim, store, say, timings)
        rates = timed("rate_sweep_s", _rate_study, sim, roles, say)
        scaled = timed("joint_scaling_s", _joint_scaling, sim, scaling, say)
        say("actuators and sensors (in their own process)")
        realism, realism_urdf = timed("realism_s", worker.result)
        say("the exported controller in MuJoCo")
        engine_section, timings["second_engine_s"] = mujoco_report_section(
            sim, [roles.proposed, roles.baseline], roles.payload_env, engine
        )
        results_dict = {
            "design": design_section(design, papers),
            "roles": roles.to_json(sim.suite),
            "model": model_section(sim, analysis),
            "analysis": analysis.to_json(),
            "theorem_check": checks,
            "simulation": simulation_section(
                sim,
                roles,
                comparison.rows,
                comparison.by_name[f"{roles.proposed}/{roles.payload_env}"].friction,
                papers_runs,
            ),
            "baselines": baselines_results(comparison.baseline_rows, roles, sim),
            "implementation": {
                "rate_sweep": rates.to_json(),
                "paper_sampling_period_s": sim.suite.delay_seconds,
            },
            "delay_modes": delay,
            "sensitivity": sensitivity,
            "what_if": what_if,
            "interpretations": None if fit is None else fit_section(fit),
            "delay_sweep": None if delays is None else delays.to_json(),
            "tightest_guarantee": tight,
            "robustness": robust,
            "joint_scaling": scaled.to_json(),
            "second_engine": engine_section,
            "realism": realism,
            "realism_urdf": realism_urdf,
        }
        results_dict["claims"] = claims(results_dict) if papers else []  # about the paper's design
        report = ReportResults(**results_dict)
        timings["total_s"] = time.perf_counter() - start
        builds = _builds(timings, ahead, on_demand, logged)
        runs = ReportRuns(
            results=comparison.by_name,
            baselines=comparison.every,
            checks=check_objects,
            delay=delay_runs,
            analysis=analysis,
            artifact=artifact,
            timings=timings,
            simulator=sim,
            robustness=robust_result,
            roles=roles,
            rate_sweep=rates,
            delay_sweep=delays,
            reproduction=fit,
            builds=builds,
        )
        return report, runs


def _builds(timings: dict, ahead: int, on_demand: int, logged: int) -> dict:
    """The report's libraries: compiled ahead, on demand (none expected) and in all since the
    store's logs had ``on_demand`` and ``logged`` entries; their compile time to ``timings``."""
    compiled_now = STORE.compile_log[logged:]
    timings["compile_s"] = sum(seconds for _name, seconds in compiled_now)  # beside the phases
    return {
        "compiled_ahead": ahead,
        "compiled_on_demand": STORE.built_on_demand[on_demand:],
        "compiled": len(compiled_now),
    }


def _timed(timings: dict, key: str, fn, *args):
    """``fn(*args)``, its wall time stored as ``timings[key]`` [s] (run.json's timings)."""
    t = time.perf_counter()
    out = fn(*args)
    timings[key] = time.perf_counter() - t
    return out


def _design_analysis(design: Design, store: UncertaintyStore, say):
    """The design analysis (poles, Lyapunov, uncertainty constants), which must pass.

    Parameters
    ----------
    design : Design
        The analysed design.
    store : UncertaintyStore
        Keeps the uncertainty constants for the theorem checks.
    say : callable
        Progress messages.

    Returns
    -------
    Analysis
        :func:`~acm_design.analysis.analyze`'s result.

    Raises
    ------
    CheckFailed
        If a check of the paper's assumptions fails (the design is not simulated).
    """
    say("design analysis (poles, Lyapunov, uncertainty constants)")
    analysis = analyze(design, store=store)
    if not analysis.passed:  # a design that fails an assumption is not simulated
        raise CheckFailed(analysis.failure())
    return analysis


def _build_artifacts(sim: Simulator, roles: Roles):
    """Every method's compiled closed loop, the proposed method's first; the proposed one's."""
    artifact = sim.artifact(roles.proposed)
    for method in roles.methods:
        sim.artifact(method)
    return artifact


@dataclass(frozen=True)
class _Comparison:
    """Every method on every environment, and the paper's comparison among them.

    Attributes
    ----------
    every : dict
        Experiment name -> result, every method of the experiments file.
    by_name : dict
        Experiment name -> result, the paper's comparison only.
    rows : list of dict
        Table 2 rows of the comparison.
    baseline_rows : list of dict
        Table 2 rows of every run.
    """

    every: dict
    by_name: dict
    rows: list
    baseline_rows: list


def _comparison_runs(sim: Simulator, roles: Roles, say) -> _Comparison:
    """Simulate every method in every environment (the experiments file's order)."""
    every = {}
    for exp in sim.suite.experiments(roles.methods):
        say(f"simulating {exp.name}")
        every[exp.name] = sim.run(exp)
    compared = [every[e.name] for e in sim.suite.experiments()]
    return _Comparison(
        every=every,
        by_name={r.name: r for r in compared},
        rows=table_rows(sim.suite, compared),
        baseline_rows=table_rows(sim.suite, list(every.values())),
    )


def _theorem_checks(sim: Simulator, roles: Roles, by_name: dict, store, say):
    """Theorem 2.1 along the proposed method's no-delay runs (when it has the guarantee).

    Returns
    -------
    (dict, dict)
        Experiment name -> its ``theorem_check`` section, and -> the live check
        (only for the runs that were checked).
    """
    checks, check_objects = {}, {}
    if not sim.controller(roles.proposed).theorem_2_1:  # the proposed method's guarantee
        return checks, check_objects
    say("Theorem 2.1 along the no-delay runs")
    for env in roles.no_delay:
        name = f"{roles.proposed}/{env}"
        res = by_name[name]
        if res.metrics is None:
            checks[name] = {"holds": False, "note": res.status}
            continue
        chk = theorem_check(sim, name, res, store=store)
        check_objects[name] = chk
        checks[name] = theorem_section(chk, sim.design.adaptive.leakage, name)
    return checks, check_objects


def _papers_design_runs(sim: Simulator, design: Design, papers: bool, say) -> dict | None:
    """The paper's design on the same experiments, beside the user's design.

    The paper's gains and design parameters with your experiments' settings
    (payload, rounding); None for the paper's own design or one that equals it.
    """
    reference = None if papers else papers_design_beside(design)
    if reference is None:
        return None
    say("the paper's design, for comparison")  # your design beside it, same experiments
    ref = sim.variant(design=reference)
    return {e.name: figures_of(ref.run(e)) for e in sim.suite.experiments()}


def _delay_modes(sim: Simulator, roles: Roles, say):
    """The delay environment's runs under each delay interpretation, with their verdicts.

    Returns
    -------
    (dict, dict)
        Mode -> experiment -> figures (the ``delay_modes`` section), and
        mode -> experiment -> result (for the figures).
    """
    say("delay interpretations")
    delay_names = [f"{m}/{roles.delay_env}" for m in (roles.proposed, roles.baseline)]
    judged = {  # each run with its verdict (a delayed loop may sit at the edge of stability)
        mode: {n: sim.judge(n, delay_mode=mode) for n in delay_names} for mode in DELAY_MODES_SHOWN
    }
    delay_runs = {mode: {n: r for n, (r, _v) in runs.items()} for mode, runs in judged.items()}
    delay = {
        mode: {n: figures_of(r, v) for n, (r, v) in runs.items()} for mode, runs in judged.items()
    }
    return delay, delay_runs


def _papers_choices(sim: Simulator, say):
    """Studies of the paper's own choices (not for your design).

    Returns
    -------
    (Reproduction, DelaySweep)
        The :func:`~acm_design.studies.reproduce.reproduce` grid of which
        interpretation fits Table 2, and the delay claim over T
        (:func:`~acm_design.studies.delay_sweep.delay_sweep`).
    """
    say("which interpretation of the paper fits Table 2")
    fit = reproduce(sim, report_grid(sim))
    say("the delay claim over T")
    return fit, delay_sweep(sim, REPORT_DELAYS)


def report_grid(sim: Simulator) -> list[Interpretation]:
    """The report's 16 interpretations: digits 2/1, armature on/off, each friction; sim's delay."""
    return parse_grid(
        digits=(2, 1),
        armature=(True, False),
        delay_modes=(sim.settings.delay_mode,),
        step=sim.settings.step,
        default_delay=sim.suite.delay_seconds,
    )


def _robustness(sim: Simulator, say, timings: dict):
    """The Monte Carlo robustness study and its ``robustness`` section.

    Records ``montecarlo_s`` (the study and its summary) in ``timings``.

    Returns
    -------
    (dict, StudyResult)
        The section (study, checks, methods of the summary) and the study.
    """
    say(f"Monte Carlo robustness ({REPORT_MC_SAMPLES} drawn arms)")
    robust_result = robustness_study(sim)
    t0 = time.perf_counter()
    robust = {
        k: v
        for k, v in summary_document(robust_result).items()
        if k in ("study", "checks", "methods")
    }
    timings["montecarlo_s"] = robust_result.run["seconds"] + time.perf_counter() - t0
    return robust, robust_result


def _tightest_guarantee(sim: Simulator, store, say, timings: dict) -> dict:
    """Theorem 2.1 with the design's Q and the optimised one (the ``tightest_guarantee`` section).

    The optimiser's volatile facts (seconds, evaluations, iterations) move
    from the section to ``timings``: run.json, not results.json.
    """
    say("the tightest guarantee over Q")
    tight = tightest_for_report(sim, store, REPORT_MAX_CONDITION)
    if "optimization" in tight:  # volatile (the optimiser's path): run.json, not results.json
        o = tight["optimization"]
        timings["tighten_q_s"] = o.pop("seconds")
        timings["tighten_q_evaluations"] = o.pop("evaluations")
        timings["tighten_q_iterations"] = o.pop("iterations")
    return tight


def _rate_study(sim: Simulator, roles: Roles, say) -> RateSweep:
    """Both methods of the payload environment sampled at :data:`REPORT_RATES` (Euler)."""
    say("sampling-rate study")
    return rate_sweep(
        sim, roles.payload_env, [roles.proposed, roles.baseline], REPORT_RATES, "euler"
    )


def _joint_scaling(sim: Simulator, scaling: bool, say):
    """The joint-scaling study on the reference arms: the counts, and with ``scaling`` the
    runs (compiled with the report's toolchain, or on the VM as the report's)."""
    say("joint scaling: parameters estimated per arm" + (" and the runs" if scaling else ""))
    return joint_scaling(
        counts_only=not scaling,
        compile=sim.toolchain is not None,
        toolchain=sim.toolchain,
        progress=say,
    )
