"""``acm-design bench``: how fast the compiled closed loop is, and against what.

On the 2 s ACM/L experiment it times (median of several runs):

* the compiled, code-generated closed loop
  (:class:`~acm_design.simulation.simulate.Simulator`);
* the same CasADi graph on CasADi's virtual machine (no code generation);
* what a user would write instead: the ACM control law in NumPy over
  roboticstoolbox-python's Puma560 with a hand-written RK4 in a Python loop
  (:mod:`acm_design.studies.bench_rtb`; reported as skipped without
  roboticstoolbox-python).

It also reports the ratios of one run, the one-time compile cost of every
method of the experiments file (in a fresh cache folder: graph, size of the
generated C, compile time), one warm run per method and all the paper's
experiments warm, the start-up and build figures
(:mod:`acm_design.studies.bench_startup`), batch and Monte Carlo throughput
(:mod:`acm_design.studies.montecarlo_bench`), the compiled run against the
number of joints beside Pinocchio (:mod:`acm_design.studies.bench_scaling`),
and what the command's
:class:`RendererProbes` time of ``outputs/``: the exported C step and the
explorer's slider-move latency.  :func:`run_bench` returns a
:class:`BenchResult`; its text is :func:`acm_design.outputs.bench_text.format_bench`.
Speed is measured here, never asserted in tests.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from acm_design.simulation.closed_loop import chunk_function
from acm_design.simulation.codegen import Toolchain, compiled, generate_c
from acm_design.simulation.runspec import SimSettings
from acm_design.simulation.simulate import Simulator
from acm_design.studies.bench_rtb import RTB_STEPS, rtb_baseline
from acm_design.studies.bench_scaling import ALL_ARMS, ScalingPlan, scaling_figures
from acm_design.studies.bench_startup import (
    REPORT_TARGETS_S,
    TARGETS_S,
    native_build,
    report_seconds,
    startup_seconds,
    step_instructions,
)
from acm_design.studies.bench_timing import EXPERIMENT, load_average, machine, timed
from acm_design.studies.montecarlo_bench import montecarlo_figures

#: the local Monte Carlo study's runs per second to reach: twice the 55 runs/s measured when
#: issue 23 was filed (1,000 runs, 2-core machine, idle)
LOCAL_RUNS_TARGET = 110.0


@dataclass(frozen=True)
class RendererProbes:
    """The benchmark's timings of ``outputs/`` renderers, passed in by the command.

    A study never imports ``outputs/``: ``acm-design bench`` hands
    :func:`run_bench` the measurements that time a renderer.  A probe left
    None is not measured.

    Attributes
    ----------
    explorer : callable, optional
        ``explorer(sim, say, moves) -> dict``: the explorer's slider-move latency
        (:func:`acm_design.outputs.bench_explorer.explorer_latency`; ``moves``
        None times all of its moves).
    exported_c : callable, optional
        ``exported_c(sim, say) -> dict``: µs per call of the exported C
        controller (:func:`acm_design.outputs.bench_export_c.exported_step`).
    """

    explorer: Callable | None = None
    exported_c: Callable | None = None


@dataclass(frozen=True)
class BenchResult:
    """All figures of the benchmark, section by section (the ``bench --json`` document).

    Timings are in seconds, agreements in mm; figures that were not measured
    are None (never NaN).  Each field is one top-level key of the document,
    already JSON-ready; :meth:`to_json` gives the document.

    Attributes
    ----------
    experiment, compiled, steps, step_size, repeats
        What was timed: the experiment, whether its runs were generated C
        (False: CasADi's VM), its RK4 steps and h [s], the timed runs asked for.
    compiled_s, vm_s
        Median run of the compiled loop and of the same graph on the VM.
    rtb : dict
        The roboticstoolbox loop (:func:`~acm_design.studies.bench_rtb.rtb_baseline`).
    ratios, agreement : dict
        The VM and the rtb loop against the compiled loop: time ratios, max |dP_e|.
    compile_s, build_total_s
        The proposed method's one-time compile, and with graph and code generation.
    methods : list of dict
        Per method: graph, size of the C, compile, build and one warm run.
    exported_c, explorer, montecarlo, native, startup, step_instructions
        The exported C step, the explorer's latency, batch and Monte Carlo
        throughput, the ``-march=native`` build, a cold ``acm-design table``
        and ``--help``, and the instructions of one RK4 step against the
        textbook step.
    report : dict or None
        ``acm-design report`` with an empty compile cache and warm
        (:func:`~acm_design.studies.bench_startup.report_seconds`).
    scaling : dict or None
        The compiled run and one RHS against n, beside Pinocchio's rnea + aba
        (:func:`~acm_design.studies.bench_scaling.scaling_figures`).
    all_experiments, all_warm_s
        The paper's experiments, and all of them run warm.
    machine, targets : dict
        Where it ran; each target met (True), not (False) or not measured (None).
    """

    experiment: str
    compiled: bool
    steps: int
    step_size: float
    repeats: int
    compiled_s: float
    vm_s: float
    rtb: dict
    ratios: dict
    compile_s: float | None
    build_total_s: float | None
    methods: list
    exported_c: dict
    explorer: dict | None
    montecarlo: dict | None
    native: dict | None
    startup: dict | None
    step_instructions: dict
    report: dict | None
    scaling: dict | None
    all_experiments: int
    all_warm_s: float
    agreement: dict
    machine: dict
    targets: dict

    def to_json(self) -> dict:
        """The sections as one dict (keys in the order of the fields: the JSON document)."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


def _few(repeats: int) -> int:
    """Timed runs of the slow variants: ``repeats``, at most 3 (at least 1).

    Parameters
    ----------
    repeats : int
        The timed runs asked for.

    Returns
    -------
    int
        ``repeats`` clipped to [1, 3].
    """
    return max(1, min(repeats, 3))


def _method_costs(sim: Simulator, methods, say) -> list[dict]:
    """Graph, size of the C and compile time of each method's controller, in a fresh cache."""
    rows = []
    key, chunk = sim.trajectory.key(), sim.settings.chunk
    env = sim.suite.get(EXPERIMENT).environment.name
    with tempfile.TemporaryDirectory() as tmp:
        tc = sim.toolchain
        fresh = None if tc is None else Toolchain(tc.compiler, tc.cflags, Path(tmp), tc.cc_setting)
        for method in methods:
            start = time.perf_counter()
            fn = chunk_function.__wrapped__(sim.controller(method), key, chunk)  # not lru-cached
            graph = time.perf_counter() - start
            start = time.perf_counter()
            source = generate_c(fn)
            row = {
                "method": method,
                "experiment": f"{method}/{env}",
                "graph_s": graph,
                "codegen_s": time.perf_counter() - start,
                "c_kB": len(source.encode()) / 1024,
                "compile_s": None,
                "build_s": None,
                "compiled": False,
                "warm_run_s": None,
            }
            if fresh is not None:
                say(f"compiling {method} in a fresh cache ({row['c_kB']:.0f} kB of C)")
                start = time.perf_counter()
                art = compiled(fn, toolchain=fresh)  # generates the C again, then compiles
                if art.compiled:
                    row.update(
                        compile_s=art.compile_seconds,
                        build_s=graph + time.perf_counter() - start,
                        compiled=True,
                    )
            rows.append(row)
    return rows


def _build_all(sim: Simulator, methods) -> bool:
    """Compile (or load from the cache) every controller timed, before any warm timing.

    Parameters
    ----------
    sim : Simulator
        The benchmark's simulator.
    methods : sequence of str
        The methods whose warm runs are timed.

    Returns
    -------
    bool
        Whether ``methods`` and the proposed method all run generated C (False:
        CasADi's VM).
    """
    for m in dict.fromkeys([*methods, *sim.suite.compared, sim.suite.proposed]):
        sim.artifact(m)  # compiled (or loaded from the cache) before any warm timing
    return all(sim.artifact(m).compiled for m in [*methods, sim.suite.proposed])


def _time_compiled(sim: Simulator, repeats: int, say):
    """The median run of the compiled loop, warm, over many repeats.

    Parameters
    ----------
    sim : Simulator
        The benchmark's simulator, its controllers built.
    repeats : int
        The timed runs asked for (at least 15 are made: a run takes milliseconds).
    say : callable
        ``say(message)`` before the timing.

    Returns
    -------
    tuple
        ``(seconds, result)``: the median and the last run's result.
    """
    say("timing the compiled closed loop")
    for _ in range(5):  # warm-up: the library's first calls, and the compilers' load gone
        sim.run(EXPERIMENT)
    # many repeats: a run takes milliseconds, and its median is every ratio's denominator
    return timed(lambda: sim.run(EXPERIMENT), max(3 * repeats, 15))


def _loop_figures(sim, settings, repeats: int, rtb_steps: int, is_compiled: bool, cold: bool, say):
    """The figures of one run of the experiment: compiled, its builds, the VM, the rtb loop.

    In this order: the compiled loop, its ``-march=native`` build (compiled
    only), the instructions of one RK4 step, a cold ``acm-design table``
    (``cold`` only), the same graph on CasADi's VM, the roboticstoolbox loop.

    Parameters
    ----------
    sim : Simulator
        The benchmark's simulator, its controllers built.
    settings : SimSettings
        Its settings (the VM's and the native build's simulators use them).
    repeats : int
        The timed runs asked for.
    rtb_steps : int
        Steps of the roboticstoolbox loop actually run.
    is_compiled : bool
        Whether the runs are generated C.
    cold : bool
        Whether to time a cold ``acm-design table`` (the figures' horizon only).
    say : callable
        ``say(message)`` before each stage.

    Returns
    -------
    dict
        The :class:`BenchResult` fields ``compiled_s``, ``vm_s``, ``rtb``,
        ``ratios``, ``native``, ``startup``, ``step_instructions``, ``agreement``.
    """
    t_compiled, res = _time_compiled(sim, repeats, say)
    native = native_build(sim, settings, res, t_compiled, repeats, say) if is_compiled else None
    say("counting the instructions of one RK4 step")
    instructions = step_instructions(sim)
    say("timing a cold acm-design table and --help")
    startup = startup_seconds(_few(repeats)) if cold else None
    say("timing the CasADi VM")
    vm = Simulator(settings=settings, compile=False)
    t_vm, res_vm = timed(lambda: vm.run(EXPERIMENT), _few(repeats))
    pe = res.signals["hand_error"][0]
    rtb = rtb_baseline(sim, pe, repeats, rtb_steps, say)
    scaled = rtb["scaled_s"]
    return {
        "compiled_s": t_compiled,
        "vm_s": t_vm,
        "rtb": rtb,
        "ratios": {
            "vm_vs_compiled": t_vm / t_compiled,
            "rtb_vs_compiled": None if scaled is None else scaled / t_compiled,
        },
        "native": native,
        "startup": startup,
        "step_instructions": instructions,
        "agreement": {
            "compiled_vs_vm_max_abs_mm": float(np.abs(pe - res_vm.signals["hand_error"][0]).max()),
            "compiled_vs_rtb_max_abs_mm": rtb["vs_compiled_max_abs_mm"],
        },
    }


def _suite_figures(sim: Simulator, rows: list[dict], repeats: int, say) -> dict:
    """One warm run per method (into its row of ``rows``), then all the paper's experiments warm.

    Parameters
    ----------
    sim : Simulator
        The benchmark's simulator, its controllers built.
    rows : list of dict
        The per-method rows of :func:`_method_costs`; their ``warm_run_s`` is set.
    repeats : int
        The timed runs asked for (at most 3 are made).
    say : callable
        ``say(message)`` before each stage.

    Returns
    -------
    dict
        The :class:`BenchResult` fields ``all_experiments`` and ``all_warm_s``.
    """
    say("timing one warm run per method")
    for row in rows:
        row["warm_run_s"] = timed(lambda e=row["experiment"]: sim.run(e), _few(repeats))[0]
    say("timing all the paper's experiments warm")
    t_all, all_runs = timed(sim.run_all, _few(repeats))
    return {"all_experiments": len(all_runs), "all_warm_s": t_all}


def _feature_figures(
    sim,
    probes: RendererProbes,
    is_compiled: bool,
    say,
    *,
    explorer_moves: int | None,
    montecarlo_samples: int,
    single_s: float,
) -> dict:
    """The toolkit's other features: the exported C step, the explorer, a Monte Carlo study.

    Parameters
    ----------
    sim : Simulator
        The benchmark's simulator, its controllers built.
    probes : RendererProbes
        The command's timings of ``outputs/`` (a probe left None is not measured).
    is_compiled : bool
        Whether the runs are generated C (the C step and the study need a compiler).
    say : callable
        ``say(message)`` before each stage.
    explorer_moves : int or None
        Slider moves timed (None: all of the probe's; 0 skips the explorer).
    montecarlo_samples : int
        Samples of the timed ACM study (0 skips the study and the batches).
    single_s : float
        The compiled loop's median run [s], the study's reference.

    Returns
    -------
    dict
        The :class:`BenchResult` fields ``exported_c``, ``explorer``, ``montecarlo``.
    """
    if not is_compiled:
        c_step = {"skipped": "no C compiler"}
    elif probes.exported_c is None:
        c_step = {"skipped": "not measured (no probe passed)"}
    else:
        c_step = probes.exported_c(sim, say)
    no_explorer = explorer_moves == 0 or probes.explorer is None
    explorer = None if no_explorer else probes.explorer(sim, say, explorer_moves)
    no_study = montecarlo_samples == 0 or not is_compiled
    montecarlo = None if no_study else montecarlo_figures(sim, montecarlo_samples, single_s, say)
    return {"exported_c": c_step, "explorer": explorer, "montecarlo": montecarlo}


def _below(figure: dict | None, key: str, limit: float):
    """``figure[key] < limit``, or None when the figure was not measured."""
    return None if not figure or key not in figure else figure[key] < limit


def _targets(figures: dict) -> dict:
    """Each of the benchmark's targets: met (True), not met (False) or not measured (None).

    Parameters
    ----------
    figures : dict
        The measured :class:`BenchResult` fields (``ratios``, ``all_warm_s``,
        ``explorer``, ``startup``, ``montecarlo``, ``report``).

    Returns
    -------
    dict
        The :class:`BenchResult` field ``targets``: {target: verdict}.
    """
    vs_rtb, vs_vm = figures["ratios"]["rtb_vs_compiled"], figures["ratios"]["vm_vs_compiled"]
    startup, report = figures["startup"] or {}, figures["report"] or {}
    montecarlo = figures["montecarlo"] or {}
    interleaved, local = montecarlo.get("interleaved"), montecarlo.get("local") or {}
    rate = local.get("runs_per_second")
    return {
        "rtb/compiled>=100": None if vs_rtb is None else vs_rtb >= 100,
        "vm/compiled>=10": vs_vm >= 10,
        "all<1s": figures["all_warm_s"] < 1.0,
        "explorer update<100ms": _below(figures["explorer"], "update_median_s", 0.1),
        **{
            f"cold {name}<{limit:g}s": _below(startup.get(name), "median_s", limit)
            for name, limit in TARGETS_S.items()
        },
        **{
            f"report {run}<={limit:g}s": _below(report.get(run), "wall_s", limit + 1e-9)
            for run, limit in REPORT_TARGETS_S.items()
        },
        "study per-run<=0.5 single": None if not interleaved else interleaved["ratio"] <= 0.5,
        f"local study>={LOCAL_RUNS_TARGET:g} runs/s": None
        if rate is None
        else rate >= LOCAL_RUNS_TARGET,
        "shipped arms' RHS<=pinocchio": (figures["scaling"] or {}).get("targets_not_slower"),
    }


def _bench_result(sim: Simulator, repeats: int, rows, is_compiled: bool, figures) -> BenchResult:
    """The :class:`BenchResult` of the measured figures, with the proposed method's build cost.

    Parameters
    ----------
    sim : Simulator
        The benchmark's simulator.
    repeats : int
        The timed runs asked for.
    rows : list of dict
        The per-method rows (:func:`_method_costs`, warm runs filled in).
    is_compiled : bool
        Whether the runs were generated C.
    figures : dict
        The measured fields (:func:`_loop_figures`, :func:`_suite_figures`,
        :func:`_feature_figures`).

    Returns
    -------
    BenchResult
        Every figure; the machine and the targets added.
    """
    acm = next((row for row in rows if row["method"] == sim.suite.proposed), None)
    return BenchResult(
        experiment=EXPERIMENT,
        compiled=is_compiled,
        steps=sim.settings.n_steps,
        step_size=sim.settings.step,
        repeats=repeats,
        compile_s=None if acm is None else acm["compile_s"],
        build_total_s=None if acm is None else acm["build_s"],
        methods=rows,
        machine=machine(sim.toolchain, figures["rtb"]["version"]),
        targets=_targets(figures),
        **figures,
    )


def run_bench(
    repeats: int = 5,
    progress=None,
    rtb_steps: int = RTB_STEPS,
    methods=None,
    horizon: float | None = None,
    compile: bool = True,
    explorer_moves: int | None = None,
    montecarlo_samples: int = 1000,
    probes: RendererProbes | None = None,
    report: bool = True,
    scaling: ScalingPlan | None = ALL_ARMS,
) -> BenchResult:
    """All figures of the benchmark (module doc).

    Parameters
    ----------
    repeats : int
        Timed runs of the compiled loop (median); the VM, the roboticstoolbox
        loop, the per-method runs and all experiments use at most 3.
    progress : callable, optional
        ``progress(message)`` before each stage.
    rtb_steps : int
        Steps of the roboticstoolbox loop actually run (its time is scaled to
        the horizon; its P_e is compared on these steps).
    methods : sequence of str, optional
        Methods whose compile cost and warm run are reported (default: every
        method of the experiments file).
    horizon : float, optional
        A shorter horizon [s] for a quick check (the figures are for 2 s).
    compile : bool
        False runs everything on CasADi's VM (as without a C compiler).
    explorer_moves : int, optional
        Slider moves timed in the explorer (default: all of the probe's
        moves; 0 skips it).
    montecarlo_samples : int
        Samples of the timed ACM Monte Carlo study (local and Dask engines),
        beside one-call batches against sequential runs; 0 skips them.
    probes : RendererProbes, optional
        The timings of ``outputs/`` renderers (the explorer, the exported C);
        default: none, those figures are not measured.
    report : bool
        Time ``acm-design report`` cold and warm (the full horizon only; about
        a minute).
    scaling : ScalingPlan or None
        The arms of the study against n (None skips it; about 15 s warm).

    Returns
    -------
    BenchResult
        Timings [s], ratios, agreement [mm], per-method costs, machine;
        figures that were not measured are None (never NaN).
    """
    say = progress or (lambda _m: None)
    load_before = load_average()
    settings = SimSettings() if horizon is None else SimSettings(horizon=horizon)
    sim = Simulator(settings=settings, compile=compile, progress=say)
    methods = list(sim.suite.methods) if methods is None else sim.suite.check_methods(methods)
    rows = _method_costs(sim, methods, say)
    is_compiled = _build_all(sim, methods)
    loop = _loop_figures(sim, settings, repeats, rtb_steps, is_compiled, horizon is None, say)
    suite = _suite_figures(sim, rows, repeats, say)
    features = _feature_figures(
        sim,
        probes or RendererProbes(),
        is_compiled,
        say,
        explorer_moves=explorer_moves,
        montecarlo_samples=montecarlo_samples,
        single_s=loop["compiled_s"],
    )
    timed_report = report_seconds(say) if report and horizon is None else None
    against_n = (
        None if scaling is None else scaling_figures(scaling, repeats, horizon, compile, say)
    )
    figures = {**loop, **suite, **features, "report": timed_report, "scaling": against_n}
    result = _bench_result(sim, repeats, rows, is_compiled, figures)
    load = {"load_before": load_before, "load_after": load_average()}  # 1-minute load averages
    return replace(result, machine={**result.machine, **load})
