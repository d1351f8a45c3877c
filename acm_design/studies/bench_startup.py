"""Start-up, the report's time and build options, for ``acm-design bench``.

:func:`cold_command_seconds`: a cold ``acm-design table`` (or ``--help``) with a
warm cache -- each run a new Python process (imports included) whose compiled
artifacts are already in the cache, what a user waits for when typing the
command.  :func:`report_seconds`: ``acm-design report`` in a new process with an
empty compile cache (cold), then again with that cache (warm).
:func:`step_instructions`: the instructions of one RK4 step, against the
textbook step built in the same run (:mod:`acm_design.studies.bench_textbook`).
:func:`native_build`: the closed loop built with ``-march=native``
(``ACM_DESIGN_MARCH``) against the default build.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from acm_design.simulation.closed_loop import STEP_VARIANTS, step_function
from acm_design.simulation.simulate import Simulator
from acm_design.studies.bench_textbook import state_update_instructions
from acm_design.studies.bench_timing import EXPERIMENT, timed

#: the commands whose cold start is timed, and their targets [s]
COMMANDS = {"table": ("table",), "help": ("--help",)}
TARGETS_S = {"table": 1.0, "help": 0.15}
#: the report's targets [s]: with an empty compile cache, and with that cache filled
REPORT_TARGETS_S = {"cold": 30.0, "warm": 15.0}
_MAIN = "import sys; from acm_design.cli import main; sys.exit(main())"


def step_instructions(sim, method: str | None = None) -> dict:
    """SX instructions of one RK4 step of the closed loop (the MX step expanded).

    Returns
    -------
    dict
        ``{variant: count}`` for
        :data:`~acm_design.simulation.closed_loop.STEP_VARIANTS`, and
        ``state_update``: the plain step's state update against the textbook
        step's, built now
        (:func:`~acm_design.studies.bench_textbook.state_update_instructions`).
    """
    ctrl = sim.controller(method or sim.suite.proposed)
    traj = sim.trajectory.function()
    counts = {v: int(step_function(ctrl, traj, v).expand().n_instructions()) for v in STEP_VARIANTS}
    return {**counts, "state_update": state_update_instructions(ctrl, traj)}


def cold_command_seconds(repeats: int = 3, command=COMMANDS["table"]) -> dict:
    """Median wall time [s] of ``acm-design COMMAND`` in a fresh process (the cache warm)."""
    argv = [sys.executable, "-c", _MAIN, *command]
    subprocess.run(argv, capture_output=True, check=False)  # fills the cache if it is cold
    times = []
    for _ in range(max(1, repeats)):
        start = time.perf_counter()
        done = subprocess.run(argv, capture_output=True, check=False)
        times.append(time.perf_counter() - start)
        if done.returncode != 0:
            return {"command": " ".join(command), "skipped": done.stderr.decode()[-200:].strip()}
    return {"command": " ".join(command), "median_s": statistics.median(times), "runs": len(times)}


def startup_seconds(repeats: int = 3) -> dict:
    """:func:`cold_command_seconds` of each of :data:`COMMANDS`, by name."""
    return {name: cold_command_seconds(repeats, argv) for name, argv in COMMANDS.items()}


def report_seconds(say=None) -> dict:
    """``acm-design report`` in a new process: an empty compile cache (cold), then warm.

    Both write into a temporary folder, with a temporary cache folder
    (``ACM_DESIGN_CACHE``): the user's cache is neither used nor filled.

    Returns
    -------
    dict
        Per run (``cold``, ``warm``): ``wall_s`` (the process, imports
        included), ``compute_s`` and ``figures_s`` (its ``run.json``) and the
        libraries it compiled ahead; or ``{"skipped": why}`` for a run that failed.
    """
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "ACM_DESIGN_CACHE": str(Path(tmp) / "cache"), "MPLBACKEND": "Agg"}
        for run in ("cold", "warm"):
            if say:
                say(f"timing the report, {run} compile cache")
            folder = Path(tmp) / f"report-{run}"
            argv = [sys.executable, "-c", _MAIN, "report", "--out", str(folder)]
            start = time.perf_counter()
            done = subprocess.run(argv, capture_output=True, check=False, env=env)
            wall = time.perf_counter() - start
            if done.returncode != 0:
                out[run] = {"skipped": done.stderr.decode()[-200:].strip()}
                continue
            facts = json.loads((folder / "run.json").read_text())
            out[run] = {
                "wall_s": wall,
                "compute_s": facts["timings"]["total_s"],
                "figures_s": facts["timings"]["figures_s"],
                "compiled_ahead": facts["cache"].get("compiled_ahead"),
            }
    return out


def native_build(sim, settings, ref, t_ref: float, repeats: int, say) -> dict:
    """The same run built with ``-march=native`` added to the flags: time ratio, agreement.

    What ``ACM_DESIGN_MARCH=native`` builds; skipped when the default build
    already has a ``-march`` (the comparison would be of a build with itself).
    """
    own = [f for f in sim.toolchain.cflags if f.startswith("-march")]
    if own:
        return {"skipped": f"the default build already has {own[0]} (ACM_DESIGN_MARCH)"}
    say("timing a -march=native build")
    tc = replace(sim.toolchain, cflags=(*sim.toolchain.cflags, "-march=native"))
    nat = Simulator(settings=settings, toolchain=tc)
    if not nat.artifact().compiled:
        return {"skipped": "the compiler refused -march=native"}
    nat.run(EXPERIMENT)
    t, res = timed(lambda: nat.run(EXPERIMENT), repeats)
    a, b = ref.signals["hand_error"][0], res.signals["hand_error"][0]
    return {
        "cflags": " ".join(tc.cflags),
        "run_s": t,
        "relative": t / t_ref,
        "max_abs_dpe_mm": float(np.abs(a - b).max()),
        "max_rel_dpe": float(np.abs(a - b).max() / np.abs(a).max()),
    }
