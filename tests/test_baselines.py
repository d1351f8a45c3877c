"""The baselines' defaults do what the README says of them (experiments file, [methods.*])."""

from __future__ import annotations

import pytest

from acm_design.simulation.simulate import Simulator


@pytest.fixture(scope="module")
def runs():
    sim = Simulator()
    return {name: sim.run(name) for name in ("ACM/L", "SL/L", "PID/L", "PID/P", "ACM/P")}


def test_sl_needs_no_more_peak_torque_than_acm_on_acm_l(runs):
    acm, sl = runs["ACM/L"].metrics, runs["SL/L"].metrics
    for joint, (ours, theirs) in enumerate(zip(sl.tau_max, acm.tau_max, strict=True)):
        assert ours <= theirs, joint + 1
    assert sl.max_pe > acm.max_pe  # and it tracks worse than the ACM at that budget


def test_the_adaptive_robust_term_lowers_the_error_beyond_pid(runs):
    assert runs["PID/L"].metrics.max_pe > 1.1 * runs["ACM/L"].metrics.max_pe
    assert runs["PID/P"].metrics.max_pe >= runs["ACM/P"].metrics.max_pe
