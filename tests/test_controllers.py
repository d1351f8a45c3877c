"""controllers/: each control law against the paper's equations in NumPy; Layout; the registry.

Every controller Function (``Simulator(compile=False).controller(NAME).function``)
is called by name at random inputs and compared with the law written here
independently, from the equations: the ACM's (3.7), (3.9)-(3.11), (3.20),
(3.21), (2.4), (2.6)-(2.10); the CTM; the PID (the ACM with u = 0, Remark 3.4);
Slotine and Li's adaptive controller.  The model terms come from
roboticstoolbox-python (``conftest.rtb_puma``, an arm rebuilt link by link),
never from the toolkit's model or regressor.
"""

from __future__ import annotations

import re

import casadi as ca
import numpy as np
import pytest
from conftest import frictionless_like, rtb_puma
from test_simulate import rtb_barycentric

from acm_design import InputError, load_model
from acm_design.controllers import Controller, Field, Layout, available_controllers, make_controller
from acm_design.controllers.base import COMMON_INPUTS
from acm_design.simulation.experiments import load_experiments
from acm_design.simulation.simulate import Simulator

N = 3  # active joints
SAMPLES = 20

#: the nominal models the samples cycle through: the toolkit's and roboticstoolbox's
NOMINALS = (
    ("exact", lambda m: m, dict()),
    ("payload 5 kg", lambda m: m.with_payload(5.0), dict(payload=5.0)),
    ("rounded to 2 digits", lambda m: m.rounded(2), dict(digits=2)),
)

#: output names of each controller's Function: tau, <state>_dot, diagnostics
OUTPUTS = {
    "ACM": ["tau", "xf_dot", "theta_hat_dot", "u", "rho"],
    "CTM": ["tau"],
    "PID": ["tau", "xf_dot"],
    "SL": ["tau", "a_hat_dot", "a_error", "s"],
}

#: outputs that are model terms (3.7) or use the regressor: the only ones q_model may reach
MODEL_OUTPUTS = {"ACM": {"tau"}, "CTM": {"tau"}, "PID": {"tau"}, "SL": {"tau", "a_hat_dot"}}


@pytest.fixture(scope="module")
def sim():
    return Simulator(compile=False)


@pytest.fixture(scope="module")
def nominals():
    """(name, toolkit parameter vector, roboticstoolbox arm) of each nominal model."""
    base = load_model()
    return [(name, make(base).parameters(), rtb_puma(**kw)) for name, make, kw in NOMINALS]


def full(v):
    """A 3-vector of the active joints padded with joints 4-6 at rest (frozen at 0)."""
    return np.concatenate((v, np.zeros(3)))


def mass_matrix(robot, q):
    """D(q) of the active joints: roboticstoolbox's inertia, joints 4-6 frozen at 0."""
    return robot.inertia(full(q))[:N, :N]


def rne(robot, q, qd, qdd):
    """roboticstoolbox's RNE torque of the active joints (joints 4-6 at rest)."""
    return np.asarray(robot.rne(full(q), full(qd), full(qdd)))[:N]


def positive_definite(rng, scale, symmetric=True):
    """A random positive definite n x n gain with eigenvalues of order ``scale``.

    Unsymmetric ones (x^T K x > 0 still) make a transposed gain in a law visible.
    """
    m = rng.normal(size=(N, N))
    k = scale * (m @ m.T / N + 0.5 * np.eye(N))
    if not symmetric:
        skew = rng.normal(size=(N, N))
        k = k + 0.3 * scale * (skew - skew.T)
    return k


def spd(rng, n, scale):
    """A random symmetric positive definite n x n matrix of order ``scale``."""
    m = rng.normal(size=(n, n))
    return scale * (m @ m.T / n + 0.2 * np.eye(n))


def common_inputs(rng, k, nominals):
    """Random t, q, qdot, q_model, qdot_model, references and nominal model of sample k."""
    name, p_nom, robot = nominals[k % len(nominals)]
    x = dict(
        t=rng.uniform(0, 2),
        q=rng.uniform(-2, 2, N),
        qdot=rng.uniform(-2, 2, N),
        q_model=rng.uniform(-2, 2, N),
        qdot_model=rng.uniform(-2, 2, N),
        q_d=rng.uniform(-2, 2, N),
        qdot_d=rng.uniform(-2, 2, N),
        qddot_d=rng.uniform(-5, 5, N),
        p_nom=p_nom,
    )
    return x, robot


