"""Simulated trajectories against the guarantees of Theorem 2.1.

For an ACM run, ``x(t) = [e, edot, x_f]`` and ``theta_tilde = theta_hat - theta``
(theta of Lemma 3.2 for the run's environment) must stay inside the envelopes
(2.17)-(2.18).  :func:`theorem_check` computes both sides.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acm_design.analysis.bounds import TheoremBounds, envelope, theorem_bounds
from acm_design.analysis.environments import UncertaintyStore
from acm_design.analysis.uncertainty import (
    UncertaintyConstants,
)
from acm_design.controllers.base import ESTIMATE_STATE, FILTER_STATE


@dataclass(frozen=True)
class TheoremCheck:
    """Simulated norms and the envelopes of Theorem 2.1 for one run.

    Attributes
    ----------
    t : ndarray
        Times [s].
    x_norm, theta_error_norm : ndarray
        ||x(t)|| and ||theta_hat(t) - theta||.
    x_bound, theta_bound : ndarray
        (2.17) and (2.18) at those times.
    constants : UncertaintyConstants
        c, theta of the environment.
    bounds : TheoremBounds
        d0, d1, d2, mu.
    holds : bool
        Both norms stay inside their envelopes.
    conservatism : float
        min over t of x_bound / x_norm (how many times the bound exceeds the worst error).
    """

    t: np.ndarray
    x_norm: np.ndarray
    theta_error_norm: np.ndarray
    x_bound: np.ndarray
    theta_bound: np.ndarray
    constants: UncertaintyConstants
    bounds: TheoremBounds
    holds: bool
    conservatism: float


def theorem_check(
    simulator, experiment, result, adaptive=None, store=None, design=None
) -> TheoremCheck:
    """Check a stable ACM run against (2.17)-(2.18).

    The uncertainty constants are those of the run's environment over the
    design's search box (the same rule as the analysis:
    :class:`~acm_design.analysis.environments.UncertaintyStore`), and P is the
    one the run used (its run spec's parameter).

    Parameters
    ----------
    simulator : Simulator
        The simulator that ran it (design, models, trajectory).
    experiment : Experiment or str
        The run's experiment (its environment gives theta).
    result : SimResult
        The run.
    adaptive : AdaptiveParameters, optional
        The design set used (default: the simulator's).
    store : UncertaintyStore, optional
        Constants already computed (e.g. by the report's analysis).
    design : Design, optional
        The design the run used (default: the simulator's).
    """
    if isinstance(experiment, str):
        experiment = simulator.suite.get(experiment)
    design = design or simulator.design
    a = adaptive or design.adaptive
    spec = simulator.spec(experiment, adaptive=a, design=design)
    true, nominal = simulator.models(experiment, design)
    store = store or UncertaintyStore()
    unc = store.constants(true, nominal, design.settings, simulator.trajectory)
    P = np.asarray(spec.parameters["P"])  # the P the run used, (2.5)
    lambda_min_P = float(np.linalg.eigvalsh(P).min())
    lambda_min_PinvQ = float(np.linalg.eigvals(np.linalg.solve(P, a.Q)).real.min())
    b = theorem_bounds(a.eps, a.leakage, a.L, lambda_min_P, lambda_min_PinvQ, unc.c, unc.theta)
    sig = result.signals
    t = sig["t"][0]
    x = np.vstack([sig["e"], sig["edot"], sig[FILTER_STATE]])  # x of (3.16)
    x_norm = np.linalg.norm(x, axis=0)
    th_err = np.linalg.norm(sig[ESTIMATE_STATE] - unc.theta[:, None], axis=0)
    z0 = float(np.hypot(x_norm[0], th_err[0]))
    xb = envelope(b.d1, b.d0, b.mu, z0, t, t[0])  # (2.17)
    tb = envelope(b.d2, b.d0, b.mu, z0, t, t[0])  # (2.18)
    holds = bool(np.all(x_norm <= xb) and np.all(th_err <= tb))
    ratio = float(np.min(xb / np.maximum(x_norm, 1e-300)))
    return TheoremCheck(t, x_norm, th_err, xb, tb, unc, b, holds, ratio)
