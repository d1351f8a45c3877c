"""tighten.py: the Q of (2.5) with the smallest ultimate bound d1 of Theorem 2.1 (2.15).

Every check recomputes what it compares against here, from the matrices
returned: A of (3.17) from the gains, the (2.5) residual, the eigenvalues of P
and of P^-1 Q, the bounds of (2.11)-(2.16).
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as sl
from conftest import another_machine

from acm_design import InputError
from acm_design.analysis import analyze, tighten
from acm_design.analysis.bounds import theorem_bounds
from acm_design.analysis.design import load_design
from acm_design.analysis.environments import UncertaintyStore
from acm_design.analysis.tighten import optimize_q

SAMPLES = 500  # the uncertainty constants do not depend on Q: a coarse search is enough


@pytest.fixture(scope="module")
def store():
    return UncertaintyStore()


@pytest.fixture(scope="module")
def design():
    return load_design(search_samples=SAMPLES)


@pytest.fixture(scope="module")
def constants(design, store):
    """c and theta, the way analyze() gets them (the same store: computed once)."""
    return analyze(design, store=store).uncertainty


@pytest.fixture(scope="module")
def diagonal(design, store):
    return optimize_q(design, mode="diagonal", store=store)


@pytest.fixture(scope="module")
def full(design, store):
    return optimize_q(design, mode="full", store=store)


def a_matrix(gains) -> np.ndarray:
    """A of (3.17), written out here."""
    n = gains.n
    eye, zero = np.eye(n), np.zeros((n, n))
    g, b, a = gains.gamma, gains.beta, gains.filter_pole
    return np.block(
        [
            [zero, eye, zero],
            [-gains.kp, -(gains.kv + g * eye), -b * g * eye],
            [gains.kp, gains.kv, -a * eye],
        ]
    )


def bounds_from(design, constants, Q, P):
    """Theorem 2.1 at (Q, P): lambda_m(P) and lambda_m(P^-1 Q) by a generalised eigensolver."""
    lam_p = np.linalg.eigvalsh(P).min()
    lam_pq = sl.eigh(Q, P, eigvals_only=True).min()  # Q v = sigma P v
    a = design.adaptive
    return theorem_bounds(a.eps, a.leakage, a.L, lam_p, lam_pq, constants.c, constants.theta)


def d1_at(design, constants, Q) -> float:
    """(2.15) at Q / lambda_m(Q), P of (2.5) from its Kronecker form (not the code's solver)."""
    Q = Q / np.linalg.eigvalsh(Q).min()
    A = a_matrix(design.gains)
    n = A.shape[0]
    K = np.kron(np.eye(n), A.T) + np.kron(A.T, np.eye(n))  # vec(A^T P + P A), column-major
    P = np.linalg.solve(K, -Q.reshape(-1, order="F")).reshape(n, n, order="F")
    return bounds_from(design, constants, Q, 0.5 * (P + P.T)).d1


def test_the_paper_design_is_9_by_9(design):
    assert a_matrix(design.gains).shape == (9, 9)


@pytest.mark.parametrize("which", ["diagonal", "full"])
def test_q_is_normalised_symmetric_positive_definite(which, request):
    r = request.getfixturevalue(which)
    Q = r.Q_optimal
    assert r.mode == which and r.objective == "d1" and r.normalisation == "lambda_min(Q) = 1"
    assert np.array_equal(Q, Q.T)
    eig = np.linalg.eigvalsh(Q)
    assert abs(eig.min() - 1) < 1e-9
    assert eig.max() / eig.min() <= r.max_condition * (1 + 1e-9)
    assert r.condition == pytest.approx(eig.max() / eig.min(), rel=1e-9)
    if which == "diagonal":
        assert np.count_nonzero(Q - np.diag(np.diag(Q))) == 0


@pytest.mark.parametrize("which", ["diagonal", "full"])
def test_p_solves_the_lyapunov_equation(which, request, design):
    r = request.getfixturevalue(which)
    A, P, Q = a_matrix(design.gains), r.P_optimal, r.Q_optimal
    residual = np.linalg.norm(A.T @ P + P @ A + Q, 2) / np.linalg.norm(Q, 2)  # (2.5)
    assert residual < 1e-9
    assert np.allclose(P, P.T, rtol=1e-12, atol=0)
    assert np.linalg.eigvalsh(P).min() > 0


@pytest.mark.parametrize("which", ["diagonal", "full"])
def test_bounds_equal_theorem_2_1_recomputed(which, request, design, constants):
    """The search reports the bounds of the Q and P it returns (its bookkeeping).

    ``theorem_bounds`` itself is checked against (2.11)-(2.20) written out in
    tests/test_bounds.py; here its inputs come from an independent generalised
    eigensolver, and d1 of (2.15) is written out once more.
    """
    r = request.getfixturevalue(which)
    expected = bounds_from(design, constants, r.Q_optimal, r.P_optimal)
    got = r.bounds_optimal
    for key in ("l_min", "l_max", "mu", "eps_bar", "d0", "d1", "d2"):
        assert getattr(got, key) == pytest.approx(getattr(expected, key), rel=1e-9), key
    assert got.simplified == expected.simplified
    assert r.objective_optimal == got.d1
    # (2.15) by hand
    lam_p = np.linalg.eigvalsh(r.P_optimal).min()
    assert got.d1 == pytest.approx(np.sqrt(got.eps_bar / (got.mu * lam_p)), rel=1e-9)
    assert r.lambda_min_P == pytest.approx(lam_p, rel=1e-9)


@pytest.mark.parametrize("which", ["diagonal", "full"])
def test_never_worse_than_the_start_or_the_identity(which, request, design, constants):
    r = request.getfixturevalue(which)
    d1_identity = d1_at(design, constants, np.eye(9))
    assert r.objective_identity == pytest.approx(d1_identity, rel=1e-9)
    assert r.objective_initial == pytest.approx(d1_identity, rel=1e-9)  # the paper's Q = I
    assert r.bounds_initial.d1 == pytest.approx(d1_identity, rel=1e-9)
    assert r.objective_optimal <= r.objective_initial
    assert r.objective_optimal <= d1_identity * (1 + 1e-12)
    assert r.objective_optimal < 0.05 * d1_identity  # far from a no-op on the paper's design
    assert r.improvement == pytest.approx(r.objective_initial / r.objective_optimal)


def test_full_is_not_worse_than_diagonal(diagonal, full):
    assert full.objective_optimal <= diagonal.objective_optimal * (1 + 1e-9)


@pytest.mark.parametrize("which", ["diagonal", "full"])
def test_no_q_beats_the_floor(which, request, constants, design):
    """lambda_m(Q) >= sigma lambda_m(P) >= 2 mu lambda_m(P): d1 >= (2 eps_bar)^(1/2)."""
    r = request.getfixturevalue(which)
    a = design.adaptive
    eps_bar = constants.c * (
        a.eps / 4 + a.leakage * constants.theta @ constants.theta / (2 * np.diag(a.L).min())
    )  # (2.13)
    assert r.d1_floor == pytest.approx(np.sqrt(2 * eps_bar), rel=1e-12)
    assert r.objective_optimal >= r.d1_floor * (1 - 1e-9)


def test_full_mode_reaches_the_floor_on_the_paper_design(full):
    assert full.objective_optimal == pytest.approx(full.d1_floor, rel=1e-9)
    assert full.success


def test_diagonal_mode_converges(diagonal):  # its time is reported, never asserted
    assert diagonal.success, diagonal.message
    assert diagonal.evaluations > 10 and diagonal.iterations > 0


def test_another_machine_reaches_the_same_d1(design, diagonal):
    """Round-off of another machine (conftest.another_machine: P of (2.5) and the model's
    parameters moved by 1e-12) sends Nelder-Mead along another path -- 6003 evaluations
    instead of ~1086, past its limit -- to the same d1: converged by the value reached."""
    with another_machine():
        other = optimize_q(load_design(search_samples=SAMPLES), mode="diagonal")  # a fresh store
    assert other.success, other.message
    assert other.objective_optimal == pytest.approx(diagonal.objective_optimal, rel=1e-8)
    assert other.message == diagonal.message  # no optimiser path in the message


@pytest.mark.parametrize("which", ["diagonal", "full"])
def test_the_new_design_analyses_to_the_same_bounds(which, request, design, store):
    r = request.getfixturevalue(which)
    assert np.array_equal(r.design.adaptive.Q, r.Q_optimal)
    assert r.design.gains is design.gains and r.design.settings is design.settings
    assert r.design.adaptive.eps == design.adaptive.eps
    result = analyze(r.design, store=store)
    assert result.passed, result.failure()
    assert result.bounds.d1 == pytest.approx(r.bounds_optimal.d1, rel=1e-12)
    assert result.bounds.d2 == pytest.approx(r.bounds_optimal.d2, rel=1e-12)


def test_deterministic(design, store, diagonal, full):
    skip = {"seconds"}
    for first in (diagonal,):  # (the full mode's IPOPT runs with fixed options too)
        again = optimize_q(design, mode=first.mode, store=store).to_json()
        base = first.to_json()
        assert {k: v for k, v in base.items() if k not in skip} == {
            k: v for k, v in again.items() if k not in skip
        }


def test_to_json_is_finite_json(full):
    data = full.to_json()
    text = json.dumps(data, allow_nan=False)
    assert json.loads(text)["objective_optimal"] == full.objective_optimal
    assert {"Q_optimal", "P_optimal", "bounds_initial", "bounds_optimal", "residual"} <= set(data)
    assert data["design_source"].endswith("paper_experiments.toml")


def test_start_is_normalised_and_condition_bounded(design, store, constants):
    """Q = 2 I: the start is I, the bounds before are those of 2 I; kappa(Q) <= 1000 is kept."""
    d = load_design(search_samples=SAMPLES, Q=2.0)
    r = optimize_q(d, store=store, max_condition=1000.0)
    assert np.array_equal(r.Q_initial, 2 * np.eye(9))
    d1_identity = d1_at(design, constants, np.eye(9))
    assert r.objective_initial == pytest.approx(d1_identity, rel=1e-9)
    assert r.bounds_initial.d1 == pytest.approx(d1_identity / np.sqrt(2), rel=1e-9)  # d1 ~ k^-1/2
    assert r.condition <= 1000 * (1 + 1e-9)
    assert r.objective_optimal <= r.objective_initial


def test_a_worse_optimiser_result_returns_the_start(design, store, monkeypatch):
    def bad(theorem, Q0, max_condition):
        return np.diag([1.0] * 6 + [1e3] * 3), True, "Nelder-Mead: pretend", 1  # d1 ~ 101

    monkeypatch.setattr(tighten, "_diagonal_search", bad)
    r = optimize_q(design, store=store)
    assert np.array_equal(r.Q_optimal, np.eye(9))
    assert r.objective_optimal == r.objective_initial
    assert "returning the start" in r.message


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(mode="diag"), "mode = 'diag'"),
        (dict(mode=None), "mode = None"),
        (dict(objective="d2"), "objective = 'd2'"),
        (dict(max_condition=0.5), "max_condition = 0.5"),
        (dict(max_condition=float("nan")), "max_condition = nan"),
        (dict(max_condition="big"), "max_condition = 'big'"),
    ],
)
def test_bad_options(design, kwargs, match):
    with pytest.raises(InputError, match=match) as err:
        optimize_q(design, **kwargs)
    assert "\n" not in str(err.value)


def test_non_diagonal_q_needs_full_mode(design):
    Q = np.eye(9)
    Q[0, 1] = Q[1, 0] = 0.1
    d = replace(design, adaptive=replace(design.adaptive, Q=Q))
    with pytest.raises(InputError, match="mode='full'"):
        optimize_q(d, mode="diagonal")


def test_q_above_max_condition(design):
    d = load_design(search_samples=SAMPLES, Q=[1, 1, 1, 1, 1, 1, 1, 1, 1000])
    with pytest.raises(InputError, match="max_condition = 10"):
        optimize_q(d, max_condition=10)


def test_not_hurwitz_names_assumption_2_1(store):
    d = load_design(search_samples=SAMPLES, filter_pole=0.0, gamma=0.0)  # A has an eigenvalue 0
    with pytest.raises(InputError, match="Assumption 2.1") as err:
        optimize_q(d, store=store)
    assert "\n" not in str(err.value)


def test_c_not_positive_names_assumption_3_1(store):
    d = load_design(search_samples=SAMPLES, payload=10.0, box="joint_limits")  # c < 0
    with pytest.raises(InputError, match="Assumption 3.1") as err:
        optimize_q(d, store=store)
    assert "\n" not in str(err.value)
