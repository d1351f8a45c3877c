"""Closed-loop simulation of the experiments of Section 4 and their metrics.

:class:`Simulator` compiles the closed-loop chunk Function of
:mod:`acm_design.closed_loop` once (cached on disk by :mod:`acm_design.codegen`)
and runs any experiment with it: the environment's true arm, the designer's
nominal model, the gains and the design parameters are runtime inputs.  The
ACM uses P of the Lyapunov equation (2.5) from :mod:`acm_design.error_system`;
the CTM is the same compiled code with gamma = 0, L = 0 and theta_hat(t0) = 0
(then u = 0).

A diverging run (NaN/inf, |qdot| > 100 rad/s or |e| > pi) is reported as
``unstable at t = ...``; its metrics are None, never NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acm_design.closed_loop import DELAY_MODES, SIGNALS, LoopLayout, chunk_function
from acm_design.codegen import Artifact, cache_dir, compiled, compiler_flags, find_compiler
from acm_design.design import Design, load_design
from acm_design.error_system import LyapunovSolution, error_system_matrices, solve_lyapunov
from acm_design.errors import InputError
from acm_design.experiments import Experiment, ExperimentSuite, load_experiments
from acm_design.limits import check_memory, check_number
from acm_design.robot import RobotModel, load_model
from acm_design.trajectory import Trajectory, load_trajectory

MAX_JOINT_SPEED = 100.0  # rad/s: beyond this a run is declared unstable
MAX_ERROR = math.pi  # rad
# memory of one run per sample, float64: the signals and the [x; f] history (2 nx rows,
# fewer than the signal rows), so twice the signal rows bounds both
BYTES_PER_STEP = 8 * 2 * sum(size for _, size in SIGNALS)
PAPER_TIMES = {"pe_1": 1.0, "pe_2": 2.0}  # Table 2's P_e(1), P_e(2)

_ARTIFACTS: dict[tuple, Artifact] = {}  # loaded closed-loop Functions of this process


@dataclass(frozen=True)
class SimSettings:
    """Integration settings (defaults: Section 4's horizon, a 0.5 ms step).

    Attributes
    ----------
    step : float
        RK4 step h [s].
    horizon : float
        Final time [s] (the trajectory is held after its last point).
    delay_mode : str
        ``none``, ``model``, ``loop`` or ``sampled`` (used in the delay environments).
    chunk : int
        Steps per call of the compiled Function.
    """

    step: float = 0.0005
    horizon: float = 2.0
    delay_mode: str = "model"
    chunk: int = 50

    def __post_init__(self):
        object.__setattr__(self, "step", check_number(self.step, "step", "step h"))
        object.__setattr__(self, "horizon", check_number(self.horizon, "horizon"))
        if self.delay_mode not in DELAY_MODES:
            raise InputError(
                f"delay mode {self.delay_mode!r} unknown (known: {', '.join(DELAY_MODES)})"
            )
        if abs(self.horizon / self.step - round(self.horizon / self.step)) > 1e-9:
            raise InputError(
                f"horizon = {self.horizon} s is not a multiple of the step h = {self.step} s"
            )

        check_memory(
            self.n_steps + 1,
            BYTES_PER_STEP,
            f"horizon = {self.horizon:g} s at step h = {self.step:g} s "
            f"({self.n_steps + 1} samples of every signal)",
        )

    @property
    def n_steps(self) -> int:
        """Steps to the horizon."""
        return int(round(self.horizon / self.step))

    def delay_steps(self, delay: float) -> int:
        """M = T / h, checked to be a whole number >= 2."""
        delay = check_number(delay, "delay", "delay T")
        m = delay / self.step
        if abs(m - round(m)) > 1e-9:
            raise InputError(
                f"delay T = {delay} s is not a multiple of the step h = {self.step} s "
                "(the delay is simulated exactly on the integration grid)"
            )
        if round(m) < 2:
            raise InputError(f"delay T = {delay} s: must be at least 2 steps of h = {self.step} s")
        return int(round(m))


@dataclass
class SimResult:
    """One simulated experiment.

    Attributes
    ----------
    name : str
        Experiment name (``ACM/L``).
    signals : dict of str to ndarray
        Per-step rows: t, q, qdot, e, edot, xf, theta_hat, tau, u, rho,
        hand_error (mm); arrays of shape (size, steps + 1) -- for a diverged
        run only the samples before ``unstable_at`` (all finite).
    unstable_at : float or None
        Time the run diverged, or None.
    metrics : dict or None
        See :func:`metrics`; None when unstable.
    delay_mode : str
        Delay mode used ("none" without delay).
    """

    name: str
    signals: dict
    unstable_at: float | None
    metrics: dict | None
    delay_mode: str

    @property
    def status(self) -> str:
        """``stable`` or ``unstable at t = ... s``."""
        return "stable" if self.unstable_at is None else f"unstable at t = {self.unstable_at:.4f} s"


def _value_at(t: np.ndarray, values: np.ndarray, when: float) -> float | None:
    """``values`` at time ``when`` (linear between grid points), or None past the run's end."""
    if when > t[-1] + 1e-9 * max(1.0, abs(when)):
        return None
    return float(np.interp(when, t, values))


def metrics(signals: dict) -> dict:
    """Table 2 figures and torque statistics of a stable run.

    Returns
    -------
    dict
        ``max_pe``, ``pe_1``, ``pe_2`` [mm] (P_e = |hand(q_d) - hand(q)|;
        ``pe_1``/``pe_2`` are None when the run ends before t = 1 s / 2 s);
        ``horizon`` [s] (``max_pe`` is the maximum over [0, horizon]);
        ``tau_max``, ``tau_rms`` per joint [N m]; ``theta_hat_final``;
        ``notes``: why a figure is missing.
    """
    t, pe, tau = signals["t"][0], signals["hand_error"][0], signals["tau"]
    out = {"max_pe": float(pe.max())}
    notes = []
    for key, when in PAPER_TIMES.items():
        out[key] = _value_at(t, pe, when)
        if out[key] is None:
            notes.append(f"P_e({when:g}) not reached: the run ends at t = {t[-1]:g} s")
    out.update(
        {
            "horizon": float(t[-1]),
            "tau_max": np.abs(tau).max(axis=1).tolist(),
            "tau_rms": np.sqrt((tau**2).mean(axis=1)).tolist(),
            "theta_hat_final": signals["theta_hat"][:, -1].tolist(),
            "notes": notes,
        }
    )
    return out


def find_divergence(signals: dict) -> int | None:
    """Index of the first diverged sample, or None."""
    bad = np.zeros(signals["t"].shape[1], dtype=bool)
    for rows in signals.values():
        bad |= ~np.all(np.isfinite(rows), axis=0)
    bad |= np.abs(signals["qdot"]).max(axis=0) > MAX_JOINT_SPEED
    bad |= np.abs(signals["e"]).max(axis=0) > MAX_ERROR
    hits = np.flatnonzero(bad)
    return int(hits[0]) if hits.size else None


def _split_signals(rows: np.ndarray) -> dict:
    out, i = {}, 0
    for name, size in SIGNALS:
        out[name] = rows[i : i + size]
        i += size
    return out


class _Caller:
    """Calls the chunk Function through CasADi's zero-copy buffer interface.

    Inputs and outputs are numpy arrays bound once (column-major, as CasADi
    stores matrices); each call only copies the accumulator and the delayed
    states in.  Falls back to an ordinary call where ``Function.buffer`` is
    missing (CasADi < 3.6).
    """

    def __init__(self, fn, fixed, layout: LoopLayout, chunk: int):
        self.fn = fn
        self.fixed = fixed
        self.acc = np.zeros(layout.n_accum)
        self.delayed = np.zeros((chunk, layout.n_delayed))  # C-order (K, r) = column-major (r, K)
        self.out_acc = np.zeros(layout.n_accum)
        self.out_sig = np.zeros((chunk, layout.n_signals))
        self.out_his = np.zeros((chunk, 2 * layout.nx))
        self.buffer = None
        if hasattr(fn, "buffer"):
            self._keep = [
                np.ascontiguousarray(np.atleast_1d(np.asarray(v, dtype=float))) for v in fixed
            ]
            self.buffer, self.trigger = fn.buffer()
            self.buffer.set_arg(0, memoryview(self.acc))
            self.buffer.set_arg(1, memoryview(self.delayed))
            for i, arr in enumerate(self._keep):
                self.buffer.set_arg(2 + i, memoryview(arr))
            self.buffer.set_res(0, memoryview(self.out_acc))
            self.buffer.set_res(1, memoryview(self.out_sig))
            self.buffer.set_res(2, memoryview(self.out_his))

    def __call__(self, acc, delayed):
        if self.buffer is None:
            a, s, h = self.fn(acc, delayed, *self.fixed)
            return np.asarray(a).ravel(), np.asarray(s), np.asarray(h)
        self.acc[:] = acc
        self.delayed[:] = delayed.T
        self.trigger()
        return self.out_acc.copy(), self.out_sig.T, self.out_his.T


class Simulator:
    """Runs experiments with one compiled closed-loop artifact.

    Parameters
    ----------
    design : Design, optional
        Gains and adaptive parameters (default: the paper's, design set "*").
    suite : ExperimentSuite, optional
        Environments and delay (default: ``models/paper_experiments.toml``).
    settings : SimSettings, optional
        Step, horizon, delay mode.
    compile : bool
        Generate C and compile (default); False runs CasADi's VM.
    progress : callable, optional
        ``progress(message)`` before long steps.
    model : RobotModel, optional
        The true arm without payload (default: the design's model file); e.g.
        ``load_model().with_armature(False)`` for a what-if study.
    lyapunov : LyapunovSolution, optional
        P of (2.5) already solved by the analysis for the design's Q (else solved here).
    """

    def __init__(
        self,
        design: Design | None = None,
        suite: ExperimentSuite | None = None,
        settings: SimSettings | None = None,
        compile: bool = True,
        progress=None,
        model: RobotModel | None = None,
        lyapunov: LyapunovSolution | None = None,
    ):
        self.design = design or load_design()
        self.suite = suite or load_experiments(self.design.source)
        self.settings = settings or SimSettings()
        self.model: RobotModel = model or load_model(self.design.model)
        self.trajectory: Trajectory = load_trajectory(self.design.trajectory)
        self.layout = LoopLayout(self.model.n, self.model.arm.n_params, self.settings.chunk)
        self._progress = progress
        self._compile = compile
        self._lyapunov: dict[bytes, LyapunovSolution] = {}
        if lyapunov is not None:
            self._lyapunov[np.asarray(self.design.adaptive.Q).tobytes()] = lyapunov
        self.lyapunov = self.lyapunov_for(self.design.adaptive.Q)

    @property
    def P(self) -> np.ndarray:
        """P of (2.5) for the design's Q (what the ACM of every run uses)."""
        return self.lyapunov.P

    def lyapunov_for(self, Q: np.ndarray) -> LyapunovSolution:
        """The Lyapunov solution (2.5) for ``Q``, solved once per Q (the analysis' code path)."""
        key = np.asarray(Q, dtype=float).tobytes()
        if key not in self._lyapunov:
            A, _ = error_system_matrices(self.design.gains)
            self._lyapunov[key] = solve_lyapunov(A, Q)
        return self._lyapunov[key]

    # ---------------------------------------------------------------- artifacts
    def artifact(self, chunk: int | None = None) -> Artifact:
        """The compiled chunk Function, loaded once per process and chunk length.

        Simulators of the same geometry and trajectory share it (the report
        creates several); the memo key includes the compiler, its flags and the
        cache folder, so changing any of them loads or builds anew.
        """
        chunk = chunk or self.settings.chunk
        tr = self.trajectory
        traj_key = (tr.times, tuple(map(tuple, tr.positions.tolist())), tr.hold_until)
        geometry = (self.model.arm.geometry_key(), self.model.arm.n_params)
        setup = (find_compiler(), compiler_flags(), str(cache_dir())) if self._compile else "vm"
        key = (geometry, traj_key, chunk, setup)
        if key not in _ARTIFACTS:
            fn = chunk_function(*geometry, traj_key, chunk)
            if self._compile:
                _ARTIFACTS[key] = compiled(fn, progress=self._progress)
            else:
                _ARTIFACTS[key] = Artifact(fn, compiled=False, built=False, library=None, key="vm")
        return _ARTIFACTS[key]

    # ------------------------------------------------------------------ models
    def models(self, experiment: Experiment) -> tuple[RobotModel, RobotModel]:
        """True arm of the environment and the designer's nominal model."""
        s, env = self.design.settings, experiment.environment
        true = self.model.with_payload(s.payload) if env.payload else self.model
        nominal = self.model.rounded(s.digits) if env.rounded and s.digits else self.model
        return true, nominal

    def inputs(self, experiment: Experiment, adaptive=None) -> dict:
        """Runtime inputs of the compiled Function for an experiment."""
        g = self.design.gains
        a = adaptive or self.design.adaptive
        acm = experiment.method == "ACM"
        gamma = g.gamma if acm else 0.0  # CTM: (3.9) with gamma = 0 ...
        L = a.L if acm else np.zeros_like(a.L)  # ... and u = 0 (theta_hat stays 0)
        true, nominal = self.models(experiment)
        gains = np.r_[g.kp.ravel(order="F"), g.kv.ravel(order="F"), g.filter_pole, g.beta, gamma]
        P = self.lyapunov_for(a.Q).P  # (2.5) for this design set's Q
        adapt = np.r_[a.eps, a.leakage, L.ravel(order="F"), P.ravel(order="F")]
        q0 = self.trajectory(self.trajectory.times[0])[0]
        theta0 = a.theta0 if acm else np.zeros_like(a.theta0)
        x0 = np.r_[q0, np.zeros(self.model.n), np.zeros(self.model.n), theta0]
        return {
            "x0": x0,
            "p_true": true.parameters(),
            "p_nom": nominal.parameters(),
            "gains": gains,
            "adaptive": adapt,
        }

    # --------------------------------------------------------------------- run
    def run(
        self,
        experiment: Experiment | str,
        adaptive=None,
        delay_mode: str | None = None,
        step: float | None = None,
    ) -> SimResult:
        """Simulate one experiment.

        Parameters
        ----------
        experiment : Experiment or str
            E.g. ``"ACM/L"``.
        adaptive : AdaptiveParameters, optional
            Another design set for the ACM.
        delay_mode : str, optional
            Override the settings' delay mode (delay environments only).
        step : float, optional
            Override the step size h (same artifact).
        """
        if isinstance(experiment, str):
            experiment = self.suite.get(experiment)
        s = self.settings
        if step is not None or delay_mode is not None:
            s = SimSettings(
                step=step or s.step,
                horizon=s.horizon,
                delay_mode=delay_mode or s.delay_mode,
                chunk=s.chunk,
            )
        mode = s.delay_mode if experiment.environment.delay else "none"
        delay = self.suite.delay_seconds if mode != "none" else 0.0
        M = s.delay_steps(delay) if mode != "none" else 0
        if mode == "sampled":  # chunks must not cross a sampling instant
            chunk = math.gcd(M, s.chunk)
        else:  # a chunk needs the history of K steps back: M > K
            chunk = s.chunk if M == 0 or M > s.chunk else M - 1
        fn = self.artifact(chunk).function
        ins = self.inputs(experiment, adaptive)
        steps = s.n_steps + 1  # samples t_0 .. t_N
        nx = self.layout.nx
        n_chunks = -(-steps // chunk)
        # history [x_j; f_j] of every step, after M columns of rest before t0
        hist = np.zeros((2 * nx, M + n_chunks * chunk))
        hist[:nx, :M] = ins["x0"][:, None]
        signals = np.zeros((self.layout.n_signals, n_chunks * chunk))
        acc = np.r_[0.0, ins["x0"]]
        fixed = [
            0.0,
            s.step,
            delay,
            float(DELAY_MODES[mode]),
            ins["p_true"],
            ins["p_nom"],
            ins["gains"],
            ins["adaptive"],
        ]
        call = _Caller(fn, fixed, self.layout, chunk)
        delayed = np.zeros((4 * nx + 1, chunk))
        for c in range(n_chunks):
            j0 = c * chunk
            if mode == "sampled":
                if j0 % M == 0:  # a sampling instant: sample the state, hold it for T
                    delayed[:] = np.r_[acc[1:], acc[1:], np.zeros(2 * nx), j0 * s.step][:, None]
            elif M:  # grid values at t_j - T and t_j + h - T (column j of hist is step j - M)
                now, nxt = hist[:, j0 : j0 + chunk], hist[:, j0 + 1 : j0 + chunk + 1]
                delayed = np.vstack([now[:nx], nxt[:nx], now[nx:], nxt[nx:], np.zeros((1, chunk))])
            acc, sig, his = call(acc, delayed)
            signals[:, j0 : j0 + chunk] = sig
            hist[:, M + j0 : M + j0 + chunk] = his
            if not np.all(np.isfinite(acc)):
                signals[:, j0 + chunk :] = np.nan
                break
        rows = _split_signals(signals[:, :steps])
        bad = find_divergence(rows)
        unstable_at = None if bad is None else float(rows["t"][0, bad])
        if bad is not None:  # keep the samples before the divergence only (no NaN rows)
            rows = {key: values[:, :bad] for key, values in rows.items()}
        return SimResult(
            name=experiment.name,
            signals=rows,
            unstable_at=unstable_at,
            metrics=None if bad is not None else metrics(rows),
            delay_mode=mode,
        )

    def run_all(self, adaptive=None, delay_mode: str | None = None) -> list[SimResult]:
        """All twelve experiments (ACM rows, then CTM)."""
        out = []
        for exp in self.suite.experiments():
            if self._progress:
                self._progress(f"simulating {exp.name}")
            out.append(self.run(exp, adaptive=adaptive, delay_mode=delay_mode))
        return out
