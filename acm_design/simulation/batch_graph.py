"""The graph of :mod:`acm_design.simulation.batch`: a whole run as one Function, reduced.

:func:`horizon_function` chains the chunk Function of
:func:`~acm_design.simulation.closed_loop.chunk_function` over the whole
horizon with ``mapaccum``; the accumulator carries the state, the last M
steps of the ``[x; f]`` history the delay needs (the method of steps of
:func:`~acm_design.simulation.simulate.execute`, moved inside the graph) and
running reductions of every chunk's signals, so no signal leaves the
Function.  :func:`batch_function` maps it over ``B`` runs with CasADi's
``"thread"`` parallelisation (the generated C starts the threads itself).

The reductions reproduce :func:`~acm_design.simulation.metrics.metrics` and
:func:`~acm_design.simulation.metrics.find_divergence` over the run's
``n_steps + 1`` samples: the first sample where a signal is not finite,
``|qdot| > MAX_JOINT_SPEED`` or ``|e| > MAX_ERROR``; the maximum of P_e; P_e at
the Table 2 times by ``numpy.interp``'s rule (exact grid hits, the left grid
point's slope formula, the last value past the end); peak ``|tau|``; the sum of
``tau^2`` (its order of summation is the only difference from ``numpy``'s
``mean``: RMS torques agree to ~1e-15 relative, every other figure bitwise);
the controller's states at the last sample.  With states ``xf`` and
``theta_hat`` (the ACM) it also counts the samples where ``||x(t)||`` or
``||theta_hat(t) - theta||`` leave the envelopes (2.17)-(2.18) of given
constants (input ``envelope``, :func:`envelope_input`).
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from acm_design.controllers.base import Field, Layout
from acm_design.simulation.closed_loop import LoopLayout, chunk_function
from acm_design.simulation.metrics import MAX_ERROR, MAX_JOINT_SPEED, PAPER_TIMES

NO_INDEX = 1e18  # "no diverged sample yet" (any real index is far smaller)
DBL_MAX = float(np.finfo(float).max)  # |x| <= DBL_MAX is false for NaN and inf
ENVELOPE_STATES = ("xf", "theta_hat")  # x = [e, edot, xf] of (3.16) and theta_hat of (2.7)


def _has_envelope(controller) -> bool:
    return all(s in controller.states.names for s in ENVELOPE_STATES)


def envelope_layout(controller) -> Layout:
    """The input ``envelope``: ``[active, d1, d2, a, mu, t0, theta]``.

    The envelopes are ``d * sqrt(1 + a exp(-2 mu (t - t0)))`` with ``d = d1``
    for ``||x||`` (2.17) and ``d2`` for ``||theta_hat - theta||`` (2.18);
    ``a = ||z0||^2 / d0^2 - 1`` when ``||z0|| > d0``, else 0 (the first case).
    """
    p = controller.states["theta_hat"].size if _has_envelope(controller) else 1
    return Layout(
        [Field(name, 1) for name in ("active", "d1", "d2", "a", "mu", "t0")] + [Field("theta", p)]
    )


def envelope_input(controller, bounds=None, z0_norm: float = 0.0, theta=None, t0: float = 0.0):
    """The ``envelope`` input of a run (zeros, i.e. inactive, without ``bounds``).

    Parameters
    ----------
    controller : Controller
        The run's controller (it needs states ``xf`` and ``theta_hat``).
    bounds : TheoremBounds, optional
        d0, d1, d2, mu of Theorem 2.1 (:func:`acm_design.analysis.bounds.theorem_bounds`).
    z0_norm : float
        ``||z(t0)||``, z = [x; theta_hat - theta].
    theta : array_like
        theta of Lemma 3.2 the bounds were computed with.
    t0 : float
        Initial time [s].
    """
    lay = envelope_layout(controller)
    values = {f.name: np.zeros(f.size) for f in lay.fields}
    if bounds is not None and _has_envelope(controller):
        # (2.17)-(2.18): the envelope's transient term for ||z(t0)|| above d0
        a = z0_norm**2 / bounds.d0**2 - 1 if z0_norm > bounds.d0 else 0.0
        values.update(
            active=1.0,
            d1=bounds.d1,
            d2=bounds.d2,
            a=a,
            mu=bounds.mu,
            t0=t0,
            theta=np.asarray(theta, float),
        )
    return lay.pack(values)


def _reduction_layout(controller, delay_steps: int) -> Layout:
    """The accumulator of :func:`horizon_function` after the loop's own ``[k, x]``."""
    lay = LoopLayout(controller)
    n, times = controller.n, len(PAPER_TIMES)
    return Layout(
        [
            Field("acc", lay.n_accum),
            Field("diverged", 1),  # first diverged sample index (NO_INDEX: none yet)
            Field("max_pe", 1),
            Field("pe_first", 1),
            Field("pe_last", 1),
            Field("prev_t", 1),  # t and P_e of the previous chunk's last sample
            Field("prev_pe", 1),
            Field("t_last", 1),
            Field("found", times),  # the Table 2 times' grid segment seen
            Field("pe_at", times),
            Field("tau_max", n),
            Field("tau_sumsq", n),
            Field("final_states", max(controller.states.size, 1)),
            Field("envelope", 3),  # violations, max ||x|| / bound, max ||theta err|| / bound
            Field("history", 2 * lay.nx * delay_steps),
        ]
    )


