"""How the benchmark times a call, and where it ran.

:func:`timed`: the median of repeated calls, within a time budget;
:func:`load_average` and :func:`machine`: the machine's load and what it is.
Shared by :mod:`acm_design.studies.bench` and the benchmark's other studies
(:mod:`~acm_design.studies.bench_startup`, :mod:`~acm_design.studies.bench_rtb`,
:mod:`~acm_design.studies.bench_scaling`, :mod:`~acm_design.studies.montecarlo_bench`).
"""

from __future__ import annotations

import os
import platform
import statistics
import time

import casadi as ca
import numpy as np

#: the experiment the benchmark times
EXPERIMENT = "ACM/L"


def timed(fn, repeats: int, budget: float = 60.0):
    """Median wall time of ``repeats`` calls of ``fn`` and its last result.

    Fewer calls are made once ``budget`` seconds are spent.
    """
    times, out = [], None
    for _ in range(max(1, repeats)):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
        if sum(times) > budget:
            break
    return statistics.median(times), out


def load_average() -> float | None:
    """The machine's 1-minute load average (None where the platform has none)."""
    try:
        return round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):
        return None


def machine(toolchain, rtb_version) -> dict:
    """Where the benchmark ran: CPUs, platform, the libraries' versions, the C toolchain.

    Parameters
    ----------
    toolchain : Toolchain or None
        The benchmark's C toolchain (None without a C compiler).
    rtb_version : str or None
        roboticstoolbox-python's version (None when it was not used).

    Returns
    -------
    dict
        The benchmark's ``machine`` section.
    """
    return {
        "cpus": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "casadi": ca.__version__,
        "roboticstoolbox": rtb_version,
        "compiler": None if toolchain is None else toolchain.compiler,
        "cflags": None if toolchain is None else " ".join(toolchain.cflags),
    }
