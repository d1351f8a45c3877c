"""Any controller as a sampled-data (discrete-time) controller: one pure step Function.

A real-time target runs the controller at a fixed sampling period T from the
measured joint state and holds the torque until the next sample (zero-order
hold).  :func:`discrete_step` turns any :class:`~acm_design.controllers.base.Controller`
into that implementation -- one named ``ca.Function`` -- used both by the
exported C library (:mod:`acm_design.outputs.export_c`) and by the Python
sampled-data simulation, so the two are the same equations.

At the sampling instant ``t_k = t`` with the sampled arm state ``q_k = q(t_k)``,
``qdot_k = qdot(t_k)`` and the packed controller state ``x_k`` (the
controller's states in the order of ``controller.states``; e.g. the ACM's
``[x_f; theta_hat]`` of (3.11), (2.7)), write the controller's law as

``tau, xdot = law(t, x, q, qdot, r(t))``,  ``r(t) = (q_d, qdot_d, qddot_d)(t)``,

with the model terms (N_o, D_o of (3.7); the regressor of Slotine-Li)
evaluated at the sampled state too (``q_model = q_k``, ``qdot_model = qdot_k``).
The step returns

* ``tau = tau(t_k, x_k, q_k, qdot_k, r(t_k))`` -- the torque held on
  ``[t_k, t_k + T)`` (zero-order hold);
* ``state_next = x_{k+1}``, the controller state at ``t_k + T``, from the
  controller-state ODE ``xdot = f(t, x) = xdot(t, x, q_k, qdot_k, r(t))`` with
  the arm state **held at its sample** over the period:

  - ``"euler"`` (forward Euler): ``x_{k+1} = x_k + T f(t_k, x_k)``.  This is
    what the ``sampled`` delay mode of
    :mod:`acm_design.simulation.closed_loop` integrates (held derivatives);
  - ``"rk4"`` (classical Runge-Kutta 4 over one period):
    ``k1 = f(t_k, x_k)``, ``k2 = f(t_k + T/2, x_k + T/2 k1)``,
    ``k3 = f(t_k + T/2, x_k + T/2 k2)``, ``k4 = f(t_k + T, x_k + T k3)``,
    ``x_{k+1} = x_k + T/6 (k1 + 2 k2 + 2 k3 + k4)``; with the embedded
    trajectory the reference is evaluated at the stage times ``t_k``,
    ``t_k + T/2``, ``t_k + T``; with ``trajectory="input"`` it is the given
    sample, held over the period like q and qdot;

* the controller's diagnostics (e.g. u of (2.6) and rho of (2.4) for the ACM)
  at ``(t_k, x_k)``.

The controller's parameters (gains, P of (2.5)) and the nominal model's
parameter vector are either inputs (``params``, ``p_nom``: one compiled
artifact serves every design) or constants baked into the graph (the exported
C code).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from acm_design.controllers.base import Controller
from acm_design.errors import InputError
from acm_design.integrators import rk4_step
from acm_design.options import DISCRETIZATION, EXPORT_TRAJECTORY

DISCRETIZATIONS = DISCRETIZATION.choices  # declared once (acm_design.options)
TRAJECTORY_MODES = EXPORT_TRAJECTORY.choices
REFERENCE_NAMES = ("q_d", "qdot_d", "qddot_d")


def discrete_step(
    controller: Controller,
    trajectory_fn: ca.Function | None,
    sample_time: float,
    discretization: str = "euler",
    values: dict | None = None,
    p_nom=None,
    trajectory: str = "embedded",
    name: str | None = None,
) -> ca.Function:
    """The sampled-data controller: one period of ``controller`` as a named Function.

    Parameters
    ----------
    controller : Controller
        Any controller of :mod:`acm_design.controllers` (its ``.function`` is
        called by name, once per stage).
    trajectory_fn : casadi.Function or None
        ``trajectory(t) -> (q_d, qdot_d, qddot_d)``
        (:meth:`acm_design.model.trajectory.Trajectory.function`); needed with
        ``trajectory="embedded"``, ignored with ``"input"``.
    sample_time : float or None
        Sampling period T [s] (> 0, finite); None makes ``T`` an input (after
        the reference inputs), so that one compiled Function serves every rate.
    discretization : {"euler", "rk4"}
        How the controller's states advance over a period (module doc).
    values : dict, optional
        The controller's parameters by name (``RunSpec.parameters``; P of (2.5)
        included).  Given together with ``p_nom``, both are baked in as constants.
    p_nom : array_like, optional
        The nominal model's parameter vector (``RunSpec.p_nom``), baked in with ``values``.
    trajectory : {"embedded", "input"}
        ``embedded``: the reference r(t) is computed inside from ``t``;
        ``input``: ``q_d``, ``qdot_d``, ``qddot_d`` at ``t_k`` are inputs.
    name : str, optional
        Name of the Function (default ``<controller.key>_discrete``; the C
        symbol when it is generated).

    Returns
    -------
    casadi.Function
        Inputs by name, in this order: ``state`` (``controller.states.size``;
        the controller's states packed by ``controller.states``), ``t`` [s],
        ``q`` [rad], ``qdot`` [rad/s], then with ``trajectory="input"``
        ``q_d`` [rad], ``qdot_d`` [rad/s], ``qddot_d`` [rad/s^2], then unless
        baked ``params`` (``controller.parameters.size``, packed by
        ``controller.parameters``) and ``p_nom`` (``controller.n_params``).
        Outputs (all structurally dense): ``tau`` [N m] (held for one period),
        ``state_next`` (packed like ``state``) and every diagnostic of
        ``controller.diagnostics`` by its name (at the sample).

    Raises
    ------
    InputError
        ``sample_time`` not positive and finite, an unknown discretization or
        trajectory mode, ``values`` without ``p_nom`` (or the reverse), a
        missing trajectory Function, wrong parameter shapes.
    """
    period = _check_arguments(
        controller, trajectory_fn, sample_time, discretization, values, p_nom, trajectory
    )
    ins = _inputs(controller, trajectory, sample_time is None, values is None)
    T = ins["T"] if period is None else period  # the sampling period
    params, nominal = _parameters(controller, ins, values, p_nom)
    control = _held_law(controller, trajectory_fn, trajectory, ins, params, nominal)
    t, x = ins["t"], ins["state"]
    now = control(t, x)
    x_next = _next_state(controller, control, now, t, x, T, discretization)
    outs = {"tau": now["tau"], "state_next": x_next}
    outs.update({d: now[d] for d in controller.diagnostics.names})
    return ca.Function(
        name or f"{controller.key}_discrete",
        list(ins.values()),
        [ca.densify(v) for v in outs.values()],  # dense: C and buffer callers index every entry
        list(ins),
        list(outs),
    )


def _check_arguments(
    controller, trajectory_fn, sample_time, discretization, values, p_nom, trajectory
) -> float | None:
    """Refuse the arguments of :func:`discrete_step` that cannot make a step (module doc).

    Returns
    -------
    float or None
        The sampling period T [s]; None when ``sample_time`` is None (T an input).

    Raises
    ------
    InputError
        As :func:`discrete_step`'s (the parameters' shapes are checked by
        :func:`_parameters`).
    ValueError
        A diagnostic of the controller named like an output.
    """
    if sample_time is None:  # T an input (one compiled artifact serves every rate)
        _check_choice_and_period(1.0, discretization, trajectory)
        period = None
    else:
        period = _check_choice_and_period(sample_time, discretization, trajectory)
    if (values is None) != (p_nom is None):
        raise InputError("discrete step: give both values and p_nom to bake them in, or neither")
    if trajectory == "embedded" and trajectory_fn is None:
        raise InputError("discrete step: trajectory='embedded' needs the trajectory Function")
    clash = {"tau", "state_next"} & set(controller.diagnostics.names)
    if clash:
        raise ValueError(f"{controller.key}: diagnostics named {sorted(clash)} clash with outputs")
    return period


def _inputs(controller: Controller, trajectory: str, period_input: bool, free: bool) -> dict:
    """The step's input symbols by name, in the order of :func:`discrete_step`'s inputs.

    Parameters
    ----------
    controller : Controller
        The controller (sizes of its states and parameters, joints n).
    trajectory : {"embedded", "input"}
        ``input`` adds the reference samples ``q_d``, ``qdot_d``, ``qddot_d``.
    period_input : bool
        Whether the sampling period ``T`` is an input.
    free : bool
        Whether ``params`` and ``p_nom`` are inputs (not baked in).

    Returns
    -------
    dict
        ``{name: casadi.MX}``.
    """
    n, n_p = controller.n, controller.n_params
    sym = ca.MX.sym
    ins = {
        "state": sym("state", controller.states.size),
        "t": sym("t"),
        "q": sym("q", n),
        "qdot": sym("qdot", n),
    }
    if trajectory == "input":
        ins.update({r: sym(r, n) for r in REFERENCE_NAMES})
    if period_input:
        ins["T"] = sym("T")
    if free:
        ins["params"] = sym("params", controller.parameters.size)
        ins["p_nom"] = sym("p_nom", n_p)
    return ins


def _parameters(controller: Controller, ins: dict, values, p_nom) -> tuple:
    """The controller's packed parameters and the nominal model's: inputs, or baked constants.

    Parameters
    ----------
    controller : Controller
        The controller (its parameter layout, ``n_params``).
    ins : dict
        The step's input symbols (:func:`_inputs`).
    values : dict or None
        The controller's parameters by name (P of (2.5) included) to bake in;
        None: the inputs ``params`` and ``p_nom``.
    p_nom : array_like or None
        The nominal model's parameter vector to bake in with ``values``.

    Returns
    -------
    tuple
        ``(params, nominal)``: casadi.MX inputs or casadi.DM constants.

    Raises
    ------
    InputError
        Parameters that do not fit the controller's layout, or a ``p_nom`` of
        the wrong size or not finite.
    """
    if values is None:
        return ins["params"], ins["p_nom"]
    n_p = controller.n_params
    try:
        params = ca.DM(controller.parameters.pack(values))
    except ValueError as exc:
        raise InputError(f"discrete step: parameters of {controller.name}: {exc}") from None
    nominal = np.asarray(p_nom, dtype=float).ravel()
    if nominal.size != n_p or not np.all(np.isfinite(nominal)):
        raise InputError(f"discrete step: p_nom must be {n_p} finite numbers")
    return params, ca.DM(nominal)


def _held_law(controller: Controller, trajectory_fn, trajectory: str, ins, params, nominal):
    """The controller's law with the arm state held at its sample: ``control(t, x) -> outputs``.

    Parameters
    ----------
    controller : Controller
        The controller (its ``.function`` is called by name).
    trajectory_fn : casadi.Function or None
        ``trajectory(t) -> (q_d, qdot_d, qddot_d)`` (``trajectory="embedded"``).
    trajectory : {"embedded", "input"}
        ``embedded``: r(t) at the stage time; ``input``: the sample ``r(t_k)``,
        held over the period like q and qdot.
    ins : dict
        The step's input symbols (:func:`_inputs`).
    params, nominal : casadi.MX or casadi.DM
        The controller's packed parameters and p_nom (:func:`_parameters`).

    Returns
    -------
    callable
        ``control(ts, x)``: the law's outputs by name,
        ``law(ts, x, q_k, qdot_k, r(ts))`` with the model terms (N_o, D_o of
        (3.7)) at the sampled state too.
    """
    par = controller.parameters.unpack(params)
    law = controller.function

    def reference(ts):
        if trajectory == "input":
            return {r: ins[r] for r in REFERENCE_NAMES}
        return trajectory_fn.call({"t": ts})

    def control(ts, x):
        """The law's outputs by name at time ts and controller state x (arm state held)."""
        ref = reference(ts)
        args = {
            "t": ts,
            "q": ins["q"],
            "qdot": ins["qdot"],
            "q_model": ins["q"],  # the model terms at the sampled state
            "qdot_model": ins["qdot"],
            "q_d": ref["q_d"],
            "qdot_d": ref["qdot_d"],
            "qddot_d": ref["qddot_d"],
            "p_nom": nominal,
            **controller.states.unpack(x),
            **par,
        }
        return law.call(args)

    return control


