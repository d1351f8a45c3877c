"""Monte Carlo robustness: every sample's arm run by every method, metrics and checks.

:func:`run_study` draws the samples of a :class:`~acm_design.outputs.montecarlo_study.Study`
(:func:`~acm_design.outputs.montecarlo_draws.sample_arm`), runs each method on
them in compiled batches (:class:`~acm_design.simulation.batch.BatchRunner`)
and summarises (:mod:`acm_design.outputs.montecarlo_stats`).  Work is cut
into tasks of ``batch`` consecutive samples, each evaluated by
:func:`evaluate_samples` -- locally one after the other (one compiled call of
``batch`` runs per method, ``workers`` threads), or on a Dask cluster
(:mod:`acm_design.outputs.montecarlo_dask`).  Locally, the Python part of a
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
    or the method has no such states.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from acm_design.analysis.bounds import theorem_bounds
from acm_design.analysis.design import Design, load_design
from acm_design.analysis.environments import search_box
from acm_design.analysis.uncertainty import entering_joints
from acm_design.errors import InputError
from acm_design.limits import check_memory
from acm_design.outputs.montecarlo_checks import (
    CHECK_OUTPUTS,
    SampledConstants,
    check_function,
    check_points,
    envelope_applies,
    sampled_constants,
)
from acm_design.outputs.montecarlo_draws import SampleArm, sample_arm
from acm_design.outputs.montecarlo_study import Study
from acm_design.simulation.batch import BatchRunner, envelope_input, whole_number
from acm_design.simulation.codegen import STORE
from acm_design.simulation.runspec import SimSettings, build_run_spec

ENGINES = ("local", "dask")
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
    from acm_design.model.robot import load_model
    from acm_design.simulation.codegen import Toolchain
    from acm_design.simulation.experiments import load_experiments

    design = design or load_design()
    suite = suite or load_experiments(design.source)
    methods = suite.check_methods(study.methods)
    study = replace(study, methods=methods)
    model = model or load_model(design.model)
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
class SampleResult:
    """One sample run by one method (module doc).

    Attributes
    ----------
    index : int
        Sample index.
    method : str
        Method name.
    drawn : dict
        The drawn values (payload, the factors of the active groups).
    unstable_at : float or None
        Divergence time [s] (None: stable).
    max_pe, pe_1, pe_2 : float or None
        [mm] (None when unstable, or a time past the horizon).
    tau_max, tau_rms : tuple of float or None
        Peak |tau_i| and RMS tau_i [N m].
    failed : bool
        Unstable, or max P_e above the study's tolerance.
    c : float
        1 - sampled max ||D^-1 dD||.
    assumption_3_1, assumption_2_2 : bool
        Sampled (module doc).
    envelope_held : bool or None
        Theorem 2.1 (module doc); None where it does not apply.
    envelope_ratio : float or None
        max over t of the larger of ||x|| / (2.17) and ||theta err|| / (2.18).
    """

    index: int
    method: str
    drawn: dict
    unstable_at: float | None
    max_pe: float | None
    pe_1: float | None
    pe_2: float | None
    tau_max: tuple | None
    tau_rms: tuple | None
    failed: bool
    c: float
    assumption_3_1: bool
    assumption_2_2: bool
    envelope_held: bool | None
    envelope_ratio: float | None

    @property
    def stable(self) -> bool:
        """Whether the run stayed bounded."""
        return self.unstable_at is None

    @property
    def assumptions_hold(self) -> bool:
        """Assumptions 3.1 and 2.2 over the sampled points."""
        return self.assumption_3_1 and self.assumption_2_2

    @property
    def peak_tau(self) -> float | None:
        """max_i peak |tau_i| [N m]."""
        return None if self.tau_max is None else max(self.tau_max)

    def as_dict(self) -> dict:
        """JSON-ready form."""
        return {
            "index": self.index,
            "method": self.method,
            "status": "stable" if self.stable else f"unstable at t = {self.unstable_at:.4f} s",
            "unstable_at": self.unstable_at,
            "max_pe": self.max_pe,
            "pe_1": self.pe_1,
            "pe_2": self.pe_2,
            "tau_max": None if self.tau_max is None else list(self.tau_max),
            "tau_rms": None if self.tau_rms is None else list(self.tau_rms),
            "failed": self.failed,
            "c": self.c,
            "assumption_3_1": self.assumption_3_1,
            "assumption_2_2": self.assumption_2_2,
            "envelope_held": self.envelope_held,
            "envelope_ratio": self.envelope_ratio,
            "drawn": dict(self.drawn),
        }


# ------------------------------------------------------------------------- evaluation


class StudyEvaluator:
    """What every task of a study shares: base specs per method, check points, runner.

    Parameters
    ----------
    ctx : StudyContext
        The study.
    threads, batch : int
        Threads and runs of each compiled call.

    Attributes
    ----------
    sim : Simulator
        Controllers and the trajectory.
    specs : dict of str to RunSpec
        Each method's run on the model file's arm (a sample replaces its
        ``p_true`` and friction).
    runner : BatchRunner
        The compiled batches.
    """

    def __init__(self, ctx: StudyContext, threads: int, batch: int):
        from acm_design.simulation.simulate import Simulator

        st = ctx.study
        mode = st.delay_mode if st.delay > 0 else "none"
        settings = SimSettings(
            step=st.step, horizon=st.horizon, friction=st.friction, friction_vs=st.friction_vs
        )
        self.sim = Simulator(
            design=ctx.design,
            suite=ctx.suite,
            settings=settings,
            model=ctx.model,
            toolchain=ctx.toolchain,
            compile=ctx.toolchain is not None,
        )
        self.ctx, self.base = ctx, ctx.model
        s = ctx.design.settings
        if st.nominal == "rounded" and s.digits is not None:
            self.nominal = self.base.rounded(s.digits)
        else:
            self.nominal = self.base
        self.specs = {}
        for method in st.methods:
            self.specs[method] = build_run_spec(
                f"{method}/mc",
                self.sim.controller(method),
                ctx.design,
                self.base,
                self.nominal,
                self.sim.trajectory,
                settings,
                delay_mode=mode,
                delay=st.delay,
            )
        box = search_box(s, self.sim.trajectory, self.base)
        searched = entering_joints([self.base, self.nominal], box)
        self.q, self.u = (ca.DM(x) for x in check_points(box, searched, st.check_points))
        arm = self.base.arm
        key = ("mc_check", arm.geometry_key(), arm.n_params, st.check_points)
        build = lambda: check_function(arm.geometry_key(), arm.n_params, st.check_points)  # noqa: E731
        self.check = STORE.load(key, build, ctx.toolchain).function
        self.threads, self._checks = threads, {}
        self.runner = BatchRunner(self.sim.trajectory, ctx.toolchain, batch, threads)
        self.lyapunov = {}  # lambda_m(P), lambda_m(P^-1 Q) of (2.5), ||x(t0)||, theta_hat(t0)
        for method, spec in self.specs.items():
            names = spec.controller.states.names
            if "P" in spec.parameters and "xf" in names and "theta_hat" in names:
                P = np.asarray(spec.parameters["P"])
                q_d, qdot_d, _ = self.sim.trajectory(spec.t0)
                x0 = spec.initial_state
                x = np.r_[q_d - x0["q"], qdot_d - x0["qdot"], np.ravel(x0["xf"])]  # (3.16)
                self.lyapunov[method] = (
                    float(np.linalg.eigvalsh(P).min()),
                    float(np.linalg.eigvals(np.linalg.solve(P, ctx.design.adaptive.Q)).real.min()),
                    float(np.linalg.norm(x)),
                    np.ravel(x0["theta_hat"]),
                )

    def constants(self, arms) -> list[SampledConstants]:
        """The sampled uncertainty constants of each arm: one call for all, on the threads."""
        if len(arms) not in self._checks:  # the compiled check mapped over the arms
            self._checks[len(arms)] = self.check.map(len(arms), "thread", self.threads)
        out = self._checks[len(arms)](
            q=self.q,
            u=self.u,
            p_true=np.column_stack([a.parameters() for a in arms]),
            p_nom=self.nominal.parameters(),
        )
        columns = {k: np.asarray(v).reshape(-1) for k, v in out.items()}
        return [
            sampled_constants({k: columns[k][j] for k in CHECK_OUTPUTS}) for j in range(len(arms))
        ]

    def envelope(self, spec, const: SampledConstants):
        """The envelope input of an ACM-like run (None where Theorem 2.1 does not apply)."""
        if spec.controller.name not in self.lyapunov:
            return None
        if not envelope_applies(self.ctx.study, spec.controller):  # outside Theorem 2.1
            return None
        if not (const.assumption_3_1 and const.assumption_2_2):
            return envelope_input(spec.controller)
        a = self.ctx.design.adaptive
        lp, lpq, x_norm, theta0 = self.lyapunov[spec.controller.name]
        b = theorem_bounds(a.eps, a.leakage, a.L, lp, lpq, const.c, const.theta)
        z0 = float(np.hypot(x_norm, np.linalg.norm(theta0 - const.theta)))
        return envelope_input(spec.controller, b, z0, const.theta, spec.t0)

    def spec(self, method: str, arm: SampleArm):
        """The run spec of a sample for a method."""
        base = self.specs[method]
        friction = None
        if base.friction is not None:
            n = self.base.n
            friction = np.asarray(base.friction, float).copy()
            friction[: 3 * n] *= arm.factors["friction"].ravel()
        return replace(
            base,
            name=f"{method}/mc{arm.index}",
            p_true=arm.parameters(),
            friction=friction,
            labels={"sample": arm.index},
        )

    def prepare(self, indices) -> list:
        """Draws, checks and the packed compiled calls of samples ``indices`` (no runs yet)."""
        st = self.ctx.study
        arms = [sample_arm(st, self.base, int(i)) for i in indices]
        consts = self.constants(arms)
        work = []
        for method in st.methods:
            specs = [self.spec(method, arm) for arm in arms]
            envs = [self.envelope(s, c) for s, c in zip(specs, consts, strict=True)]
            work.append((arms, consts, envs, self.runner.plan(specs, envs)))
        return work

    def compute(self, work) -> list:
        """The compiled calls of :meth:`prepare`'s work (they run without the GIL)."""
        return [[self.runner.execute(call) for call in calls] for *_, calls in work]

    def finish(self, work, outputs) -> list[SampleResult]:
        """The :class:`SampleResult` of each sample and method from :meth:`compute`'s outputs."""
        out = []
        for (arms, consts, envs, calls), raw in zip(work, outputs, strict=True):
            runs = self.runner.results(calls, raw, len(arms))
            for arm, const, env, res in zip(arms, consts, envs, runs, strict=True):
                out.append(_sample_result(self.ctx.study, arm, const, env, res))
        return out

    def run(self, indices) -> list[SampleResult]:
        """The samples ``indices`` run by every method (method by method, then index)."""
        work = self.prepare(indices)
        return self.finish(work, self.compute(work))


