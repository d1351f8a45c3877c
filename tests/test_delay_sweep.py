"""studies/delay_sweep.py, outputs/delay_sweep.py: the delay claim over T, against direct runs."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from acm_design.cli import main
from acm_design.errors import InputError
from acm_design.simulation.simulate import Simulator
from acm_design.studies.delay_sweep import DelaySweep, delay_claim, delay_sweep


def test_growth_is_the_delay_run_over_the_no_delay_run():
    sim = Simulator()
    data = delay_sweep(sim, delays=(0.002, 0.01), modes=("loop",), methods=["CTM"])
    ref = sim.run("CTM/L").metrics.max_pe
    other = Simulator(suite=replace(sim.suite, delay_seconds=0.01))
    direct = other.run("CTM/LD", delay_mode="loop").metrics.max_pe
    run = data.methods["CTM"]["modes"]["loop"][1]
    assert run["delay"] == 0.01 and run["max_pe"] == direct
    assert run["growth"] == pytest.approx(direct / ref, rel=1e-15)
    assert data.methods["CTM"]["reference_max_pe"] == ref


def test_the_sweep_reads_back_equal():
    """DelaySweep at the edge: its fields are the document's keys in order and from_json() of
    to_json() through real JSON text is the same sweep (the report's sweep against the
    committed section: test_report's test_the_report_s_studies_read_back_and_are_its_sections)."""
    sweep = delay_sweep(Simulator(), (0.01,), modes=("loop",))
    document = json.loads(json.dumps(sweep.to_json()))
    assert DelaySweep.from_json(document) == sweep
    assert list(document) == [
        "environment",
        "reference",
        "delays",
        "modes",
        "friction",
        "methods",
        "claim",
    ]
    with pytest.raises(InputError, match=r"sweep.json: not a DelaySweep document \(missing"):
        DelaySweep.from_json({k: v for k, v in document.items() if k != "claim"}, "sweep.json")


def _claim(growths, verdict_of_none="unstable"):
    """:func:`delay_claim` of ACM with one loop run per T = 0.01, 0.05 s of these growths."""

    def row(T, g):
        verdict = "stable" if g is not None else verdict_of_none
        return {"delay": T, "growth": g, "max_pe": g, "verdict": verdict}

    delays = [0.01, 0.05]
    runs = [row(T, g) for T, g in zip(delays, growths, strict=True)]
    return delay_claim(delays, {"ACM": {"modes": {"loop": runs}}}, "ACM")


def test_the_claim_is_read_off_the_growths():
    held = _claim([1.2, 2.5])
    assert held["holds_at"] == [{"mode": "loop", "delay": 0.05, "growth": 2.5}]
    assert "grows 2-3 times under: loop at T = 0.05 s" in held["statement"]
    none = _claim([1.2, None])
    assert none["holds_at"] == [] and "largest growth is x1.2" in none["statement"]
    assert "unstable under loop from T = 0.05 s" in none["statement"]
    assert "marginal" not in none["statement"]
    edge = _claim([1.2, None], verdict_of_none="marginal")
    assert "unstable" not in edge["statement"]
    assert "marginal (at the edge of stability) under loop at T = 0.05 s" in edge["statement"]


def test_bad_delays_are_refused(capsys):
    assert main(["delay-sweep", "--delays", "0.0001"]) == 2
    assert "whole number (>= 2) of steps" in capsys.readouterr().err
    assert main(["delay-sweep", "--delay-modes", "late"]) == 2
    assert "--delay-modes = 'late': delay mode unknown" in capsys.readouterr().err
