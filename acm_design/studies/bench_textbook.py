"""The benchmark's baseline step: the same closed loop written the textbook way, built in the run.

``acm-design bench`` counts the SX instructions of one RK4 step of the closed
loop (:func:`acm_design.simulation.closed_loop.step_function`) against this
step, built from the same model and controller in the same run:

* the true arm's (3.1) from the runtime parameters at every right-hand side
  (``forward_dynamics``: the moving bodies lumped at each call), where the
  closed loop lumps them once per chunk (``forward_dynamics_lumped``);
* the controller's Function on ``p_nom`` (its nominal model lumped at each
  call), where the closed loop passes ``bodies_nom`` (``loop_function``);
* the reference evaluated at each of the four stages, where the closed loop
  evaluates it once per distinct stage time (three).

Both count the state update only (``acc_next`` of the step: no recorded
signals), with the delay mode ``none``.
"""

from __future__ import annotations

import casadi as ca

from acm_design.integrators import rk4_step
from acm_design.model.dynamics import build_functions
from acm_design.model.friction import friction_function
from acm_design.simulation.closed_loop import LoopLayout, step_function


def textbook_step(controller, trajectory_fn: ca.Function) -> ca.Function:
    """One RK4 step of the closed loop the textbook way (module doc): ``x_next``.

    Parameters
    ----------
    controller : Controller
        The controller (its ``function``, on ``p_nom``).
    trajectory_fn : casadi.Function
        The reference ``trajectory(t) -> (q_d, qdot_d, qddot_d)``.

    Returns
    -------
    casadi.Function
        ``textbook_step(x, t, h, p_true, friction, p_nom, params) -> x_next``.
    """
    dyn = build_functions(controller.geometry_key, controller.n_params)
    lay = LoopLayout(controller)
    sym = ca.MX.sym
    x, t, h = sym("x", lay.nx), sym("t"), sym("h")
    p_true, p_nom = sym("p_true", controller.n_params), sym("p_nom", controller.n_params)
    friction = sym("friction", 3 * controller.n + 1)
    params = sym("params", lay.parameters.size)
    par = lay.parameters.unpack(params)
    tau_friction = friction_function(controller.n)
    law = controller.function

    def stage(_c, ts, z):
        now = lay.state.unpack(z)
        ref = trajectory_fn(t=ts)  # at every stage (k2 and k3 each evaluate t + h/2)
        args = {"t": ts, "q": now["q"], "qdot": now["qdot"], "p_nom": p_nom, **par}
        args |= {"q_model": now["q"], "qdot_model": now["qdot"]}
        args |= {k: ref[k] for k in ("q_d", "qdot_d", "qddot_d")}
        args |= {s: now[s] for s in controller.states.names}
        out = law.call(args)
        tau_f = tau_friction(qdot=now["qdot"], friction=friction)["tau_f"]
        plant = {"q": now["q"], "qdot": now["qdot"], "tau": out["tau"] - tau_f, "params": p_true}
        deriv = {"q": now["qdot"], "qdot": dyn["forward_dynamics"](**plant)["qddot"]}  # (3.1)
        deriv |= {s: out[f"{s}_dot"] for s in controller.states.names}
        return lay.state.pack_symbolic(deriv)

    x_next = rk4_step(stage, t, x, h)
    names = ["x", "t", "h", "p_true", "friction", "p_nom", "params"]
    return ca.Function(
        "textbook_step", [x, t, h, p_true, friction, p_nom, params], [x_next], names, ["x_next"]
    )


def state_update_instructions(controller, trajectory_fn: ca.Function) -> dict:
    """SX instructions of one RK4 step's state update: the closed loop's and the textbook's.

    Returns
    -------
    dict
        ``closed_loop`` (:func:`~acm_design.simulation.closed_loop.step_function`'s
        ``plain`` variant, its ``acc_next`` only), ``textbook``
        (:func:`textbook_step`) and ``ratio`` (closed loop over textbook).
    """
    plain = step_function(controller, trajectory_fn, "plain")
    ins = [ca.MX.sym(plain.name_in(i), plain.sparsity_in(i)) for i in range(plain.n_in())]
    update = ca.Function("state_update", ins, [plain.call(ins)[plain.index_out("acc_next")]])
    ours = int(update.expand().n_instructions())
    textbook = int(textbook_step(controller, trajectory_fn).expand().n_instructions())
    return {"closed_loop": ours, "textbook": textbook, "ratio": ours / textbook}
