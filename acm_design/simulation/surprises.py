"""Results that surprise, explained in one sentence with a pointer to the docs.

Two results look wrong at first sight and are not:

* a run diverges although every check of the analysis passes
  (:func:`why_unstable`): the checks are Theorem 2.1's, about the
  continuous-time loop of its assumptions; a method without that guarantee, a
  delay or a friction outside the model (3.1), or the fixed-step RK4 on a loop
  made stiff by the saturation boundary layer of (2.9)-(2.10) are outside it;
* the envelope (2.17) stays far above the simulated error (:func:`why_envelope_far`):
  it is a worst case over every arm the uncertainty constants admit.

Each sentence ends with ``see docs/<page>.md#<anchor>`` (:data:`DOCS`), where the
choice is explained at length.
"""

from __future__ import annotations

import numpy as np

#: where each explanation is written at length (README's reference pages)
DOCS = {
    "stiff": "docs/choices.md#gamma--0-and-the-saturation-boundary-layer",
    "cover": "docs/choices.md#what-the-checks-cover",
    "envelope": "docs/choices.md#when-the-envelope-is-far-above-the-error",
}
#: RK4's stability interval on the negative real axis: h |lambda| <= 2.785 (about 2.7853)
RK4_LIMIT = 2.785
#: a diverging run is re-run once with the step divided by this (finer: stable or later)
FINER = 5
#: the envelope's ratio to the simulated ||x|| above which it is explained
FAR_ABOVE = 10.0


def _see(key: str) -> str:
    return f"see {DOCS[key]}"


def why_unstable(sim, experiment, result, design=None) -> str | None:
    """Why a run diverged although its design passes every check (None: it did not diverge).

    Call it for a design whose analysis passes.  Outside Theorem 2.1 -- a method
    without the guarantee, a computational delay, friction in the true arm -- the
    sentence says so.  Inside it, the run is re-run at h / :data:`FINER`: a loop
    that is stable there, or diverges later, is stiff for RK4 at h (the robust
    term's gain inside its boundary layer is reported against RK4's limit), not
    unstable.

    Parameters
    ----------
    sim : Simulator
        The simulator that ran it.
    experiment : str or Experiment
        The run's experiment.
    result : SimResult
        The run.
    design : Design, optional
        The design it ran (default: the simulator's).
    """
    if result.metrics is not None:
        return None
    exp = sim.suite.get(experiment) if isinstance(experiment, str) else experiment
    design = design or sim.design
    at = f"{exp.name} diverges (t = {result.unstable_at:.4g} s) although every check passes"
    if not sim.controller(exp.method).theorem_2_1:
        return (
            f"{at}: the checks are of Theorem 2.1, the guarantee of {sim.suite.proposed}, and "
            f"{exp.method} has none ({_see('cover')})"
        )
    if result.delay_mode != "none":
        return (
            f"{at}: its computational delay (T = {sim.suite.delay_seconds:g} s, delay mode "
            f"{result.delay_mode}) is outside Theorem 2.1, whose loop acts at once "
            f"({_see('cover')})"
        )
    if sim.settings.friction != "none":
        return (
            f"{at}: the true arm's friction ({sim.settings.friction}) is outside the model (3.1) "
            f"Theorem 2.1's constants bound ({_see('cover')})"
        )
    h = sim.settings.step
    finer = sim.run(exp, design=design, step=h / FINER)
    later = finer.metrics is not None or finer.unstable_at > result.unstable_at * (1 + 1e-9)
    if not later:
        return (
            f"{at}, and at h/{FINER} too (t = {finer.unstable_at:.4g} s): the step is not the "
            f"cause; the checks sample the worst cases over the search box and bound the "
            f"continuous-time loop ({_see('cover')})"
        )
    finer_text = (
        f"at h/{FINER} it is stable"
        if finer.metrics is not None
        else f"at h/{FINER} it diverges later (t = {finer.unstable_at:.4g} s)"
    )
    crossed = stiff_layer_time(sim, exp, design, result)
    layer = (
        ""
        if crossed is None
        else "inside the saturation boundary layer of (2.9)-(2.10) the robust term is the linear "
        f"feedback u = -(rho^2/eps) B^T P x, and h times its gain passed RK4's stability limit "
        f"{RK4_LIMIT:g} at t = {crossed:.4g} s, after which the steps chatter across the layer "
        "and the adaptive law (2.7) drives rho up; "
    )
    return (
        f"{at}: the loop is stiff for RK4 at h = {h:g} s (Theorem 2.1 is about the "
        f"continuous-time loop) -- {layer}{finer_text}; "
        "a smaller --L slows rho, --gamma or --filter-pole moving A's slowest pole left shrinks "
        f"P, a larger --eps widens the layer, a smaller --step follows it ({_see('stiff')})"
    )


def stiff_layer_time(sim, exp, design, result) -> float | None:
    """The first time [s] at which h rho^2 lambda_M(B^T P B) / eps -- h times the robust
    term's gain inside its boundary layer -- exceeds :data:`RK4_LIMIT` (None: never, or no
    rho among the run's signals)."""
    rho = result.signals.get("rho")
    if rho is None or not np.size(rho):
        return None
    n = design.gains.n
    P = np.asarray(sim.spec(exp, design=design).parameters["P"])  # the P the run used (2.5)
    bpb = float(np.linalg.eigvalsh(P[n : 2 * n, n : 2 * n]).max())  # B = [0; I; 0]
    hg = sim.settings.step * np.asarray(rho, float).ravel() ** 2 * bpb / design.adaptive.eps
    over = np.flatnonzero(hg > RK4_LIMIT)
    return None if over.size == 0 else float(np.asarray(result.signals["t"]).ravel()[over[0]])


def why_envelope_far(bounds, max_x: float, leakage: float, c: float, theta, where: str):
    """Why the envelope (2.17) stays far above the simulated ||x||: its ultimate bound d1 is
    more than :data:`FAR_ABOVE` times the simulated max ||x|| (else None).

    Parameters
    ----------
    bounds : TheoremBounds
        The run's constants of Theorem 2.1.
    max_x : float
        The simulated max ||x(t)||.
    leakage : float
        lambda of (2.7).
    c : float
        c of Assumption 3.1 (the run's environment).
    theta : array_like
        theta of Lemma 3.2 (the run's environment).
    where : str
        The run (``ACM/L``).
    """
    if bounds is None or not max_x > 0 or not bounds.d1 > FAR_ABOVE * max_x:
        return None
    b = bounds
    lambda_min_P = b.eps_bar / (b.mu * b.d1**2)  # (2.15): d1 = sqrt(eps_bar / (mu lambda_m(P)))
    th2 = float(np.dot(theta, theta))
    share = c * leakage * th2 / (2 * b.l_min) / b.eps_bar  # of eps_bar (2.13)
    return (
        f"The ultimate bound d1 = {b.d1:.4g} of the envelope (2.17) is {b.d1 / max_x:.3g} times "
        f"the simulated max ||x|| of {where} because it is a worst case: d1 = sqrt(eps_bar / "
        f"(mu lambda_m(P))) of (2.15) holds for every arm the constants c and theta admit, here "
        f"with lambda_m(P) = {lambda_min_P:.3g} and eps_bar = {b.eps_bar:.3g}, {share:.0%} of it "
        f"the leakage term lambda ||theta||^2 / (2 lambda_m(L)) of (2.13); analyze --optimize-Q "
        f"chooses the Q of (2.5) with the smallest d1, a smaller --leakage or a larger --L "
        f"shrinks eps_bar ({_see('envelope')})"
    )
