"""The design report's figures, drawn from the results and the runs behind them.

File names and captions follow the roles of the experiments file
(:class:`~acm_design.outputs.report_results.Roles`): with the paper's file,
Fig. 1 is ACM/L's joint errors, Fig. 2 CTM/L's, Fig. 3 ACM/L's estimates.
"""

from __future__ import annotations

from pathlib import Path

from acm_design.outputs import plots
from acm_design.outputs.rate_sweep import plot_rate_sweep


def _slug(name: str) -> str:
    return name.lower().replace("/", "-")


def draw_figures(out: Path, results: dict, runs, design) -> dict:
    """All PNGs of the report; returns {key: path}."""
    roles = runs.roles
    by = runs.results
    p_run = f"{roles.proposed}/{roles.payload_env}"
    b_run = f"{roles.baseline}/{roles.payload_env}"
    f = {
        "poles": plots.pole_map(runs.analysis.poles.poles, out / "poles.png"),
        "bode": plots.bode_compensator(design.gains, out / "bode-compensator.png"),
        "fig1": plots.time_series(
            by[p_run],
            "e",
            out / f"fig1-{_slug(p_run)}-joint-errors.png",
            f"Fig. 1: position errors for {p_run} [deg]",
            "position error e [deg]",
            "joint {i}",
            degrees=True,
        ),
        "fig2": plots.time_series(
            by[b_run],
            "e",
            out / f"fig2-{_slug(b_run)}-joint-errors.png",
            f"Fig. 2: position errors for {b_run} [deg]",
            "position error e [deg]",
            "joint {i}",
            degrees=True,
        ),
    }
    if "theta_hat" in by[p_run].signals:
        f["fig3"] = plots.time_series(
            by[p_run],
            "theta_hat",
            out / f"fig3-{_slug(p_run)}-estimates.png",
            f"Fig. 3: parameter estimates for {p_run}",
            "estimate [-]",
            "theta_hat_{i}",
        )
    rows = results["simulation"]["rows"]
    f["hand"] = plots.hand_errors_all(
        list(by.values()), out / "hand-errors-all.png", [roles.proposed, roles.baseline]
    )
    f["torques"] = plots.torque_bars(rows, out / "torques.png", roles.proposed, roles.baseline)
    f["baselines"] = plots.baseline_bars(
        results["baselines"]["rows"],
        list(roles.methods),
        list(runs.simulator.suite.environments),
        out / "baselines.png",
    )
    f["delay"] = plots.delay_modes(runs.delay, out / "delay-modes.png")
    fig, ax = plots._pyplot().subplots(figsize=(7, 4))
    plot_rate_sweep(results["implementation"]["rate_sweep"], ax)
    f["rates"] = plots.save_figure(fig, out / "sample-rates.png")
    chk = runs.checks.get(p_run)
    if chk is not None:
        f["theorem"] = plots.theorem_envelopes(chk, out / f"theorem-2-1-{_slug(p_run)}.png", p_run)
    return f
