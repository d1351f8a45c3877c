"""simulate.py / closed_loop.py / controllers.py: the closed loop against independent references."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import rtb_puma
from scipy.integrate import solve_ivp
from scipy.linalg import solve_continuous_lyapunov

from acm_design import InputError, load_trajectory
from acm_design.guarantees import theorem_check
from acm_design.simulate import SimSettings, Simulator
from acm_design.table import method_ratios, table_rows

NO_DELAY = ["ACM/P", "ACM/L", "ACM/LP", "CTM/P", "CTM/L", "CTM/LP"]


@pytest.fixture(scope="module")
def sim():
    s = Simulator()
    s.artifact()
    return s


@pytest.fixture(scope="module")
def table(sim):
    return {r.name: r for r in sim.run_all()}


def scipy_reference(method: str, payload: float, digits: int | None):
    """The closed loop from the paper's equations: roboticstoolbox arm, NumPy control law.

    Written independently of acm_design's controller, closed loop and RK4:
    (3.7), (3.9)-(3.11), (2.6)-(2.10), (3.20)-(3.21), P from SciPy's Lyapunov
    solver, integrated by solve_ivp (DOP853, rtol 1e-10).
    """
    plant, nominal = rtb_puma(payload=payload), rtb_puma(digits=digits)
    traj = load_trajectory()
    kp, kv, alpha, beta = 400 * np.eye(3), 40 * np.eye(3), 0.01, 0.9999
    gamma = 100.0 if method == "ACM" else 0.0
    eps, lam, L = 0.01, 1.0, (1000.0 if method == "ACM" else 0.0) * np.eye(3)
    I3, Z3 = np.eye(3), np.zeros((3, 3))
    A = np.block(
        [[Z3, I3, Z3], [-kp, -(kv + 100.0 * I3), -beta * 100.0 * I3], [kp, kv, -alpha * I3]]
    )
    P = solve_continuous_lyapunov(A.T, -np.eye(9))  # A^T P + P A = -I

    def full(v):
        return np.r_[v, 0.0, 0.0, 0.0]

    def f(t, x):
        q, qd, xf, th = x[0:3], x[3:6], x[6:9], x[9:12]
        qr, vr, ar = traj(t)
        e, ed = qr - q, vr - qd
        z = np.r_[e, ed, xf]
        a_vec = (P @ z)[3:6]  # B^T P x
        zeta = ar + (kv + gamma * I3) @ ed + kp @ e + beta * gamma * xf
        phi = np.array([np.sum(qd**2), np.linalg.norm(zeta), 1.0])
        rho = th @ phi
        eta = rho * a_vec / eps
        norm = np.linalg.norm(eta)
        u = -rho * (eta if norm <= 1 else eta / norm)
        ubar = ar + kv @ ed + kp @ e + gamma * (ed + beta * xf) - u
        Do = nominal.inertia(full(q))[:3, :3]
        No = nominal.rne(full(q), full(qd), np.zeros(6))[:3]
        tau = No + Do @ ubar
        D = plant.inertia(full(q))[:3, :3]
        N = plant.rne(full(q), full(qd), np.zeros(6))[:3]
        qdd = np.linalg.solve(D, tau - N)
        return np.r_[
            qd, qdd, -alpha * xf + kv @ ed + kp @ e, -lam * th + L @ phi * np.linalg.norm(a_vec)
        ]

    x0 = np.r_[traj(0.0)[0], np.zeros(9)]
    sol = solve_ivp(f, (0, 2), x0, method="DOP853", rtol=1e-10, atol=1e-12, dense_output=True)
    assert sol.success
    robot = rtb_puma()

    def hand_error(t):
        q = sol.sol(t)[:3]
        return 1000 * np.linalg.norm(robot.fkine(full(traj(t)[0])).t - robot.fkine(full(q)).t)

    return hand_error


@pytest.mark.parametrize("name,payload,digits", [("ACM/L", 5.0, None), ("CTM/LP", 5.0, 2)])
def test_agrees_with_scipy_reference(sim, table, name, payload, digits):
    ref = scipy_reference(name.split("/")[0], payload, digits)
    res = table[name]
    t = res.signals["t"][0][::10]
    ours = res.signals["hand_error"][0][::10]
    theirs = np.array([ref(ti) for ti in t])
    assert np.abs(ours - theirs).max() < 1e-6  # mm (issue: 1e-4; measured ~4e-8)


def test_compiled_equals_vm(sim):
    vm = Simulator(compile=False)
    for name in ("ACM/L", "ACM/LPD", "CTM/PD"):
        a, b = sim.run(name), vm.run(name)
        for key in a.signals:
            np.testing.assert_allclose(a.signals[key], b.signals[key], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", NO_DELAY + ["ACM/LD"])
def test_halving_the_step_changes_table_figures_by_less_than_0p1_percent(sim, table, name):
    fine = sim.run(name, step=sim.settings.step / 2)
    coarse = table[name]
    for key in ("max_pe", "pe_1", "pe_2"):
        assert fine.metrics[key] == pytest.approx(coarse.metrics[key], rel=1e-3), key


@pytest.mark.parametrize("name", ["ACM/P", "ACM/L", "ACM/LP"])
def test_theorem_2_1_envelopes_hold(sim, table, name):
    check = theorem_check(sim, sim.suite.get(name), table[name])
    assert check.holds
    assert np.all(check.x_norm <= check.x_bound) and np.all(
        check.theta_error_norm <= check.theta_bound
    )
    assert check.conservatism > 1


def test_paper_claims_on_reproduced_table(sim, table):
    rows = table_rows(sim, list(table.values()))
    ratios = method_ratios(rows)
    assert set(ratios) == {"P", "PD", "L", "LD", "LP", "LPD"}
    for env, ratio in ratios.items():
        assert ratio is not None and ratio <= 1 / 5, env  # ACM at least 5x smaller than CTM
    assert table["ACM/L"].metrics["pe_2"] < 0.05
    for env in ratios:
        acm, ctm = table[f"ACM/{env}"].metrics, table[f"CTM/{env}"].metrics
        for a, c in zip(acm["tau_max"], ctm["tau_max"], strict=True):
            assert a <= 1.1 * c, env


def test_ctm_has_no_adaptation(table):
    ctm = table["CTM/L"].signals
    assert not ctm["theta_hat"].any() and not ctm["u"].any() and not ctm["rho"].any()


def test_full_loop_delay_is_reported_unstable(sim):
    res = sim.run("ACM/LD", delay_mode="loop")
    assert res.unstable_at is not None and 0 < res.unstable_at < 2
    assert res.metrics is None and res.status.startswith("unstable at t = ")
    row = table_rows(sim, [res])[0]
    assert row["max_pe"] is None and row["status"].startswith("unstable")


def test_delay_modes_differ(sim, table):
    model = table["ACM/LD"]
    assert model.delay_mode == "model"
    none = sim.run("ACM/LD", delay_mode="none")
    assert none.metrics["max_pe"] == pytest.approx(table["ACM/L"].metrics["max_pe"], rel=1e-12)
    assert model.metrics["max_pe"] != none.metrics["max_pe"]
    # delayed model terms: the torque at t < T uses the rest state, so it differs at once
    assert not np.allclose(model.signals["tau"][:, 1:100], none.signals["tau"][:, 1:100])


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(step=0.0), r"step h = 0\.0 s: must be > 0"),
        (dict(step=-1e-3), "must be > 0"),
        (dict(horizon=0.0), r"horizon = 0\.0 s: must be > 0"),
        (dict(delay_mode="later"), "delay mode 'later' unknown"),
        (dict(horizon=1.0003), "not a multiple of the step"),
    ],
)
def test_bad_settings(kwargs, match):
    with pytest.raises(InputError, match=match):
        SimSettings(**kwargs)


def test_bad_experiment_and_delay(sim):
    with pytest.raises(InputError, match="unknown experiment 'ACM/Q'"):
        sim.run("ACM/Q")
    with pytest.raises(InputError, match="not a multiple of the step"):
        SimSettings(step=0.0007).delay_steps(0.05)


def test_sampled_mode_holds_the_torque(sim):
    res = sim.run("CTM/LD", delay_mode="sampled")
    assert res.unstable_at is None and res.delay_mode == "sampled"
    tau, t = res.signals["tau"], res.signals["t"][0]
    M = 100  # 0.05 s / 0.5 ms
    for k in range(0, 3900, M):  # constant within each sampling period, zero-order hold
        block = tau[:, k : k + M]
        assert np.abs(block - block[:, :1]).max() == 0.0, t[k]
    assert np.abs(tau[:, M] - tau[:, M - 1]).max() > 0  # and it changes at the sampling instant
    acm = sim.run("ACM/LD", delay_mode="sampled")
    assert acm.unstable_at is not None and acm.metrics is None


def test_sampled_mode_compiled_equals_vm(sim):
    a = sim.run("CTM/PD", delay_mode="sampled")
    b = Simulator(compile=False).run("CTM/PD", delay_mode="sampled")
    np.testing.assert_allclose(a.signals["hand_error"], b.signals["hand_error"], rtol=0, atol=1e-12)
