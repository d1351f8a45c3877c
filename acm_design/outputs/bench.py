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
experiments warm, and the explorer's slider-move latency
(:mod:`acm_design.outputs.bench_explorer`).  Speed is measured here, never asserted in tests.
"""

from __future__ import annotations

import os
import platform
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from acm_design.errors import InputError
from acm_design.outputs.bench_explorer import explorer_latency
from acm_design.outputs.bench_startup import (
    BASELINE_INSTRUCTIONS,
    cold_command_seconds,
    native_build,
    step_instructions,
)
from acm_design.outputs.bench_startup import TARGET_S as STARTUP_TARGET_S
from acm_design.outputs.bench_timing import EXPERIMENT, timed
from acm_design.simulation.closed_loop import chunk_function
from acm_design.simulation.codegen import Toolchain, compiled, generate_c
from acm_design.simulation.runspec import SimSettings
from acm_design.simulation.simulate import Simulator

#: steps of the roboticstoolbox loop that are run (0.2 s of the 2 s at h = 0.5 ms)
RTB_STEPS = 400
#: why the roboticstoolbox baseline is skipped when the package is missing
RTB_MISSING = "roboticstoolbox-python is not installed (pip install roboticstoolbox-python)"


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
        A fresh robot (roboticstoolbox caches dynamics parameters on first use,
        so a modified link needs a new robot).
    """
    links = []
    for i, lk in enumerate(rtb.models.DH.Puma560().links):
        m, r, inertia = float(lk.m), np.array(lk.r, float), np.array(lk.I, float)
        if i == 5 and payload:  # inertia about the frame origin, then about the new COM
            about_origin = inertia + m * (r @ r * np.eye(3) - np.outer(r, r))
            m, r = m + payload, m * r / (m + payload)
            inertia = about_origin - m * (r @ r * np.eye(3) - np.outer(r, r))
        geometry = {"d": lk.d, "a": lk.a, "alpha": lk.alpha, "Jm": lk.Jm, "G": lk.G}
        links.append(rtb.RevoluteDH(**geometry, m=m, r=r, I=inertia, B=0.0, Tc=[0.0, 0.0]))
    return rtb.DHRobot(links, name="puma560-bench")


