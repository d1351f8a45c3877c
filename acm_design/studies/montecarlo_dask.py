"""The Dask engine of a Monte Carlo study (``--engine dask``): optional, ``pip install ".[dask]"``.

Dask is imported here only.  :func:`run_dask` starts a
``dask.distributed.LocalCluster`` of ``workers`` processes (one thread each)
unless ``scheduler`` names a running scheduler, submits one task per batch of
consecutive samples (:func:`~acm_design.studies.montecarlo.evaluate_samples`:
``batch`` samples, every method, one compiled call of ``batch`` runs per
method) and yields each task's results as it finishes (``as_completed``).

Compiled artifacts: before submitting, this process builds (or loads) every
method's batch artifact for one thread per worker in the on-disk cache
(:func:`~acm_design.simulation.build_folders.cache_dir`).  Workers on this machine,
or on machines that share the cache folder (``$ACM_DESIGN_CACHE`` on a shared
file system), load it from there -- each worker process once, through its own
artifact store; a worker that cannot see the cache compiles it itself on its
first task (same code, same results).  A sample's results do not depend on
the engine: the per-run code is the same, only the number of threads of the
compiled map differs.
"""

from __future__ import annotations

import asyncio
import atexit
import logging

from acm_design.errors import InputError
from acm_design.simulation.codegen import STORE
from acm_design.studies.montecarlo_evaluate import StudyEvaluator, evaluate_samples

CONNECT_TIMEOUT = "5s"
#: seconds without one finished task after which a study gives up (no worker, workers that
#: cannot run the tasks, all workers lost), plus :data:`TIMEOUT_PER_RUN` for each run of a
#: task: a run takes ~10 ms, a new worker's first task (compiling without the shared
#: cache) well under a minute
NO_PROGRESS_TIMEOUT = 180.0
TIMEOUT_PER_RUN = 0.5


def _dask():
    try:
        from dask import distributed
    except ImportError:
        raise InputError(
            '--engine dask needs Dask: pip install ".[dask]" (dask[distributed]); '
            "or use --engine local"
        ) from None
    return distributed


def prepare_artifacts(ctx, batch: int) -> None:
    """Build or load the one-thread batch artifacts of every method and the sampled check
    (the shared cache), before any worker starts: none compiles them itself."""
    if ctx.toolchain is None:
        return

    ev = StudyEvaluator(ctx, 1, batch)
    for job in ev.jobs():  # the batches, the sampled check, the friction path
        STORE.load(*job, ctx.toolchain)


#: the local clusters of this process by worker count, each ``(Client, LocalCluster)``: started
#: once and reused by every later study (their workers keep the artifacts they loaded); closed
#: when the process exits, or dropped after a study that failed or was interrupted
_LOCAL_CLUSTERS: dict = {}


def local_client(workers: int):
    """The ``(Client, LocalCluster)`` of this process's local cluster of ``workers`` workers.

    Started on first use (:func:`connect`) and reused by later studies while it
    runs; closed at exit (:func:`close_local_clusters`).
    """
    entry = _LOCAL_CLUSTERS.get(workers)
    if entry is not None and entry[0].status == "running":
        return entry
    if entry is not None:
        _close(*_LOCAL_CLUSTERS.pop(workers))
    if not _LOCAL_CLUSTERS:
        atexit.register(close_local_clusters)
    entry = _LOCAL_CLUSTERS[workers] = connect(None, workers)
    return entry


def close_local_clusters() -> None:
    """Close every local cluster :func:`local_client` started (quietly)."""
    quiet_shutdown()
    while _LOCAL_CLUSTERS:
        _close(*_LOCAL_CLUSTERS.popitem()[1])


def _close(client, cluster) -> None:
    try:
        client.close()
        if cluster is not None:
            cluster.close()
    except Exception:  # a cluster already gone: nothing left to close  # noqa: S110
        pass


