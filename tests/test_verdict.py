"""simulation/verdict.py: a stability verdict with its margin (a run beside a perturbed twin)."""

from __future__ import annotations

from dataclasses import make_dataclass, replace

import numpy as np
import pytest

from acm_design.errors import InputError
from acm_design.simulation import verdict as V
from acm_design.simulation.metrics import SimResult
from acm_design.simulation.simulate import Simulator
from acm_design.studies.delay_sweep import _with_delay


@pytest.fixture(scope="module")
def sim():
    return Simulator()


Spec = make_dataclass("Spec", [("p_true", object)], frozen=True)


def _result(e, unstable_at=None):
    """A SimResult whose error signals are ``e`` (2 x steps), diverged at ``unstable_at``."""
    e = np.asarray(e, float)
    signals = {"t": np.arange(e.shape[1])[None, :] * 0.1, "e": e, "edot": np.zeros_like(e)}
    return SimResult("X/L", "X", signals, unstable_at, None, "none")


def _judged(nominal, twin):
    runs = iter([nominal, twin])
    seen = []

    def run(spec):
        seen.append(spec)
        return next(runs)

    spec = Spec(np.array([2.0, 4.0]))  # judge() perturbs p_true with dataclasses.replace
    _res, verdict = V.judge(run, spec)
    assert seen[0] is spec
    np.testing.assert_array_equal(seen[1].p_true, spec.p_true * (1 + V.PERTURBATION))
    return verdict


def test_the_verdict_follows_both_runs_and_the_amplification():
    base = [[0.0, 1.0, 2.0], [0.0, -1.0, 0.5]]  # max |x| = 2
    tiny = np.array(base) + np.array([[0, 0, 2 * 5 * V.PERTURBATION], [0, 0, 0]])
    v = _judged(_result(base), _result(tiny))
    assert v.verdict == "stable" and v.amplification == pytest.approx(5.0, rel=1e-6)
    assert v.status == "stable" and "amplification 5" in v.margin
    moved = np.array(base) + np.array([[0, 0, 2 * 1e7 * V.PERTURBATION], [0, 0, 0]])
    v = _judged(_result(base), _result(moved))
    assert v.verdict == "marginal" and v.amplification > V.AMPLIFICATION_LIMIT
    assert v.status.startswith("marginal (amplification 9.9e+06, limit 1e+06)")  # 0.02 / 2.02
    v = _judged(_result(base, unstable_at=1.0), _result(base, unstable_at=1.01))
    assert v.verdict == "unstable" and v.status == "unstable at t = 1.0000 s"
    v = _judged(_result(base, unstable_at=1.0), _result(moved, unstable_at=1.01))
    assert v.verdict == "marginal"  # both diverge, but after chaos: the time is round-off's
    assert "the run diverges at t = 1.0000 s, its perturbed twin at 1.0100 s; amplif" in v.margin
    v = _judged(_result(base, unstable_at=1.0), _result(base, unstable_at=1.5))
    assert v.verdict == "marginal" and "1.0000 s, its perturbed twin at 1.5000 s" in v.margin
    v = _judged(_result(base), _result(base, unstable_at=0.2))
    assert v.verdict == "marginal" and "its perturbed twin alone diverges" in v.margin
    v = _judged(_result(base, unstable_at=0.2), _result(base))
    assert v.verdict == "marginal" and "the run alone diverges" in v.margin
    assert set(v.to_json()) == {"verdict", "margin", "amplification"}


def test_a_chattering_sampled_loop_at_the_edge_is_marginal(sim):
    """The knife edge of the issue: ACM/LD sampled at T = 4 ms chatters from 0.75 s on and
    diverges or not by the last bit of the arithmetic (stable here, unstable at 0.9685 s
    with another BLAS kernel and an FMA build; both runs diverging 0.8 % apart on a third):
    its twin's error moves by far more than the limit on every machine."""
    res, v = _with_delay(sim, 0.004).judge("ACM/LD", delay_mode="sampled")
    assert v.verdict == "marginal", v.margin
    assert v.amplification > 1e2 * V.AMPLIFICATION_LIMIT  # ~1e9 (Haswell; Sandybridge + FMA)


def test_clear_cases_keep_their_verdict_with_decades_of_margin(sim):
    res, v = sim.judge("CTM/L")
    assert v.verdict == "stable" and v.amplification < 1e-3 * V.AMPLIFICATION_LIMIT
    assert res.metrics.max_pe == sim.run("CTM/L").metrics.max_pe  # the run itself, unchanged
    res, v = sim.judge("ACM/LD", delay_mode="loop")  # diverges at 0.135 s (T = 50 ms)
    assert v.verdict == "unstable" and v.unstable_at == pytest.approx(0.135, abs=1e-3)
    assert abs(v.unstable_at - v.twin_unstable_at) <= V.TIME_TOLERANCE * v.unstable_at
    res, v = sim.judge("ACM/L", sample_rate=1000)
    assert v.verdict == "stable" and v.amplification < 1e-3 * V.AMPLIFICATION_LIMIT


def test_judged_rows_have_figures_only_when_stable(sim):
    res, v = sim.judge("CTM/L")
    row = V.judged_row({"rate_hz": 5.0}, res, v, 2 * res.metrics.max_pe, "relative")
    assert row["rate_hz"] == 5.0 and row["verdict"] == "stable" and row["relative"] == 0.5
    edge = replace(v, verdict="marginal")
    row = V.judged_row({}, res, edge, 1.0, "relative")
    assert row["max_pe"] is None and row["relative"] is None and row["unstable_at"] is None
    assert row["status"].startswith("marginal")


def test_a_sample_rate_with_a_delay_environment_is_refused(sim):
    with pytest.raises(InputError, match="has a computational delay"):
        sim.run("ACM/LD", sample_rate=1000)
