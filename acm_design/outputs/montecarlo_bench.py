"""Throughput of the batch runner and of a Monte Carlo study (for ``bench``; ratios in one run).

:func:`batch_throughput` times warm sequential :meth:`Simulator.run` calls of
one experiment against one-call batches of the same spec
(:class:`~acm_design.simulation.batch.BatchRunner`) with 1 and ``threads``
threads; :func:`study_throughput` times a whole study per run.  Compilation
is done (and excluded) before timing; each figure is the median of ``repeats``.
"""

from __future__ import annotations

import statistics
import time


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
    from acm_design.simulation.batch import BatchRunner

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

    The Dask figure includes starting the local cluster and the workers' first
    import and load of the artifacts (what a user waits for).
    """
    from dataclasses import replace

    from acm_design.studies.montecarlo import make_context, run_study

    batch = min(batch, ctx.study.samples)
    if engine == "dask":
        from acm_design.studies.montecarlo_dask import prepare_artifacts

        prepare_artifacts(ctx, batch)
    else:
        small = replace(ctx.study, samples=batch)
        small_ctx = make_context(small, ctx.design, ctx.suite, ctx.model, ctx.toolchain)
        run_study(small_ctx, engine="local", workers=workers, batch=batch)
    result = run_study(ctx, engine=engine, workers=workers, batch=batch)
    return {**result.run, "samples": ctx.study.samples, "methods": list(ctx.study.methods)}


def interleaved_ratio(ctx, single, rounds: int = 10, samples: int = 100, workers: int = 2):
    """Per-run time of a local study over one warm single run, robust to a drifting machine.

    ``rounds`` times: a ``samples``-sample study (one task: no overlap of the
    next task's preparation, so slightly pessimistic), then ten calls of
    ``single()``; each round's ratio is its study's seconds per run over its
    single run's median, and the median round's figures are returned.
    """
    from dataclasses import replace

    from acm_design.studies.montecarlo import make_context, run_study

    small = replace(ctx.study, samples=samples)
    small_ctx = make_context(small, ctx.design, ctx.suite, ctx.model, ctx.toolchain)
    run_study(small_ctx, engine="local", workers=workers, batch=samples)  # warm
    trials = []
    for _ in range(rounds):
        per_run = run_study(small_ctx, engine="local", workers=workers, batch=samples).run
        one = _median_seconds(single, 10)
        trials.append((per_run["seconds_per_run"] / one, per_run["seconds_per_run"], one))
    trials.sort()
    ratio, per_run, one = trials[len(trials) // 2]
    return {
        "ratio": ratio,
        "seconds_per_run": per_run,
        "single_run_s": one,
        "rounds": rounds,
        "samples": samples,
        "spread": [trials[0][0], trials[-1][0]],
    }
