"""outputs/rate_sweep.py: the sample-rate sweep's table and figure, on a sweep made by hand."""

from __future__ import annotations

import numpy as np
from conftest import text_overlaps, texts_outside, unaligned_rows

from acm_design.outputs.plots import SIZES, new_figure, save_figure, styled
from acm_design.outputs.rate_sweep import format_rate_sweep, plot_rate_sweep
from acm_design.studies.rate_sweep import RateSweep


def _run(rate, max_pe=None, verdict="unstable", relative=None):
    return {
        "rate_hz": rate,
        "status": "stable" if max_pe is not None else "unstable at t = 0.0120 s",
        "verdict": verdict if max_pe is None else "stable",
        "margin": None,
        "amplification": None,
        "unstable_at": None if max_pe is not None else 0.012,
        "max_pe": max_pe,
        "relative": relative,
    }


def _sweep() -> RateSweep:
    """ACM unstable at 20 and 50 Hz, marginal at 100 Hz; CTM unstable at 20 Hz only."""
    acm = [_run(20.0), _run(50.0), _run(100.0, verdict="marginal")]
    acm += [_run(500.0, 1.327, relative=1.037), _run(1000.0, 1.302, relative=1.017)]
    ctm = [_run(20.0)]
    ctm += [_run(r, 32.9 + 0.01 * k, relative=1.001) for k, r in enumerate([50, 100, 500, 1e3])]
    methods = {
        "ACM": {"continuous_status": "stable", "continuous_max_pe": 1.28, "runs": acm},
        "CTM": {"continuous_status": "stable", "continuous_max_pe": 32.86, "runs": ctm},
    }
    for m in methods.values():
        m.update(slowest_stable_hz=500.0, slowest_within_tolerance_hz=500.0, marginal_hz=[])
    return RateSweep(
        environment="L",
        rates=[20.0, 50.0, 100.0, 500.0, 1000.0],
        discretization="euler",
        tolerance=0.1,
        methods=methods,
    )


def test_a_rate_without_a_stable_run_is_marked_on_the_lower_edge_not_on_a_value(tmp_path):
    """An x at each rate where a method has no stable run, at the bottom of the axes (axes
    coordinates, one row per method so that both show at 20 Hz): not at the continuous
    design's level, nor at any other value of max P_e; the legend says what the line, the
    dashed level and the x mean, for each method."""
    sweep = _sweep()
    fig = new_figure(SIZES["rate_sweep"])
    ax = fig.subplots()
    styled(plot_rate_sweep)(sweep, ax)
    save_figure(fig, tmp_path / "rates.png")
    acm, ctm = ax.collections
    for marks in (acm, ctm):
        assert marks.get_offset_transform() == ax.get_xaxis_transform()
    np.testing.assert_array_equal(acm.get_offsets(), [[20.0, 0.0], [50.0, 0.0], [100.0, 0.0]])
    (row,) = ctm.get_offsets()
    assert row[0] == 20.0 and 0.0 < row[1] < 0.1  # beside ACM's at 20 Hz, not on it
    assert acm.get_label() == "ACM, not stable at that rate"
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    for method in ("ACM", "CTM"):
        assert f"{method}, sampled-data" in labels and f"{method}, continuous design" in labels
    sampled = [line for line in ax.get_lines() if line.get_label() == "ACM, sampled-data"][0]
    assert np.isnan(sampled.get_ydata()[:3]).all()  # no made-up value where there is none
    assert ax.get_ylabel() == "max P_e [mm]" and ax.get_xlabel().endswith("[Hz]")
    lo, hi = ax.get_xlim()
    assert lo < 20.0 and hi > 1000.0  # the edge marks inside the axes
    assert text_overlaps(fig) == [] and texts_outside(fig) == []


def test_the_table_s_columns_line_up():
    lines = format_rate_sweep(_sweep()).splitlines()
    table = lines[1:4]
    assert table[0].split()[:2] == ["method", "continuous"] and unaligned_rows(table) == []
    assert "1.327 (x1.04)" in table[1] and "marginal" in table[1]
