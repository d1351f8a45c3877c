"""uncertainty.py: worst-case constants against independent random sampling."""

from __future__ import annotations

import numpy as np
import pytest

from acm_design import InputError, load_model, load_trajectory
from acm_design.analysis.uncertainty import joint_limit_box, trajectory_box, uncertainty_constants


@pytest.fixture(scope="module")
def box():
    return trajectory_box(load_trajectory(), 5.0)


@pytest.fixture(scope="module")
def payload_case(box):
    true = load_model().with_payload(5.0)
    return true, load_model(), uncertainty_constants(true, load_model(), box)


def test_trajectory_box(box):
    np.testing.assert_allclose(np.degrees(box), [[-5, 95], [-50, 50], [40, 140]], atol=1e-9)


def test_payload_constants_beat_random_samples(payload_case, box):
    true, nominal, u = payload_case
    assert 0 < u.c < 1
    rng = np.random.default_rng(99)
    best_m = 0.0
    worst_dinv = [np.inf, 0.0]
    for _ in range(10_000):
        q = rng.uniform(box[:, 0], box[:, 1])
        D = true.inertia(q)
        Dinv = np.linalg.inv(D)
        best_m = max(best_m, np.linalg.norm(Dinv @ (D - nominal.inertia(q)), 2))
        nd = np.linalg.norm(Dinv, 2)
        worst_dinv = [min(worst_dinv[0], nd), max(worst_dinv[1], nd)]
    assert 1 - u.c >= best_m  # the optimiser adds something over sampling
    assert u.worst["DinvdD"].refined
    assert u.b1 <= worst_dinv[0] and u.b2 >= worst_dinv[1]
    # the worst case is where it says
    q = u.worst["DinvdD"].q
    D = true.inertia(q)
    assert np.linalg.norm(np.linalg.solve(D, D - nominal.inertia(q)), 2) == pytest.approx(
        1 - u.c, rel=1e-12
    )


def test_b3_b4_bound_dN(payload_case, box):
    true, nominal, u = payload_case
    rng = np.random.default_rng(5)
    for _ in range(2000):
        q = rng.uniform(box[:, 0], box[:, 1])
        qd = rng.uniform(-4, 4, 3)
        dN = true.bias(q, qd) - nominal.bias(q, qd)
        assert np.linalg.norm(dN) <= u.b3 * qd @ qd + u.b4 + 1e-12  # (3.6)


def test_theta_and_lemma(payload_case):
    _, _, u = payload_case
    np.testing.assert_allclose(u.theta, [u.b2 * u.b3 / u.c, (1 - u.c) / u.c, u.b2 * u.b4 / u.c])
    assert u.assumption_2_2 and u.lemma_3_1_min >= u.c  # Lemma 3.1: 1 + lambda_m(sym E) > c
    assert u.searched == (1, 2)  # q1 does not enter D, N: 2-D search


def test_identical_models(box):
    m = load_model().rounded(2)
    u = uncertainty_constants(m, m, box, samples=500)
    assert u.c == 1.0 and u.b3 == 0 and u.b4 == 0
    assert np.array_equal(u.theta, np.zeros(3)) and np.all(np.isfinite(u.theta))


def test_rounding_only_is_small(box):
    u = uncertainty_constants(load_model(), load_model().rounded(2), box, samples=2000)
    assert 0.99 < u.c < 1 and np.linalg.norm(u.theta) < 1


def test_heavy_payload_full_range_fails_assumption_3_1():
    m = load_model()
    with pytest.raises(
        InputError, match=r"^Assumption 3\.1 fails: \|\|D\^-1 dD\|\| reaches 1\.3\d at q = \["
    ):
        uncertainty_constants(m.with_payload(50.0), m, joint_limit_box(m), samples=3000)


def test_500kg_over_trajectory_box_keeps_c_positive(box):
    m = load_model()
    u = uncertainty_constants(m.with_payload(500.0), m, box, samples=3000)
    assert 0 < u.c < 0.01


def test_degenerate_search_box_is_refused():
    model = load_model()
    box = np.radians([[0.0, 90.0], [10.0, 10.0], [40.0, 140.0]])  # q2 enters D, N: width 0
    with pytest.raises(InputError, match=r"search box is degenerate: q2 in \[10, 10\] deg"):
        uncertainty_constants(model.with_payload(5.0), model.rounded(2), box, samples=100)
    with pytest.raises(InputError, match="finite angles"):
        uncertainty_constants(model, model, np.array([[0, 1], [0, np.inf], [0, 1]]), samples=100)