def _chunk_reducer(controller, trajectory_key, chunk: int, delay_steps: int) -> ca.Function:
    """One chunk of the loop plus the reductions of its signals (accumulator in, out)."""
    lay = LoopLayout(controller)
    nx, K, M = lay.nx, chunk, delay_steps
    red = _reduction_layout(controller, M)
    loop = chunk_function(controller, trajectory_key, chunk)
    acc_in = ca.MX.sym("acc", red.size)
    names = ["t0", "h", "delay", "mode", "p_true", "friction", "p_nom", "params"]
    fixed = {name: ca.MX.sym(name, loop.sparsity_in(name)) for name in names}
    n_samples, pe_times = ca.MX.sym("n_samples"), ca.MX.sym("pe_times", len(PAPER_TIMES))
    env = envelope_layout(controller)
    env_in = ca.MX.sym("envelope", env.size)
    r = red.unpack(acc_in)
    hist = ca.reshape(r["history"], 2 * nx, M) if M else None
    live = ca.DM.ones(1, K)  # every step of the chunk runs
    out = loop.call(
        {"acc": r["acc"], "delayed": _delayed_columns(lay, hist, K), "live": live, **fixed}
    )
    S = out["signals"]
    sig = {f.name: S[lay.signals.slice(f.name), :] for f in lay.signals.fields}
    samples = _ChunkSamples(r["acc"][0], K, n_samples)
    bad = samples.diverged(S, sig)
    t, pe = sig["t"], sig["hand_error"]

    nxt_r = dict(r)
    nxt_r["acc"] = out["acc_next"]
    nxt_r["diverged"] = ca.fmin(r["diverged"], ca.mmin(ca.if_else(bad, samples.k, NO_INDEX)))
    nxt_r.update(_hand_error_reductions(r, samples, t, pe, pe_times))
    tau = sig["tau"]
    nxt_r["tau_max"] = ca.fmax(r["tau_max"], samples.row_max(ca.fabs(tau), 0.0))
    valid_rows = ca.repmat(samples.valid, controller.n, 1)
    nxt_r["tau_sumsq"] = r["tau_sumsq"] + ca.sum2(ca.if_else(valid_rows, tau**2, 0))
    if controller.states.size:
        states = ca.vertcat(*[sig[s] for s in controller.states.names])
        nxt_r["final_states"] = r["final_states"] + samples.at_last(states)
    if _has_envelope(controller):
        nxt_r["envelope"] = _envelope_reduction(r["envelope"], samples, sig, env.unpack(env_in))
    if M:
        nxt_r["history"] = ca.vec(ca.horzcat(hist[:, K:], out["history"]))
    inputs = [acc_in, *fixed.values(), n_samples, pe_times, env_in]
    return ca.Function(
        f"{controller.key}_reduce_k{chunk}_m{M}",
        inputs,
        [red.pack_symbolic(nxt_r)],
        ["acc", *fixed, "n_samples", "pe_times", "envelope"],
        ["acc_next"],
    )