def rtb_closed_loop(spec, trajectory, payload: float, steps: int, rtb=None) -> np.ndarray:
    """The ACM closed loop as a user would write it: NumPy, roboticstoolbox, RK4 in Python.

    The nominal model (D_o, N_o) is roboticstoolbox-python's Puma560 without
    payload, the true arm the same with ``payload`` lumped at the hand,
    friction removed, joints 4-6 frozen at 0.  Gains and P of (2.5) are the
    numbers of ``spec`` (the toolkit's run spec of the experiment); nothing
    else of the toolkit is used but the reference ``trajectory``.

    Parameters
    ----------
    spec : RunSpec
        The ACM run (``Simulator().spec("ACM/L")``): parameters, initial state, h.
    trajectory : Trajectory
        q_d(t), qdot_d(t), qddot_d(t).
    payload : float
        Payload of the true arm [kg].
    steps : int
        RK4 steps to take.
    rtb : module, optional
        roboticstoolbox (default: imported; ImportError if it is missing).

    Returns
    -------
    ndarray
        P_e = |hand(q_d) - hand(q)| [mm] at t0 + k h, k = 0 .. steps (hand
        position from roboticstoolbox's ``fkine``).
    """
    if rtb is None:
        rtb, why = import_rtb()
        if rtb is None:
            raise ImportError(why)
    nominal, plant = rtb_puma(rtb), rtb_puma(rtb, payload)
    p = spec.parameters
    kp, kv, P, L = (np.asarray(p[k], float) for k in ("kp", "kv", "P", "L"))
    alpha, beta, gamma, eps, lam = (
        float(p[k]) for k in ("filter_pole", "beta", "gamma", "eps", "leakage")
    )
    n, h, t0 = 3, spec.settings.step, spec.t0
    BtP = P[n : 2 * n]  # B^T P with B = [0; I; 0]
    kv_gamma = kv + gamma * np.eye(n)
    frozen, zero6 = np.zeros(3), np.zeros(6)

    def f(t, x):
        q, qd, xf, th = x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :]
        q_d, qd_d, qdd_d = trajectory(t)
        e, ed = q_d - q, qd_d - qd  # (3.10)
        zeta = qdd_d + kv_gamma @ ed + kp @ e + beta * gamma * xf  # (3.20)
        phi = np.array([qd @ qd, np.linalg.norm(zeta), 1.0])  # (3.21)
        rho = th @ phi  # (2.4)
        a_vec = BtP @ np.concatenate((e, ed, xf))  # (2.8)
        eta = rho * a_vec / eps  # (2.9)
        u = -rho * eta / max(1.0, np.linalg.norm(eta))  # (2.6), (2.10)
        v = qdd_d + kv @ ed + kp @ e + gamma * (ed + beta * xf) - u  # (3.9)
        Q, QD = np.concatenate((q, frozen)), np.concatenate((qd, frozen))
        tau = nominal.rne(Q, QD, zero6)[:n] + nominal.inertia(Q)[:n, :n] @ v  # (3.7)
        qdd = np.linalg.solve(plant.inertia(Q)[:n, :n], tau - plant.rne(Q, QD, zero6)[:n])  # (3.1)
        xf_dot = -alpha * xf + kv @ ed + kp @ e  # (3.11)
        th_dot = -lam * th + L @ phi * np.linalg.norm(a_vec)  # (2.7)
        return np.concatenate((qd, qdd, xf_dot, th_dot))

    def hand(q):
        return plant.fkine(np.concatenate((q, frozen))).t

    s = spec.initial_state
    x = np.concatenate([np.asarray(s[k], float) for k in ("q", "qdot", "xf", "theta_hat")])
    pe = np.empty(steps + 1)
    for k in range(steps + 1):
        t = t0 + k * h
        pe[k] = 1000.0 * np.linalg.norm(hand(trajectory(t)[0]) - hand(x[:n]))
        if k == steps:
            break
        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return pe


def _rtb_baseline(sim: Simulator, pe_compiled, repeats: int, steps: int, say) -> dict:
    """Time the roboticstoolbox loop on ``steps`` steps and scale; or say why it is skipped."""
    total = sim.settings.n_steps
    steps = max(1, min(int(steps), total))
    out = {
        "skipped": None,
        "steps_measured": steps,
        "steps_total": total,
        "measured_s": None,
        "per_step_s": None,
        "scaled_s": None,
        "vs_compiled_max_abs_mm": None,
        "version": None,
    }
    rtb, why = import_rtb()
    if rtb is None:
        out["skipped"] = why
        return out
    exp = sim.suite.get(EXPERIMENT)
    spec = sim.spec(exp)
    true, nominal = sim.models(exp)
    if nominal.digits is not None or not (true.armature and nominal.armature):
        raise ValueError(f"the roboticstoolbox loop models {EXPERIMENT} only (exact, armature)")
    payload = true.payload_mass
    say(f"timing the roboticstoolbox loop ({steps} of {total} steps, slow)")
    t, pe = timed(
        lambda: rtb_closed_loop(spec, sim.trajectory, payload, steps, rtb=rtb),
        max(1, min(repeats, 3)),
        budget=20.0,
    )
    out.update(
        measured_s=t,
        per_step_s=t / steps,
        scaled_s=t / steps * total,
        vs_compiled_max_abs_mm=float(np.abs(pe - pe_compiled[: steps + 1]).max()),
        version=getattr(rtb, "__version__", None),
    )
    return out


