"""Many runs of one controller in one compiled call, metrics only.

:func:`~acm_design.simulation.simulate.execute` runs one spec chunk by chunk
from Python and keeps every step's signals (0.86 MB for a 2 s ACM run).  A
Monte Carlo study needs thousands of runs and only their figures, so here
each run is one call of :func:`~acm_design.simulation.batch_graph.horizon_function`
(the whole horizon, reduced to its metrics inside the graph: see that module
for exactly what is computed) and ``B`` of them are one threaded call of
:func:`~acm_design.simulation.batch_graph.batch_function`.
:class:`BatchRunner` compiles that through the artifact store
(:data:`~acm_design.simulation.codegen.STORE`; key: controller, trajectory,
chunk length, number of chunks, delay steps M, batch size B, thread count and
the toolchain) and turns specs into :class:`RunMetrics`, equal to
``Simulator.run(spec).metrics`` (every figure bitwise but the RMS torques,
which agree to ~1e-15 relative).

The ``sampled`` delay mode is not composed here (it runs in
:mod:`acm_design.simulation.sampled`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from acm_design.errors import InputError
from acm_design.limits import check_memory, check_number
from acm_design.simulation.batch_graph import (
    HORIZON_INPUTS,
    batch_function,
    envelope_input,
    envelope_layout,
    horizon_function,
)
from acm_design.simulation.codegen import STORE
from acm_design.simulation.delay_mode import DELAY_MODES
from acm_design.simulation.metrics import PAPER_TIMES, Metrics, value_at

__all__ = [
    "BatchRunner",
    "RunMetrics",
    "batch_function",
    "envelope_input",
    "envelope_layout",
    "horizon_function",
]


@dataclass(frozen=True)
class RunMetrics:
    """The figures of one run of a batch (no signals).

    Attributes
    ----------
    name, method : str
        Run and method names.
    unstable_at : float or None
        Time of the first diverged sample (None: stable), as :class:`SimResult`.
    metrics : Metrics or None
        As :func:`~acm_design.simulation.metrics.metrics` (None when unstable).
    envelope : dict or None
        With active envelope constants: ``violations`` (samples outside
        (2.17) or (2.18)), ``x_ratio``, ``theta_ratio`` (max of norm / bound;
        <= 1 inside); None otherwise.
    delay_mode : str
        The run's delay mode.
    friction : dict
        The true arm's friction (``mode``, ``v_s``), as :class:`SimResult`.
    limited_share : float or None
        The share of the samples whose torque a limit changed (a sampled-data run with
        torque limits, :mod:`acm_design.simulation.realism`); None otherwise.
    """

    name: str
    method: str
    unstable_at: float | None
    metrics: Metrics | None
    envelope: dict | None = None
    delay_mode: str = "none"
    friction: dict = field(default_factory=lambda: {"mode": "none", "v_s": None})
    limited_share: float | None = None

    @property
    def status(self) -> str:
        """``stable`` or ``unstable at t = ... s``."""
        return "stable" if self.unstable_at is None else f"unstable at t = {self.unstable_at:.4f} s"

    def to_json(self) -> dict:
        """JSON-ready form."""
        return {
            "name": self.name,
            "method": self.method,
            "status": self.status,
            "unstable_at": self.unstable_at,
            "metrics": None if self.metrics is None else self.metrics.to_json(),
            "envelope": self.envelope,
            "delay_mode": self.delay_mode,
            "friction": dict(self.friction),
            "limited_share": self.limited_share,
        }


def run_structure(spec) -> tuple:
    """What of a spec the compiled Function depends on: controller, chunk, chunks, M."""
    if spec.delay_mode == "sampled":
        raise InputError(
            f"{spec.name}: the sampled delay mode has no batch runner (use Simulator.run)"
        )
    s, M = spec.settings, spec.delay_steps
    chunk = s.chunk_for(spec.delay_mode, M)
    steps = s.n_steps + 1
    return spec.controller, chunk, -(-steps // chunk), M


class BatchRunner:
    """Runs many specs per compiled call (metrics only), through the artifact store.

    Parameters
    ----------
    trajectory : Trajectory
        The reference every spec runs (built into the code).
    toolchain : Toolchain or None
        Compiler, flags and cache (None: CasADi's VM, identical results).
    batch : int
        Runs per compiled call; a shorter last call is padded with copies of
        its first run (their results dropped).
    threads : int
        Threads of the compiled map (1: serial).
    progress : callable, optional
        ``progress(message)`` before a compilation.
    """

    def __init__(
        self, trajectory, toolchain=None, batch: int = 100, threads: int = 2, progress=None
    ):
        self.trajectory = trajectory
        self.toolchain = toolchain
        self.batch = check_number(batch, "batch", "batch size")
        self.threads = check_number(threads, "workers", "threads")
        self._progress = progress

    def job(self, controller, chunk: int, n_chunks: int, delay_steps: int) -> tuple:
        """``(key, build)`` of the batch Function of a structure, for the artifact store."""
        traj_key = self.trajectory.key()
        key = ("batch", controller, traj_key, chunk, n_chunks, delay_steps)
        key = (*key, self.batch, self.threads)
        batch, threads = self.batch, self.threads
        return key, lambda: batch_function(
            controller, traj_key, chunk, n_chunks, delay_steps, batch, threads
        )

    def artifact(self, controller, chunk: int, n_chunks: int, delay_steps: int):
        """The compiled batch Function of a structure (built or loaded once per process)."""
        key, build = self.job(controller, chunk, n_chunks, delay_steps)
        return STORE.load(key, build, self.toolchain, self._progress)

    def jobs(self, specs) -> list[tuple]:
        """``(key, build)`` of every batch Function the specs need (:meth:`job`)."""
        return [self.job(*key) for key in dict.fromkeys(run_structure(spec) for spec in specs)]

    def prepare(self, specs) -> list:
        """Build or load the artifacts the specs need (e.g. before workers start); their list."""
        keys = dict.fromkeys(run_structure(spec) for spec in specs)
        return [self.artifact(*key) for key in keys]

    def plan(self, specs, envelopes=None) -> list[BatchCall]:
        """The compiled calls that run ``specs`` (grouped by structure, ``batch`` per call).

        Parameters
        ----------
        specs : sequence of RunSpec
            Runs of any controllers and delays (not the ``sampled`` mode).
        envelopes : sequence of ndarray or None, optional
            Per spec, its ``envelope`` input (:func:`envelope_input`; None: inactive).
        """
        specs = list(specs)
        envelopes = [None] * len(specs) if envelopes is None else list(envelopes)
        if len(envelopes) != len(specs):
            raise ValueError(f"{len(envelopes)} envelopes for {len(specs)} specs")
        groups: dict = {}
        for i, spec in enumerate(specs):
            groups.setdefault(run_structure(spec), []).append(i)
        calls, packed = [], {}
        for (controller, chunk, n_chunks, M), members in groups.items():
            fn = self.artifact(controller, chunk, n_chunks, M).function
            # one call's work vectors (the delay history of its threads' runs), before any call;
            # (the local engine runs one call at a time, a Dask worker one at a time each)
            check_memory(
                fn.sz_w() + sum(fn.nnz_in(i) for i in range(fn.n_in())),
                8,
                f"one batch call of {self.batch} runs (a delay of {M} steps)",
            )
            for start in range(0, len(members), self.batch):
                part = members[start : start + self.batch]
                sp, env = [specs[i] for i in part], [envelopes[i] for i in part]
                pad = self.batch - len(part)  # filled with copies of the first run
                columns = {name: [] for name in HORIZON_INPUTS}
                for spec, e in zip(sp + sp[:1] * pad, env + env[:1] * pad, strict=True):
                    for name, value in _inputs(spec, e, packed).items():
                        columns[name].append(value)
                args = {name: np.column_stack(cols) for name, cols in columns.items()}
                calls.append(BatchCall(fn, args, tuple(part), tuple(sp), tuple(env)))
        return calls

    @staticmethod
    def execute(call: BatchCall) -> dict:
        """The outputs of one call by name (the compiled code runs without the GIL)."""
        return {k: np.asarray(v) for k, v in call.function.call(call.args).items()}

    @staticmethod
    def results(calls, outputs, count: int) -> list[RunMetrics]:
        """:class:`RunMetrics` of the ``count`` specs of a plan from its calls' outputs."""
        out: list = [None] * count
        for call, res in zip(calls, outputs, strict=True):
            for j, (i, spec, env) in enumerate(
                zip(call.members, call.specs, call.envelopes, strict=True)
            ):
                out[i] = _result(spec, env, {k: v[:, j] for k, v in res.items()})
        return out

    def run(self, specs, envelopes=None) -> list[RunMetrics]:
        """:class:`RunMetrics` of each spec, in order (:meth:`plan`, :meth:`execute`)."""
        specs = list(specs)
        calls = self.plan(specs, envelopes)
        return self.results(calls, [self.execute(c) for c in calls], len(specs))


@dataclass(frozen=True)
class BatchCall:
    """One compiled call: the Function, its inputs (one column per run), which specs fill it.

    Attributes
    ----------
    function : casadi.Function
        The compiled batch Function.
    args : dict of str to ndarray
        Its inputs by name (padded to the batch size).
    members : tuple of int
        Positions of its runs among the planned specs.
    specs, envelopes : tuple
        Those specs and their envelope inputs.
    """

    function: ca.Function
    args: dict
    members: tuple
    specs: tuple
    envelopes: tuple


def _inputs(spec, env, packed: dict) -> dict:
    """The horizon Function's inputs of one spec (``packed``: layouts already packed)."""
    key = (spec.controller, id(spec.initial_state), id(spec.parameters))
    if key not in packed:  # runs made by replacing p_true share these objects: pack once
        lay = spec.layout  # (the spec is kept in ``packed``, so its ids stay unique)
        x0, params = lay.state.pack(spec.initial_state), lay.parameters.pack(spec.parameters)
        packed[key] = (spec, x0, params)
    _, x0, params = packed[key]
    f = np.asarray(spec.friction_input, float)
    e = envelope_input(spec.controller) if env is None else np.asarray(env, float)
    return {
        "x0": x0,
        "t0": np.array([spec.t0]),
        "h": np.array([spec.settings.step]),
        "delay": np.array([spec.delay]),
        "mode": np.array([float(DELAY_MODES[spec.delay_mode])]),
        "p_true": np.asarray(spec.p_true, float),
        "friction": f,
        "p_nom": np.asarray(spec.p_nom, float),
        "params": params,
        "n_samples": np.array([float(spec.settings.n_steps + 1)]),
        "pe_times": np.array(list(PAPER_TIMES.values()), dtype=float),
        "envelope": e,
    }


def _result(spec, env, res: dict) -> RunMetrics:
    """A :class:`RunMetrics` from one column of the batch outputs."""
    bad = int(res["diverged_at"][0])
    s = spec.settings
    envelope = None
    if env is not None and env[0] > 0:
        envelope = {
            "violations": int(res["outside"][0]),
            "x_ratio": float(res["outside"][1]),
            "theta_ratio": float(res["outside"][2]),
        }
    common = {
        "name": spec.name,
        "method": spec.controller.name,
        "envelope": envelope,
        "delay_mode": spec.delay_mode,
        "friction": dict(spec.friction_info),
    }
    if bad >= 0:
        return RunMetrics(unstable_at=float(spec.t0 + bad * s.step), metrics=None, **common)
    t_last = float(res["t_last"][0])
    t_end = np.array([t_last])
    at = {}
    for i, (key, when) in enumerate(PAPER_TIMES.items()):  # value_at's "past the end" rule
        at[key] = None if value_at(t_end, t_end, when) is None else float(res["pe_at"][i])
    notes = tuple(
        f"P_e({PAPER_TIMES[key]:g}) not reached: the run ends at t = {t_last:g} s"
        for key, value in at.items()
        if value is None
    )
    states, final, start = spec.controller.states, {}, 0
    for f in states.fields:
        final[f.name] = res["final_states"][start : start + f.size].tolist()
        start += f.size
    steps = s.n_steps + 1
    metrics = Metrics(
        max_pe=float(res["max_pe"][0]),
        pe_1=at["pe_1"],
        pe_2=at["pe_2"],
        horizon=t_last,
        tau_max=tuple(res["tau_max"].tolist()),
        tau_rms=tuple(np.sqrt(res["tau_sumsq"] / steps).tolist()),
        final_states=final,
        notes=notes,
    )
    return RunMetrics(unstable_at=None, metrics=metrics, **common)