def _delayed_columns(lay: LoopLayout, hist, K: int):
    """The chunk's input ``delayed``: per step the grid values at t_j - T and t_j + h - T.

    ``hist`` is the accumulator's ``[x; f]`` history of the last M steps as
    2 nx x M (None without a delay: zeros); the step's values are its columns
    j and j + 1.
    """
    nx = lay.nx
    if hist is None:
        return ca.MX(lay.n_delayed, K)
    now, nxt = hist[:, :K], hist[:, 1 : K + 1]
    return ca.vertcat(now[:nx, :], nxt[:nx, :], now[nx:, :], nxt[nx:, :], ca.MX(1, K))


class _ChunkSamples:
    """The sample indices of one chunk and reductions over its samples of the run.

    Attributes
    ----------
    k : casadi.MX
        1 x K sample indices of the chunk.
    valid : casadi.MX
        Which of them belong to the run (``k < n_samples``).
    last : casadi.MX
        Which is the run's last sample (``k == n_samples - 1``).
    """

    def __init__(self, first, K: int, n_samples):
        self.k = first + ca.DM(np.arange(K, dtype=float)).T  # sample indices of the chunk
        self.valid = self.k < n_samples
        self.last = self.k == n_samples - 1

    def diverged(self, S, sig: dict):
        """Which samples diverged: a signal not finite, ``|qdot| > MAX_JOINT_SPEED`` or
        ``|e| > MAX_ERROR`` (:func:`~acm_design.simulation.metrics.find_divergence`)."""
        finite = ca.sum1(ca.fabs(S) <= DBL_MAX)  # entries of each column that are finite
        fast = ca.sum1(ca.fabs(sig["qdot"]) > MAX_JOINT_SPEED)
        far = ca.sum1(ca.fabs(sig["e"]) > MAX_ERROR)
        return ca.logic_and(self.valid, (finite < S.size1()) + (fast > 0) + (far > 0) > 0)

    def row_max(self, values, floor):
        """Each row's maximum over the valid samples (``floor`` if there are none)."""
        return ca.vertcat(
            *[ca.mmax(ca.if_else(self.valid, values[i, :], floor)) for i in range(values.size1())]
        )

    def at_last(self, values):
        """The column of ``values`` at the run's last sample (zeros if it is not in the chunk)."""
        mask = ca.repmat(self.last, values.size1(), 1)
        return ca.sum2(ca.if_else(mask, values, 0))


def _hand_error_reductions(r: dict, samples: _ChunkSamples, t, pe, pe_times) -> dict:
    """The reductions of P_e over the chunk: its maximum, its first and last values, the
    chunk's last sample (for the next segment) and P_e at the Table 2 times.

    ``r``: the accumulator's fields by name, ``t`` and ``pe``: 1 x K times and
    P_e [mm], ``pe_times``: the times of Table 2's P_e.  P_e at a time ``w`` is
    ``numpy.interp``'s: on the grid segment ``[t_prev, t)`` holding ``w``, the
    exact value on a hit, else ``slope * (w - t_prev) + pe_prev``.
    """
    K = samples.k.size2()
    valid, k = samples.valid, samples.k
    red = {}
    red["max_pe"] = ca.fmax(r["max_pe"], samples.row_max(pe, -1.0))
    red["pe_first"] = ca.if_else(r["acc"][0] == 0, pe[0, 0], r["pe_first"])
    red["pe_last"] = r["pe_last"] + samples.at_last(pe)
    red["prev_t"], red["prev_pe"] = t[0, K - 1], pe[0, K - 1]
    red["t_last"] = ca.fmax(r["t_last"], samples.row_max(t, -1e300))
    # numpy.interp on the segment [t_prev, t): exact hit, else slope * (w - t_prev) + pe_prev
    t_prev = ca.horzcat(r["prev_t"], t[:, : K - 1])
    pe_prev = ca.horzcat(r["prev_pe"], pe[:, : K - 1])
    found, value = [], []
    for i in range(len(PAPER_TIMES)):
        w = pe_times[i]
        seg = ca.logic_and(ca.logic_and(valid, k >= 1), ca.logic_and(t_prev <= w, w < t))
        slope = (pe - pe_prev) / (t - t_prev)
        val = ca.if_else(t_prev == w, pe_prev, slope * (w - t_prev) + pe_prev)
        found.append(r["found"][i] + ca.sum2(seg))
        value.append(r["pe_at"][i] + ca.sum2(ca.if_else(seg, val, 0)))
    red["found"], red["pe_at"] = ca.vertcat(*found), ca.vertcat(*value)
    return red


