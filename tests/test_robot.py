"""robot.py / dynamics.py: the symbolic PUMA 560 against independent references."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import rtb_puma
from scipy.integrate import solve_ivp

from acm_design import InputError, load_model

N_STATES = 50


def variants():
    true = load_model("puma560")
    for armature in (True, False):
        base = true.with_armature(armature)
        yield f"true-arm{armature}", base, dict(armature=armature)
        yield f"payload-arm{armature}", base.with_payload(5.0), dict(payload=5.0, armature=armature)
        yield f"nominal-arm{armature}", base.rounded(2), dict(digits=2, armature=armature)


@pytest.mark.parametrize(
    "label,model,ref_kw", list(variants()), ids=lambda v: v if isinstance(v, str) else ""
)
def test_dynamics_equal_roboticstoolbox(label, model, ref_kw, rng):
    ref = rtb_puma(**ref_kw)
    worst_d = worst_n = 0.0
    for _ in range(N_STATES):
        q = rng.uniform(-np.pi, np.pi, 3)
        qd = rng.uniform(-3, 3, 3)
        Q, QD = np.r_[q, 0, 0, 0], np.r_[qd, 0, 0, 0]
        D_ref = ref.inertia(Q)[:3, :3]
        N_ref = ref.rne(Q, QD, np.zeros(6))[:3]
        D, N = model.inertia(q), model.bias(q, qd)
        worst_d = max(worst_d, np.abs(D - D_ref).max() / np.abs(D_ref).max())
        worst_n = max(worst_n, np.abs(N - N_ref).max() / np.abs(N_ref).max())
        np.testing.assert_allclose(model.gravity(q), ref.gravload(Q)[:3], rtol=1e-9, atol=1e-9)
    assert worst_d < 1e-9, label
    assert worst_n < 1e-9, label


@pytest.mark.parametrize("payload", [0.0, 5.0])
def test_lumped_dynamics_equal_roboticstoolbox(payload, rng):
    """The closed loop's Functions (lumped parameters computed once) against roboticstoolbox."""
    model = load_model().with_payload(payload)
    ref = rtb_puma(payload=payload)
    fns = model.functions
    bodies = fns["lumped_parameters"](params=model.parameters())["bodies"]
    for _ in range(N_STATES):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-3, 3, 3), rng.uniform(-9, 9, 3)
        Q, QD, QDD = np.r_[q, 0, 0, 0], np.r_[qd, 0, 0, 0], np.r_[qdd, 0, 0, 0]
        tau_ref = ref.rne(Q, QD, QDD)[:3]
        tau = fns["inverse_dynamics_lumped"](q=q, qdot=qd, qddot=qdd, bodies=bodies)["tau"]
        np.testing.assert_allclose(tau.full().ravel(), tau_ref, rtol=1e-10, atol=1e-10)
        # forward dynamics: D^-1 (tau - N) from roboticstoolbox's own D and N
        want = np.linalg.solve(ref.inertia(Q)[:3, :3], tau_ref - ref.rne(Q, QD, np.zeros(6))[:3])
        got = fns["forward_dynamics_lumped"](q=q, qdot=qd, tau=tau_ref, bodies=bodies)["qddot"]
        np.testing.assert_allclose(got.full().ravel(), want, rtol=1e-9, atol=1e-9)
        # a side check (the same recursion, parameters lumped per call): the Functions agree
        per_call = model.inverse_dynamics(q, qd, qdd)
        np.testing.assert_allclose(tau.full().ravel(), per_call, rtol=1e-14, atol=1e-12)