def call(fn, inputs):
    """The Function called by name; outputs as flat float arrays."""
    return {k: np.asarray(v, dtype=float).ravel() for k, v in fn(**inputs).items()}


def sat(xi):
    """(2.10): xi inside the unit ball, xi / ||xi|| outside."""
    norm = np.linalg.norm(xi)
    return xi if norm <= 1 else xi / norm


def compensator_expected(x, robust: bool):
    """(3.9)-(3.11), (3.20), (3.21), (2.4)-(2.10) in NumPy, without the model terms.

    Returns ubar of (3.9) and the other outputs; ``robust=False`` is the PID
    (Remark 3.4): u = 0.
    """
    I3 = np.eye(N)
    kp, kv, gamma, beta = x["kp"], x["kv"], x["gamma"], x["beta"]
    e = x["q_d"] - x["q"]  # (3.10)
    ed = x["qdot_d"] - x["qdot"]
    xf = x["xf"]
    out = {"xf_dot": -x["filter_pole"] * xf + kv @ ed + kp @ e}  # (3.11)
    u = np.zeros(N)
    if robust:
        zeta = x["qddot_d"] + (kv + gamma * I3) @ ed + kp @ e + beta * gamma * xf  # (3.20)
        phi = np.array([x["qdot"] @ x["qdot"], np.linalg.norm(zeta), 1.0])  # (3.21)
        rho = x["theta_hat"] @ phi  # (2.4)
        B = np.vstack((np.zeros((N, N)), I3, np.zeros((N, N))))
        alpha = B.T @ x["P"] @ np.concatenate((e, ed, xf))  # (2.8), x of (3.16)
        eta = rho * alpha / x["eps"]  # (2.9)
        u = -rho * sat(eta)  # (2.6)
        theta_dot = -x["leakage"] * x["theta_hat"] + x["L"] @ phi * np.linalg.norm(alpha)  # (2.7)
        out.update(u=u, rho=np.array([rho]), theta_hat_dot=theta_dot, eta_norm=np.linalg.norm(eta))
    ubar = x["qddot_d"] + kv @ ed + kp @ e + gamma * (ed + beta * xf) - u  # (3.9)
    return ubar, out


def compensator_inputs(rng, k):
    """Random gains of (3.9)-(3.11) (unsymmetric K_p, K_v in every other sample) and x_f."""
    sym = k % 2 == 0
    return dict(
        kp=positive_definite(rng, 400.0, sym),
        kv=positive_definite(rng, 40.0, sym),
        filter_pole=rng.uniform(0, 10),
        beta=rng.uniform(0, 1),
        gamma=rng.uniform(0, 200),
        xf=rng.uniform(-1, 1, N),
    )


def test_acm_law_is_the_papers_equations(sim, nominals, rng):
    """ACM: tau = N_o + D_o ubar (3.7), ubar of (3.9) with u = -rho sat(eta) (2.6)-(2.10).

    D_o, N_o are roboticstoolbox's for the nominal model, at (q_model,
    qdot_model); everything else at (q, qdot).  eps is set per sample from the
    NumPy eta so that half the samples have ||eta|| <= 1 (sat linear) and half
    ||eta|| > 1 (sat normalising).
    """
    fn = sim.controller("ACM").function
    inside = 0
    for k in range(SAMPLES):
        x, robot = common_inputs(rng, k, nominals)
        x.update(compensator_inputs(rng, k))
        x.update(
            theta_hat=rng.uniform(0, 5, 3),
            leakage=rng.uniform(0.1, 5),
            L=spd(rng, 3, 1000.0),
            P=spd(rng, 3 * N, 1.0),
            eps=1.0,
        )
        norm_at_1 = compensator_expected(x, robust=True)[1]["eta_norm"]  # ||eta|| ~ 1 / eps
        x["eps"] = norm_at_1 * (rng.uniform(1.2, 10) if k % 2 else rng.uniform(0.01, 0.8))
        ubar, want = compensator_expected(x, robust=True)
        inside += want.pop("eta_norm") <= 1
        q_m, qd_m = x["q_model"], x["qdot_model"]
        want["tau"] = rne(robot, q_m, qd_m, np.zeros(N)) + mass_matrix(robot, q_m) @ ubar  # (3.7)
        assert_outputs(call(fn, x), want)
    assert inside == SAMPLES // 2  # both branches of sat (2.10)