def _envelope_reduction(previous, samples: _ChunkSamples, sig: dict, e: dict):
    """The envelope field after the chunk: samples outside (2.17)-(2.18), max ratios.

    ``previous``: the field before the chunk (violations, max ``||x|| / bound``,
    max ``||theta_hat - theta|| / bound``), ``sig``: the chunk's signals by
    name, ``e``: the ``envelope`` input unpacked (:func:`envelope_layout`).
    """
    K = samples.k.size2()
    t = sig["t"]
    x = ca.vertcat(sig["e"], sig["edot"], sig["xf"])  # x of (3.16)
    x_norm = ca.sqrt(ca.sum1(x * x))
    th = sig["theta_hat"] - ca.repmat(e["theta"], 1, K)
    th_norm = ca.sqrt(ca.sum1(th * th))
    grow = ca.sqrt(1 + e["a"] * ca.exp(-2 * e["mu"] * (t - e["t0"])))
    xb, tb = e["d1"] * grow, e["d2"] * grow  # (2.17) for ||x||, (2.18) for ||theta err||
    outside = ca.logic_and(samples.valid, (x_norm > xb) + (th_norm > tb) > 0)
    return ca.vertcat(
        previous[0] + ca.sum2(outside),
        ca.fmax(previous[1], samples.row_max(x_norm / xb, 0.0)),
        ca.fmax(previous[2], samples.row_max(th_norm / tb, 0.0)),
    )


HORIZON_INPUTS = (
    "x0",
    "t0",
    "h",
    "delay",
    "mode",
    "p_true",
    "friction",
    "p_nom",
    "params",
    "n_samples",
    "pe_times",
    "envelope",
)
HORIZON_OUTPUTS = (
    "diverged_at",
    "max_pe",
    "pe_at",
    "t_last",
    "tau_max",
    "tau_sumsq",
    "final_states",
    "outside",
)


@lru_cache(maxsize=16)
def horizon_function(controller, trajectory_key, chunk: int, n_chunks: int, delay_steps: int):
    """A whole run of ``n_chunks * chunk`` steps as one Function, metrics out (module doc).

    Parameters
    ----------
    controller : Controller
        The method.
    trajectory_key : tuple
        :meth:`Trajectory.key` of the reference.
    chunk, n_chunks : int
        Steps per chunk and chunks (``mapaccum``); the run's own length is the
        runtime input ``n_samples`` (<= ``chunk * n_chunks``).
    delay_steps : int
        M = T / h (0: no delay history); requires M > chunk (as :func:`execute`).

    Returns
    -------
    casadi.Function
        ``<controller>_horizon_k<chunk>_c<n_chunks>_m<M>``, inputs
        :data:`HORIZON_INPUTS` (``x0`` the initial state; ``envelope`` of
        :func:`envelope_layout`), outputs :data:`HORIZON_OUTPUTS`:
        ``diverged_at`` (first diverged sample, -1 if none), ``max_pe`` [mm],
        ``pe_at`` (P_e at ``pe_times``), ``t_last``, ``tau_max``, ``tau_sumsq``,
        ``final_states`` (the controller's), ``outside`` (samples outside the
        envelopes, max ratios of norm to envelope).
    """
    if delay_steps and delay_steps <= chunk:
        raise ValueError(f"delay steps M = {delay_steps} must exceed the chunk {chunk}")
    lay = LoopLayout(controller)
    reducer = _chunk_reducer(controller, trajectory_key, chunk, delay_steps)
    red = _reduction_layout(controller, delay_steps)
    ins = {name: ca.MX.sym(name, reducer.sparsity_in(name)) for name in reducer.name_in()[1:]}
    x0 = ca.MX.sym("x0", lay.nx)
    start = _start_accumulator(red, lay.nx, x0, delay_steps)
    steps = reducer.mapaccum(f"{controller.key}_chunks", n_chunks, [0], [0])
    repeated = [ca.repmat(v, 1, n_chunks) for v in ins.values()]
    final = red.unpack(steps(red.pack_symbolic(start), *repeated)[:, -1])
    outputs = _horizon_outputs(final, ins["pe_times"])
    return ca.Function(
        f"{controller.key}_horizon_k{chunk}_c{n_chunks}_m{delay_steps}",
        [x0, *ins.values()],
        [ca.densify(outputs[name]) for name in HORIZON_OUTPUTS],
        list(HORIZON_INPUTS),
        list(HORIZON_OUTPUTS),
    )


