"""How the benchmark times a call: the median of repeated calls, within a time budget.

Shared by :mod:`acm_design.studies.bench` and the benchmark's other studies
(:mod:`~acm_design.studies.bench_startup`, :mod:`~acm_design.studies.bench_rtb`,
:mod:`~acm_design.studies.montecarlo_bench`).
"""

from __future__ import annotations

import statistics
import time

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
