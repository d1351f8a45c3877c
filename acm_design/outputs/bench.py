"""``acm-design bench``: how fast the compiled closed loop is.

On the 2 s ACM/L experiment it times (median of several runs):

* the compiled, code-generated integrator (:class:`~acm_design.simulation.simulate.Simulator`);
* the same CasADi graph on CasADi's virtual machine (no code generation);
* a plain NumPy implementation of the same closed loop -- its own recursive
  Newton-Euler in link frames (Corke's formulation), its own ACM and a
  fixed-step RK4 in a Python loop -- which also cross-checks the result;

and reports the ratios, the one-time compile cost (measured in a fresh cache
folder) and the time of all twelve experiments warm.
"""

from __future__ import annotations

import os
import platform
import statistics
import tempfile
import time

import casadi as ca
import numpy as np

from acm_design.simulation.integrate import rk4_step
from acm_design.simulation.simulate import Simulator

EXPERIMENT = "ACM/L"


def _timed(fn, repeats: int, budget: float = 60.0):
    """Median time of ``repeats`` runs (fewer once ``budget`` seconds are spent)."""
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
        if sum(times) > budget:
            break
    return statistics.median(times), out


def _cross(a, b):
    """3-vector cross product (np.cross is slow on tiny arrays)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


class NumpyArm:
    """Plain NumPy dynamics of a standard-DH chain (link-frame RNE, no CasADi).

    Parameters
    ----------
    model : RobotModel
        Supplies the geometry and a variant's link parameters (rounded,
        payload lumped) -- data only, no symbolic code.
    """

    def __init__(self, model):
        arm = model.arm
        self.links = model.links()
        self.active = arm.active
        self.frozen = dict(
            zip([j for j in range(arm.n_links) if j not in arm.active], arm.frozen_rad, strict=True)
        )
        self.g = np.asarray(arm.gravity)
        self.armature = np.array(
            [
                lk.motor_inertia * lk.gear_ratio**2 if model.armature else 0.0
                for lk in (self.links[j] for j in self.active)
            ]
        )

    def _full(self, v, frozen_value):
        out = np.empty(len(self.links))
        for j in range(len(self.links)):
            out[j] = v[self.active.index(j)] if j in self.active else frozen_value(j)
        return out

    def rne(self, q, qd, qdd, gravity=True):
        """Active-joint torques for joint positions/velocities/accelerations."""
        n = len(self.links)
        Q = self._full(q, lambda j: self.frozen[j])
        QD, QDD = self._full(qd, lambda j: 0.0), self._full(qdd, lambda j: 0.0)
        z = np.array([0.0, 0.0, 1.0])
        w, dw = np.zeros(3), np.zeros(3)
        acc = -self.g if gravity else np.zeros(3)
        Rs, ps, Fs, Ns = [], [], [], []
        for i, lk in enumerate(self.links):
            ct, st = np.cos(Q[i]), np.sin(Q[i])
            ca_, sa = np.cos(lk.alpha), np.sin(lk.alpha)
            R = np.array([[ct, -st * ca_, st * sa], [st, ct * ca_, -ct * sa], [0, sa, ca_]])
            p = np.array([lk.a, lk.d * sa, lk.d * ca_])  # frame-i origin in frame i
            Rt = R.T
            dw = Rt @ (dw + z * QDD[i] + _cross(w, z * QD[i]))
            w = Rt @ (w + z * QD[i])
            acc = _cross(dw, p) + _cross(w, _cross(w, p)) + Rt @ acc
            r = np.asarray(lk.com)
            a_c = _cross(dw, r) + _cross(w, _cross(w, r)) + acc
            inertia = np.asarray(lk.inertia)
            Fs.append(lk.mass * a_c)
            Ns.append(inertia @ dw + _cross(w, inertia @ w))
            Rs.append(R)
            ps.append(p)
        f, nn = np.zeros(3), np.zeros(3)
        tau = np.zeros(n)
        for i in reversed(range(n)):
            R_next = Rs[i + 1] if i + 1 < n else np.eye(3)
            p, r = ps[i], np.asarray(self.links[i].com)
            nn = R_next @ (nn + _cross(R_next.T @ p, f)) + _cross(p + r, Fs[i]) + Ns[i]
            f = R_next @ f + Fs[i]
            tau[i] = nn @ (Rs[i].T @ z)
        return tau[list(self.active)] + self.armature * qdd

    def inertia(self, q):
        """D(q) column by column from the RNE."""
        n = len(self.active)
        return np.column_stack([self.rne(q, np.zeros(n), e, gravity=False) for e in np.eye(n)])

    def bias(self, q, qd):
        """N(q, qd)."""
        return self.rne(q, qd, np.zeros(len(self.active)))


def numpy_closed_loop(sim: Simulator, experiment=EXPERIMENT) -> np.ndarray:
    """The ACM closed loop in NumPy with RK4 in a Python loop; returns P_e(t) [mm].

    The control law is (3.7), (3.9)-(3.11) with u of (2.6), (2.8)-(2.10) and
    the adaptive law (2.7), phi and zeta of (3.20)-(3.21); the plant is (3.1).
    """
    exp = sim.suite.get(experiment)
    true_model, nominal_model = sim.models(exp)
    plant, nominal = NumpyArm(true_model), NumpyArm(nominal_model)
    g, a, P = sim.design.gains, sim.design.adaptive, sim.P
    n = g.n
    traj = sim.trajectory
    hand = sim.model.functions["hand_position"]
    h, steps = sim.settings.step, sim.settings.n_steps

    def rhs(_c, t, x):
        q, qd, xf, th = x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :]
        q_d, qd_d, qdd_d = traj(t)
        e, ed = q_d - q, qd_d - qd
        xs = np.r_[e, ed, xf]
        av = P[n : 2 * n] @ xs  # (2.8)
        zeta = qdd_d + (g.kv + g.gamma * np.eye(n)) @ ed + g.kp @ e + g.beta * g.gamma * xf
        phi = np.array([qd @ qd, np.linalg.norm(zeta), 1.0])  # (3.21)
        rho = th @ phi
        eta = rho * av / a.eps  # (2.9)
        u = -rho * eta / max(1.0, np.linalg.norm(eta))  # (2.6), (2.10)
        v = qdd_d + g.kv @ ed + g.kp @ e + g.gamma * (ed + g.beta * xf) - u  # (3.9)
        tau = nominal.bias(q, qd) + nominal.inertia(q) @ v  # (3.7)
        qdd = np.linalg.solve(plant.inertia(q), tau - plant.bias(q, qd))  # (3.1)
        return np.r_[
            qd,
            qdd,
            -g.filter_pole * xf + g.kv @ ed + g.kp @ e,  # (3.11)
            -a.leakage * th + a.L @ phi * np.linalg.norm(av),  # (2.7)
        ]

    x = np.r_[traj(0.0)[0], np.zeros(2 * n), a.theta0]
    pe = np.zeros(steps + 1)
    for k in range(steps + 1):
        t = k * h
        pe[k] = 1000 * np.linalg.norm(
            np.asarray(hand(traj(t)[0])).ravel() - np.asarray(hand(x[:n])).ravel()
        )
        x = rk4_step(rhs, t, x, h)
    return pe


def run_bench(repeats: int = 5, progress=None) -> dict:
    """All timings of the benchmark (see module doc) as a dict."""
    say = progress or (lambda _m: None)
    with tempfile.TemporaryDirectory() as tmp:
        old = os.environ.get("ACM_DESIGN_CACHE")
        os.environ["ACM_DESIGN_CACHE"] = tmp
        try:
            say("compiling in a fresh cache (one-time cost)")
            start = time.perf_counter()
            cold = Simulator()
            art = cold.artifact()
            compile_total = time.perf_counter() - start
        finally:
            if old is None:
                del os.environ["ACM_DESIGN_CACHE"]
            else:
                os.environ["ACM_DESIGN_CACHE"] = old
        sim = Simulator(progress=say)
        compiled = sim.artifact().compiled
        say("timing the compiled integrator")
        t_compiled, res = _timed(lambda: sim.run(EXPERIMENT), repeats)
        say("timing the CasADi VM")
        vm = Simulator(compile=False)
        t_vm, res_vm = _timed(lambda: vm.run(EXPERIMENT), max(1, min(repeats, 3)))
        say("timing the NumPy loop (slow)")
        t_np, pe_np = _timed(lambda: numpy_closed_loop(sim), repeats, budget=30.0)
        say("timing all 12 experiments warm")
        t_all, _ = _timed(sim.run_all, max(1, min(repeats, 3)))
    pe = res.signals["hand_error"][0]
    return {
        "experiment": EXPERIMENT,
        "compiled": compiled,
        "steps": sim.settings.n_steps,
        "step_size": sim.settings.step,
        "compiled_s": t_compiled,
        "vm_s": t_vm,
        "numpy_s": t_np,
        "speedup_vs_vm": t_vm / t_compiled,
        "speedup_vs_numpy": t_np / t_compiled,
        "compile_s": art.compile_seconds,
        "build_total_s": compile_total,
        "all12_warm_s": t_all,
        "agreement": {
            "compiled_vs_vm_max_abs_mm": float(np.abs(pe - res_vm.signals["hand_error"][0]).max()),
            "compiled_vs_numpy_max_abs_mm": float(np.abs(pe - pe_np).max()),
        },
        "machine": {
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "casadi": ca.__version__,
        },
        "targets": {
            "vs_numpy>=100": t_np / t_compiled >= 100,
            "vs_vm>=10": t_vm / t_compiled >= 10,
            "all12<1s": t_all < 1.0,
        },
    }


def format_bench(r: dict) -> str:
    """The benchmark as text."""
    agree = r["agreement"]
    lines = [
        f"acm-design bench: {r['experiment']}, {r['steps']} RK4 steps of h = {r['step_size']} s",
        f"  compiled (generated C)   {r['compiled_s'] * 1e3:10.1f} ms"
        + ("" if r["compiled"] else "   (NOT compiled: no usable C compiler, this is the VM)"),
        f"  CasADi VM (same graph)   {r['vm_s'] * 1e3:10.1f} ms   "
        f"({r['speedup_vs_vm']:.1f}x slower)",
        f"  NumPy loop (Python RK4)  {r['numpy_s'] * 1e3:10.1f} ms   "
        f"({r['speedup_vs_numpy']:.0f}x slower)",
        f"  one-time compile         {r['compile_s']:10.2f} s    "
        f"(with code generation {r['build_total_s']:.2f} s)",
        f"  all 12 experiments warm  {r['all12_warm_s'] * 1e3:10.1f} ms",
        f"  agreement: compiled vs VM {agree['compiled_vs_vm_max_abs_mm']:.2e} mm, "
        f"vs NumPy {agree['compiled_vs_numpy_max_abs_mm']:.2e} mm",
        "  targets: "
        + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in r["targets"].items()),
    ]
    return "\n".join(lines)
