"""compensator.py: Remarks 3.4 and 3.5 for random gains, and that the checks can fail."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acm_design.analysis.compensator import (
    check_remark_3_4,
    check_remark_3_5,
    compare_characteristic,
    compensator_gains,
    remark_3_4_mismatch,
    remark_3_5_polynomial,
)
from acm_design.analysis.design import Gains, load_design
from acm_design.analysis.error_system import error_system_matrices

OMEGA = np.logspace(-3, 4, 40)


def spd(rng, n, scale):
    M = rng.standard_normal((n, n))
    return scale * (M @ M.T / n + np.eye(n))


gain_strategy = dict(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 4),
    alpha=st.floats(0.0, 20.0),
    beta=st.floats(0.0, 2.0),
    gamma=st.floats(0.0, 300.0),
)


def random_gains(seed, n, alpha, beta, gamma) -> Gains:
    rng = np.random.default_rng(seed)
    return Gains(kp=spd(rng, n, 300), kv=spd(rng, n, 30), filter_pole=alpha, beta=beta, gamma=gamma)


@settings(max_examples=50, deadline=None)
@given(**gain_strategy)
def test_remark_3_4_random_gains(seed, n, alpha, beta, gamma):
    gains = random_gains(seed, n, alpha, beta, gamma)
    result = check_remark_3_4(gains, OMEGA)
    assert result.holds
    assert result.max_relative_error < 1e-9 and result.gains_error < 1e-9
    # closed forms of (3.23), written out here
    eye = np.eye(n)
    np.testing.assert_allclose(result.K1, gains.kv + gamma * eye)
    np.testing.assert_allclose(result.K2, gains.kp + beta * gamma * gains.kv)
    np.testing.assert_allclose(result.K3, beta * gamma * (gains.kp - alpha * gains.kv))


@settings(max_examples=30, deadline=None)
@given(**gain_strategy)
def test_remark_3_4_fails_for_perturbed_gains(seed, n, alpha, beta, gamma):
    gains = random_gains(seed, n, alpha, beta, gamma)
    K1, K2, K3 = compensator_gains(gains)
    assert remark_3_4_mismatch(gains, K1, K2, K3, OMEGA) < 1e-9
    assert remark_3_4_mismatch(gains, K1, K2 * 1.001, K3, OMEGA) > 1e-7
    assert remark_3_4_mismatch(gains, K1 + 1e-3 * np.eye(n), K2, K3, OMEGA) > 1e-9


def test_remark_3_4_pd_and_pid_limits():
    paper = load_design().gains
    pd = Gains(kp=paper.kp, kv=paper.kv, filter_pole=0.01, beta=0.9999, gamma=0.0)
    K1, K2, K3 = compensator_gains(pd)
    assert np.array_equal(K1, paper.kv) and np.array_equal(K2, paper.kp) and not K3.any()
    pid = Gains(kp=paper.kp, kv=paper.kv, filter_pole=0.0, beta=0.9999, gamma=100.0)
    r = check_remark_3_4(pid, OMEGA)
    assert r.holds
    np.testing.assert_allclose(r.pid_limit["K_I"], 0.9999 * 100 * 400 * np.eye(3))
    np.testing.assert_allclose(r.K3, r.pid_limit["K_I"])
    np.testing.assert_allclose(r.pid_limit["K_P"], (400 + 0.9999 * 100 * 40) * np.eye(3))


@settings(max_examples=50, deadline=None)
@given(
    kv=st.lists(st.floats(0.1, 200.0), min_size=1, max_size=4),
    kp_scale=st.floats(0.1, 5.0),
    gamma=st.floats(0.1, 300.0),
    alpha=st.floats(0.0, 5.0),
    beta=st.floats(0.0, 2.0),
)
def test_remark_3_5_random_gains(kv, kp_scale, gamma, alpha, beta):
    kv = np.array(kv)
    kp = kp_scale * kv**2 / 4 + 1.0
    gains = Gains(kp=np.diag(kp), kv=np.diag(kv), filter_pole=alpha, beta=beta, gamma=gamma)
    result = check_remark_3_5(gains)
    assert result.holds and result.coefficient_error < 1e-9
    # the check can fail: a perturbed polynomial is rejected
    g0 = Gains(kp=np.diag(kp), kv=np.diag(kv), filter_pole=0.0, beta=1.0, gamma=gamma)
    A, _ = error_system_matrices(g0)
    poly, roots = remark_3_5_polynomial(kv * 1.01, kp, gamma)
    assert not compare_characteristic(A, poly, roots).holds


def test_remark_3_5_is_not_true_for_alpha_beta_of_the_paper():
    """det(sI - A) with the paper's alpha = 0.01, beta = 0.9999 differs from the product."""
    paper = load_design().gains
    A, _ = error_system_matrices(paper)
    poly, roots = remark_3_5_polynomial(np.diag(paper.kv), np.diag(paper.kp), paper.gamma)
    assert not compare_characteristic(A, poly, roots).holds
    assert check_remark_3_5(paper).holds  # the remark sets alpha = 0, beta = 1


def test_remark_3_5_needs_diagonal_gains():
    kp = np.array([[400.0, 1.0], [1.0, 400.0]])
    with pytest.raises(ValueError, match="diagonal"):
        check_remark_3_5(Gains(kp=kp, kv=40 * np.eye(2), filter_pole=0, beta=1, gamma=1))


def test_remarks_symbolically():
    """Remarks 3.4 and 3.5 as identities in SymPy (one joint, all gains symbolic)."""
    sp = pytest.importorskip("sympy")
    s, kp, kv, a, b, g = sp.symbols("s k_p k_v alpha beta gamma")
    # Remark 3.4: Laplace transform of (3.9) with u = 0 and (3.11), per joint
    Xf = (s * kv + kp) / (s + a)  # X_f(s) / E(s) from (3.11)
    G = s * kv + kp + g * (s + b * Xf)  # (Ū(s) - s^2 Q_d(s)) / E(s) from (3.9)
    K1, K2, K3 = kv + g, kp + b * g * kv, b * g * (kp - a * kv)
    assert sp.simplify(G - (K1 * s + K2 + K3 / (s + a))) == 0
    # Remark 3.5: the joint's 3x3 block of (3.17) with alpha = 0, beta = 1
    A = sp.Matrix([[0, 1, 0], [-kp, -(kv + g), -b * g], [kp, kv, -a]])
    char = (s * sp.eye(3) - A).det().subs({a: 0, b: 1})
    assert sp.expand(char - (s**2 + kv * s + kp) * (s + g)) == 0
    # and the identity needs alpha = 0, beta = 1 (the check can fail)
    assert sp.expand((s * sp.eye(3) - A).det() - (s**2 + kv * s + kp) * (s + g)) != 0
