"""The analysis' stages and their wall times (``analyze`` prints them; the report's ``run.json``).

A :class:`Stage` is one step of :func:`acm_design.analysis.checks.analyze` --
the error system, the Lyapunov equation, the uncertainty constants' global
sampling and their IPOPT refinement, Theorem 2.1's bounds, ... -- with its
wall time and what it did (sample counts, what was refined).  Times change
from run to run: they are never part of the analysis' document
(:class:`~acm_design.analysis.checks.AnalysisDocument`, the report's
``results.json``), only of ``analyze``'s text and its ``--json`` key
``stages``, and of the report's ``run.json`` (``analysis_stages``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass


@dataclass(frozen=True)
class Stage:
    """One timed stage of the analysis.

    Attributes
    ----------
    key : str
        A stable name (``uncertainty_sampling``; ``refine_b3`` for a worst case).
    label : str
        What it computes, for a person.
    seconds : float
        Its wall time [s].
    detail : str
        What it did: sample counts, the joints searched, what was refined.
    depth : int
        0 for a stage, 1 for a part of the stage before it (a refinement's worst case).
    """

    key: str
    label: str
    seconds: float
    detail: str = ""
    depth: int = 0

    def to_json(self) -> dict:
        """Plain-dict form (``analyze --json``'s ``stages``)."""
        return {
            "key": self.key,
            "label": self.label,
            "seconds": self.seconds,
            "detail": self.detail,
            "depth": self.depth,
        }


def run_stage(stages: list, key: str, label: str, fn, *args, detail=""):
    """``fn(*args)``, its wall time appended to ``stages`` as a :class:`Stage`.

    Parameters
    ----------
    stages : list
        Where the stage goes.
    key, label : str
        :attr:`Stage.key` and :attr:`Stage.label`.
    fn : callable
        The stage's computation.
    *args
        Its arguments.
    detail : str or callable
        :attr:`Stage.detail`, or ``detail(result)`` computed from ``fn``'s result.

    Returns
    -------
    object
        ``fn(*args)``.
    """
    start = time.perf_counter()
    out = fn(*args)
    seconds = time.perf_counter() - start
    stages.append(Stage(key, label, seconds, detail(out) if callable(detail) else detail))
    return out
