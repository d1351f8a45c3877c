"""error_system.py: A, B of (3.17), Assumption 2.1, the Lyapunov solution of (2.5)."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from acm_design import InputError
from acm_design.analysis.design import Gains, load_design
from acm_design.analysis.error_system import (
    check_poles,
    error_system,
    error_system_matrices,
    require_hurwitz,
    solve_lyapunov,
)


def joint_cubic(kp, kv, alpha, beta, gamma):
    """det(sI - A_i) of one joint's 3x3 block, expanded by hand."""
    return [
        1.0,
        kv + gamma + alpha,
        kp + alpha * (kv + gamma) + beta * gamma * kv,
        kp * (alpha + beta * gamma),
    ]


@pytest.fixture(scope="module")
def paper_gains():
    return load_design().gains


def test_paper_gains_poles(paper_gains):
    result = check_poles(paper_gains)
    assert result.holds and len(result.poles) == 9
    assert np.all(result.poles.real < 0)
    roots = np.sort(np.roots(joint_cubic(400, 40, 0.01, 0.9999, 100)).real)
    np.testing.assert_allclose(roots, [-100.0, -20.45, -19.56], atol=0.006)
    np.testing.assert_allclose(np.sort(result.poles.real), np.repeat(roots, 3), rtol=1e-6)
    assert result.max_real == pytest.approx(roots.max(), rel=1e-9)


def test_matrices_layout(paper_gains):
    A, B = error_system_matrices(paper_gains)
    assert A.shape == (9, 9) and B.shape == (9, 3)
    assert np.array_equal(A[0:3, 3:6], np.eye(3))
    assert np.array_equal(A[3:6, 0:3], -400 * np.eye(3))
    assert np.array_equal(A[3:6, 3:6], -140 * np.eye(3))
    assert np.allclose(A[3:6, 6:9], -0.9999 * 100 * np.eye(3))
    assert np.array_equal(A[6:9, 0:3], 400 * np.eye(3)) and np.array_equal(
        A[6:9, 3:6], 40 * np.eye(3)
    )
    assert np.array_equal(A[6:9, 6:9], -0.01 * np.eye(3))
    assert np.array_equal(B[3:6], np.eye(3)) and not B[:3].any() and not B[6:].any()
    sys = error_system(paper_gains)
    assert sys.nstates == 9 and sys.ninputs == 3


def test_lyapunov_paper(paper_gains):
    A, _ = error_system_matrices(paper_gains)
    sol = solve_lyapunov(A, np.eye(9))
    assert np.array_equal(sol.P, sol.P.T)
    assert np.linalg.eigvalsh(sol.P).min() > 0
    assert np.linalg.norm(A.T @ sol.P + sol.P @ A + np.eye(9), 2) < 1e-9
    assert sol.residual < 1e-9
    # independent solvers (ours is the Kronecker form solved by LU): SciPy's Bartels-Stewart
    # and python-control's lyap (MATLAB's A X + X A^T + Q = 0, called with A^T)
    n = A.shape[0]
    P_ref = scipy.linalg.solve_continuous_lyapunov(A.T, -np.eye(n))
    np.testing.assert_allclose(sol.P, P_ref, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(sol.P, control.lyap(A.T, np.eye(n)), rtol=1e-10, atol=1e-14)
    eig = np.linalg.eigvalsh(P_ref)
    assert sol.lambda_min_P == pytest.approx(eig.min(), rel=1e-8)
    assert sol.lambda_max_P == pytest.approx(eig.max(), rel=1e-8)
    assert sol.lambda_min_PinvQ == pytest.approx(1 / eig.max(), rel=1e-8)  # Q = I


def test_lyapunov_general_Q(paper_gains):
    A, _ = error_system_matrices(paper_gains)
    rng = np.random.default_rng(3)
    M = rng.standard_normal((9, 9))
    Q = M @ M.T + 9 * np.eye(9)
    sol = solve_lyapunov(A, Q)
    assert np.linalg.norm(A.T @ sol.P + sol.P @ A + Q) < 1e-8 * np.linalg.norm(Q)
    lam = np.linalg.eigvals(np.linalg.solve(sol.P, Q)).real.min()
    assert sol.lambda_min_PinvQ == pytest.approx(lam, rel=1e-9)


positive = st.floats(min_value=0.05, max_value=200.0)


@settings(max_examples=60, deadline=None)
@given(
    lam=st.lists(positive, min_size=1, max_size=4),
    alpha=st.floats(min_value=1e-3, max_value=50.0),
    beta=st.floats(min_value=1e-3, max_value=5.0),
    gamma=positive,
)
def test_theorem_3_1_property(lam, alpha, beta, gamma):
    """Kv = 2 Lambda, Kp = Lambda^2, alpha, beta, gamma > 0 => A Hurwitz."""
    gains = Gains.from_lambda(lam, len(lam), filter_pole=alpha, beta=beta, gamma=gamma)
    A, _ = error_system_matrices(gains)
    eig = np.linalg.eigvals(A)
    assert eig.real.max() < 0
    assert check_poles(gains).holds


def test_theorem_3_1_needs_positive_lambda():
    with pytest.raises(InputError, match="Theorem 3.1"):
        Gains.from_lambda([1.0, -2.0, 3.0], 3, 0.01, 1.0, 1.0)


@pytest.mark.parametrize(
    "overrides,message",
    [
        (
            dict(kp=-400.0),
            r"^Assumption 2\.1 fails: A has an eigenvalue with real part \+[0-9.]+ "
            r"\(Kp must be positive definite\)$",
        ),
        (
            dict(kv=[-150.0, 40.0, 40.0]),
            r"^Assumption 2\.1 fails: .*\(Kv must be positive definite\)$",
        ),
    ],
)
def test_unstable_A_is_named(overrides, message):
    design = load_design(**overrides)
    with pytest.raises(InputError, match=message):
        require_hurwitz(design.gains)


def test_stable_but_not_positive_definite_gain():
    # stable A, yet Kp is not symmetric: (3.11) requires positive-definite gains
    kp = 400 * np.eye(3)
    kp[0, 1] = 1.0
    design = load_design(kp=kp.tolist())
    with pytest.raises(InputError, match=r"Kp = .*must be symmetric \(\(3\.11\)"):
        require_hurwitz(design.gains)
