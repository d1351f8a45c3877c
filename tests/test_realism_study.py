"""realism_study.py: each setting alone and all together on every method, and the Monte
Carlo over the noise seed, against runs and an interval computed here."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy.stats import beta

from acm_design import load_model
from acm_design.cli import main
from acm_design.simulation.guarantees import theorem_check
from acm_design.simulation.realism import realism_for
from acm_design.simulation.simulate import Simulator
from acm_design.studies.realism_study import (
    FAILURE_FACTOR,
    LEVELS,
    LIMITED_SHARE,
    _levels,
    realism_study,
)


@pytest.fixture(scope="module")
def sim():
    return Simulator()


@pytest.fixture(scope="module")
def study(sim):
    return realism_study(sim, seeds=4).to_json()


def test_every_scenario_and_method(sim, study):
    assert list(study["runs"]) == [
        "ideal",
        "saturation",
        "encoder",
        "noise",
        "velocity",
        "drops",
        "jitter",
        "all",
    ]
    assert study["levels"]["saturation"]["options"] == {"torque_limit": "effort"}  # [WEB]'s
    for by_method in study["runs"].values():
        assert list(by_method) == list(sim.suite.methods)
        for m, r in by_method.items():
            ideal = study["runs"]["ideal"][m]["max_pe"]
            if r["max_pe"] is not None:
                assert r["ratio"] == pytest.approx(r["max_pe"] / ideal, rel=1e-12)
            else:
                assert r["status"].startswith("unstable") and r["ratio"] is None
    # a scenario's run is the simulator's own run with those settings
    encoder = sim.run(
        "ACM/L", sample_rate=1000, realism=realism_for(sim.model.arm, **LEVELS["encoder"])
    )
    assert study["runs"]["encoder"]["ACM"]["max_pe"] == pytest.approx(
        encoder.metrics.max_pe, rel=1e-12
    )
    assert study["runs"]["drops"]["ACM"]["samples_dropped"] > 0


def test_the_seeds_failure_probability_and_interval(sim, study):
    s = study["seeds"]
    ideal = study["runs"]["ideal"]["ACM"]["max_pe"]
    failures = 0
    for seed in range(s["samples"]):  # the runs again, judged here
        options = {k: v for o in LEVELS.values() for k, v in o.items()}
        r = sim.run(
            "ACM/L", sample_rate=1000, realism=realism_for(sim.model.arm, seed=seed, **options)
        )
        t = r.signals["t"][0]
        first = np.r_[True, np.diff(np.floor((t - t[0]) * 1000 + 1e-9)) > 0]
        limited = r.signals["limited"][0][first] > 0  # each sample's flag, from the signals
        failures += (
            r.metrics is None
            or r.unstable_at is not None
            or r.metrics.max_pe > FAILURE_FACTOR * ideal
            or limited.sum() > LIMITED_SHARE * first.sum()
        )
    assert s["failures"] == failures and s["failure_probability"] == failures / s["samples"]
    n, k = s["samples"], failures  # Clopper-Pearson from the beta distribution
    lo = 0.0 if k == 0 else beta.ppf(0.025, k, n - k + 1)
    hi = 1.0 if k == n else beta.ppf(0.975, k + 1, n - k)
    np.testing.assert_allclose(s["failure_ci95"], [lo, hi], atol=1e-9)


def test_an_arm_with_effort_limits_has_the_saturation_scenario():
    levels = _levels(load_model("ur5").arm)
    assert levels["saturation"]["options"] == {"torque_limit": "effort"}
    assert all(v["breaks"] for v in levels.values())
    puma = load_model("puma560").arm
    links = tuple(dataclasses.replace(link, limits=None) for link in puma.links)
    none = _levels(dataclasses.replace(puma, links=links))  # a model file without efforts
    assert none["saturation"]["options"] is None
    assert "no effort limit" in none["saturation"]["why_not"]


def test_the_envelope_verdict_and_its_margin(sim, study):
    """The proposed method's margin is the smallest envelope-to-norm ratio of (2.17)-(2.18)
    over the run, the envelopes written here from the paper's formula; other methods have
    none."""
    r = study["runs"]["jitter"]
    assert r["CTM"]["envelope"] is None
    run = sim.run("ACM/L", sample_rate=1000, realism=realism_for(sim.model.arm, **LEVELS["jitter"]))
    chk = theorem_check(sim, "ACM/L", run)
    b, theta = chk.bounds, chk.constants.theta
    sig = run.signals
    x = np.linalg.norm(np.vstack([sig["e"], sig["edot"], sig["xf"]]), axis=0)
    th = np.linalg.norm(sig["theta_hat"] - theta[:, None], axis=0)
    t = sig["t"][0] - sig["t"][0, 0]
    z0 = np.hypot(x[0], th[0])

    def paper(d):  # (2.17) with d = d1, (2.18) with d = d2
        if z0 <= b.d0:
            return np.full_like(t, d)
        return d * np.sqrt(1 + (z0**2 / b.d0**2 - 1) * np.exp(-2 * b.mu * t))

    with np.errstate(divide="ignore"):  # x(0) = 0: the run starts on the reference
        ratio = np.minimum(paper(b.d1) / x, paper(b.d2) / th)
    env = r["ACM"]["envelope"]
    assert env["margin"] == pytest.approx(ratio.min(), rel=1e-9)
    with np.errstate(divide="ignore"):
        assert env["x_margin"] == pytest.approx(np.min(paper(b.d1) / x), rel=1e-9)
    assert env["theta_margin"] == pytest.approx(np.min(paper(b.d2) / th), rel=1e-9)
    assert env["at_s"] == pytest.approx(sig["t"][0, np.argmin(ratio)])
    assert env["verdict"] == ("held" if ratio.min() > 1 + 1e-6 else "broken")
    assert study["seeds"]["envelope_held"] <= study["seeds"]["samples"]


def test_the_table_s_columns_line_up(study):
    """A run that diverges ('unstable at t = ...', wider than a number) widens its column."""
    from conftest import unaligned_rows

    from acm_design.outputs.realism_study import format_realism_study

    lines = format_realism_study(study).splitlines()
    table = lines[1 : 2 + len(study["runs"])]
    assert table[0].split()[0] == "scenario" and len(table) == 1 + len(study["runs"])
    assert unaligned_rows(table) == []


def test_command(capsys):
    assert main(["realism", "--seeds", "2", "--json"]) == 0
    out = capsys.readouterr().out
    assert "NaN" not in out and "Infinity" not in out
    assert json.loads(out)["seeds"]["samples"] == 2
    assert main(["realism", "--seeds", "0"]) == 2
