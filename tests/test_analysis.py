"""analysis.py and `acm-design analyze`: the assembled checks and their errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from acm_design.analysis import analyze, format_text
from acm_design.analysis.design import load_design
from acm_design.cli import main


@pytest.fixture(scope="module")
def paper():
    return analyze(load_design(search_samples=3000))


def test_paper_design_passes_every_check(paper):
    checks = paper.checks()
    assert all(ok for _, _, ok, _ in checks), [c for c in checks if not c[2]]
    refs = {c[0] for c in checks}
    assert {
        "Assumption 2.1",
        "Theorem 3.1",
        "(2.5)",
        "Assumption 3.1",
        "Remark 3.4",
        "Remark 3.5",
    } <= refs


def test_paper_design_numbers(paper):
    assert paper.lyapunov.residual < 1e-9
    assert paper.theorem_3_1 is True
    u, b = paper.uncertainty, paper.bounds
    assert 0.4 < u.c < 0.5  # 5 kg payload + rounding: ||D^-1 dD|| about 0.54
    assert not b.simplified  # lambda_m(P^-1 Q) ~ 0.099 < lambda = 1
    assert b.mu == pytest.approx(0.5 * paper.lyapunov.lambda_min_PinvQ)
    assert b.d2 >= np.linalg.norm(u.theta)


def test_json_keys_stable(capsys):
    assert main(["analyze", "--search-samples", "500", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == {
        "design",
        "poles",
        "theorem_3_1",
        "lyapunov",
        "uncertainty",
        "theorem_2_1",
        "remark_3_4",
        "remark_3_5",
        "checks",
        "passed",
        "status",
    }
    assert data["passed"] is True and data["status"] == "all checks pass"
    assert len(data["poles"]["values"]) == 9
    assert set(data["theorem_2_1"]) >= {"mu", "eps_bar", "d0", "d1", "d2"}
    assert set(data["uncertainty"]["worst"]) == {
        "DinvdD",
        "Dinv_min",
        "Dinv_max",
        "b3",
        "b4",
        "lemma_3_1",
    }
    assert all(c["passed"] for c in data["checks"])


def test_text_output(paper):
    text = format_text(paper)
    for needle in (
        "Poles of A (3.17)",
        "Lyapunov equation (2.5)",
        "Theorem 2.1",
        "Remark 3.4",
        "[PASS] Assumption 2.1",
        "does not state Q",
        "search is 2-D",
    ):
        assert needle in text


def test_design_options_reach_the_analysis(capsys):
    assert (
        main(
            [
                "analyze",
                "--search-samples",
                "500",
                "--Lambda",
                "10",
                "--gamma",
                "50",
                "--L",
                "100",
                "--eps",
                "1",
                "--leakage",
                "2.5",
                "--json",
            ]
        )
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert data["design"]["gains"]["Kp"] == "100 I" and data["design"]["gains"]["Kv"] == "20 I"
    assert data["theorem_2_1"]["l_min"] == 100.0