def _sample_result(study, arm, const, env, res) -> SampleResult:
    m = res.metrics
    held = ratio = None
    if env is not None and env[0] > 0:
        e = res.envelope
        held = m is not None and e["violations"] == 0
        ratio = max(e["x_ratio"], e["theta_ratio"]) if m is not None else None
    return SampleResult(
        index=arm.index,
        method=res.method,
        drawn=arm.drawn(study),
        unstable_at=res.unstable_at,
        max_pe=None if m is None else m.max_pe,
        pe_1=None if m is None else m.pe_1,
        pe_2=None if m is None else m.pe_2,
        tau_max=None if m is None else m.tau_max,
        tau_rms=None if m is None else m.tau_rms,
        failed=m is None or m.max_pe > study.tolerance_mm,
        c=const.c,
        assumption_3_1=const.assumption_3_1,
        assumption_2_2=const.assumption_2_2,
        envelope_held=held,
        envelope_ratio=ratio,
    )


def evaluate_samples(
    ctx: StudyContext, indices, threads: int = 1, batch: int | None = None
) -> list[SampleResult]:
    """One task: the samples ``indices`` run by every method of the study.

    The compiled batch holds ``batch`` runs (default ``len(indices)``; a shorter
    task is padded), evaluated on ``threads`` threads.  Loads (or builds) the
    compiled artifacts through the process's artifact store, so a worker
    process compiles or loads each one once.
    """
    indices = [int(i) for i in indices]
    if not indices:
        return []
    ev = StudyEvaluator(ctx, threads, batch or len(indices))
    return ev.run(indices)