def _next_state(controller: Controller, control, now: dict, t, x, T, discretization: str):
    """x_{k+1}: the controller's states after one period, the arm state held (module doc).

    Parameters
    ----------
    controller : Controller
        The controller (the names of its states).
    control : callable
        ``control(ts, x)`` of :func:`_held_law`.
    now : dict
        ``control(t_k, x_k)``, the law's outputs at the sample.
    t, x : casadi.MX
        t_k and x_k.
    T : float or casadi.MX
        The sampling period.
    discretization : {"euler", "rk4"}
        ``euler``: ``x_k + T f(t_k, x_k)``; ``rk4``: classical RK4 over the period.

    Returns
    -------
    casadi.MX
        ``x_{k+1}`` (``x_k`` for a stateless law).
    """

    def rate(out):
        """Packed xdot of the controller's states (empty for a stateless law)."""
        return ca.vertcat(*[ca.vec(out[f"{s}_dot"]) for s in controller.states.names])

    k1 = rate(now)
    if not controller.states.names:
        return x
    if discretization == "euler":
        return x + T * k1  # x_{k+1} = x_k + T f(t_k, x_k)
    return rk4_step(lambda _c, ts, z: rate(control(ts, z)), t, x, T, k1=k1)


def _check_choice_and_period(sample_time, discretization, trajectory) -> float:
    if discretization not in DISCRETIZATIONS:
        raise InputError(
            f"discretization {discretization!r} unknown (known: {', '.join(DISCRETIZATIONS)})"
        )
    if trajectory not in TRAJECTORY_MODES:
        raise InputError(
            f"trajectory mode {trajectory!r} unknown (known: {', '.join(TRAJECTORY_MODES)})"
        )
    if (
        isinstance(sample_time, bool)
        or not isinstance(sample_time, (int, float, np.integer, np.floating))
        or not math.isfinite(sample_time)
        or sample_time <= 0
    ):
        raise InputError(f"sample time = {sample_time!r}: must be a finite number of seconds > 0")
    return float(sample_time)
