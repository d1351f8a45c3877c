"""dynamics.regressor_functions: Y(q, qdot, qdot_r, qddot_r) pi against the RNE and rtb.

The independent reference is roboticstoolbox-python's Puma560 (rebuilt link by
link in conftest.py): the dynamics are linear in the barycentric parameters pi
(m, m c, inertia about the link origin), so column k of its regressor is
tau(pi + e_k) - tau(pi), computed with roboticstoolbox's own RNE after turning
the perturbed pi back into (m, c, I about the centre of mass).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import frictionless_like, rtb_puma

from acm_design import load_model
from acm_design.model.dynamics import regressor_functions


@pytest.fixture(scope="module")
def model():
    return load_model().with_payload(5.0)


@pytest.fixture(scope="module")
def fns(model):
    return regressor_functions(model.arm.geometry_key(), model.arm.n_params)


def test_regressor_times_parameters_is_the_rne_torque(model, fns, rng):
    pi = np.asarray(fns["barycentric"](model.parameters())).ravel()
    for _ in range(50):
        q, qd, qdd = rng.uniform(-2, 2, (3, model.n))
        Y = np.asarray(fns["regressor"](q, qd, qd, qdd))
        tau = model.inverse_dynamics(q, qd, qdd)
        assert np.abs(Y @ pi - tau).max() <= 1e-12 * max(1.0, np.abs(tau).max())


def test_regressor_is_d_qddr_plus_c_qdotr_plus_g(model, fns, rng):
    """qdot_r != qdot: Y pi = D qdd_r + C(q, qdot) qdot_r + G, C from D's Christoffel symbols."""
    pi = np.asarray(fns["barycentric"](model.parameters())).ravel()
    n, h = model.n, 1e-6
    for _ in range(10):
        q, qd, qr, qrr = rng.uniform(-2, 2, (4, n))
        dD = [(model.inertia(q + h * e) - model.inertia(q - h * e)) / (2 * h) for e in np.eye(n)]
        C = np.zeros((n, n))
        for i in range(n):
            for j in range(n):
                C[i, j] = 0.5 * sum(
                    (dD[k][i, j] + dD[j][i, k] - dD[i][j, k]) * qd[k] for k in range(n)
                )
        expected = model.inertia(q) @ qrr + C @ qr + model.gravity(q)
        Y = np.asarray(fns["regressor"](q, qd, qr, qrr))
        np.testing.assert_allclose(Y @ pi, expected, rtol=1e-7, atol=1e-7)


def _rtb_torque(pi, q, qd, qdd):
    """roboticstoolbox's RNE of the arm with barycentric parameters pi (joints 4-6 at rest)."""
    rtb = pytest.importorskip("roboticstoolbox")
    ref = rtb_puma()
    links = []
    for i, lk in enumerate(ref.links):
        m, h = pi[10 * i], pi[10 * i + 1 : 10 * i + 4]
        jxx, jyy, jzz, jxy, jyz, jxz = pi[10 * i + 4 : 10 * i + 10]
        J = np.array([[jxx, jxy, jxz], [jxy, jyy, jyz], [jxz, jyz, jzz]])
        c = h / m if m else np.zeros(3)
        inertia_c = J - m * (c @ c * np.eye(3) - np.outer(c, c))
        armature = pi[60 + i] / lk.G**2 if i < 3 else lk.Jm
        links.append(frictionless_like(lk, m, c, inertia_c, armature))
    robot = rtb.DHRobot(links)
    full = [np.r_[v, 0.0, 0.0, 0.0] for v in (q, qd, qdd)]
    return np.asarray(robot.rne(*full))[:3]


def test_regressor_equals_roboticstoolbox_finite_regressor(model, fns, rng):
    pi = np.asarray(fns["barycentric"](model.parameters())).ravel()
    states = [rng.uniform(-2, 2, (3, model.n)) for _ in range(2)]
    base = [_rtb_torque(pi, *s) for s in states]
    ours = [np.asarray(fns["regressor"](s[0], s[1], s[1], s[2])) for s in states]
    for k in range(pi.size):
        if k % 10 == 0 and pi[k] == 0:  # a massless link stays massless (c = h / m)
            continue
        step = np.zeros(pi.size)
        step[k] = 1.0
        for s, tau0, Y in zip(states, base, ours, strict=True):
            column = _rtb_torque(pi + step, *s) - tau0  # exact: tau is linear in pi
            np.testing.assert_allclose(Y[:, k], column, rtol=1e-8, atol=1e-8, err_msg=str(k))


def test_regressor_rank_is_the_number_of_base_parameters(model, fns, rng):
    """16 combinations of the 63 parameters are identifiable (the rest never enter tau)."""
    rows = [np.asarray(fns["regressor"](*rng.uniform(-2, 2, (4, model.n)))) for _ in range(60)]
    sv = np.linalg.svd(np.vstack(rows), compute_uv=False)
    assert int(np.sum(sv > 1e-9 * sv[0])) == 16
    names = model.arm.parameter_names()
    never = {names[k] for k in np.flatnonzero(np.abs(np.vstack(rows)).max(axis=0) == 0)}
    assert {"link1.m", "link1.Ixx", "link1.Izz"} <= never  # link 1 only turns about its axis
