"""The benchmark's baseline: the ACM closed loop as a user would write it without the toolkit.

:func:`rtb_closed_loop` is the ACM control law in NumPy over
roboticstoolbox-python's Puma560 (``rne``, ``inertia``) with a hand-written
fixed-step RK4 in a Python loop.  It is slow, so :func:`rtb_baseline` runs
the first ``rtb_steps`` steps only and scales its time per step to the whole
horizon; on those steps its P_e cross-checks the compiled result.
roboticstoolbox-python is an optional dependency: without it this baseline is
reported as skipped (:data:`RTB_MISSING`).
"""

from __future__ import annotations

import numpy as np

from acm_design.simulation.simulate import Simulator
from acm_design.studies.bench_timing import EXPERIMENT, timed

#: steps of the roboticstoolbox loop that are run (0.2 s of the 2 s at h = 0.5 ms)
RTB_STEPS = 400
#: why the roboticstoolbox baseline is skipped when the package is missing
RTB_MISSING = "roboticstoolbox-python is not installed (pip install roboticstoolbox-python)"


def import_rtb():
    """roboticstoolbox-python, or the reason it cannot be used.

    Returns
    -------
    tuple
        ``(module, None)``, or ``(None, reason)`` when it is not installed
        (:data:`RTB_MISSING`) or fails to import.
    """
    try:  # lazy: an optional, heavy dependency (the ``bench`` extra)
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


def rtb_baseline(sim: Simulator, pe_compiled, repeats: int, steps: int, say) -> dict:
    """Time the roboticstoolbox loop on ``steps`` steps and scale; or say why it is skipped.

    Parameters
    ----------
    sim : Simulator
        The benchmark's simulator; its :data:`EXPERIMENT` is the loop modelled.
    pe_compiled : ndarray
        P_e of the compiled run [mm], compared on the steps run.
    repeats : int
        Timed runs (at most 3 are made, within a 20 s budget).
    steps : int
        Steps of the loop to run (clipped to the horizon).
    say : callable
        ``say(message)`` before the timing.

    Returns
    -------
    dict
        ``skipped`` (the reason, or None), ``steps_measured``, ``steps_total``,
        ``measured_s``, ``per_step_s``, ``scaled_s`` (to the whole horizon),
        ``vs_compiled_max_abs_mm`` and the package's ``version``; None where
        not measured.
    """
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