def test_frozen_joint_between_active_joints_equals_roboticstoolbox(rng):
    """Joints 1 and 3 driven, joint 2 frozen at 0.4 rad: the recursion keeps it as a body."""
    from acm_design.model.dynamics import build_functions

    model, ref = load_model(), rtb_puma()
    dh, gravity, _, _, hand_frame, tool = model.arm.geometry_key()
    key = (dh, gravity, (0, 2), (0.4, 0.0, 0.0, 0.0), hand_frame, tool)
    links = np.asarray(model.parameters())[:60]
    armature = [float(ref.links[j].Jm * ref.links[j].G ** 2) for j in (0, 2)]
    params = np.r_[links, armature]
    fns = build_functions(key, params.size)
    bodies = fns["lumped_parameters"](params=params)["bodies"]
    for _ in range(20):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2), rng.uniform(-9, 9, 2)
        Q = np.r_[q[0], 0.4, q[1], 0, 0, 0]
        QD, QDD = np.r_[qd[0], 0, qd[1], 0, 0, 0], np.r_[qdd[0], 0, qdd[1], 0, 0, 0]
        tau_ref = ref.rne(Q, QD, QDD)[[0, 2]]
        for tau in (
            fns["inverse_dynamics"](q=q, qdot=qd, qddot=qdd, params=params)["tau"],
            fns["inverse_dynamics_lumped"](q=q, qdot=qd, qddot=qdd, bodies=bodies)["tau"],
        ):
            np.testing.assert_allclose(tau.full().ravel(), tau_ref, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize(
    "active,frozen",
    [((0, 2, 3), (0.4, 0.7, -0.2)), ((1, 3), (0.5, 0.1, 0.2, -0.3)), ((0, 1, 2, 3, 4, 5), ())],
    ids=["frozen-between", "frozen-first", "all-driven"],
)
def test_general_chain_equals_roboticstoolbox(active, frozen):
    """Any standard-DH chain: random a and d, twists other than 0 and +-pi/2, tilted gravity.

    The PUMA's twists make the link rotations signed permutations; here the
    recursion in link coordinates must hold for general ones too, with frozen
    joints first, between and after the driven ones (lumped onto the last).
    """
    rtb = pytest.importorskip("roboticstoolbox")
    from acm_design.model.dynamics import build_functions

    rng = np.random.default_rng(1)
    twists = (0.3, -1.1, np.pi / 2, 2.0, np.pi, -np.pi / 2)
    dh = tuple((float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-0.4, 0.4)), t) for t in twists)
    gravity = (0.3, -2.0, -9.81)
    params, links = [], []
    for a, d, alpha in dh:
        m, c = rng.uniform(1, 5), rng.uniform(-0.2, 0.2, 3)
        A = rng.normal(size=(3, 3))
        inertia = A @ A.T * 0.1 + 0.05 * np.eye(3)
        six = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[1, 2]]
        six.append(inertia[0, 2])
        params += [m, *c, *six]
        links.append(rtb.RevoluteDH(a=a, d=d, alpha=alpha, m=m, r=c, I=six, Jm=0, G=1, B=0))
    armature = rng.uniform(0.1, 1, len(active))
    p = np.r_[params, armature]
    robot = rtb.DHRobot(links, gravity=np.array(gravity))
    fns = build_functions((dh, gravity, active, frozen, 5, (0.0, 0.0, 0.0)), p.size)
    bodies = fns["lumped_parameters"](params=p)["bodies"]
    for _ in range(20):
        q, qd, qdd = (rng.uniform(-3, 3, len(active)) for _ in range(3))
        Q, QD, QDD = np.zeros(6), np.zeros(6), np.zeros(6)
        rest = iter(frozen)
        for j in range(6):
            if j in active:
                k = active.index(j)
                Q[j], QD[j], QDD[j] = q[k], qd[k], qdd[k]
            else:
                Q[j] = next(rest)
        tau_ref = robot.rne(Q, QD, QDD)[list(active)] + armature * qdd
        scale = np.abs(tau_ref).max()
        for tau in (
            fns["inverse_dynamics"](q=q, qdot=qd, qddot=qdd, params=p)["tau"],
            fns["inverse_dynamics_lumped"](q=q, qdot=qd, qddot=qdd, bodies=bodies)["tau"],
        ):
            np.testing.assert_allclose(tau.full().ravel(), tau_ref, rtol=0, atol=1e-11 * scale)
        back = fns["forward_dynamics_lumped"](q=q, qdot=qd, tau=tau_ref, bodies=bodies)["qddot"]
        np.testing.assert_allclose(back.full().ravel(), qdd, rtol=1e-9, atol=1e-9)


def test_hand_position_equals_roboticstoolbox(rng):
    ref, model = rtb_puma(), load_model()
    for _ in range(N_STATES):
        q = rng.uniform(-np.pi, np.pi, 3)
        np.testing.assert_allclose(
            model.hand_position(q), ref.fkine(np.r_[q, 0, 0, 0]).t, atol=1e-12
        )


