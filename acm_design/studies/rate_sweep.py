"""Which sampling rate a design tolerates: ``acm-design rate-sweep``.

For each method and each rate, the experiment is run as a sampled-data loop
(:mod:`acm_design.simulation.sampled`: the controller every 1/rate s from the
sampled state, its torque held) and compared with the continuous-time run:
max P_e, stability, and the slowest rate at which the method stays stable
and within :data:`TOLERANCE` of its continuous max P_e.  The paper's
"computational time-delay ... 0.05-second, which coincides with the sampling
period" is the rate 20 Hz.

:func:`rate_sweep` computes (data); its text and figure are
:mod:`acm_design.outputs.rate_sweep`'s.
"""

from __future__ import annotations

from dataclasses import dataclass

from acm_design.files import JsonDocument
from acm_design.limits import number_list
from acm_design.simulation.sampled import refuse_delayed, sample_steps
from acm_design.simulation.verdict import judged_row

DEFAULT_RATES = (20.0, 50.0, 100.0, 200.0, 500.0, 1000.0, 2000.0)
TOLERANCE = 0.10  # within 10 % of the continuous design's max P_e


@dataclass(frozen=True)
class RateSweep(JsonDocument):
    """The sampling-rate study: :func:`rate_sweep`'s result (the ``--json`` document).

    Attributes
    ----------
    environment : str
        The environment every run uses.
    rates : list of float
        The controller's sampling rates tested [Hz], in the order run.
    discretization : str
        How the sampled-data controller's states advance over a period
        (``euler`` or ``rk4``).
    tolerance : float
        The relative excess of max P_e over the continuous run still counted
        as close [-] (:data:`TOLERANCE`: 0.10, 10 %).
    methods : dict
        Method -> ``continuous_status``, ``continuous_max_pe`` (max P_e of the
        continuous-time run [mm]; None when unstable), ``runs`` (one per rate:
        ``rate_hz`` [Hz], ``status``, ``verdict`` with its ``margin`` and
        ``amplification`` (:mod:`acm_design.simulation.verdict`),
        ``unstable_at`` [s], ``max_pe`` [mm], ``relative`` to the continuous
        [-]; figures only for a stable verdict), ``slowest_stable_hz`` and
        ``slowest_within_tolerance_hz`` [Hz] (None when no tested rate
        qualifies), ``marginal_hz`` (rates at the edge of stability [Hz]).
    """

    environment: str
    rates: list
    discretization: str
    tolerance: float
    methods: dict


def parse_rates(text: str | None, step: float) -> tuple[float, ...]:
    """``"50,100,1000"`` -> rates [Hz], each period a whole number of steps (one-line errors)."""
    rates = DEFAULT_RATES if text is None else number_list(text, "--rates", "rates [Hz]")
    for rate in rates:
        sample_steps(rate, step, "--rates")
    return tuple(sorted(set(rates)))


def rate_sweep_jobs(sim, environment: str, methods, rates, discretization: str = "euler"):
    """``(key, build)`` of the compiled Functions :func:`rate_sweep` runs (same arguments).

    For :meth:`~acm_design.simulation.codegen.ArtifactStore.prefetch`.
    """
    if sim.suite.get(f"{sim.suite.proposed}/{environment}").environment.delay:
        return []  # rate_sweep refuses it
    jobs = []
    for method in sim.suite.check_methods(methods):
        name = f"{method}/{environment}"
        jobs += sim.jobs(name)
        for rate in rates:
            jobs += sim.jobs(name, sample_rate=rate, discretization=discretization)
    return jobs


def rate_sweep(sim, environment: str, methods, rates, discretization: str = "euler") -> RateSweep:
    """Max P_e and stability of ``METHOD/environment`` at every rate, beside the continuous run.

    Parameters
    ----------
    sim : Simulator
        Design, experiments file and settings.
    environment : str
        The environment's name (one without the delay).
    methods : sequence of str
        The methods run.
    rates : sequence of float
        Sampling rates [Hz].
    discretization : str
        ``euler`` or ``rk4``: how the controller's states advance over a period.

    Returns
    -------
    RateSweep
        Per method the continuous run and one run per rate, and the slowest
        rates that qualify.
    """
    per_method = {}
    env = sim.suite.get(f"{sim.suite.proposed}/{environment}").environment
    if env.delay:  # every run would be refused after the continuous one
        without = [e.name for e in sim.suite.environments.values() if not e.delay]
        refuse_delayed(f"rate-sweep of {environment}", sim.suite.delay_seconds, without)
    for method in sim.suite.check_methods(methods):
        name = f"{method}/{environment}"
        continuous = sim.run(name)
        ref = None if continuous.metrics is None else continuous.metrics.max_pe
        runs = []
        for rate in rates:
            res, verdict = sim.judge(name, sample_rate=rate, discretization=discretization)
            runs.append(judged_row({"rate_hz": rate}, res, verdict, ref, "relative"))
        stable = [r["rate_hz"] for r in runs if r["verdict"] == "stable"]
        close = [
            r["rate_hz"]
            for r in runs
            if r["relative"] is not None and r["relative"] <= 1 + TOLERANCE
        ]
        per_method[method] = {
            "continuous_status": continuous.status,
            "continuous_max_pe": ref,
            "runs": runs,
            "slowest_stable_hz": min(stable) if stable else None,
            "slowest_within_tolerance_hz": _slowest_from_top(runs, close),
            "marginal_hz": [r["rate_hz"] for r in runs if r["verdict"] == "marginal"],
        }
    return RateSweep(
        environment=environment,
        rates=list(rates),
        discretization=discretization,
        tolerance=TOLERANCE,
        methods=per_method,
    )


def _slowest_from_top(runs, close) -> float | None:
    """The slowest rate from which every faster tested rate is also within tolerance."""
    best = None
    for r in sorted(runs, key=lambda r: -r["rate_hz"]):
        if r["rate_hz"] not in close:
            break
        best = r["rate_hz"]
    return best