def _start_accumulator(red: Layout, nx: int, x0, delay_steps: int) -> dict:
    """The accumulator before the first chunk (fields of :func:`_reduction_layout`).

    Step 0 at ``x0``, no divergence, the maxima at their floors and, with a
    delay, a history of M steps at rest at ``x0`` before t0 (f = 0).
    """
    start = {f.name: ca.MX.zeros(f.size) for f in red.fields}
    start["acc"] = ca.vertcat(0, x0)
    start["diverged"] = ca.MX(NO_INDEX)
    start["max_pe"] = start["t_last"] = ca.MX(-1e300)
    if delay_steps:  # rest at x0 before t0 (f = 0)
        start["history"] = ca.vec(ca.repmat(ca.vertcat(x0, ca.MX.zeros(nx)), 1, delay_steps))
    return start


def _horizon_outputs(final: dict, pe_times) -> dict:
    """The run's metrics (:data:`HORIZON_OUTPUTS`) from the accumulator after the last chunk.

    P_e at ``pe_times`` takes ``numpy.interp``'s ends: the last value past the
    run's end, the first before its start.
    """
    at = []
    for i in range(len(PAPER_TIMES)):  # numpy.interp's ends: last value past it, first before
        w = pe_times[i]
        edge = ca.if_else(w >= final["t_last"], final["pe_last"], final["pe_first"])
        at.append(ca.if_else(final["found"][i] > 0, final["pe_at"][i], edge))
    bad = final["diverged"]
    return {
        "diverged_at": ca.if_else(bad < NO_INDEX, bad, -1),
        "max_pe": final["max_pe"],
        "pe_at": ca.vertcat(*at),
        "t_last": final["t_last"],
        "tau_max": final["tau_max"],
        "tau_sumsq": final["tau_sumsq"],
        "final_states": final["final_states"],
        "outside": final["envelope"],
    }


def batch_function(
    controller,
    trajectory_key,
    chunk: int,
    n_chunks: int,
    delay_steps: int,
    batch: int,
    threads: int,
) -> ca.Function:
    """:func:`horizon_function` over ``batch`` runs (one column each), ``threads`` in parallel.

    Named ``<controller>_batch_b<batch>_t<threads>_k<chunk>_c<n_chunks>_m<M>``;
    inputs and outputs as the horizon Function's, with ``batch`` columns.
    """
    one = horizon_function(controller, trajectory_key, chunk, n_chunks, delay_steps)
    mapped = one.map(batch, "thread", threads) if threads > 1 else one.map(batch)
    ins = [ca.MX.sym(name, one.size1_in(name), batch) for name in HORIZON_INPUTS]
    outs = mapped.call(ins)
    return ca.Function(
        f"{controller.key}_batch_b{batch}_t{threads}_k{chunk}_c{n_chunks}_m{delay_steps}",
        ins,
        outs,
        list(HORIZON_INPUTS),
        list(HORIZON_OUTPUTS),
    )
