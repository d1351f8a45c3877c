"""The design report's figures, drawn from the results and the runs behind them.

Each figure is drawn by a function of :mod:`acm_design.outputs.plots` into a
new figure and saved here (the only place that writes them).  File names and
captions follow the roles of the experiments file
(:class:`~acm_design.simulation.experiments.Roles`): with the paper's file,
Fig. 1 is ACM/L's joint errors, Fig. 2 CTM/L's, Fig. 3 ACM/L's estimates.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from acm_design.controllers.base import ESTIMATE_STATE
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
    """All PNGs of the report; returns {key: path} (in the report's order)."""
    return {
        **_design_figures(out, runs, design),
        **_comparison_figures(out, results, runs),
        **_study_figures(out, results, runs),
        **_theorem_figure(out, runs),
    }


def _design_figures(out: Path, runs, design) -> dict:
    """The design's figures: the pole map of A and the compensator's Bode plot."""
    sizes = plots.SIZES
    return {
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


def _comparison_figures(out: Path, results: dict, runs) -> dict:
    """The paper's comparison: Figs. 1-3 of the payload runs, every hand error, the torques.

    Parameters
    ----------
    out : Path
        The report folder.
    results : dict
        The results (``simulation.rows`` for the torques).
    runs : ReportRuns
        The runs behind them (``results``, ``roles``).

    Returns
    -------
    dict
        ``fig1``, ``fig2``, ``fig3`` (a method with estimates), ``hand``,
        ``torques`` -> path.
    """
    roles, by = runs.roles, runs.results
    p_run = f"{roles.proposed}/{roles.payload_env}"
    b_run = f"{roles.baseline}/{roles.payload_env}"
    two = [roles.proposed, roles.baseline]
    f = {
        "fig1": _series(
            out, "fig1", p_run, by[p_run], "e", f"Fig. 1: position errors for {p_run} [deg]"
        ),
        "fig2": _series(
            out, "fig2", b_run, by[b_run], "e", f"Fig. 2: position errors for {b_run} [deg]"
        ),
    }
    if ESTIMATE_STATE in by[p_run].signals:  # the estimate theta_hat of (2.7)
        f["fig3"] = _series(
            out,
            "fig3",
            p_run,
            by[p_run],
            ESTIMATE_STATE,
            f"Fig. 3: parameter estimates for {p_run}",
        )
    f["hand"] = _save(
        out / "hand-errors-all.png",
        (5 * len(two), 3.8),
        plots.hand_errors_all,
        list(by.values()),
        two,
    )
    f["torques"] = _save(
        out / "torques.png",
        plots.SIZES["torque_bars"],
        plots.torque_bars,
        results["simulation"]["rows"],
        *two,
    )
    return f


def _study_figures(out: Path, results: dict, runs) -> dict:
    """The studies beside the comparison: baselines, delays, sampling rates, fit, robustness.

    The fit of the interpretations and the delay over T are the paper's design's only.

    Parameters
    ----------
    out : Path
        The report folder.
    results : dict
        The results (``baselines``, ``interpretations``).
    runs : ReportRuns
        The runs and studies behind them (``delay``, ``robustness``, ``roles``,
        ``simulator``, ``rate_sweep``, ``delay_sweep``, ``reproduction``).

    Returns
    -------
    dict
        ``baselines``, ``delay``, ``rates`` and, when computed, ``fit``,
        ``delay_sweep``, ``robustness`` -> path.
    """
    f = {
        "baselines": _save(
            out / "baselines.png",
            plots.SIZES["baseline_bars"],
            plots.baseline_bars,
            results["baselines"]["rows"],
            list(runs.roles.methods),
            list(runs.simulator.suite.environments),
            tight=False,
        )
    }
    names = {n for by_name in runs.delay.values() for n in by_name}
    f["delay"] = _save(
        out / "delay-modes.png", (5 * len(names), 3.8), plots.delay_modes, runs.delay
    )
    f["rates"] = _save(
        out / "sample-rates.png",
        plots.SIZES["rate_sweep"],
        plots.styled(plot_rate_sweep),
        runs.rate_sweep,
        axes=True,
    )
    if runs.reproduction is not None:  # the paper's design only
        f["fit"] = _save(
            out / "interpretations.png", (12, 4.6), _fit_figure, results, runs.reproduction
        )
    if runs.delay_sweep is not None:  # the paper's design only
        f["delay_sweep"] = _save(
            out / "delay-over-t.png",
            plots.SIZES["delay_sweep"],
            plots.styled(plot_delay_sweep),
            runs.delay_sweep,
        )
    if runs.robustness is not None:
        f["robustness"] = _save(out / "robustness-ecdf.png", (7, 4), _robustness_figure, runs)
    return f


def _theorem_figure(out: Path, runs) -> dict:
    """The proposed method's payload run against the envelopes of Theorem 2.1, when checked."""
    p_run = f"{runs.roles.proposed}/{runs.roles.payload_env}"
    chk = runs.checks.get(p_run)
    if chk is None:
        return {}
    return {
        "theorem": _save(
            out / f"theorem-2-1-{_slug(p_run)}.png",
            plots.SIZES["theorem_envelopes"],
            plots.theorem_envelopes,
            chk,
            p_run,
        )
    }


def _robustness_figure(runs, fig):
    from acm_design.outputs.montecarlo_plots import draw_study

    ax = fig.subplots()
    draw_study(runs.robustness, "max_pe", ax)
    return [ax]


def _fit_figure(results, grid, fig):
    """The report's part of the grid (its ``interpretations`` section) as :func:`plot_reproduce`
    draws it: the top rows, the default below them; ``grid`` is the whole Reproduction."""
    fit = results["interpretations"]
    rows = [{**t, "rows": fit["best_rows"] if i == 0 else []} for i, t in enumerate(fit["top"])]
    d = fit["default"]
    if d is not None and all(t["label"] != d["label"] for t in rows):
        rows.append({**d, "rows": []})  # the default, below the top rows
    return plots.styled(plot_reproduce)(replace(grid, interpretations=rows, default=d), fig)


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
