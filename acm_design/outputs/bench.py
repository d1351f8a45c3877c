"""``acm-design bench``: how fast the compiled closed loop is, and against what.

On the 2 s ACM/L experiment it times (median of several runs):

* the compiled, code-generated closed loop
  (:class:`~acm_design.simulation.simulate.Simulator`);
* the same CasADi graph on CasADi's virtual machine (no code generation);
* what a user would write instead: the ACM control law in NumPy over
  roboticstoolbox-python's Puma560 (``rne``, ``inertia``) with a hand-written
  fixed-step RK4 in a Python loop (:func:`rtb_closed_loop`).  It is slow, so
  it runs the first ``rtb_steps`` steps only and its time per step is scaled
  to the whole horizon; on those steps its P_e cross-checks the compiled
  result.  roboticstoolbox-python is an optional dependency: without it this
  baseline is reported as skipped (:data:`RTB_MISSING`).

It also reports the ratios of one run, the one-time compile cost of every
method of the experiments file (in a fresh cache folder: graph, size of the
generated C, compile time), one warm run per method and all the paper's
experiments warm.  Speed is measured here, never asserted in tests.
"""

from __future__ import annotations

import os
import platform
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np

from acm_design.simulation.closed_loop import chunk_function
from acm_design.simulation.codegen import Toolchain, compiled, generate_c
from acm_design.simulation.runspec import SimSettings
from acm_design.simulation.simulate import Simulator

EXPERIMENT = "ACM/L"
#: steps of the roboticstoolbox loop that are run (0.2 s of the 2 s at h = 0.5 ms)
RTB_STEPS = 400
#: why the roboticstoolbox baseline is skipped when the package is missing
RTB_MISSING = "roboticstoolbox-python is not installed (pip install roboticstoolbox-python)"


def _timed(fn, repeats: int, budget: float = 60.0):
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


# ------------------------------------------------------------ the rtb baseline
def import_rtb():
    """roboticstoolbox-python, or the reason it cannot be used.

    Returns
    -------
    tuple
        ``(module, None)``, or ``(None, reason)`` when it is not installed
        (:data:`RTB_MISSING`) or fails to import.
    """
    try:
        import roboticstoolbox
    except ImportError:
        return None, RTB_MISSING
    except Exception as exc:  # a broken installation: skip, never a traceback
        return None, f"roboticstoolbox-python does not import ({type(exc).__name__}: {exc})"
    return roboticstoolbox, None


def rtb_puma(rtb, payload: float = 0.0):
    """roboticstoolbox-python's Puma560 without friction, a point payload lumped into link 6.

    Parameters
    ----------
    rtb : module
        roboticstoolbox.
    payload : float
        Point mass at the origin of frame 6 (the hand point) [kg].

    Returns
    -------
    roboticstoolbox.DHRobot
        A fresh robot (roboticstoolbox caches dynamics parameters on first use).
    """
    links = []
    for i, lk in enumerate(rtb.models.DH.Puma560().links):
        m, r, inertia = float(lk.m), np.array(lk.r, float), np.array(lk.I, float)
        if i == 5 and payload:  # parallel-axis theorem: about the origin, then the new COM
            pass
        links.append(
            rtb.RevoluteDH(
                d=lk.d,
                a=lk.a,
                alpha=lk.alpha,
                m=m,
                r=r,
                I=inertia,
                Jm=lk.Jm,
                G=lk.G,
                B=0.0,
                Tc=[0.0, 0.0],
            )
        )
    return rtb.DHRobot(links, name="puma560-bench")
