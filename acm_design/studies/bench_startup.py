"""Start-up and build options, for ``acm-design bench``.

:func:`cold_command_seconds`: a cold ``acm-design table`` with a warm cache --
each run a new Python process (imports included) whose compiled artifacts are
already in the cache, what a user waits for when typing the command.
:func:`native_build`: the closed loop built with ``-march=native``
(``ACM_DESIGN_MARCH``) against the default build.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np

from acm_design.simulation.closed_loop import STEP_VARIANTS, step_function
from acm_design.simulation.simulate import Simulator
from acm_design.studies.bench_timing import EXPERIMENT, timed

COMMAND = ("table",)
TARGET_S = 1.5


#: SX instructions of one RK4 step of the ACM's closed loop before the recursion in
#: link coordinates, the lumped parameters computed once per chunk and one reference
#: per distinct stage time (commit f30e76f, CasADi 3.8.2).  The issue quoted ~9,100
#: for an earlier step (no friction input).  Counts are deterministic: a recorded
#: baseline is as good as one rebuilt in the same run.
BASELINE_INSTRUCTIONS = {"plain": 11_319, "loop": 12_970}
ISSUE_BASELINE = 9_100


def step_instructions(sim, method: str | None = None) -> dict:
    """SX instructions of one RK4 step of the closed loop (the MX step expanded), per variant.

    Returns ``{variant: count}`` for :data:`~acm_design.simulation.closed_loop.STEP_VARIANTS`.
    """
    ctrl = sim.controller(method or sim.suite.proposed)
    traj = sim.trajectory.function()
    return {v: int(step_function(ctrl, traj, v).expand().n_instructions()) for v in STEP_VARIANTS}


def cold_command_seconds(repeats: int = 3, command=COMMAND) -> dict:
    """Median wall time [s] of ``acm-design COMMAND`` in a fresh process (the cache warm)."""
    argv = [sys.executable, "-c", "import sys; from acm_design.cli import main; sys.exit(main())"]
    argv += list(command)
    subprocess.run(argv, capture_output=True, check=False)  # fills the cache if it is cold
    times = []
    for _ in range(max(1, repeats)):
        start = time.perf_counter()
        done = subprocess.run(argv, capture_output=True, check=False)
        times.append(time.perf_counter() - start)
        if done.returncode != 0:
            return {"command": " ".join(command), "skipped": done.stderr.decode()[-200:].strip()}
    return {"command": " ".join(command), "median_s": statistics.median(times), "runs": len(times)}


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