# ------------------------------------------------------------------ the bench
def _method_costs(sim: Simulator, methods, say) -> list[dict]:
    """Graph, size of the C and compile time of each method's controller, in a fresh cache."""
    rows = []
    key, chunk = sim.trajectory.key(), sim.settings.chunk
    env = sim.suite.get(EXPERIMENT).environment.name
    with tempfile.TemporaryDirectory() as tmp:
        tc = sim.toolchain
        fresh = None if tc is None else Toolchain(tc.compiler, tc.cflags, Path(tmp), tc.cc_setting)
        for method in methods:
            start = time.perf_counter()
            fn = chunk_function.__wrapped__(sim.controller(method), key, chunk)  # not lru-cached
            graph = time.perf_counter() - start
            start = time.perf_counter()
            source = generate_c(fn)
            row = {
                "method": method,
                "experiment": f"{method}/{env}",
                "graph_s": graph,
                "codegen_s": time.perf_counter() - start,
                "c_kB": len(source.encode()) / 1024,
                "compile_s": None,
                "build_s": None,
                "compiled": False,
                "warm_run_s": None,
            }
            if fresh is not None:
                say(f"compiling {method} in a fresh cache ({row['c_kB']:.0f} kB of C)")
                start = time.perf_counter()
                art = compiled(fn, toolchain=fresh)  # generates the C again, then compiles
                if art.compiled:
                    row.update(
                        compile_s=art.compile_seconds,
                        build_s=graph + time.perf_counter() - start,
                        compiled=True,
                    )
            rows.append(row)
    return rows


