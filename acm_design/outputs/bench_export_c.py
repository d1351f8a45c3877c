"""The exported C controller's step time, for ``acm-design bench``.

It times what ``acm-design export-c`` writes (:func:`~acm_design.outputs.export_c.export_c`,
its ``example.c`` run by :func:`~acm_design.outputs.export_c_folder.run_example`),
so it lives beside that writer; the command passes :func:`exported_step` to
:func:`acm_design.studies.bench.run_bench` (a study never imports ``outputs/``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from acm_design.outputs.export_c import export_c
from acm_design.outputs.export_c_folder import run_example


def exported_step(sim, say, rate_hz: float = 1000.0) -> dict:
    """µs per call of the exported C controller (``example.c``) and the 1 kHz budget left.

    Parameters
    ----------
    sim : Simulator
        The benchmark's simulator (compiled); its proposed method is exported.
    say : callable
        ``say(message)`` before the export.
    rate_hz : float
        The controller's sampling rate [Hz].

    Returns
    -------
    dict
        ``method``, ``rate_hz``, ``step_us_mean``, ``step_us_max``,
        ``budget_used`` (of one period) and ``max_pe``; or ``{"skipped": why}``
        when make or the compiler failed.
    """
    say("exporting the controller to C and running example.c")
    with tempfile.TemporaryDirectory() as tmp:
        try:
            export_c(Path(tmp) / "c", method=sim.suite.proposed, rate_hz=rate_hz, simulator=sim)
            line = run_example(Path(tmp) / "c")
        except (OSError, RuntimeError) as exc:  # make or the compiler failed: say so
            return {"skipped": " ".join(str(exc).split())[:200]}
    mean_us = line.get("step_us_mean")
    period_us = 1e6 / rate_hz
    return {
        "method": sim.suite.proposed,
        "rate_hz": rate_hz,
        "step_us_mean": mean_us,
        "step_us_max": line.get("step_us_max"),
        "budget_used": None if mean_us is None else mean_us / period_us,
        "max_pe": line.get("max_pe"),
    }
