"""Monte Carlo robustness: every sample's arm run by every method, metrics and checks.

:func:`run_study` draws the samples of a :class:`~acm_design.studies.montecarlo_study.Study`
(:func:`~acm_design.studies.montecarlo_draws.sample_arm`), runs each method on
them in compiled batches (:class:`~acm_design.simulation.batch.BatchRunner`)
and summarises (:mod:`acm_design.studies.montecarlo_stats`).  Work is cut
into tasks of ``batch`` consecutive samples, each evaluated by
:func:`evaluate_samples` -- locally one after the other (one compiled call of
``batch`` runs per method, ``workers`` threads), or on a Dask cluster
(:mod:`acm_design.studies.montecarlo_dask`).  Locally, the Python part of a
task (draws, checks, packing the inputs, assembling the results) runs while
the previous task's compiled calls run on the other threads.  A sample's
result depends on its index only, never on the engine, the batch size or the
worker count.

Per sample and method (:class:`SampleResult`): the drawn values, ``max_pe``,
``pe_1``, ``pe_2``, peak and RMS torque, stable or unstable-at, and two checks:

Assumptions 3.1 and 2.2 (Lemma 3.1), *sampled*
    ``||D^-1 dD||``, ``||D^-1||``, ``||dN(q, u) - dN(q, 0)||``, ``||dg||`` and
    ``1 + lambda_m(sym(-D^-1 dD))`` of the sample's arm against the nominal
    model at ``check_points`` fixed (q, u) pairs -- q uniform in the design's
    search box over the joints that enter D and N, u a unit direction, drawn
    once from ``default_rng(CHECK_SEED)`` -- in one compiled call per sample
    (:func:`check_function`: closed-form eigenvalues of the 3 x 3 matrices,
    reduced over the points inside).  So
    c = 1 - max ||D^-1 dD|| is the sampled maximum, not a guaranteed one (no
    IPOPT refinement as in ``analyze``): ``assumption_3_1`` is c > 0,
    ``assumption_2_2`` is min (1 + lambda_m) >= c, both over those points.
Theorem 2.1 envelope (methods with states ``xf`` and ``theta_hat``: the ACM)
    With both assumptions holding, theta of Lemma 3.2 from the same sampled
    constants (b2 b3 / c, (1 - c) / c, b2 b4 / c), the design's P, Q, eps,
    lambda, L and ``z0 = ||[x(t0); theta_hat(t0) - theta]||`` give the envelopes
    (2.17)-(2.18); ``envelope_held`` says the run is stable and
    ``||x(t)|| <= (2.17)``, ``||theta_hat(t) - theta|| <= (2.18)`` at every
    step (evaluated inside the compiled run).  None where the assumptions fail
    or the method has no such states.  A violation of this sampled envelope is
    re-checked with the guaranteed constants of ``analyze`` for that arm
    (:mod:`acm_design.studies.montecarlo_confirm`): ``envelope_confirmed``.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

from acm_design.analysis.design import Design, load_design
from acm_design.errors import InputError, stop_if_signalled
from acm_design.files import JsonDocument, finite
from acm_design.limits import check_memory, check_number
from acm_design.options import ENGINE
from acm_design.simulation.codegen import Toolchain
from acm_design.simulation.experiments import load_experiments
from acm_design.simulation.runspec import SimSettings
from acm_design.studies.montecarlo_confirm import confirm_violations
from acm_design.studies.montecarlo_dask import run_dask
from acm_design.studies.montecarlo_draws import sample_arm
from acm_design.studies.montecarlo_evaluate import (
    SampleResult,
    StudyEvaluator,
    check_document,
    evaluate_samples,
)
from acm_design.studies.montecarlo_sampled import seeded, study_realism
from acm_design.studies.montecarlo_study import Study

__all__ = [
    "SampleResult",
    "StudyContext",
    "StudyEvaluator",
    "StudyResult",
    "evaluate_samples",
    "make_context",
    "rerun_sample",
    "run_study",
]

ENGINES = ENGINE.choices  # --engine's, declared once (acm_design.options)
DEFAULT_BATCH = 100


@dataclass(frozen=True)
class StudyContext:
    """Everything a task needs, picklable (sent to Dask workers as is).

    Attributes
    ----------
    study : Study
        The study.
    design : Design
        The controllers' design.
    suite : ExperimentSuite
        Methods of the experiments file.
    model : RobotModel
        The arm of the model file (no payload).
    toolchain : Toolchain or None
        Compiler and cache of the compiled batches (None: CasADi's VM).
    """

    study: Study
    design: Design
    suite: object
    model: object
    toolchain: object


def make_context(
    study: Study, design: Design | None = None, suite=None, model=None, toolchain="environment"
) -> StudyContext:
    """A :class:`StudyContext`, its methods checked against the experiments file.

    ``toolchain="environment"`` (default) takes ``$CC``, ``$ACM_DESIGN_CFLAGS``
    and ``$ACM_DESIGN_CACHE``; None runs CasADi's VM.
    """
    design = design or load_design()
    suite = (suite or load_experiments(design.source)).for_task(
        design.model, design.trajectory, design.true_model
    )
    methods = suite.check_methods(study.methods)
    study = replace(study, methods=methods)
    model = model or design.true_arm()
    settings = SimSettings(
        step=study.step,
        horizon=study.horizon,
        friction=study.friction,
        friction_vs=study.friction_vs,
    )
    if study.delay > 0:
        settings.delay_steps(study.delay)  # a whole number of steps, checked now
    tc = Toolchain.from_environment() if toolchain == "environment" else toolchain
    return StudyContext(study, design, suite, model, tc)


@dataclass(frozen=True)
class Progress:
    """Where a study is: samples done of total, elapsed [s], rate [samples/s], ETA [s]."""

    done: int
    total: int
    elapsed: float
    rate: float
    eta: float | None
    note: str = ""

    def text(self) -> str:
        """``"120/1000 samples (12%), 85.3 samples/s, ETA 10 s"`` (then the note, if any)."""
        eta = "-" if self.eta is None else f"{self.eta:.0f} s"
        return (
            f"{self.done}/{self.total} samples ({100 * self.done / self.total:.0f}%), "
            f"{self.rate:.1f} samples/s, ETA {eta}" + (f"; {self.note}" if self.note else "")
        )


def progress_of(done: int, total: int, start: float) -> Progress:
    """A :class:`Progress` from a start time of ``time.perf_counter()``."""
    elapsed = time.perf_counter() - start
    rate = done / elapsed if elapsed > 0 else 0.0
    eta = (total - done) / rate if rate > 0 else None
    return Progress(done, total, elapsed, rate, eta)


@dataclass(frozen=True)
class StudyResult(JsonDocument):
    """A finished study: every sample's results (index order, then method) and the run facts.

    Its document (:meth:`to_json`) is ``{"samples": [...], "run": {...}}``:
    each sample's :meth:`SampleResult.to_json` and the run facts.  The context
    (the study, the design, the arm: objects) is not in it; :meth:`from_json`
    takes it beside the document (a study folder's:
    :func:`~acm_design.outputs.montecarlo_folder.load_study_folder`).

    Attributes
    ----------
    context : StudyContext or None
        What was run (None: a document read back without it).
    samples : tuple of SampleResult
        Sorted by (method order, index).
    run : dict
        ``engine``, ``workers``, ``batch``, ``scheduler``, ``seconds`` [s],
        ``runs``, ``runs_per_second`` [1/s], ``seconds_per_run`` [s],
        ``compiler``, ``cflags`` (not deterministic).
    """

    context: StudyContext | None
    samples: tuple
    run: dict

    def __post_init__(self):  # the context stays an object, the run facts in JSON form
        object.__setattr__(self, "samples", tuple(self.samples))
        object.__setattr__(self, "run", finite(dict(self.run)))

    def to_json(self) -> dict:
        """The document: every sample's results and the run facts (not the context)."""
        return {"samples": [s.to_json() for s in self.samples], "run": dict(self.run)}

    @classmethod
    def from_json(cls, data, where: str = "", context: StudyContext | None = None):
        """The result of a document :meth:`to_json` wrote (one-line InputError otherwise).

        Parameters
        ----------
        data : dict
            The document (e.g. ``json.loads`` of it).
        where : str
            What it came from, for messages.
        context : StudyContext, optional
            What was run (not in the document).
        """
        label = where or cls.__name__
        check_document(data, ("samples", "run"), cls.__name__, label)
        if not isinstance(data["samples"], list) or not isinstance(data["run"], dict):
            raise InputError(f"{label}: samples must be a list and run an object")
        samples = [
            SampleResult.from_json(s, f"{label}: samples[{i}]")
            for i, s in enumerate(data["samples"])
        ]
        return cls(context, tuple(samples), data["run"])

    def of(self, method: str) -> list[SampleResult]:
        """The results of one method, by index."""
        return [s for s in self.samples if s.method == method]


def cpu_count() -> int:
    """CPUs this process may run on (the local engine's default thread count)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def tasks_of(total: int, batch: int) -> list[range]:
    """Consecutive sample ranges of ``batch`` (the last one shorter)."""
    return [range(i, min(i + batch, total)) for i in range(0, total, batch)]


#: memory of one kept sample result and its CSV row (measured: ~7.5 kB + ~1.1 kB)
SAMPLE_BYTES = 9_000


def run_study(
    ctx: StudyContext,
    engine: str = "local",
    workers: int | None = None,
    batch: int = DEFAULT_BATCH,
    scheduler: str | None = None,
    progress=None,
) -> StudyResult:
    """Run every sample of a study (module doc).

    Parameters
    ----------
    ctx : StudyContext
        :func:`make_context`.
    engine : {"local", "dask"}
        ``local``: this process, ``workers`` threads per compiled call
        (default: the CPU count); ``dask``: :mod:`acm_design.studies.montecarlo_dask`.
    workers : int, optional
        Threads (local) or worker processes of a started cluster (dask).
    batch : int
        Samples per task and runs per compiled call (min with the sample count).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``; dask only).
    progress : callable, optional
        ``progress(Progress)`` after every finished task.
    """
    batch, workers = _checked_run_options(ctx, engine, workers, batch, scheduler)
    total = ctx.study.samples
    tasks = tasks_of(total, batch)
    start = time.perf_counter()

    def done(results: list) -> None:  # after every finished task
        if progress:
            progress(progress_of(len(results) // len(ctx.study.methods), total, start))

    if engine == "local":
        results = _run_local(ctx, tasks, workers, batch, done)
    else:
        results = _run_on_dask(ctx, tasks, workers, batch, scheduler, done)
    order = {m: k for k, m in enumerate(ctx.study.methods)}
    results.sort(key=lambda s: (order[s.method], s.index))

    # a sampled violation re-checked as analyze would (nothing to do without candidates)
    def say(note: str) -> None:  # the re-check takes ~0.35 s per candidate: say so
        if progress:
            progress(replace(progress_of(total, total, start), note=note))

    results = confirm_violations(ctx, results, threads=min(workers, cpu_count()), say=say)
    seconds = time.perf_counter() - start
    return StudyResult(
        ctx, tuple(results), _run_facts(ctx, engine, workers, batch, scheduler, seconds)
    )


def local_study_jobs(ctx: StudyContext, workers: int | None = None, batch: int = DEFAULT_BATCH):
    """``(key, build)`` of every compiled Function :func:`run_study` (local engine) needs.

    For :meth:`~acm_design.simulation.codegen.ArtifactStore.prefetch`: the
    compilers can start while something else runs.  Same options as
    :func:`run_study`.
    """
    batch, workers = _checked_run_options(ctx, "local", workers, batch, None)
    return StudyEvaluator(ctx, workers, batch).jobs()


def _checked_run_options(ctx: StudyContext, engine: str, workers, batch, scheduler):
    """The engine options of :func:`run_study` checked, with their defaults.

    Returns
    -------
    (int, int)
        The batch (at most the sample count) and the worker count.

    Raises
    ------
    InputError
        An unknown engine, a scheduler without Dask, a batch or worker count
        out of range, or more results than fit in memory.
    """
    if engine not in ENGINES:
        raise InputError(f"--engine = {engine!r}: expected one of {', '.join(ENGINES)}")
    if scheduler is not None and engine != "dask":
        raise InputError(f"--dask-scheduler = {scheduler!r}: only with --engine dask")
    batch = check_number(batch, "batch", "--batch")
    total = ctx.study.samples
    # every sample's result is kept (and written as a CSV row): refuse what cannot fit
    check_memory(total * len(ctx.study.methods), SAMPLE_BYTES, "the Monte Carlo results")
    batch = min(batch, total)
    default_workers = 2 if engine == "dask" else cpu_count()
    workers = default_workers if workers is None else check_number(workers, "workers", "--workers")
    return batch, workers


def _run_local(ctx: StudyContext, tasks: list[range], workers: int, batch: int, done) -> list:
    """Every task in this process, one after the other (compiled calls on ``workers`` threads).

    The Python work of the neighbour tasks overlaps the compiled calls.

    Parameters
    ----------
    ctx : StudyContext
        The study.
    tasks : list of range
        :func:`tasks_of`.
    workers : int
        Threads per compiled call.
    batch : int
        Runs per compiled call.
    done : callable
        ``done(results)`` after every finished task, with the results so far.

    Returns
    -------
    list of SampleResult
        In task order.
    """
    results: list = []
    ev = StudyEvaluator(ctx, workers, batch)
    with ThreadPoolExecutor(max_workers=1) as pool:
        pending = None
        for task in [*tasks, None]:
            stop_if_signalled()  # an interrupt a library call swallowed stops the study
            work = None if task is None else ev.prepare(task)
            outputs = None if pending is None else pending[1].result()
            nxt = None if work is None else (work, pool.submit(ev.compute, work))
            if pending is not None:
                results.extend(ev.finish(pending[0], outputs))
                done(results)
            pending = nxt
    return results


def _run_on_dask(ctx: StudyContext, tasks, workers: int, batch: int, scheduler, done) -> list:
    """Every task on a Dask cluster (:func:`~acm_design.studies.montecarlo_dask.run_dask`).

    ``done(results)`` after every finished task, with the results so far.
    """
    results: list = []
    for part in run_dask(ctx, tasks, workers, batch, scheduler):
        stop_if_signalled()
        results.extend(part)
        done(results)
    return results


def _run_facts(ctx: StudyContext, engine: str, workers: int, batch: int, scheduler, seconds):
    """The ``run`` facts of a :class:`StudyResult`: engine, speed, build (not deterministic)."""
    runs = ctx.study.samples * len(ctx.study.methods)
    return {
        "engine": engine,
        "workers": workers,
        "batch": batch,
        "scheduler": scheduler,
        "seconds": seconds,
        "runs": runs,
        "runs_per_second": runs / seconds if seconds > 0 else None,
        "seconds_per_run": seconds / runs,
        # the build behind the numbers: -march / -ffast-math change them at round-off level
        "compiler": None if ctx.toolchain is None else ctx.toolchain.compiler,
        "cflags": None if ctx.toolchain is None else " ".join(ctx.toolchain.cflags),
    }


def sample_spec(ctx: StudyContext, index: int, method: str | None = None):
    """Sample ``index`` for ``method`` (default: the study's first).

    Returns
    -------
    (RunSpec, Simulator)
        The run and a simulator that runs it (``sim.run(spec)``).
    """
    ev = StudyEvaluator(ctx, 1, 1)
    method = ctx.suite.check_methods([method])[0] if method else ctx.study.methods[0]
    if method not in ev.specs:
        raise InputError(
            f"method {method!r} is not in the study (its methods: {', '.join(ctx.study.methods)})"
        )
    return ev.spec(method, sample_arm(ctx.study, ev.base, index)), ev.sim


def rerun_sample(ctx: StudyContext, index: int, method: str | None = None):
    """Sample ``index`` run alone with every step's signals (``Simulator.run``): a SimResult
    (a sampled-data study's at its rate, with its actuators and sensors and the sample's
    seed)."""
    spec, sim = sample_spec(ctx, index, method)
    st = ctx.study
    if st.sample_rate is None:
        return sim.run(spec)
    realism = seeded(st, study_realism(st, ctx.model.arm), index)
    return sim.run(
        spec, sample_rate=st.sample_rate, discretization=st.discretization, realism=realism
    )
