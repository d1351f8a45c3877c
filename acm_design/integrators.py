"""The one fixed-step integrator of the toolkit: classical Runge-Kutta 4.

A pure function on CasADi expressions (and numpy arrays), on the ground floor
of the package so that every stage can use it: the sampled-data controller's
states over a period (:mod:`acm_design.controllers.discrete`) and the closed
loop's and the held-torque arm's steps (:mod:`acm_design.simulation`).
"""

from __future__ import annotations


def rk4_step(stage, t, x, h, k1=None):
    """One classical RK4 step (works on CasADi expressions and numpy arrays).

    ``k1 = f(t, x)``, ``k2 = f(t + h/2, x + h/2 k1)``, ``k3 = f(t + h/2, x + h/2 k2)``,
    ``k4 = f(t + h, x + h k3)``, ``x(t + h) = x + h/6 (k1 + 2 k2 + 2 k3 + k4)``.

    Parameters
    ----------
    stage : callable
        ``stage(c, t_c, x_c)`` -> dx/dt at the stage time ``t_c = t + c h``,
        with ``c`` in {0, 0.5, 1.0} (a delay-differential right-hand side uses
        ``c`` to pick its delayed value).
    t, x : scalar, vector
        Time and state at the start of the step.
    h : scalar
        Step size.
    k1 : vector, optional
        dx/dt at (t, x) if already computed.

    Returns
    -------
    vector
        The state at t + h.
    """
    k1 = stage(0.0, t, x) if k1 is None else k1
    k2 = stage(0.5, t + h / 2, x + h / 2 * k1)
    k3 = stage(0.5, t + h / 2, x + h / 2 * k2)
    k4 = stage(1.0, t + h, x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