def test_payload_adds_point_mass_inertia(rng):
    """D_p(q) = m J^T J with J the hand point's translational Jacobian (roboticstoolbox)."""
    ref, model = rtb_puma(), load_model()
    heavy = model.with_payload(5.0)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 3)
        J = ref.jacob0(np.r_[q, 0, 0, 0])[:3, :3]
        np.testing.assert_allclose(heavy.inertia(q) - model.inertia(q), 5.0 * J.T @ J, atol=1e-12)
        np.testing.assert_allclose(
            heavy.gravity(q) - model.gravity(q), -5.0 * J.T @ np.array([0, 0, -9.81]), atol=1e-10
        )


def test_rounding_changes_parameters_not_geometry():
    true, nominal = load_model(), load_model().rounded(2)
    assert nominal.links()[1].mass == 17.0 and true.links()[1].mass == 17.4
    assert nominal.links()[1].com == (-0.36, 0.006, 0.23)
    assert nominal.links()[2].inertia[2][2] == 0.013  # 0.0125 -> half away from zero
    assert [lk.a for lk in nominal.links()] == [lk.a for lk in true.links()]
    assert load_model().rounded(1).links()[1].mass == 20.0
    dD, dN = true.delta(nominal)
    q = np.array([0.1, 0.2, 0.3])
    assert np.abs(dD(q)).max() > 1e-3 and np.abs(dN(q, q)).max() > 1e-3
    zero_dD, zero_dN = true.delta(true)
    assert np.abs(zero_dD(q)).max() == 0 and np.abs(zero_dN(q, q)).max() == 0


@pytest.mark.parametrize("armature", [True, False])
def test_inertia_symmetric_positive_definite(armature, rng):
    model = load_model().with_payload(5.0).with_armature(armature)
    for _ in range(N_STATES):
        D = model.inertia(rng.uniform(-np.pi, np.pi, 3))
        assert np.array_equal(D, D.T)
        assert np.linalg.eigvalsh(D).min() > 1e-3


def christoffel_coriolis(model):
    """C(q, qdot) from Christoffel symbols of the symbolic D, and Ddot (test's own)."""
    q, qd = ca.SX.sym("q", 3), ca.SX.sym("qd", 3)
    D = model.inertia(q)
    dD = [ca.jacobian(D[:, j], q) for j in range(3)]  # dD[j][k, i] = d D_kj / d q_i
    C = ca.SX.zeros(3, 3)
    for k in range(3):
        for j in range(3):
            for i in range(3):
                C[k, j] += 0.5 * (dD[j][k, i] + dD[i][k, j] - dD[j][i, k]) * qd[i]
    Ddot = ca.SX.zeros(3, 3)
    for j in range(3):
        Ddot[:, j] = dD[j] @ qd
    return ca.Function("cc", [q, qd], [C, Ddot])


def test_coriolis_from_christoffel_and_skew_symmetry(rng):
    model = load_model().with_payload(5.0)
    cc = christoffel_coriolis(model)
    for _ in range(N_STATES):
        q, qd = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-3, 3, 3)
        C, Ddot = (np.asarray(x) for x in cc(q, qd))
        S = Ddot - 2 * C
        assert np.abs(S + S.T).max() < 1e-12
        np.testing.assert_allclose(model.bias(q, qd) - model.gravity(q), C @ qd, atol=1e-11)


def dh_potential_energy(q):
    """Potential energy of the payload-free PUMA written out from the data (test's own)."""
    from pathlib import Path

    from acm_design.model.data_files import tomllib  # tomllib, or tomli on Python 3.10

    data = tomllib.loads((Path(__file__).parents[1] / "models" / "puma560.toml").read_text())
    T = ca.SX.eye(4)
    V = 0
    for i, lk in enumerate(data["link"]):
        th = q[i] if i < 3 else 0.0
        a, d, al = lk["a"], lk["d"], lk["alpha"]
        A = ca.SX(ca.DM([[0, 0, 0, a], [0, 0, 0, 0], [0, np.sin(al), np.cos(al), d], [0, 0, 0, 1]]))
        A[0, 0], A[0, 1], A[0, 2] = ca.cos(th), -ca.sin(th) * np.cos(al), ca.sin(th) * np.sin(al)
        A[1, 0], A[1, 1], A[1, 2] = ca.sin(th), ca.cos(th) * np.cos(al), -ca.cos(th) * np.sin(al)
        A[0, 3], A[1, 3] = a * ca.cos(th), a * ca.sin(th)
        T = T @ A
        com = T @ ca.DM([*lk["com"], 1.0])
        V += lk["mass"] * 9.81 * com[2]
    return V


