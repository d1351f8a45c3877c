"""The closed loop of any controller as one fixed-step CasADi Function: plant + controller + delay.

The environment's true arm (3.1), driven by a controller of
:mod:`acm_design.controllers` that uses the nominal model, integrated by the
classical fixed-step RK4 (:func:`acm_design.integrators.rk4_step`).
The composer knows a controller only through its interface -- the names and
shapes of its states, parameters and diagnostics and its named Function,
called by name -- so every controller composes the same way.  One step is an
MX Function whose controller, forward dynamics, trajectory and hand position
are calls of their own (SX) Functions, so the generated C holds each of them
once however often RK4 and the delay variants call them (ACM: ~85 kB of C,
~1-1.5 s to compile).  Inlining the step into one SX graph with its common
subexpressions merged was measured: bit-identical results, 0.77x the run time
of a single run and 0.89x in a 2-thread Monte Carlo batch, but ~190 kB of C
and twice the compile time (SL: 6.5 s instead of 1.1 s) -- not adopted.
``K`` steps are chained with ``mapaccum`` into the *chunk* Function that is
generated to C and compiled
(:mod:`acm_design.simulation.codegen`).  Step size, delay, delay mode, model
parameters, the controller's parameters and the initial state are runtime
inputs; only the controller, the trajectory and the chunk length ``K`` are
structural, so one artifact per controller serves every experiment.

The true arm may have joint friction (:mod:`acm_design.model.friction`, not
part of (3.1); the controllers' nominal model never has it): its
coefficients are the runtime input ``friction``, and the arm then obeys
``D(q) qddot + N(q, qdot) + tau_f(qdot) = tau``.  All zeros (mode ``none``)
gives ``tau_f = 0`` exactly, i.e. the frictionless arm to the last bit.

State ``x = [q, qdot, controller states]`` (:class:`LoopLayout`).

Computational time delay T (Section 4: 0.05 s, one sampling period) is a
delay-differential equation solved exactly on the integration grid (method of
steps, T = M h): every step returns its state and derivative, and the runner
(:mod:`acm_design.simulation.simulate`) keeps that history and feeds each step
the grid values at ``t - T`` and ``t + h - T``.  The delayed state at the RK4
stage time ``t + h/2 - T`` is the cubic Hermite interpolant of those two grid
points (fourth-order accurate, like RK4 itself).  Since a chunk of K steps
needs the history up to K steps back, M > K is required (a shorter delay uses a
shorter chunk).  Before t0 the history is the initial state at rest.  Delay
modes (runtime input ``mode``):

* ``none`` (0): no delay.
* ``model`` (1): the controller's model-based terms (N_o, D_o of (3.7); the
  regressor of Slotine-Li) are computed from the state T seconds old; the rest
  of the law (the compensator (3.9)-(3.11), the adaptive laws) acts on the
  current state.
* ``loop`` (2): the whole torque reaches the arm T late: tau(t) is the
  controller's output for the state and reference at t - T.
* ``sampled`` (3): sampled-data control with sampling period T: the
  controller is evaluated at t_k = k T from the state sampled then, its
  torque is held (zero-order hold) until t_k + T and its states advance with
  the held derivatives (forward Euler over a period).  This is not composed
  here: it is the sampled-data loop of :mod:`acm_design.simulation.sampled`
  (the exported C controller's) at rate 1 / T.

Recorded signals (:attr:`LoopLayout.signals`): ``t``, ``q``, ``qdot``,
``e = q_d - q`` (3.10), ``edot``, ``tau``, ``hand_error`` (P_e [mm]), then the
controller's states and diagnostics, all at the start of each step.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import casadi as ca

from acm_design.controllers.base import Controller, Field, Layout
from acm_design.integrators import rk4_step
from acm_design.model.dynamics import build_functions
from acm_design.model.friction import friction_function
from acm_design.model.trajectory_files import reference_function
from acm_design.simulation.delay_mode import DELAY_MODES

STEP_VARIANTS = ("plain", "loop")  # "sampled" runs in acm_design.simulation.sampled


class LoopLayout:
    """The packed vectors of one controller's closed loop (each packs and unpacks itself).

    Attributes
    ----------
    state : Layout
        ``x = [q, qdot, controller states]``.
    signals : Layout
        The per-step signals (module doc).
    parameters : Layout
        The controller's runtime parameters.
    nx, n_accum, n_delayed : int
        Sizes of the state, the accumulator ``[step counter, x]`` and the per-step
        delayed input (state and derivative at t - T and t + h - T, then the last
        sampling instant).
    """

    def __init__(self, controller: Controller):
        n = controller.n
        self.state = Layout(
            [Field("q", n, unit="rad"), Field("qdot", n, unit="rad_s"), *controller.states.fields]
        )
        self.signals = Layout(
            [
                Field("t", 1, unit="s"),
                Field("q", n, unit="rad"),
                Field("qdot", n, unit="rad_s"),
                Field("e", n, unit="rad", doc="e = q_d - q of (3.10)"),
                Field("edot", n, unit="rad_s"),
                Field("tau", n, unit="Nm"),
                Field("hand_error", 1, unit="mm", doc="P_e = |hand(q_d) - hand(q)|"),
                *controller.states.fields,
                *controller.diagnostics.fields,
            ]
        )
        self.parameters = controller.parameters
        self.nx = self.state.size
        self.n_accum = 1 + self.nx
        self.n_delayed = 4 * self.nx + 1


def true_arm_acceleration(dyn, tau_friction, q, qdot, tau, friction, bodies):
    """qddot of the true arm: (3.1) plus its joint friction, ``D qdd + N + tau_f = tau``.

    ``dyn``: the arm's Functions (:func:`~acm_design.model.dynamics.build_functions`),
    ``tau_friction``: :func:`~acm_design.model.friction.friction_function`'s
    (zero in mode none), ``bodies``: the true arm's lumped parameters.
    """
    tau_f = tau_friction(qdot=qdot, friction=friction)["tau_f"]
    plant = {"q": q, "qdot": qdot, "tau": tau - tau_f, "bodies": bodies}
    return dyn["forward_dynamics_lumped"](**plant)["qddot"]  # (3.1)


def step_function(controller: Controller, trajectory_fn: ca.Function, variant: str):
    """One RK4 step of the closed loop (MX Function calling the controller's Function).

    Inputs (by name): ``acc`` (step counter, state), ``delayed`` (state and
    derivative at ``t - T`` and at ``t + h - T``, then the sampling instant),
    ``t0``, ``h``, ``delay``, ``mode``, ``bodies_true`` (the true arm's lumped
    parameters, :func:`~acm_design.model.dynamics.lumped_vector`),
    ``friction`` (the true arm's,
    :func:`~acm_design.model.friction.friction_vector`), ``p_nom`` and
    ``bodies_nom`` (the nominal model's parameters and lumped parameters),
    ``params`` (the controller's, packed by its layout).  Outputs: ``acc_next``, ``signals``
    (at the start of the step) and ``history`` (state and derivative at the
    start of the step).  Variants: ``plain`` (modes ``none`` and ``model``) and
    ``loop`` (the torque is the controller's output at the delayed state).
    """
    if variant not in STEP_VARIANTS:
        raise ValueError(f"step variant {variant!r} unknown")
    dyn = build_functions(controller.geometry_key, controller.n_params)
    lay = LoopLayout(controller)
    ins = _step_inputs(controller, lay, dyn["lumped_parameters"].size1_out(0))
    acc, h = ins["acc"], ins["h"]
    k = acc[0]
    x = acc[1 : 1 + lay.nx]
    t = ins["t0"] + k * h
    references = _stage_references(trajectory_fn, variant, t, h, ins["delay"])
    rhs = _loop_rhs(controller, variant, dyn, lay, ins, references)
    delayed = _delayed_stage_states(ins["delayed"], lay.nx, h)
    f_now, tau_now, out_now = rhs(0.0, x, delayed[0.0])

    def stage(c, ts, z):
        return rhs(c, z, delayed[c])[0]  # ts is the stage time of c

    x_next = rk4_step(stage, t, x, h, k1=f_now)
    acc_next = ca.vertcat(k + 1, x_next)
    ref = references.at[0.0]  # r(t)
    signals = _step_signals(controller, lay, dyn["hand_position"], t, x, ref, tau_now, out_now)
    outputs = [acc_next, signals, ca.vertcat(x, f_now)]
    return ca.Function(
        f"{controller.key}_step_{variant}",
        list(ins.values()),
        outputs,
        list(ins),
        ["acc_next", "signals", "history"],
    )


def _step_inputs(controller: Controller, lay: LoopLayout, n_lumped: int) -> dict:
    """The input symbols of :func:`step_function` by name, in its input order.

    Parameters
    ----------
    controller : Controller
        The controller (joints n, ``n_params``).
    lay : LoopLayout
        Its closed loop's vectors.
    n_lumped : int
        Size of the arm's lumped parameters (``bodies_true``, ``bodies_nom``).

    Returns
    -------
    dict
        ``{name: casadi.MX}``: ``acc``, ``delayed``, ``t0``, ``h``, ``delay``,
        ``mode``, ``bodies_true``, ``friction``, ``p_nom``, ``bodies_nom``, ``params``.
    """
    sym = ca.MX.sym
    ins = {"acc": sym("acc", lay.n_accum), "delayed": sym("delayed", lay.n_delayed)}
    ins.update({name: sym(name) for name in ("t0", "h", "delay", "mode")})
    ins["bodies_true"] = sym("bodies_true", n_lumped)
    ins["friction"] = sym("friction", 3 * controller.n + 1)
    ins["p_nom"] = sym("p_nom", controller.n_params)
    ins["bodies_nom"] = sym("bodies_nom", n_lumped)
    ins["params"] = sym("params", lay.parameters.size)
    return ins


def _delayed_stage_states(delayed_in, nx: int, h) -> dict:
    """The delayed state at each RK4 stage (by c): at t - T, t + h/2 - T and t + h - T.

    ``delayed_in`` is the step's input ``delayed``: the grid values x and
    f = dx/dt at t - T and t + h - T (the method of steps, module doc).  The
    midpoint is their cubic Hermite interpolant, fourth-order accurate like
    RK4 itself.
    """
    x_del0, x_del1, f_del0, f_del1 = (delayed_in[i * nx : (i + 1) * nx] for i in range(4))
    x_delh = 0.5 * (x_del0 + x_del1) + h * (f_del0 - f_del1) / 8
    return {0.0: x_del0, 0.5: x_delh, 1.0: x_del1}


class _StageReferences(NamedTuple):
    """The reference r = (q_d, qdot_d, qddot_d) at the RK4 stage times of one step, by c."""

    times: dict  # t + c h for c = 0, 1/2, 1: the stage times of rk4_step (same expressions)
    at: dict  # r at each (once per distinct time: k2 and k3 share t + h/2)
    late: dict | None  # r T earlier (the loop variant's torque), else None


def _stage_references(trajectory_fn: ca.Function, variant: str, t, h, delay) -> _StageReferences:
    """The reference at the stage times of :func:`~acm_design.integrators.rk4_step`
    from t with step h (and T = ``delay`` earlier for the ``loop`` variant)."""
    stage_times = {0.0: t, 0.5: t + h / 2, 1.0: t + h}
    refs = {c: trajectory_fn(t=ts) for c, ts in stage_times.items()}
    refs_late = None
    if variant == "loop":
        refs_late = {c: trajectory_fn(t=ts - delay) for c, ts in stage_times.items()}
    return _StageReferences(stage_times, refs, refs_late)


def _loop_rhs(controller: Controller, variant: str, dyn, lay: LoopLayout, ins, references):
    """The closed loop's right-hand side at an RK4 stage: ``rhs(c, z, z_delayed)``.

    Parameters
    ----------
    controller : Controller
        The controller (its ``loop_function`` is called by name).
    variant : {"plain", "loop"}
        As :func:`step_function`'s.
    dyn : dict
        The arm's Functions (:func:`~acm_design.model.dynamics.build_functions`).
    lay : LoopLayout
        The closed loop's vectors.
    ins : dict
        The step's input symbols (:func:`_step_inputs`).
    references : _StageReferences
        The reference at the step's stage times.

    Returns
    -------
    callable
        ``rhs(c, z, z_delayed) -> (xdot, tau, out)`` at the stage time of c:
        the packed derivative of the state z, the torque on the arm and the
        controller's outputs by name; ``z_delayed`` is the state T earlier.
    """
    stage_times, refs, refs_late = references
    par = lay.parameters.unpack(ins["params"])
    tau_friction = friction_function(controller.n)
    law = controller.loop_function
    state_names = controller.states.names

    def control(ts, ref, z, z_model) -> dict:
        """The controller's outputs by name at time ts (reference ref), state z, model z_model."""
        now, model = lay.state.unpack(z), lay.state.unpack(z_model)
        args = {
            "t": ts,
            "q": now["q"],
            "qdot": now["qdot"],
            "q_model": model["q"],
            "qdot_model": model["qdot"],
            "q_d": ref["q_d"],
            "qdot_d": ref["qdot_d"],
            "qddot_d": ref["qddot_d"],
            "p_nom": ins["p_nom"],
            "bodies_nom": ins["bodies_nom"],
            **{s: now[s] for s in state_names},
            **par,
        }
        return law.call(args)

    def rhs(c, z, z_delayed):
        now_state = lay.state.unpack(z)
        ts = stage_times[c]
        if variant == "loop":
            out = control(ts, refs[c], z, z)
            late = control(ts - ins["delay"], refs_late[c], z_delayed, z_delayed)
            tau = late["tau"]  # the torque T late
        else:
            model_state = ca.if_else(ins["mode"] == DELAY_MODES["model"], z_delayed, z)
            out = control(ts, refs[c], z, model_state)
            tau = out["tau"]
        q, qdot = now_state["q"], now_state["qdot"]
        qdd = true_arm_acceleration(
            dyn, tau_friction, q, qdot, tau, ins["friction"], ins["bodies_true"]
        )
        deriv = {"q": qdot, "qdot": qdd}
        deriv.update({s: out[f"{s}_dot"] for s in state_names})
        return lay.state.pack_symbolic(deriv), tau, out

    return rhs


def _step_signals(controller: Controller, lay: LoopLayout, hand, t, x, ref, tau, out):
    """The recorded signals at the start of a step, packed (:attr:`LoopLayout.signals`).

    ``hand``: the arm's hand position Function, ``ref``: the reference at t,
    ``tau`` and ``out``: the torque on the arm and the controller's outputs at t.
    """
    now = lay.state.unpack(x)
    signals = {
        "t": t,
        "q": now["q"],
        "qdot": now["qdot"],
        "e": ref["q_d"] - now["q"],  # (3.10)
        "edot": ref["qdot_d"] - now["qdot"],
        "tau": tau,
        "hand_error": 1000 * ca.norm_2(hand(ref["q_d"]) - hand(now["q"])),  # mm
        **{s: now[s] for s in controller.states.names},
        **{d: out[d] for d in controller.diagnostics.names},
    }
    return lay.signals.pack_symbolic(signals)


@lru_cache(maxsize=16)
def chunk_function(controller: Controller, trajectory_key, chunk: int) -> ca.Function:
    """Up to ``chunk`` closed-loop steps of one controller as one Function (``mapaccum``).

    ``trajectory_key`` is the :meth:`key` of the
    reference; the trajectory is built into the code.  Inputs ``acc``,
    ``delayed`` (one column per step), ``live`` (one entry per step: 1 runs
    the step, 0 leaves the state as it is and records zeros), ``t0``, ``h``,
    ``delay``, ``mode``, ``p_true``, ``friction``, ``p_nom``, ``params`` (as
    :func:`step_function`, with the parameter vectors in the runtime layout:
    their lumped parameters are computed here, once per chunk); outputs
    ``acc_next`` (after the chunk), ``signals`` and ``history`` (one column per
    step).  Named ``<controller>_loop_k<chunk>``.

    With ``live`` a run can take fewer steps per call than ``chunk`` (a delay
    of M <= chunk steps needs M - 1 at most, the method of steps) from the
    same compiled library: an idle step is a branch that copies the state,
    not a step computed and thrown away -- but each call still pays for all
    ``chunk`` steps' inputs and dispatch, so a run with a delay of a few steps
    takes about twice or three times as long as with a library of its own
    length would (no compile for any delay instead).  ``live`` defaults to 1.
    """
    traj = reference_function(trajectory_key)
    plain, looped = (step_function(controller, traj, v) for v in STEP_VARIANTS)
    step_ins = [ca.MX.sym(plain.name_in(i), plain.sparsity_in(i)) for i in range(plain.n_in())]
    acc_in = step_ins[plain.index_in("acc")]
    idle = ca.Function(  # a step not taken: the state as it is, nothing recorded
        f"{controller.key}_idle",
        step_ins,
        [
            acc_in,
            ca.MX.zeros(plain.sparsity_out("signals")),
            ca.MX.zeros(plain.sparsity_out("history")),
        ],
        plain.name_in(),
        plain.name_out(),
    )
    # evaluate only the branch taken: the delay mode's (the loop branch costs twice as much),
    # or none for an idle step
    switch = ca.Function.conditional(f"{controller.key}_switch", [plain, looped], idle)
    live = ca.MX.sym("live")
    is_loop = step_ins[plain.index_in("mode")] == DELAY_MODES["loop"]
    branch = ca.if_else(live, is_loop, len(STEP_VARIANTS))  # 0 plain, 1 loop, 2 idle
    step = ca.Function(
        f"{controller.key}_step_any",
        [*step_ins, live],
        switch(branch, *step_ins),
        [*plain.name_in(), "live"],
        plain.name_out(),
    )
    acc_map = step.mapaccum(f"{controller.key}_steps", chunk, [0], [0])

    sym = ca.MX.sym
    n_p = controller.n_params
    ins = {
        "acc": sym("acc", plain.sparsity_in("acc")),
        "delayed": sym("delayed", plain.sparsity_in("delayed").size1(), chunk),
        "live": sym("live", 1, chunk),
        **{name: sym(name) for name in ("t0", "h", "delay", "mode")},
        "p_true": sym("p_true", n_p),
        "friction": sym("friction", plain.sparsity_in("friction")),
        "p_nom": sym("p_nom", n_p),
        "params": sym("params", plain.sparsity_in("params")),
    }
    lumped = build_functions(controller.geometry_key, n_p)["lumped_parameters"]
    per_step = {
        **{k: v for k, v in ins.items() if k not in ("acc", "delayed", "live", "p_true")},
        "bodies_true": lumped(params=ins["p_true"])["bodies"],
        "bodies_nom": lumped(params=ins["p_nom"])["bodies"],
    }
    args = {k: ca.repmat(v, 1, chunk) for k, v in per_step.items()}
    mapped = {"acc": ins["acc"], "delayed": ins["delayed"], "live": ins["live"]}
    out = acc_map.call({**mapped, **args})
    # dense outputs: the runner binds them to dense buffers (a structural zero, e.g. a
    # parameter the dynamics never see, would otherwise shift every later entry)
    acc_last = ca.densify(out["acc_next"][:, -1])
    return ca.Function(
        f"{controller.key}_loop_k{chunk}",
        list(ins.values()),
        [acc_last, ca.densify(out["signals"]), ca.densify(out["history"])],
        list(ins),
        ["acc_next", "signals", "history"],
        {"default_in": [1.0 if name == "live" else 0.0 for name in ins]},  # every step runs
    )
