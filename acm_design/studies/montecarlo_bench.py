"""Throughput of the batch runner and of a Monte Carlo study (for ``bench``; ratios in one run).

:func:`montecarlo_figures` is the benchmark's Monte Carlo section:
:func:`batch_throughput` times warm sequential :meth:`Simulator.run` calls of
one experiment against one-call batches of the same spec
(:class:`~acm_design.simulation.batch.BatchRunner`) with 1 and ``threads``
threads; :func:`study_throughput` times a whole study per run.  Compilation
is done (and excluded) before timing; each figure is the median of ``repeats``.
"""

from __future__ import annotations

import cProfile
import pstats
import statistics
import time
from dataclasses import replace

from acm_design.errors import InputError
from acm_design.simulation.batch import BatchRunner
from acm_design.studies.bench_timing import EXPERIMENT, timed
from acm_design.studies.montecarlo import make_context, run_study
from acm_design.studies.montecarlo_dask import close_local_clusters, prepare_artifacts
from acm_design.studies.montecarlo_study import load_study, study_with


def _median_seconds(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def batch_throughput(
    sim,
    experiment: str = "ACM/L",
    batch: int = 100,
    threads: int = 2,
    sequential: int = 50,
    repeats: int = 3,
) -> dict:
    """Per-run seconds of sequential runs and of one-call batches (1 and ``threads`` threads).

    Returns
    -------
    dict
        ``experiment``, ``batch``, ``threads``, ``sequential_s`` (per run),
        ``batch_s`` ({threads: per run}), ``runs_per_s`` (the same as rates),
        ``speedup`` ({threads: sequential_s / batch_s}).
    """
    spec = sim.spec(experiment)
    sim.run(spec)  # compiled and warm
    counts = sorted({1, threads})
    runners = {k: BatchRunner(sim.trajectory, sim.toolchain, batch, k) for k in counts}
    specs = [spec] * batch
    for runner in runners.values():
        runner.run(specs[:1])  # build or load before timing
    seq = _median_seconds(lambda: [sim.run(spec) for _ in range(sequential)], repeats)
    seq /= sequential
    per_run = {
        k: _median_seconds(lambda r=r: r.run(specs), repeats) / batch for k, r in runners.items()
    }
    return {
        "experiment": experiment,
        "batch": batch,
        "threads": threads,
        "sequential_s": seq,
        "batch_s": per_run,
        "runs_per_s": {"sequential": 1 / seq, **{k: 1 / v for k, v in per_run.items()}},
        "speedup": {k: seq / v for k, v in per_run.items()},
    }


def study_throughput(ctx, engine: str = "local", workers: int = 2, batch: int = 100) -> dict:
    """Seconds per run of a whole study (``run_study``), its artifacts compiled beforehand.

    The Dask figure includes starting the process's local cluster and the
    workers' first import and load of the artifacts (what a user waits for in
    a first study); ``again`` is the same study once more on that cluster
    (what every later study of the process costs), and ``start_s`` the
    difference of the two.
    """
    batch = min(batch, ctx.study.samples)
    if engine == "dask":
        close_local_clusters()  # the first study starts its cluster, as in a new process
        prepare_artifacts(ctx, batch)
    else:
        small = replace(ctx.study, samples=batch)
        small_ctx = make_context(small, ctx.design, ctx.suite, ctx.model, ctx.toolchain)
        run_study(small_ctx, engine="local", workers=workers, batch=batch)
    result = run_study(ctx, engine=engine, workers=workers, batch=batch)
    out = {**result.run, "samples": ctx.study.samples, "methods": list(ctx.study.methods)}
    if engine == "dask":
        again = run_study(ctx, engine=engine, workers=workers, batch=batch).run
        out["again"] = {k: again[k] for k in ("seconds", "runs_per_second", "seconds_per_run")}
        out["start_s"] = max(0.0, result.run["seconds"] - again["seconds"])
        close_local_clusters()
    return out


def dask_break_even(local: dict, dask: dict) -> dict:
    """From which study size Dask pays off on this machine, from :func:`study_throughput`'s.

    A study of n runs takes ``n t_local`` locally and ``start + n t_dask`` on a
    new cluster (``n t_dask`` on a running one): Dask is faster from
    ``start / (t_local - t_dask)`` runs when its runs are faster, never when not.

    Returns
    -------
    dict
        ``runs``: the break-even size of a first study (None: never), and
        ``faster_per_run``: whether Dask's runs are faster than the local engine's.
    """
    t_local, t_dask = local["seconds_per_run"], dask["again"]["seconds_per_run"]
    faster = t_dask < t_local
    return {
        "faster_per_run": faster,
        "runs": dask["start_s"] / (t_local - t_dask) if faster else None,
    }


def interleaved_ratio(
    ctx, single, rounds: int = 10, samples: int = 100, more: int = 300, workers: int = 2
):
    """Per-run time of a local study over one warm single run, robust to a drifting machine.

    The issue's measure (ACM only, fixed start-up removed): ``rounds`` times, a
    ``samples``- and a ``more``-sample study (tasks of 100: a task's
    preparation overlaps the previous task's compiled runs), then ten calls of
    ``single()``.  A round's time per run is the two studies' difference over
    their ``more - samples`` extra runs (what a run adds: the study's fixed
    start-up, its first preparation and last summary cancel), its ratio that
    over the round's single-run median; the median round's figures are
    returned, with the fixed start-up the difference leaves out.
    """
    small_ctx, big_ctx = (
        make_context(replace(ctx.study, samples=k), ctx.design, ctx.suite, ctx.model, ctx.toolchain)
        for k in (samples, more)
    )
    batch = min(100, samples)
    run_study(small_ctx, engine="local", workers=workers, batch=batch)  # warm
    trials = []
    for _ in range(rounds):
        start = time.perf_counter()
        run_study(small_ctx, engine="local", workers=workers, batch=batch)
        t_small = time.perf_counter() - start
        start = time.perf_counter()
        run_study(big_ctx, engine="local", workers=workers, batch=batch)
        t_big = time.perf_counter() - start
        per_run = (t_big - t_small) / (more - samples)
        one = _median_seconds(single, 10)
        trials.append((per_run / one, per_run, one, t_small - samples * per_run))
    trials.sort()
    ratio, per_run, one, fixed = trials[len(trials) // 2]
    return {
        "ratio": ratio,
        "seconds_per_run": per_run,
        "single_run_s": one,
        "fixed_s": fixed,
        "rounds": rounds,
        "samples": [samples, more],
        "spread": [trials[0][0], trials[-1][0]],
    }


def study_profile(ctx, workers: int = 2, batch: int = 100, top: int = 8) -> dict:
    """Where a local study's time goes: ``cProfile`` of one :func:`run_study`, its top functions.

    The profile sees the calling thread only: the compiled batch calls run in
    the study's worker thread, so the main thread's waiting for them shows as
    lock acquisition (``<method 'acquire'...>``).

    Returns
    -------
    dict
        ``seconds`` (the profiled study), ``samples`` and ``top``: per function
        (``module:line(name)``) its own time [s] and share of the study, the
        largest first.
    """
    profile = cProfile.Profile()
    start = time.perf_counter()
    profile.enable()
    run_study(ctx, engine="local", workers=workers, batch=batch)
    profile.disable()
    seconds = time.perf_counter() - start
    stats = pstats.Stats(profile).stats  # {(file, line, name): (cc, nc, tottime, cumtime, ...)}
    rows = sorted(stats.items(), key=lambda kv: kv[1][2], reverse=True)[:top]

    def label(where) -> str:
        file, line, name = where
        module = file.rsplit("/", 1)[-1] if file != "~" else ""
        return f"{module}:{line}({name})" if module else name

    return {
        "seconds": seconds,
        "samples": ctx.study.samples,
        "top": [{"function": label(k), "own_s": v[2], "share": v[2] / seconds} for k, v in rows],
    }


def montecarlo_figures(sim, samples: int, single_s: float, say) -> dict:
    """Batch vs sequential runs, and a ``samples``-sample ACM study per run (local, Dask).

    Parameters
    ----------
    sim : Simulator
        The benchmark's simulator (compiled, warm).
    samples : int
        Samples of the timed ACM study.
    single_s : float
        The median of a warm single run of the benchmark's experiment [s].
    say : callable
        ``say(message)`` before each stage.

    Returns
    -------
    dict
        ``batch`` (:func:`batch_throughput`), ``samples``, ``single_run_s``,
        one entry per engine (:func:`study_throughput` with the single run timed
        after it and the ratio to both single runs, or ``{"skipped": why}``),
        ``dask_break_even`` (:func:`dask_break_even`) when both engines ran,
        and ``interleaved`` (:func:`interleaved_ratio`) and ``profile``
        (:func:`study_profile`) when the local study ran.
    """
    say("timing one-call batches against sequential runs")
    batch = batch_throughput(sim)
    s = sim.settings  # the study runs what the single run ran (h, horizon)
    study = study_with(
        load_study(), samples=samples, methods=("ACM",), step=s.step, horizon=s.horizon
    )
    ctx = make_context(study, sim.design, sim.suite, sim.model, sim.toolchain)
    out = {"batch": batch, "samples": samples, "single_run_s": single_s}
    for engine in ("local", "dask"):
        say(f"timing a {samples}-sample ACM study ({engine})")
        try:
            run = study_throughput(ctx, engine=engine, workers=2, batch=100)
        except ImportError as exc:  # dask is an optional extra
            out[engine] = {"skipped": f"{exc} (pip install '.[dask]')"}
            continue
        except InputError as exc:
            out[engine] = {"skipped": str(exc)}
            continue
        after, _ = timed(lambda: sim.run(EXPERIMENT), 15)
        run["single_run_after_s"] = after
        # against the single runs timed before and after (the machine's speed drifts)
        run["relative_to_single_run"] = run["seconds_per_run"] / (0.5 * (single_s + after))
        out[engine] = run
    if "seconds_per_run" in out["local"] and "again" in out["dask"]:
        out["dask_break_even"] = dask_break_even(out["local"], out["dask"])
    if "seconds_per_run" in out["local"]:
        say("timing studies interleaved with single runs")
        out["interleaved"] = interleaved_ratio(ctx, lambda: sim.run(EXPERIMENT))
        say("profiling a local study")
        out["profile"] = study_profile(ctx)
    return out
