"""bounds.py: Theorem 2.1 constants on hand-computed examples and the paper's remarks."""

from __future__ import annotations

import numpy as np
import pytest

from acm_design import InputError
from acm_design.analysis.bounds import envelope, theorem_bounds

# eps = 0.4, lambda = 0.5, L = diag(2, 4), lambda_m(P) = 2, c = 0.5, theta = [1, 1]
EXAMPLE = dict(
    eps=0.4, leakage=0.5, L=np.diag([2.0, 4.0]), lambda_min_P=2.0, c=0.5, theta=[1.0, 1.0]
)


def test_hand_computed_simplified_case():
    # lambda_m(P^-1 Q) = 1 >= lambda = 0.5: mu = 0.25, eps_bar = 0.5 (0.1 + 0.25) = 0.175
    b = theorem_bounds(lambda_min_PinvQ=1.0, **EXAMPLE)
    assert (b.l_min, b.l_max) == (2.0, 4.0)
    assert b.mu == pytest.approx(0.25)
    assert b.eps_bar == pytest.approx(0.175)
    assert b.d0 == pytest.approx(np.sqrt(0.35))  # 0.175 / (0.25 * max(2, 0.25))
    assert b.d1 == pytest.approx(np.sqrt(0.35))  # 0.175 / (0.25 * 2)
    assert b.d2 == pytest.approx(np.sqrt(5.6))  # 4 * 0.175 / (0.5 * 0.25)
    assert b.simplified
    assert b.d1_simplified == pytest.approx(b.d1, rel=1e-12)  # (2.19) = (2.15)
    assert b.d2_simplified == pytest.approx(b.d2, rel=1e-12)  # (2.20) = (2.16)


def test_hand_computed_general_case():
    # lambda_m(P^-1 Q) = 0.2 < lambda: mu = 0.1; (2.19)-(2.20) do not apply
    b = theorem_bounds(lambda_min_PinvQ=0.2, **EXAMPLE)
    assert b.mu == pytest.approx(0.1)
    assert b.d1 == pytest.approx(np.sqrt(0.875))
    assert b.d2 == pytest.approx(np.sqrt(14.0))
    assert not b.simplified and b.d1_simplified is None


def test_d0_uses_c_over_lm_when_larger():
    b = theorem_bounds(lambda_min_PinvQ=1.0, **(EXAMPLE | dict(lambda_min_P=0.1)))
    assert b.d0 == pytest.approx(np.sqrt(0.175 / (0.25 * 0.25)))  # c / l_m = 0.25 > 0.1


@pytest.mark.parametrize("pinvq", [0.05, 0.3, 2.0])
def test_d1_decreases_as_lm_grows_and_d2_exceeds_theta(pinvq):
    theta = np.array([1.7, 1.2, 29.0])
    d1s, d2s = [], []
    for l in np.logspace(-1, 4, 12):
        b = theorem_bounds(0.01, 1.0, l * np.eye(3), 0.004, pinvq, 0.46, theta)
        d1s.append(b.d1)
        d2s.append(b.d2)
        assert b.d2 >= np.linalg.norm(theta)  # remark after (2.20)
    assert np.all(np.diff(d1s) < 0)


def test_simplified_and_general_agree_randomly():
    rng = np.random.default_rng(7)
    for _ in range(200):
        leakage = rng.uniform(0.1, 3)
        b = theorem_bounds(
            rng.uniform(1e-3, 2),
            leakage,
            np.diag(rng.uniform(1, 1e3, 3)),
            rng.uniform(1e-3, 5),
            leakage * rng.uniform(1.0, 5.0),
            rng.uniform(0.01, 1.0),
            rng.uniform(0, 10, 3),
        )
        assert b.simplified
        assert b.d1_simplified == pytest.approx(b.d1, rel=1e-12)
        assert b.d2_simplified == pytest.approx(b.d2, rel=1e-12)


def test_envelope_cases():
    t = np.linspace(0, 10, 11)
    assert np.all(envelope(2.0, 1.0, 0.5, 0.8, t) == 2.0)
    e = envelope(2.0, 1.0, 0.5, 3.0, t)
    assert e[0] == pytest.approx(2.0 * 3.0)  # d1 ||z0|| / d0 at t0
    assert np.all(np.diff(e) < 0) and e[-1] == pytest.approx(2.0, rel=1e-3)
    assert e[5] == pytest.approx(2.0 * np.sqrt(1 + 8 * np.exp(-5.0)))


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(eps=0.0), "must be > 0"),
        (dict(leakage=-1.0), "must be > 0"),
        (dict(c=0.0), "Assumption 3.1"),
    ],
)
def test_bad_constants(kw, match):
    args = dict(EXAMPLE, lambda_min_PinvQ=1.0) | kw
    with pytest.raises(InputError, match=match):
        theorem_bounds(**args)