def test_gravity_is_gradient_of_potential_energy(rng):
    q = ca.SX.sym("q", 3)
    V = dh_potential_energy(q)
    grad = ca.Function("g", [q], [ca.gradient(V, q)])
    model = load_model()
    for _ in range(N_STATES):
        qv = rng.uniform(-np.pi, np.pi, 3)
        np.testing.assert_allclose(model.gravity(qv), np.asarray(grad(qv)).ravel(), atol=1e-10)
        assert abs(model.potential_energy(qv) - float(ca.Function("V", [q], [V])(qv))) < 1e-10


def test_passive_arm_conserves_energy():
    """tau = 0 with gravity: total energy constant over 1 s (DOP853, tight tolerances)."""
    model = load_model()
    q_sym = ca.SX.sym("q", 3)
    V = ca.Function("V", [q_sym], [dh_potential_energy(q_sym)])

    def rhs(_t, x):
        return np.r_[x[3:], model.forward_dynamics(x[:3], x[3:], np.zeros(3))]

    def energy(x):
        return model.kinetic_energy(x[:3], x[3:]) + float(V(x[:3]))

    x0 = np.r_[0.3, 0.9, -0.4, 1.0, -0.5, 2.0]
    sol = solve_ivp(rhs, (0, 1), x0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    assert sol.success
    E = np.array([energy(sol.sol(t)) for t in np.linspace(0, 1, 101)])
    swing = np.ptp(
        [model.kinetic_energy(sol.sol(t)[:3], sol.sol(t)[3:]) for t in np.linspace(0, 1, 101)]
    )
    assert swing > 1.0  # the arm really moves: kinetic energy changes by > 1 J
    assert np.ptp(E) < 1e-8 * max(1.0, abs(E[0]))


def test_symbolic_inputs_give_expressions():
    model = load_model()
    q = ca.SX.sym("q", 3)
    D = model.inertia(q)
    assert isinstance(D, ca.SX) and D.shape == (3, 3)
    fn = model.functions["inertia"]
    assert fn.name_in() == ["q", "params"] and fn.name_out() == ["D"]
    assert set(model.functions) >= {
        "inertia",
        "bias",
        "gravity",
        "forward_dynamics",
        "hand_position",
    }
    # one Function for every variant: only the parameter vector differs
    assert model.with_payload(5).functions["inertia"] is fn
    assert model.parameters().shape == (model.arm.n_params,) == (63,)


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda m: m.inertia([0.0, 0.1]), "expected 3 entries"),
        (lambda m: m.bias([0.0, np.nan, 0.0], [0, 0, 0]), "finite"),
        (lambda m: m.rounded(0), "digits = 0"),
        (lambda m: m.with_payload(-1.0), "payload mass = -1.0"),
    ],
)
def test_bad_input_one_line(call, match):
    with pytest.raises(InputError, match=match) as info:
        call(load_model())
    assert "\n" not in str(info.value)


# ------------------------------------------------------------ the six-joint PUMA


def test_six_joint_puma_equals_roboticstoolbox(rng):
    """puma560_6dof (derived from puma560.toml: all six joints driven): D, N, G and the hand
    against roboticstoolbox's Puma560 with every joint moving, 1e-9 relative."""
    model, ref = load_model("puma560_6dof"), rtb_puma()
    assert model.n == 6 and model.arm.links == load_model("puma560").arm.links  # one source
    worst = 0.0
    for _ in range(N_STATES):
        q, qd = rng.uniform(-np.pi, np.pi, 6), rng.uniform(-3, 3, 6)
        D_ref, N_ref = ref.inertia(q), ref.rne(q, qd, np.zeros(6))
        worst = max(worst, np.abs(model.inertia(q) - D_ref).max() / np.abs(D_ref).max())
        worst = max(worst, np.abs(model.bias(q, qd) - N_ref).max() / np.abs(N_ref).max())
        np.testing.assert_allclose(model.gravity(q), ref.gravload(q), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(model.hand_position(q), ref.fkine(q).t, rtol=0, atol=1e-12)
    assert worst < 1e-9


def test_six_joint_puma_holds_roboticstoolbox_friction():
    rtb = pytest.importorskip("roboticstoolbox")
    friction = load_model("puma560_6dof").arm.friction
    for j, lk in enumerate(rtb.models.DH.Puma560().links):
        assert friction.B[j] == lk.B
        assert (friction.Tc_plus[j], friction.Tc_minus[j]) == tuple(lk.Tc)