def assert_outputs(got: dict, want: dict) -> None:
    """The same outputs, each equal to 1e-10 of its own size (at least 1)."""
    assert set(got) == set(want)
    for key, value in want.items():
        scale = max(1.0, np.abs(value).max())
        np.testing.assert_allclose(got[key], value, rtol=0, atol=1e-10 * scale, err_msg=key)


def test_pid_law_is_the_acm_without_u(sim, nominals, rng):
    """PID (Remark 3.4): tau = N_o + D_o ubar (3.7) with ubar of (3.9) at u = 0, x_f' of (3.11)."""
    fn = sim.controller("PID").function
    for k in range(SAMPLES):
        x, robot = common_inputs(rng, k, nominals)
        x.update(compensator_inputs(rng, k))
        ubar, want = compensator_expected(x, robust=False)
        q_m, qd_m = x["q_model"], x["qdot_model"]
        want["tau"] = rne(robot, q_m, qd_m, np.zeros(N)) + mass_matrix(robot, q_m) @ ubar  # (3.7)
        assert_outputs(call(fn, x), want)


def test_ctm_law_is_computed_torque(sim, nominals, rng):
    """CTM: tau = N_o(q_m, qdot_m) + D_o(q_m) (qddot_d + K_v edot + K_p e), e of (3.10)."""
    fn = sim.controller("CTM").function
    for k in range(SAMPLES):
        x, robot = common_inputs(rng, k, nominals)
        sym = k % 2 == 0
        x.update(kp=positive_definite(rng, 400.0, sym), kv=positive_definite(rng, 40.0, sym))
        e, ed = x["q_d"] - x["q"], x["qdot_d"] - x["qdot"]
        v = x["qddot_d"] + x["kv"] @ ed + x["kp"] @ e  # (3.9) with gamma = 0, u = 0
        q_m, qd_m = x["q_model"], x["qdot_model"]
        want = rne(robot, q_m, qd_m, np.zeros(N)) + mass_matrix(robot, q_m) @ v  # (3.7)
        got = call(fn, x)
        assert set(got) == {"tau"}
        np.testing.assert_allclose(got["tau"], want, rtol=0, atol=1e-10 * np.abs(want).max())


def random_rtb_arm(rng):
    """A roboticstoolbox arm with the PUMA's geometry and randomly changed inertial parameters.

    Masses and armatures scaled by U(0.5, 1.5) (link 1 given a mass), centres
    of mass moved by up to 5 cm, inertias scaled and a random SPD part added;
    any such arm is a legitimate a_hat (its barycentric vector).
    """
    rtb = pytest.importorskip("roboticstoolbox")
    links = []
    for lk in rtb_puma().links:
        m = float(lk.m) * rng.uniform(0.5, 1.5) if lk.m else rng.uniform(0.5, 2.0)
        r = np.asarray(lk.r, float) + rng.uniform(-0.05, 0.05, 3)
        inertia = np.asarray(lk.I, float) * rng.uniform(0.5, 1.5) + spd(rng, 3, 0.01)
        links.append(frictionless_like(lk, m, r, inertia, lk.Jm * rng.uniform(0.5, 1.5)))
    return rtb.DHRobot(links, name="random")


