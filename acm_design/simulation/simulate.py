"""Running closed loops: the artifact store, the runner and the thin :class:`Simulator`.

* :func:`load_artifact` -- the compiled closed-loop Function of a controller,
  kept in the toolkit's one artifact store (:data:`acm_design.simulation.codegen.STORE`),
  keyed by everything it depends on (controller, arm geometry, trajectory,
  chunk length and the toolchain: compiler, flags, cache folder).  One
  artifact per controller serves every experiment, design, step size and delay.
* :func:`execute` -- runs one :class:`~acm_design.simulation.runspec.RunSpec`
  on a chunk Function: the method of steps for the delay, divergence
  detection, :class:`~acm_design.simulation.metrics.Metrics`.
* :class:`Simulator` -- experiments by name (``"SL/LP"``) on loaded objects:
  builds each run's spec with the one rule of
  :func:`acm_design.analysis.environments.environment_models` and runs it.

A diverging run (NaN/inf, |qdot| > 100 rad/s or |e| > pi) is reported as
``unstable at t = ...``; its signals end before the divergence and its
metrics are None, never NaN.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from acm_design.analysis.design import Design, check_task, load_design
from acm_design.analysis.environments import environment_models
from acm_design.controllers import make_controller
from acm_design.errors import InputError
from acm_design.model.robot import RobotModel
from acm_design.model.trajectory_files import Reference, load_trajectory
from acm_design.simulation.closed_loop import chunk_function
from acm_design.simulation.codegen import STORE, Artifact, Toolchain
from acm_design.simulation.delay_mode import DELAY_MODES
from acm_design.simulation.experiments import Experiment, ExperimentSuite, load_experiments
from acm_design.simulation.metrics import SimResult, find_divergence, metrics
from acm_design.simulation.realism import Realism
from acm_design.simulation.runspec import RunSpec, SimSettings, build_run_spec
from acm_design.simulation.sampled import (
    execute_sampled,
    refuse_delayed,
    sample_steps,
    sampled_jobs,
)
from acm_design.simulation.verdict import Verdict, judge

__all__ = ["SimResult", "SimSettings", "Simulator", "Verdict", "execute", "load_artifact"]


def loop_job(controller, trajectory: Reference, chunk: int) -> tuple:
    """``(key, build)`` of the chunk Function of ``controller``, for the artifact store.

    :func:`load_artifact` loads it; :meth:`~acm_design.simulation.codegen.ArtifactStore.prefetch`
    compiles it ahead of the runs.
    """
    traj_key = trajectory.key()
    return ("loop", controller, traj_key, chunk), lambda: chunk_function(
        controller, traj_key, chunk
    )


def load_artifact(controller, trajectory: Reference, chunk: int, toolchain, progress=None):
    """The chunk Function of ``controller``, compiled (or on the VM), once per process.

    ``toolchain`` is a :class:`~acm_design.simulation.toolchain.Toolchain`, or
    ``None`` for CasADi's VM (no code generation).
    """
    return STORE.load(*loop_job(controller, trajectory, chunk), toolchain, progress)


class _Caller:
    """Calls a chunk Function through CasADi's zero-copy buffer interface, by input name.

    Inputs and outputs are numpy arrays bound once (column-major, as CasADi
    stores matrices); each call only copies the accumulator and the delayed
    states in.  Falls back to an ordinary call where ``Function.buffer`` is
    missing (CasADi < 3.6).
    """

    def __init__(self, fn, fixed: dict, nx: int, n_signals: int, chunk: int, steps: int):
        self.fn = fn
        self.fixed = fixed
        self.acc = np.zeros(1 + nx)
        self.delayed = np.zeros((chunk, 4 * nx + 1))  # C-order (K, r) = column-major (r, K)
        self.live = np.zeros(chunk)  # the first ``steps`` steps of each call run
        self.live[:steps] = 1.0
        self.steps = steps
        self.out = {
            "acc_next": np.zeros(1 + nx),
            "signals": np.zeros((chunk, n_signals)),
            "history": np.zeros((chunk, 2 * nx)),
        }
        self.buffer = None
        dense = all(fn.sparsity_out(i).is_dense() for i in range(fn.n_out()))
        if not dense:
            raise ValueError(f"{fn.name()}: the runner needs dense outputs")
        if hasattr(fn, "buffer"):
            self._keep = {
                k: np.ascontiguousarray(np.atleast_1d(np.asarray(v, dtype=float)))
                for k, v in fixed.items()
            }
            self.buffer, self.trigger = fn.buffer()
            self.buffer.set_arg(fn.index_in("acc"), memoryview(self.acc))
            self.buffer.set_arg(fn.index_in("delayed"), memoryview(self.delayed))
            self.buffer.set_arg(fn.index_in("live"), memoryview(self.live))
            for name, arr in self._keep.items():
                self.buffer.set_arg(fn.index_in(name), memoryview(arr))
            for name, arr in self.out.items():
                self.buffer.set_res(fn.index_out(name), memoryview(arr))

    def __call__(self, acc, delayed):
        """``steps`` steps from ``acc`` (``delayed``: one column per step): the next ``acc``,
        and the steps' signals and history (one column per step)."""
        m = self.steps
        if self.buffer is None:
            padded = np.zeros((self.delayed.shape[1], self.delayed.shape[0]))
            padded[:, :m] = delayed
            res = self.fn(acc=acc, delayed=padded, live=self.live, **self.fixed)
            return (
                np.asarray(res["acc_next"]).ravel(),
                np.asarray(res["signals"])[:, :m],
                np.asarray(res["history"])[:, :m],
            )
        self.acc[:] = acc
        self.delayed[:m] = delayed.T
        self.trigger()
        return self.out["acc_next"].copy(), self.out["signals"][:m].T, self.out["history"][:m].T


