"""simulation/surprises.py: a surprising result explained in one sentence, with a docs pointer.

Each sentence is checked against numbers computed here on their own: the runs it cites at a
finer step, and the analysis' lambda_m(P) and eps_bar for the envelope.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from acm_design.analysis.checks import analyze
from acm_design.analysis.design import load_design
from acm_design.cli import main
from acm_design.simulation.guarantees import theorem_check
from acm_design.simulation.simulate import Simulator
from acm_design.simulation.surprises import DOCS, FINER, why_envelope_far, why_unstable


def _number(text: str, after: str) -> float:
    return float(re.search(re.escape(after) + r"\s*([-+0-9.e]+)", text).group(1))


@pytest.mark.parametrize("gamma", [0.0, 1.0])
def test_a_stiff_boundary_layer_is_said_so(gamma):
    """gamma ~ 0 leaves A's filter pole -0.01 (P large): every check passes, ACM/L diverges."""
    design = load_design(gamma=gamma, search_samples=500)
    assert analyze(design).passed
    sim = Simulator(design=design)
    res = sim.run("ACM/L")
    why = why_unstable(sim, "ACM/L", res)
    assert why.startswith(f"ACM/L diverges (t = {res.unstable_at:.4g} s) although every check")
    assert "stiff for RK4 at h = 0.0005 s" in why and "saturation boundary layer" in why
    assert "--eps widens the layer" in why and f"see {DOCS['stiff']}" in why
    assert _number(why, "stability limit 2.785 at t =") < res.unstable_at  # stiff first
    finer = Simulator(design=design).run("ACM/L", step=0.0005 / FINER)  # computed here again
    if finer.metrics is None:
        assert f"diverges later (t = {finer.unstable_at:.4g} s)" in why
        assert finer.unstable_at > res.unstable_at
    else:
        assert f"at h/{FINER} it is stable" in why
    assert why.count(". ") == 0  # one sentence
    assert why_unstable(Simulator(), "ACM/L", Simulator().run("ACM/L")) is None  # stable


def test_runs_outside_theorem_2_1_are_said_so():
    sim = Simulator()
    ctm = sim.run("CTM/LD", delay_mode="loop")
    assert ctm.metrics is None
    why = why_unstable(sim, "CTM/LD", ctm)
    assert "the guarantee of ACM, and CTM has none" in why and DOCS["cover"] in why
    acm = sim.run("ACM/LD", delay_mode="loop")
    assert acm.metrics is None
    why = why_unstable(sim, "ACM/LD", acm)
    assert "computational delay (T = 0.05 s, delay mode loop) is outside Theorem 2.1" in why


def test_an_envelope_far_above_the_error_is_said_so():
    design = load_design()
    sim = Simulator(design=design)
    res = sim.run("ACM/L")
    chk = theorem_check(sim, "ACM/L", res)
    x_max = float(chk.x_norm.max())
    why = why_envelope_far(
        chk.bounds, x_max, design.adaptive.leakage, chk.constants.c, chk.constants.theta, "ACM/L"
    )
    a = analyze(design)  # the analysed environment (5 kg + rounding) shares P and lambda
    assert f"{chk.bounds.d1 / x_max:.3g} times the simulated max ||x|| of ACM/L" in why
    assert _number(why, "lambda_m(P) =") == pytest.approx(a.lyapunov.lambda_min_P, rel=2e-3)
    th2 = float(np.dot(chk.constants.theta, chk.constants.theta))
    share = chk.constants.c * th2 / (2 * 1000.0) / chk.bounds.eps_bar  # lambda = 1, L = 1000 I
    assert f"{share:.0%} of it the leakage term" in why and DOCS["envelope"] in why
    assert why_envelope_far(chk.bounds, chk.bounds.d1 / 5, 1.0, 0.5, [1, 1, 1], "x") is None


def test_the_sweep_and_the_explorer_print_the_reason(capsys, tmp_path):
    argv = ["sweep", "gamma=0:100:2", "--search-samples", "500"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "  note (gamma = 0): ACM/L diverges" in out and DOCS["stiff"] in out
    assert "note (gamma = 100)" not in out  # stable: nothing to explain
    png = tmp_path / "ex.png"
    assert main(["explore", "--snapshot", str(png), "--set", "gamma=0"]) == 0
    assert "  note: ACM/L diverges" in capsys.readouterr().out
    assert main(["explore", "--snapshot", str(png)]) == 0
    assert "  note: The ultimate bound d1 = " in capsys.readouterr().out