def run_bench(
    repeats: int = 5,
    progress=None,
    rtb_steps: int = RTB_STEPS,
    methods=None,
    horizon: float | None = None,
    compile: bool = True,
    explorer_moves: int | None = None,
    montecarlo_samples: int = 1000,
) -> dict:
    """All figures of the benchmark (module doc) as a JSON-ready dict.

    Parameters
    ----------
    repeats : int
        Timed runs of the compiled loop (median); the VM, the roboticstoolbox
        loop, the per-method runs and all experiments use at most 3.
    progress : callable, optional
        ``progress(message)`` before each stage.
    rtb_steps : int
        Steps of the roboticstoolbox loop actually run (its time is scaled to
        the horizon; its P_e is compared on these steps).
    methods : sequence of str, optional
        Methods whose compile cost and warm run are reported (default: every
        method of the experiments file).
    horizon : float, optional
        A shorter horizon [s] for a quick check (the figures are for 2 s).
    compile : bool
        False runs everything on CasADi's VM (as without a C compiler).
    explorer_moves : int, optional
        Slider moves timed in the explorer (default: all of
        :data:`~acm_design.outputs.bench_explorer.MOVES`; 0 skips it).
    montecarlo_samples : int
        Samples of the timed ACM Monte Carlo study (local and Dask engines),
        beside one-call batches against sequential runs; 0 skips them.

    Returns
    -------
    dict
        Timings [s], ratios, agreement [mm], per-method costs, machine;
        figures that were not measured are None (never NaN).
    """
    say = progress or (lambda _m: None)
    settings = SimSettings() if horizon is None else SimSettings(horizon=horizon)
    sim = Simulator(settings=settings, compile=compile, progress=say)
    methods = list(sim.suite.methods) if methods is None else sim.suite.check_methods(methods)
    rows = _method_costs(sim, methods, say)
    for m in dict.fromkeys([*methods, *sim.suite.compared, sim.suite.proposed]):
        sim.artifact(m)  # compiled (or loaded from the cache) before any warm timing
    is_compiled = all(sim.artifact(m).compiled for m in [*methods, sim.suite.proposed])
    few = max(1, min(repeats, 3))
    say("timing the compiled closed loop")
    for _ in range(5):  # warm-up: the library's first calls, and the compilers' load gone
        sim.run(EXPERIMENT)
    # many repeats: a run takes milliseconds, and its median is every ratio's denominator
    t_compiled, res = timed(lambda: sim.run(EXPERIMENT), max(3 * repeats, 15))
    native = native_build(sim, settings, res, t_compiled, repeats, say) if is_compiled else None
    say("counting the instructions of one RK4 step")
    instructions = step_instructions(sim)
    say("timing a cold acm-design table")
    startup = cold_command_seconds(few) if horizon is None else None
    say("timing the CasADi VM")
    vm = Simulator(settings=settings, compile=False)
    t_vm, res_vm = timed(lambda: vm.run(EXPERIMENT), few)
    pe = res.signals["hand_error"][0]
    rtb = _rtb_baseline(sim, pe, repeats, rtb_steps, say)
    say("timing one warm run per method")
    for row in rows:
        row["warm_run_s"] = timed(lambda e=row["experiment"]: sim.run(e), few)[0]
    say("timing all the paper's experiments warm")
    t_all, all_runs = timed(sim.run_all, few)
    c_step = _exported_step(sim, say) if is_compiled else {"skipped": "no C compiler"}
    explorer = None if explorer_moves == 0 else explorer_latency(sim, say, explorer_moves)
    montecarlo = (
        None
        if montecarlo_samples == 0 or not is_compiled
        else _montecarlo(sim, montecarlo_samples, t_compiled, say)
    )
    acm = next((row for row in rows if row["method"] == sim.suite.proposed), None)
    vs_vm = t_vm / t_compiled
    vs_rtb = None if rtb["scaled_s"] is None else rtb["scaled_s"] / t_compiled
    tc = sim.toolchain
    return {
        "experiment": EXPERIMENT,
        "compiled": is_compiled,
        "steps": sim.settings.n_steps,
        "step_size": sim.settings.step,
        "repeats": repeats,
        "compiled_s": t_compiled,
        "vm_s": t_vm,
        "rtb": rtb,
        "ratios": {"vm_vs_compiled": vs_vm, "rtb_vs_compiled": vs_rtb},
        "compile_s": None if acm is None else acm["compile_s"],
        "build_total_s": None if acm is None else acm["build_s"],
        "methods": rows,
        "exported_c": c_step,
        "explorer": explorer,
        "montecarlo": montecarlo,
        "native": native,
        "startup": startup,
        "step_instructions": instructions,
        "all_experiments": len(all_runs),
        "all_warm_s": t_all,
        "agreement": {
            "compiled_vs_vm_max_abs_mm": float(np.abs(pe - res_vm.signals["hand_error"][0]).max()),
            "compiled_vs_rtb_max_abs_mm": rtb["vs_compiled_max_abs_mm"],
        },
        "machine": {
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "casadi": ca.__version__,
            "roboticstoolbox": rtb["version"],
            "compiler": None if tc is None else tc.compiler,
            "cflags": None if tc is None else " ".join(tc.cflags),
        },
        "targets": {
            "rtb/compiled>=100": None if vs_rtb is None else vs_rtb >= 100,
            "vm/compiled>=10": vs_vm >= 10,
            "all<1s": t_all < 1.0,
            "explorer update<100ms": None
            if explorer is None
            else explorer["update_median_s"] < 0.1,
            "cold table<1.5s": None
            if not startup or "median_s" not in startup
            else startup["median_s"] < STARTUP_TARGET_S,
            "study per-run<=0.55 single": None
            if montecarlo is None or "interleaved" not in montecarlo
            else montecarlo["interleaved"]["ratio"] <= 0.55,
            "step instructions<=0.7 baseline": instructions["plain"]
            <= 0.7 * BASELINE_INSTRUCTIONS["plain"],
        },
    }


def _montecarlo(sim, samples: int, single_s: float, say) -> dict:
    """Batch vs sequential runs, and a ``samples``-sample ACM study per run (local, Dask)."""

    from acm_design.outputs.montecarlo_bench import (
        batch_throughput,
        interleaved_ratio,
        study_throughput,
    )
    from acm_design.studies.montecarlo import make_context
    from acm_design.studies.montecarlo_study import load_study, study_with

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
    if "seconds_per_run" in out["local"]:
        say("timing studies interleaved with single runs")
        out["interleaved"] = interleaved_ratio(ctx, lambda: sim.run(EXPERIMENT))
    return out


def _exported_step(sim, say, rate_hz: float = 1000.0) -> dict:
    """µs per call of the exported C controller (``example.c``) and the 1 kHz budget left."""
    from acm_design.outputs.export_c import export_c
    from acm_design.outputs.export_c_folder import run_example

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