def execute(spec: RunSpec, artifact_for) -> SimResult:
    """Run one spec.

    Parameters
    ----------
    spec : RunSpec
        What to run.
    artifact_for : callable
        ``artifact_for(controller, chunk) -> Artifact`` (see :func:`load_artifact`).
    """
    s, mode, lay = spec.settings, spec.delay_mode, spec.layout
    M = spec.delay_steps
    chunk = s.chunk_for(mode, M)  # steps per call: the artifact's s.chunk, or fewer (live)
    fn = artifact_for(spec.controller, s.chunk).function
    steps = s.n_steps + 1  # samples t_0 .. t_N
    x0 = lay.state.pack(spec.initial_state)
    call = _Caller(fn, _fixed_inputs(spec), lay.nx, lay.signals.size, s.chunk, chunk)
    if mode == "sampled":
        raise ValueError("the sampled delay mode runs in acm_design.simulation.sampled")
    signals = _method_of_steps(call, lay, x0, M, chunk, steps)
    return _result(spec, lay.signals.unpack(signals[:, :steps]))


def _fixed_inputs(spec: RunSpec) -> dict:
    """The chunk Function's inputs that are the same every chunk, by name (numbers)."""
    s, lay = spec.settings, spec.layout
    return {
        "t0": spec.t0,
        "h": s.step,
        "delay": spec.delay,
        "mode": float(DELAY_MODES[spec.delay_mode]),
        "p_true": spec.p_true,
        "friction": spec.friction_input,
        "p_nom": spec.p_nom,
        "params": lay.parameters.pack(spec.parameters),
    }