def connect(scheduler: str | None, workers: int):
    """A ``Client`` of a new local cluster, or of the scheduler at ``scheduler``.

    Returns
    -------
    (Client, LocalCluster or None)

    Raises
    ------
    InputError
        Dask missing, or no scheduler reachable at ``scheduler`` (one line).
    """
    distributed = _dask()
    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler.strip():
            raise InputError(
                f"--dask-scheduler = {scheduler!r}: expected an address (tcp://host:port)"
            )
        try:
            client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT)
        except Exception as exc:  # OSError, TimeoutError, ValueError of a bad address...
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise InputError(
                f"--dask-scheduler = {scheduler!r}: no scheduler reachable ({reason[:160]})"
            ) from None
        return client, None
    try:
        cluster = distributed.LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=40,
        )
        return distributed.Client(cluster), cluster
    except Exception as exc:  # a worker process that cannot start (spawn, memory, ports)
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        import __main__

        hint = (  # the workers re-import a script's main module: a script needs the guard
            '; a script that starts a cluster runs it under `if __name__ == "__main__":`'
            if "Nanny" in reason
            and str(getattr(__main__, "__file__", "acm-design")).endswith(
                (".py", ".ipynb")
            )  # a user's script, not the acm-design command
            and not str(__main__.__file__).endswith("acm_design/__main__.py")
            else ""
        )
        raise InputError(
            f"--engine dask: cannot start a local cluster of {workers} workers "
            f"({reason[:160]}){hint}"
        ) from None


def _result(distributed, future):
    """A finished task's results, or one line saying why a worker could not give them."""
    try:
        return future.result()
    except ImportError as exc:  # the toolkit is missing where the worker runs
        raise InputError(
            f"--engine dask: a worker cannot import the toolkit ({exc}); install acm-design "
            "where the workers run"
        ) from None
    except distributed.KilledWorker as exc:
        raise InputError(
            f"--engine dask: the workers running a task died ({str(exc).splitlines()[0][:160]})"
        ) from None


def run_dask(ctx, tasks, workers: int, batch: int, scheduler: str | None = None):
    """Yield the results of each task (a list of SampleResult) as it finishes (module doc).

    Without ``scheduler`` the process's local cluster of ``workers`` workers
    runs it (:func:`local_client`: started by the first study, reused by the
    next); the study's context is sent to the workers once (``scatter``).
    """
    distributed = _dask()

    client, cluster = connect(scheduler, workers) if scheduler else local_client(workers)
    pending = set()
    try:
        prepare_artifacts(ctx, batch)
        shared = _shared(client, ctx)
        pending = {
            client.submit(evaluate_samples, shared, list(task), 1, batch, pure=False)
            for task in tasks
        }
        timeout = NO_PROGRESS_TIMEOUT + TIMEOUT_PER_RUN * batch * len(ctx.study.methods)
        while pending:
            try:
                done, pending = distributed.wait(
                    pending, timeout=timeout, return_when="FIRST_COMPLETED"
                )
            except (TimeoutError, asyncio.TimeoutError):  # (distinct before Python 3.11)
                connected = len(client.scheduler_info().get("workers", {}))
                raise InputError(
                    f"--engine dask: no task finished in {timeout:g} s "
                    f"({connected} worker{'s' if connected != 1 else ''} connected"
                    + ("" if connected else "; start workers for the scheduler")
                    + ")"
                ) from None
            for future in done:
                yield _result(distributed, future)
    except BaseException:  # an error or Ctrl-C: the cluster goes quietly, its tasks cancelled
        quiet_shutdown()
        if pending:
            client.cancel(list(pending))
        if cluster is not None:  # not reused after a failure
            _LOCAL_CLUSTERS.pop(workers, None)
            _close(client, cluster)
        raise
    finally:
        if scheduler:  # a client of somebody's scheduler is this study's only
            client.close()


def _shared(client, ctx):
    """``ctx`` sent to every worker once (``scatter``): a future the tasks take instead.

    With no worker connected yet (a scheduler whose workers start later) the
    context goes with each task instead.
    """
    if not client.scheduler_info().get("workers"):
        return ctx
    try:
        return client.scatter(ctx, broadcast=True, hash=False)
    except (TimeoutError, asyncio.TimeoutError):  # the workers left meanwhile
        return ctx


def quiet_shutdown() -> None:
    """Silence Dask's and asyncio's loggers for a shutdown the command asked for.

    Closing a cluster while tasks run makes its nannies log errors and asyncio
    report cancelled tasks (tracebacks on stderr); the command's own one line
    (``interrupted``, or the error) is what the user should read.
    """
    for name in ("distributed", "asyncio", "tornado"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)