def christoffel_c(robot, q, qd, h=1e-5):
    """C(q, qdot) of the Christoffel symbols of roboticstoolbox's D (central differences).

    ``C_ij = sum_k 1/2 (dD_ij/dq_k + dD_ik/dq_j - dD_jk/dq_i) qdot_k``.
    """
    dD = [
        (mass_matrix(robot, q + h * e) - mass_matrix(robot, q - h * e)) / (2 * h) for e in np.eye(N)
    ]  # dD[k][i, j] = dD_ij / dq_k
    C = np.zeros((N, N))
    for i in range(N):
        for j in range(N):
            C[i, j] = 0.5 * sum((dD[k][i, j] + dD[j][i, k] - dD[i][j, k]) * qd[k] for k in range(N))
    return C


def reference_torque(robot, q, qd, qd_r, qdd_r):
    """D(q) qdd_r + C(q, qdot) qdot_r + G(q) exactly, from three roboticstoolbox RNE calls.

    C(q, .) . of the Christoffel symbols is a symmetric bilinear form B(qdot,
    qdot_r) whose diagonal B(v, v) is the velocity term of the RNE, so by
    polarisation ``B(a, b) = (B(a + b, a + b) - B(a - b, a - b)) / 4``: with
    ``RNE(q, v, 0) = B(v, v) + G`` the gravity cancels in the difference.
    """
    zero = np.zeros(N)
    polar = (rne(robot, q, qd + qd_r, zero) - rne(robot, q, qd - qd_r, zero)) / 4
    return rne(robot, q, zero, qdd_r) + polar


def test_slotine_li_law(sim, nominals, rng):
    """SL: tau = Y a_hat - K_D s, a_hat' = -Gamma Y^T s, s = q~' + Lambda q~, a_error.

    q~ = q - q_d, qdot_r = qdot_d - Lambda q~, qddot_r = qddot_d - Lambda q~';
    Y, as the docs say, at (q_model, qdot_model).  a_hat is the barycentric
    vector of a random roboticstoolbox arm A, so
    ``Y a_hat = D_A(q_m) qddot_r + C_A(q_m, qdot_m) qdot_r + G_A(q_m)`` with D_A
    (``inertia``), G_A (``gravload``) from roboticstoolbox and C_A from
    finite-difference Christoffel symbols of D_A (to 1e-7); the exact
    polarisation form (:func:`reference_torque`) agrees with it.

    a_hat' is checked without any regressor: Y is linear in the parameters,
    so for the barycentric vector b of any other arm B,
    ``(Y^T s) . (b - a_hat) = s^T (tau_r(B) - tau_r(A))`` with tau_r the
    reference torque above.  With g = -a_hat' / Gamma (Gamma a random positive
    diagonal) this is checked along four random arms per sample: an error in
    any entry of a_hat' (including the parameters that never enter the
    torque, whose entries must be 0) shows up along random directions.
    """
    fn = sim.controller("SL").function
    nominal_bary = {name: rtb_barycentric(robot) for name, _, robot in nominals}
    for k in range(SAMPLES):
        x, _ = common_inputs(rng, k, nominals)
        arm, *others = (random_rtb_arm(rng) for _ in range(5))
        sym = k % 2 == 0
        x.update(
            a_hat=rtb_barycentric(arm),
            Lambda=positive_definite(rng, 20.0, sym),
            KD=positive_definite(rng, 100.0, sym),
            Gamma=rng.uniform(0.1, 10, x["p_nom"].size),
        )
        lam = x["Lambda"]
        err, err_dot = x["q"] - x["q_d"], x["qdot"] - x["qdot_d"]
        s = err_dot + lam @ err
        qd_r = x["qdot_d"] - lam @ err
        qdd_r = x["qddot_d"] - lam @ err_dot
        q_m, qd_m = x["q_model"], x["qdot_model"]
        gravity = np.asarray(arm.gravload(full(q_m)))[:N]
        y_a = mass_matrix(arm, q_m) @ qdd_r + christoffel_c(arm, q_m, qd_m) @ qd_r + gravity
        exact = reference_torque(arm, q_m, qd_m, qd_r, qdd_r)
        np.testing.assert_allclose(exact, y_a, rtol=0, atol=1e-7 * np.abs(y_a).max(), err_msg="C")
        got = call(fn, x)
        assert set(got) == {"tau", "a_hat_dot", "a_error", "s"}
        np.testing.assert_allclose(got["s"], s, rtol=0, atol=1e-12 * np.abs(s).max(), err_msg="s")
        tau = exact - x["KD"] @ s
        np.testing.assert_allclose(
            got["tau"], tau, rtol=0, atol=1e-10 * np.abs(tau).max(), err_msg="tau"
        )
        a_nominal = nominal_bary[nominals[k % len(nominals)][0]]
        np.testing.assert_allclose(
            got["a_error"], [np.linalg.norm(x["a_hat"] - a_nominal)], rtol=1e-12, err_msg="a_error"
        )
        g = -got["a_hat_dot"] / x["Gamma"]  # Y^T s
        directions = [rtb_barycentric(b) - x["a_hat"] for b in others]
        along = [g @ v for v in directions]
        want = [s @ (reference_torque(b, q_m, qd_m, qd_r, qdd_r) - exact) for b in others]
        size = max(np.abs(g) @ np.abs(v) for v in directions)
        np.testing.assert_allclose(along, want, rtol=1e-9, atol=1e-12 * size, err_msg="a_hat_dot")