# --------------------------------------------------------------------------- a study


@dataclass(frozen=True)
class Progress:
    """Where a study is: samples done of total, elapsed [s], rate [samples/s], ETA [s]."""

    done: int
    total: int
    elapsed: float
    rate: float
    eta: float | None

    def as_dict(self) -> dict:
        """JSON-ready form."""
        return {
            "done": self.done,
            "total": self.total,
            "elapsed": self.elapsed,
            "rate": self.rate,
            "eta": self.eta,
        }

    def text(self) -> str:
        """``"120/1000 samples (12%), 85.3 samples/s, ETA 10 s"``."""
        eta = "-" if self.eta is None else f"{self.eta:.0f} s"
        return (
            f"{self.done}/{self.total} samples ({100 * self.done / self.total:.0f}%), "
            f"{self.rate:.1f} samples/s, ETA {eta}"
        )


def progress_of(done: int, total: int, start: float) -> Progress:
    """A :class:`Progress` from a start time of ``time.perf_counter()``."""
    elapsed = time.perf_counter() - start
    rate = done / elapsed if elapsed > 0 else 0.0
    eta = (total - done) / rate if rate > 0 else None
    return Progress(done, total, elapsed, rate, eta)


@dataclass(frozen=True)
class StudyResult:
    """A finished study: every sample's results (index order, then method) and the run facts.

    Attributes
    ----------
    context : StudyContext
        What was run.
    samples : tuple of SampleResult
        Sorted by (method order, index).
    run : dict
        Engine, workers, batch, seconds, samples per second (not deterministic).
    """

    context: StudyContext
    samples: tuple
    run: dict

    def as_dict(self) -> dict:
        """Every sample's results and the run facts (JSON-ready)."""
        return {"samples": [s.as_dict() for s in self.samples], "run": dict(self.run)}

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
        (default: the CPU count); ``dask``: :mod:`acm_design.outputs.montecarlo_dask`.
    workers : int, optional
        Threads (local) or worker processes of a started cluster (dask).
    batch : int
        Samples per task and runs per compiled call (min with the sample count).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``; dask only).
    progress : callable, optional
        ``progress(Progress)`` after every finished task.
    """
    if engine not in ENGINES:
        raise InputError(f"--engine = {engine!r}: expected one of {', '.join(ENGINES)}")
    if scheduler is not None and engine != "dask":
        raise InputError(f"--dask-scheduler = {scheduler!r}: only with --engine dask")
    batch = whole_number(batch, "--batch", 1, 100_000)
    total = ctx.study.samples
    # every sample's result is kept (and written as a CSV row): refuse what cannot fit
    check_memory(total * len(ctx.study.methods), SAMPLE_BYTES, "the Monte Carlo results")
    batch = min(batch, total)
    default_workers = 2 if engine == "dask" else cpu_count()
    workers = default_workers if workers is None else whole_number(workers, "--workers", 1, 256)
    tasks = tasks_of(total, batch)
    start = time.perf_counter()
    results: list = []
    if engine == "local":  # Python work of the neighbour tasks overlaps the compiled calls
        ev = StudyEvaluator(ctx, workers, batch)
        with ThreadPoolExecutor(max_workers=1) as pool:
            pending = None
            for task in [*tasks, None]:
                work = None if task is None else ev.prepare(task)
                outputs = None if pending is None else pending[1].result()
                nxt = None if work is None else (work, pool.submit(ev.compute, work))
                if pending is not None:
                    results.extend(ev.finish(pending[0], outputs))
                    if progress:
                        progress(progress_of(len(results) // len(ctx.study.methods), total, start))
                pending = nxt
    else:
        from acm_design.outputs.montecarlo_dask import run_dask

        for part in run_dask(ctx, tasks, workers, batch, scheduler):
            results.extend(part)
            if progress:
                progress(progress_of(len(results) // len(ctx.study.methods), total, start))
    order = {m: k for k, m in enumerate(ctx.study.methods)}
    results.sort(key=lambda s: (order[s.method], s.index))
    seconds = time.perf_counter() - start
    runs = total * len(ctx.study.methods)
    run = {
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
    return StudyResult(ctx, tuple(results), run)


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
    """Sample ``index`` run alone with every step's signals (``Simulator.run``): a SimResult."""
    spec, sim = sample_spec(ctx, index, method)
    return sim.run(spec)
