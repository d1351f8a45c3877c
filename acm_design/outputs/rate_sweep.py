"""Which sampling rate a design tolerates: ``acm-design rate-sweep``.

For each method and each rate, the experiment is run as a sampled-data loop
(:mod:`acm_design.simulation.sampled`: the controller every 1/rate s from the
sampled state, its torque held) and compared with the continuous-time run:
max P_e, stability, and the slowest rate at which the method stays stable
and within :data:`TOLERANCE` of its continuous max P_e.  The paper's
"computational time-delay ... 0.05-second, which coincides with the sampling
period" is the rate 20 Hz.

:func:`rate_sweep` computes (data); :func:`plot_rate_sweep` draws it on given
axes and returns the artists (drawing); nothing here writes files.
"""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import FuncFormatter, LogFormatter, NullFormatter

from acm_design.limits import number_list
from acm_design.simulation.sampled import refuse_delayed, sample_steps
from acm_design.simulation.verdict import judged_row

DEFAULT_RATES = (20.0, 50.0, 100.0, 200.0, 500.0, 1000.0, 2000.0)
TOLERANCE = 0.10  # within 10 % of the continuous design's max P_e


def parse_rates(text: str | None, step: float) -> tuple[float, ...]:
    """``"50,100,1000"`` -> rates [Hz], each period a whole number of steps (one-line errors)."""
    rates = DEFAULT_RATES if text is None else number_list(text, "--rates", "rates [Hz]")
    for rate in rates:
        sample_steps(rate, step, "--rates")
    return tuple(sorted(set(rates)))


def rate_sweep(sim, environment: str, methods, rates, discretization: str = "euler") -> dict:
    """Max P_e and stability of ``METHOD/environment`` at every rate, beside the continuous run.

    Returns
    -------
    dict
        ``environment``, ``rates``, ``discretization``, ``tolerance`` and per
        method: ``continuous_max_pe``, ``runs`` (one per rate: ``rate_hz``,
        ``status``, ``verdict`` with its ``margin`` and ``amplification``
        (:mod:`acm_design.simulation.verdict`), ``unstable_at``, ``max_pe``,
        ``relative`` to the continuous; figures only for a stable verdict),
        ``slowest_stable_hz``, ``slowest_within_tolerance_hz`` (None when no
        tested rate qualifies), ``marginal_hz`` (rates at the edge of stability).
    """
    out = {
        "environment": environment,
        "rates": list(rates),
        "discretization": discretization,
        "tolerance": TOLERANCE,
        "methods": {},
    }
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
        out["methods"][method] = {
            "continuous_status": continuous.status,
            "continuous_max_pe": ref,
            "runs": runs,
            "slowest_stable_hz": min(stable) if stable else None,
            "slowest_within_tolerance_hz": _slowest_from_top(runs, close),
            "marginal_hz": [r["rate_hz"] for r in runs if r["verdict"] == "marginal"],
        }
    return out


def _slowest_from_top(runs, close) -> float | None:
    """The slowest rate from which every faster tested rate is also within tolerance."""
    best = None
    for r in sorted(runs, key=lambda r: -r["rate_hz"]):
        if r["rate_hz"] not in close:
            break
        best = r["rate_hz"]
    return best


def format_rate_sweep(data: dict) -> str:
    """The sweep as aligned text."""
    rates = data["rates"]
    lines = [
        f"sample-rate sweep: {data['environment']} environment, controller states by "
        f"{data['discretization']}, max P_e [mm] (x continuous)",
        f"{'method':8s} {'continuous':>11s} " + " ".join(f"{r:>14g}" for r in rates),
    ]
    for method, m in data["methods"].items():
        cells = []
        for r in m["runs"]:
            cells.append(
                f"{r['verdict']:>14s}"
                if r["max_pe"] is None
                else f"{r['max_pe']:8.4g} x{r['relative']:<5.3g}"
            )
        cont = "unstable" if m["continuous_max_pe"] is None else f"{m['continuous_max_pe']:.4g}"
        lines.append(f"{method:8s} {cont:>11s} " + " ".join(cells))
    lines.append("")
    for method, m in data["methods"].items():
        lines.append(
            f"{method}: slowest stable rate {_hz(m['slowest_stable_hz'])}; slowest rate within "
            f"{data['tolerance']:.0%} of the continuous design "
            f"{_hz(m['slowest_within_tolerance_hz'])}"
            + (
                f"; marginal at {', '.join(f'{r:g}' for r in m['marginal_hz'])} Hz"
                if m["marginal_hz"]
                else ""
            )
        )
    return "\n".join(lines)


def _hz(value) -> str:
    return "none of the tested" if value is None else f"{value:g} Hz"


def plot_rate_sweep(data: dict, ax):
    """max P_e against the rate per method (log-log), the continuous level dashed.

    Returns the artists drawn on ``ax``.
    """
    artists = []
    for k, (method, m) in enumerate(data["methods"].items()):
        rates = np.array([r["rate_hz"] for r in m["runs"]])
        pe = np.array([np.nan if r["max_pe"] is None else r["max_pe"] for r in m["runs"]])
        (line,) = ax.loglog(rates, pe, "o-", color=f"C{k}", label=method)
        artists.append(line)
        unstable = np.isnan(pe)
        if unstable.any():
            y = np.nanmin(pe) if np.isfinite(pe).any() else 1.0
            artists.append(
                ax.scatter(rates[unstable], np.full(unstable.sum(), y), marker="x", color=f"C{k}")
            )
        if m["continuous_max_pe"] is not None:
            artists.append(ax.axhline(m["continuous_max_pe"], color=f"C{k}", ls="--", lw=0.8))
    # plain numbers (1.3, 200), not 1.3 x 10^0; a narrow P_e range still gets labels
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _p: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.yaxis.set_major_formatter(LogFormatter())
    ax.yaxis.set_minor_formatter(LogFormatter(minor_thresholds=(2, 0.5)))
    ax.set_xticks(sorted({r["rate_hz"] for m in data["methods"].values() for r in m["runs"]}))
    ax.set_xlabel("controller sampling rate [Hz]")
    ax.set_ylabel("max P_e [mm]")
    ax.set_title(
        f"{data['environment']}: sampled-data vs continuous (dashed); x = not stable at that rate"
    )
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return artists
