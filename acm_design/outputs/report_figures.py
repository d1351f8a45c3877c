"""The design report's figures, drawn from the results and the runs behind them.

Each figure is drawn by a function of :mod:`acm_design.outputs.plots` into a
new figure and saved here (the only place that writes them).  File names and
captions follow the roles of the experiments file
(:class:`~acm_design.simulation.experiments.Roles`): with the paper's file,
Fig. 1 is ACM/L's joint errors, Fig. 2 CTM/L's, Fig. 3 ACM/L's estimates.
"""

from __future__ import annotations

from pathlib import Path

from acm_design.outputs import plots
from acm_design.outputs.delay_sweep import plot_delay_sweep
from acm_design.outputs.rate_sweep import plot_rate_sweep
from acm_design.outputs.reproduce import plot_reproduce


def _slug(name: str) -> str:
    return name.lower().replace("/", "-")


def _save(path: Path, size, draw, *args, tight: bool = True, axes: bool = False) -> Path:
    """Draw into a new figure (``draw(*args, fig)``, or ``(*args, ax)``) and save it."""
    fig = plots.new_figure(size)
    if axes:
        draw(*args, ax=fig.subplots())
    else:
        draw(*args, fig=fig)
    return plots.save_figure(fig, path, tight=tight)


def draw_figures(out: Path, results: dict, runs, design) -> dict:
    """All PNGs of the report; returns {key: path}."""
    roles, by, sizes = runs.roles, runs.results, plots.SIZES
    p_run = f"{roles.proposed}/{roles.payload_env}"
    b_run = f"{roles.baseline}/{roles.payload_env}"
    rows = results["simulation"]["rows"]
    two = [roles.proposed, roles.baseline]
    envs = list(runs.simulator.suite.environments)
    f = {
        "poles": _save(
            out / "poles.png", sizes["pole_map"], plots.pole_map, runs.analysis.poles.poles
        ),
        "bode": _save(
            out / "bode-compensator.png",
            sizes["bode_compensator"],
            plots.bode_compensator,
            design.gains,
        ),
    }
    f["fig1"] = _series(
        out, "fig1", p_run, by[p_run], "e", f"Fig. 1: position errors for {p_run} [deg]"
    )
    f["fig2"] = _series(
        out, "fig2", b_run, by[b_run], "e", f"Fig. 2: position errors for {b_run} [deg]"
    )
    if "theta_hat" in by[p_run].signals:
        f["fig3"] = _series(
            out, "fig3", p_run, by[p_run], "theta_hat", f"Fig. 3: parameter estimates for {p_run}"
        )
    f["hand"] = _save(
        out / "hand-errors-all.png",
        (5 * len(two), 3.8),
        plots.hand_errors_all,
        list(by.values()),
        two,
    )
    f["torques"] = _save(out / "torques.png", sizes["torque_bars"], plots.torque_bars, rows, *two)
    f["baselines"] = _save(
        out / "baselines.png",
        sizes["baseline_bars"],
        plots.baseline_bars,
        results["baselines"]["rows"],
        list(roles.methods),
        envs,
        tight=False,
    )
    names = {n for by_name in runs.delay.values() for n in by_name}
    f["delay"] = _save(
        out / "delay-modes.png", (5 * len(names), 3.8), plots.delay_modes, runs.delay
    )
    f["rates"] = _save(
        out / "sample-rates.png",
        sizes["rate_sweep"],
        plots.styled(plot_rate_sweep),
        results["implementation"]["rate_sweep"],
        axes=True,
    )
    if results.get("interpretations"):  # the paper's design only
        f["fit"] = _save(out / "interpretations.png", (12, 4.6), _fit_figure, results)
        f["delay_sweep"] = _save(
            out / "delay-over-t.png",
            (7, 4),
            plots.styled(plot_delay_sweep),
            results["delay_sweep"],
        )
    if runs.robustness is not None:
        f["robustness"] = _save(out / "robustness-ecdf.png", (7, 4), _robustness_figure, runs)
    chk = runs.checks.get(p_run)
    if chk is not None:
        f["theorem"] = _save(
            out / f"theorem-2-1-{_slug(p_run)}.png",
            sizes["theorem_envelopes"],
            plots.theorem_envelopes,
            chk,
            p_run,
        )
    return f


def _robustness_figure(runs, fig):
    from acm_design.outputs.montecarlo_plots import draw_study

    ax = fig.subplots()
    draw_study(runs.robustness, "max_pe", ax)
    return [ax]


def _fit_figure(results, fig):
    """The report's grid in the form :func:`plot_reproduce` draws."""
    fit = results["interpretations"]
    rows = [{**t, "rows": fit["best_rows"] if i == 0 else []} for i, t in enumerate(fit["top"])]
    d = fit["default"]
    if d is not None and all(t["label"] != d["label"] for t in rows):
        rows.append({**d, "rows": []})  # the default, below the top rows
    data = {"interpretations": rows, "default": d}
    return plots.styled(plot_reproduce)(data, fig)


def _series(out: Path, key: str, name: str, run, signal: str, title: str) -> Path:
    """Figs. 1-3: one signal of a run (the joint errors in degrees, or the estimates)."""
    errors = signal == "e"
    fig = plots.new_figure(plots.SIZES["time_series"])
    plots.time_series(
        run,
        signal,
        title,
        "position error e [deg]" if errors else "estimate [-]",
        "joint {i}" if errors else "theta_hat_{i}",
        ax=fig.subplots(),
        degrees=errors,
    )
    kind = "joint-errors" if errors else "estimates"
    return plots.save_figure(fig, out / f"{key}-{_slug(name)}-{kind}.png")