def test_reference_helpers_are_roboticstoolbox_rne():
    """The NumPy side of the comparisons is itself checked: D, N from roboticstoolbox match (3.1).

    D_o qdd + N_o(q, qdot) is roboticstoolbox's RNE torque at qdd (so the model
    terms of (3.7) the tests use are those of one arm), and the polarisation
    form of :func:`reference_torque` with qdot_r = qdot is the RNE itself.
    """
    rng = np.random.default_rng(5)
    robot = rtb_puma(payload=5.0)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-2, 2, (3, N))
        tau = rne(robot, q, qd, qdd)
        split = mass_matrix(robot, q) @ qdd + rne(robot, q, qd, np.zeros(N))
        np.testing.assert_allclose(split, tau, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(reference_torque(robot, q, qd, qd, qdd), tau, atol=1e-12)


@pytest.mark.parametrize("name", list(OUTPUTS))
def test_model_inputs_reach_only_the_model_terms(sim, nominals, rng, name):
    """q_model, qdot_model enter N_o, D_o of (3.7) (SL: the regressor), nothing else.

    Structurally (CasADi's dependency analysis) and numerically: moving
    (q_model, qdot_model) leaves every other output bit-identical and changes
    the model outputs.
    """
    controller = sim.controller(name)
    fn = controller.function
    for model_input in ("q_model", "qdot_model"):
        reach = {o for o in fn.name_out() if any(fn.which_depends(model_input, [o], 1, False))}
        assert reach == MODEL_OUTPUTS[name], model_input
    x, _ = common_inputs(rng, 0, nominals)
    for f in (*controller.states.fields, *controller.parameters.fields):
        x[f.name] = rng.uniform(0.5, 1.5, f.shape)
    moved = dict(x, q_model=x["q_model"] + 0.1, qdot_model=x["qdot_model"] - 0.2)
    a, b = call(fn, x), call(fn, moved)
    for key in a:
        if key in MODEL_OUTPUTS[name]:
            assert np.abs(a[key] - b[key]).max() > 1e-6, key
        else:
            assert np.array_equal(a[key], b[key]), key


@pytest.mark.parametrize("name", list(OUTPUTS))
def test_loop_function_is_the_function_with_lumped_parameters(sim, nominals, rng, name):
    """The closed loop's variant (``bodies_nom`` an input) gives the public Function's numbers."""
    controller = sim.controller(name)
    fn, loop = controller.function, controller.loop_function
    assert loop.name_in() == [*fn.name_in(), "bodies_nom"] and loop.name_out() == fn.name_out()
    lumped = load_model().functions["lumped_parameters"]
    for i in range(len(nominals)):
        x, _ = common_inputs(rng, i, nominals)
        for f in (*controller.states.fields, *controller.parameters.fields):
            x[f.name] = rng.uniform(0.5, 1.5, f.shape)
        bodies = lumped(params=x["p_nom"])["bodies"].full().ravel()
        a, b = call(fn, x), call(loop, dict(x, bodies_nom=bodies))
        for key in a:
            np.testing.assert_allclose(b[key], a[key], rtol=1e-13, atol=1e-12, err_msg=key)
        # another arm's lumped parameters move the (3.7) model terms: they are really used
        # (Slotine-Li's model terms are its regressor and estimate, not the nominal model)
        other = call(loop, dict(x, bodies_nom=1.1 * bodies))
        moved = np.abs(other["tau"] - a["tau"]).max()
        assert moved > 1e-3 if name != "SL" else moved == 0.0


@pytest.mark.parametrize("name", list(OUTPUTS))
def test_declared_outputs_are_the_functions(sim, name):
    """tau, <state>_dot per state, then the diagnostics: names and shapes of the Function."""
    controller = sim.controller(name)
    fn = controller.function
    assert fn.name() == f"{controller.key}_controller"
    assert list(controller.output_names) == OUTPUTS[name] == fn.name_out()
    expected = ["tau", *(f"{f.name}_dot" for f in controller.states.fields)]
    expected += list(controller.diagnostics.names)
    assert fn.name_out() == expected
    shapes = {"tau": (N, 1)}
    shapes.update({f"{f.name}_dot": f.shape for f in controller.states.fields})
    shapes.update({f.name: f.shape for f in controller.diagnostics.fields})
    for out in fn.name_out():
        assert fn.size_out(out) == shapes[out], out
    ins = [n for n, _ in COMMON_INPUTS] + list(controller.states.names)
    ins += list(controller.parameters.names)
    assert fn.name_in() == ins


# ------------------------------------------------------------------ Layout


def random_layout(rng):
    """Six fields of random shapes (vectors and matrices)."""
    fields = [Field(f"f{i}", int(rng.integers(1, 5)), int(rng.integers(1, 4))) for i in range(6)]
    return Layout(fields)


def test_layout_round_trips(rng):
    """pack(unpack(v)) == v and unpack(pack(d)) == d; matrices column-major."""
    for _ in range(20):
        lay = random_layout(rng)
        v = rng.normal(size=lay.size)
        d = lay.unpack(v)
        assert list(d) == list(lay.names)
        for f in lay.fields:
            assert d[f.name].shape == (f.shape if f.cols > 1 else (f.rows,))
            np.testing.assert_array_equal(d[f.name].ravel(order="F"), v[lay.slice(f.name)])
        np.testing.assert_array_equal(lay.pack(d), v)
        values = {f.name: rng.normal(size=f.shape) for f in lay.fields}
        back = lay.unpack(lay.pack(values))
        for f in lay.fields:
            np.testing.assert_array_equal(back[f.name].reshape(f.shape, order="F"), values[f.name])


def test_layout_is_column_major():
    """Matrices are stored column by column, as CasADi does (``M[:, 0]`` first)."""
    lay = Layout([Field("a", 2), Field("M", 2, 3), Field("s", 1)])
    M = np.array([[1.0, 3.0, 5.0], [2.0, 4.0, 6.0]])
    v = lay.pack({"a": [-1.0, 0.0], "M": M, "s": 7.0})
    np.testing.assert_array_equal(v, [-1, 0, 1, 2, 3, 4, 5, 6, 7])
    assert lay.slice("M") == slice(2, 8) and lay.size == 9
    np.testing.assert_array_equal(lay.unpack(v)["M"], M)


@pytest.mark.parametrize(
    "values,match",
    [
        ({"a": [1.0, 2.0]}, r"missing \['M'\]"),
        ({"a": [1.0, 2.0], "M": np.zeros((2, 3)), "b": 1.0}, r"unknown \['b'\]"),
        ({"a": [1.0, 2.0, 3.0], "M": np.zeros((2, 3))}, r"a: expected shape \(2, 1\)"),
        ({"a": [1.0, 2.0], "M": np.zeros((3, 2))}, r"M: expected shape \(2, 3\)"),
        ({"a": [1.0, 2.0], "M": np.zeros(5)}, r"M: expected shape \(2, 3\)"),
        ({"a": [[1.0, 2.0]], "M": np.zeros((2, 3))}, r"a: expected shape \(2, 1\), got \(1, 2\)"),
    ],
)
def test_layout_pack_errors(values, match):
    """A missing, unknown or wrongly shaped field is a ValueError naming it."""
    lay = Layout([Field("a", 2), Field("M", 2, 3)])
    with pytest.raises(ValueError, match=match):
        lay.pack(values)


def test_layout_rejects_duplicate_names():
    with pytest.raises(ValueError, match="unique"):
        Layout([Field("a", 1), Field("a", 2)])


@pytest.mark.parametrize("sym", [ca.SX.sym, ca.MX.sym])
def test_layout_symbolic_unpack(rng, sym):
    """unpack of a CasADi column: the fields' shapes, the same entries as the numeric unpack."""
    lay = random_layout(rng)
    v = sym("v", lay.size)
    parts = lay.unpack(v)
    for f in lay.fields:
        assert parts[f.name].shape == f.shape
    fn = ca.Function("unpacked", [v], [parts[n] for n in lay.names], ["v"], list(lay.names))
    num = rng.normal(size=lay.size)
    numeric = lay.unpack(num)
    for f in lay.fields:
        value = np.asarray(fn(v=num)[f.name])
        assert value.shape == f.shape
        np.testing.assert_array_equal(value, numeric[f.name].reshape(f.shape, order="F"))
    packed = ca.Function("packed", [v], [lay.pack_symbolic(parts)])
    np.testing.assert_array_equal(np.asarray(packed(num)).ravel(), num)


# ---------------------------------------------------------------- registry


@pytest.fixture(scope="module")
def arm():
    model = load_model()
    return (model.arm.geometry_key(), model.arm.n_params)


def test_every_method_of_the_experiments_file_makes_its_controller(arm):
    """make_controller for every [methods.X] entry: the class of its controller module."""
    methods = load_experiments().methods
    assert {"ACM", "CTM", "PID", "SL"} <= set(methods)
    for name, entry in methods.items():
        controller = make_controller(name, entry, arm)
        assert isinstance(controller, Controller)
        assert controller.name == name and controller.key == entry["controller"]
        assert controller.n == N and controller.n_params == arm[1]


def test_unknown_controller_module_lists_the_known_ones(arm):
    """Every module of the package but base and compensator_law is a controller; all are listed."""
    known = available_controllers()
    assert {"acm", "ctm", "pid", "slotine_li"} <= set(known) and known == sorted(known)
    assert not {"base", "compensator_law"} & set(known)
    listed = re.escape(f"(known: {', '.join(known)})")
    with pytest.raises(InputError, match=rf"^controller 'lqr' unknown {listed}$"):
        make_controller("LQR", {"controller": "lqr"}, arm)
    with pytest.raises(InputError, match="controller 'base' unknown"):
        make_controller("B", {"controller": "base"}, arm)
    with pytest.raises(InputError, match="expected a module name"):
        make_controller("X", {}, arm)


@pytest.mark.parametrize(
    "name,entry,field",
    [
        ("SL", {"controller": "slotine_li", "Lambda": 20.0, "KD": 100.0, "Gama": 1.0}, "Gama"),
        ("ACM", {"controller": "acm", "kp": 400.0}, "kp"),
    ],
)
def test_unknown_field_of_a_method_entry_is_named(arm, name, entry, field):
    """A misspelt setting of a method is refused by name, not ignored."""
    with pytest.raises(InputError, match=rf"methods\.{name}: unknown field\(s\) {field}"):
        make_controller(name, entry, arm)


def test_only_the_acm_claims_theorem_2_1_and_a_false_claim_is_refused():
    """Studies and renderers ask the controller (Controller.theorem_2_1), not its key."""
    from acm_design.controllers.ctm import CTM

    sim = Simulator()
    claims = {m: sim.controller(m).theorem_2_1 for m in sim.suite.methods}
    assert claims == {"ACM": True, "CTM": False, "PID": False, "SL": False}

    class Claims(CTM):  # no x_f, theta_hat or P: Theorem 2.1 cannot be its guarantee
        theorem_2_1 = True

    arm = (sim.model.arm.geometry_key(), sim.model.arm.n_params)
    with pytest.raises(ValueError, match="Theorem 2.1 needs the states"):
        Claims("X", arm)