def _method_of_steps(call: _Caller, lay, x0, M: int, chunk: int, steps: int) -> np.ndarray:
    """Every step's signals, chunk by chunk, the delay by the method of steps (T = M h).

    Parameters
    ----------
    call : _Caller
        The chunk Function, bound to the run's fixed inputs.
    lay : LoopLayout
        The closed loop's vectors.
    x0 : ndarray
        The initial state (packed).
    M : int
        Delay steps (0: no delay).
    chunk : int
        Steps per call (M > chunk with a delay).
    steps : int
        Samples of the run.

    Returns
    -------
    ndarray
        Shape (size of the signals, whole chunks of steps): at least ``steps``
        columns; NaN after the chunk where the state stopped being finite.
    """
    nx = lay.nx
    n_chunks = -(-steps // chunk)
    # history [x_j; f_j] of every step, after M columns of rest before t0
    hist = np.zeros((2 * nx, M + n_chunks * chunk))
    hist[:nx, :M] = x0[:, None]
    signals = np.zeros((lay.signals.size, n_chunks * chunk))
    acc = np.r_[0.0, x0]
    delayed = np.zeros((4 * nx + 1, chunk))
    for c in range(n_chunks):
        j0 = c * chunk
        if M:  # grid values at t_j - T and t_j + h - T (column j of hist is step j - M)
            now, nxt = hist[:, j0 : j0 + chunk], hist[:, j0 + 1 : j0 + chunk + 1]
            delayed = np.vstack([now[:nx], nxt[:nx], now[nx:], nxt[nx:], np.zeros((1, chunk))])
        acc, sig, his = call(acc, delayed)
        signals[:, j0 : j0 + chunk] = sig
        hist[:, M + j0 : M + j0 + chunk] = his
        if not np.all(np.isfinite(acc)):
            signals[:, j0 + chunk :] = np.nan
            break
    return signals


def _result(spec: RunSpec, rows: dict) -> SimResult:
    """The SimResult of a run's signals by name (those before a divergence only)."""
    lay = spec.layout
    bad = find_divergence(rows)
    unstable_at = None if bad is None else float(rows["t"][0, bad])
    if bad is not None:  # keep the samples before the divergence only (no NaN rows)
        rows = {key: values[:, :bad] for key, values in rows.items()}
    return SimResult(
        name=spec.name,
        method=spec.controller.name,
        signals=rows,
        unstable_at=unstable_at,
        metrics=None if bad is not None else metrics(rows, spec.controller.states.names),
        delay_mode=spec.delay_mode,
        units={f.name: f.unit for f in lay.signals.fields},
        friction=dict(spec.friction_info),
    )


class Simulator:
    """Runs experiments by name with one compiled artifact per controller.

    Parameters
    ----------
    design : Design, optional
        Gains, adaptive parameters, settings (default: the paper's, design set "*").
    suite : ExperimentSuite, optional
        Methods, environments, delay (default: the design's experiments file).
    settings : SimSettings, optional
        Step, horizon, delay mode, the true arm's friction (default: none).
    compile : bool
        Generate C and compile (default); False runs CasADi's VM.
    progress : callable, optional
        ``progress(message)`` before long steps.
    model : RobotModel, optional
        The arm without payload (default: the design's model file); e.g.
        ``load_model().with_armature(False)`` for a what-if study.
    toolchain : Toolchain, optional
        Compiler, flags, cache (default: from the environment variables).
    """

    def __init__(
        self,
        design: Design | None = None,
        suite: ExperimentSuite | None = None,
        settings: SimSettings | None = None,
        compile: bool = True,
        progress=None,
        model: RobotModel | None = None,
        toolchain: Toolchain | None = None,
    ):
        self.design = design or load_design()
        suite = suite or load_experiments(self.design.source)
        self.suite = suite.for_task(
            self.design.model, self.design.trajectory, self.design.true_model
        )
        self.settings = settings or SimSettings()
        self.model: RobotModel = model or self.design.true_arm()
        self.trajectory: Reference = load_trajectory(self.design.trajectory)
        check_task(self.design, self.model, self.trajectory)
        self.toolchain = (toolchain or Toolchain.from_environment()) if compile else None
        self._progress = progress
        self._controllers = {}

    def variant(self, design=None, suite=None, settings=None, model=None) -> Simulator:
        """This simulator with some of its inputs replaced; the rest, the toolchain (compiled
        or the VM) and the progress callback (its compile messages) are kept, and compiled
        artifacts are shared through the store."""
        return Simulator(
            design=self.design if design is None else design,
            suite=self.suite if suite is None else suite,
            settings=self.settings if settings is None else settings,
            model=self.model if model is None else model,
            compile=self.toolchain is not None,
            toolchain=self.toolchain,
            progress=self._progress,
        )

    # ------------------------------------------------------------- structure
    def controller(self, method: str):
        """The controller of a method of the experiments file."""
        method = self.suite.check_methods([method])[0]
        if method not in self._controllers:
            arm = (self.model.arm.geometry_key(), self.model.arm.n_params)
            self._controllers[method] = make_controller(method, self.suite.methods[method], arm)
        return self._controllers[method]

    def artifact(self, method: str | None = None, chunk: int | None = None) -> Artifact:
        """The compiled chunk Function of a method's controller (default: the proposed one)."""
        controller = self.controller(method or self.suite.proposed)
        return self._artifact(controller, chunk or self.settings.chunk)

    def _artifact(self, controller, chunk: int) -> Artifact:
        return load_artifact(controller, self.trajectory, chunk, self.toolchain, self._progress)

    def models(
        self, experiment: Experiment, design: Design | None = None
    ) -> tuple[RobotModel, RobotModel]:
        """True arm of the environment and the nominal model of ``design`` (default: the
        simulator's): the one rule of
        :func:`~acm_design.analysis.environments.environment_models`."""
        env = experiment.environment
        settings = (design or self.design).settings
        return environment_models(self.model, env.payload, env.rounded, settings)

    # ------------------------------------------------------------------ runs
    def spec(
        self,
        experiment: Experiment | str,
        adaptive=None,
        delay_mode: str | None = None,
        step: float | None = None,
        design: Design | None = None,
        friction: str | None = None,
    ) -> RunSpec:
        """The run spec of an experiment (options as :meth:`run`)."""
        if isinstance(experiment, str):
            experiment = self.suite.get(experiment)
        design = design or self.design
        if adaptive is not None:
            design = replace(design, adaptive=adaptive)
        s = self.settings
        if step is not None:
            s = replace(s, step=step)
        if friction is not None:
            s = replace(s, friction=friction)
        mode = (delay_mode or s.delay_mode) if experiment.environment.delay else "none"
        true, nominal = self.models(experiment, design)  # of the design this run belongs to
        return build_run_spec(
            experiment.name,
            self.controller(experiment.method),
            design,
            true,
            nominal,
            self.trajectory,
            s,
            delay_mode=mode,
            delay=self.suite.delay_seconds,
            labels={"environment": experiment.environment.name},
        )

    def run(
        self,
        experiment: Experiment | str | RunSpec,
        adaptive=None,
        delay_mode: str | None = None,
        step: float | None = None,
        design: Design | None = None,
        sample_rate: float | None = None,
        discretization: str = "euler",
        friction: str | None = None,
        realism: Realism | None = None,
    ) -> SimResult:
        """Simulate one experiment (or a ready :class:`RunSpec`).

        Parameters
        ----------
        experiment : Experiment, str or RunSpec
            E.g. ``"ACM/L"``, ``"SL/LPD"``.
        adaptive : AdaptiveParameters, optional
            Another design set (ACM).
        delay_mode : str, optional
            Override the settings' delay mode (delay environments only).
        step : float, optional
            Override the step size h (same artifact).
        design : Design, optional
            Another design (gains, design parameters) for this run.
        sample_rate : float, optional
            Run the controller as a sampled-data controller at this rate [Hz]
            (:mod:`acm_design.simulation.sampled`: what the exported C does);
            the ``sampled`` delay mode is this at 1 / T with forward Euler.
        discretization : {"euler", "rk4"}
            How a sampled-data controller's states advance over a period.
        friction : {"none", "viscous", "coulomb", "full"}, optional
            Override the settings' friction of the true arm (same artifact).
        realism : Realism, optional
            Actuators and sensors of the sampled-data loop
            (:mod:`acm_design.simulation.realism`); they need ``sample_rate``.
        """
        options = {
            "adaptive": adaptive,
            "delay_mode": delay_mode,
            "step": step,
            "design": design,
            "friction": friction,
        }
        spec = self._spec_of(experiment, options)
        sampling = self._sampling(spec, sample_rate, discretization)
        if realism is not None and realism.active and sample_rate is None:
            raise InputError(
                "actuator and sensor settings (--torque-limit, --encoder-counts, ...) model the "
                "digital controller: give its rate, --sample-rate HZ"
            )
        if sampling is not None:
            return execute_sampled(
                spec, self.trajectory, *sampling, self.toolchain, self._progress, realism
            )
        return execute(spec, self._artifact)

    def _spec_of(self, experiment, options: dict) -> RunSpec:
        """The run spec of an experiment with :meth:`spec`'s ``options``, or a ready spec
        (which holds them already: an option given beside it is refused, not ignored)."""
        if not isinstance(experiment, RunSpec):
            return self.spec(experiment, **options)
        given = sorted(k for k, v in options.items() if v is not None)
        if given:
            raise ValueError(
                f"{experiment.name}: a RunSpec holds its design, step, delay mode and "
                f"friction; {', '.join(given)} given beside it would be ignored (build the spec "
                "with them: Simulator.spec)"
            )
        return experiment

    def _sampling(self, spec: RunSpec, sample_rate, discretization: str):
        """``(rate [Hz], discretization)`` of a sampled-data run of ``spec``; None: continuous."""
        if sample_rate is not None and spec.delay_mode != "none":
            without = [e.name for e in self.suite.environments.values() if not e.delay]
            refuse_delayed(spec.name, spec.delay, without)
        if sample_rate is not None:
            return sample_rate, discretization
        if spec.delay_mode == "sampled":
            return 1.0 / spec.delay, "euler"
        return None

    def jobs(
        self,
        experiment: Experiment | str | RunSpec,
        sample_rate: float | None = None,
        discretization: str = "euler",
        realism: Realism | None = None,
        **options,
    ) -> list[tuple]:
        """``(key, build)`` of the compiled Functions :meth:`run` needs for this run.

        For :meth:`~acm_design.simulation.codegen.ArtifactStore.prefetch`
        (``STORE.prefetch(sim.jobs(...), sim.toolchain)``): their compilers
        can start before the run.  Arguments as :meth:`run`'s (``options``:
        :meth:`spec`'s).
        """
        spec = self._spec_of(experiment, options)
        sampling = self._sampling(spec, sample_rate, discretization)
        if sampling is not None:
            rate, disc = sampling
            M = sample_steps(rate, spec.settings.step)
            jitter = realism is not None and bool(realism.sensors.jitter)
            return sampled_jobs(spec.controller, self.trajectory, disc, M, jitter)
        return [loop_job(spec.controller, self.trajectory, spec.settings.chunk)]

    def judge(
        self,
        experiment: Experiment | str | RunSpec,
        sample_rate: float | None = None,
        discretization: str = "euler",
        realism: Realism | None = None,
        **options,
    ) -> tuple[SimResult, Verdict]:
        """:meth:`run` and its stability verdict with a margin
        (:func:`~acm_design.simulation.verdict.judge`: the run beside a twin whose
        true arm is perturbed by 1e-9).  ``options`` are :meth:`spec`'s."""
        spec = self._spec_of(experiment, options)
        return judge(
            lambda s: self.run(
                s, sample_rate=sample_rate, discretization=discretization, realism=realism
            ),
            spec,
        )

    def run_all(self, methods=None, adaptive=None, delay_mode: str | None = None) -> list:
        """Every environment for each method (default: the paper's comparison), method by method."""
        out = []
        for exp in self.suite.experiments(methods):
            if self._progress:
                self._progress(f"simulating {exp.name}")
            out.append(self.run(exp, adaptive=adaptive, delay_mode=delay_mode))
        return out
