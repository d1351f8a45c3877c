"""simulate.py / closed_loop.py / controllers.py: the closed loop against independent references."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import rtb_puma
from scipy.integrate import solve_ivp
from scipy.linalg import solve_continuous_lyapunov

from acm_design import InputError, load_trajectory
from acm_design.outputs.table import method_ratios, table_rows
from acm_design.simulation.guarantees import theorem_check
from acm_design.simulation.simulate import SimSettings, Simulator

NO_DELAY = ["ACM/P", "ACM/L", "ACM/LP", "CTM/P", "CTM/L", "CTM/LP"]


@pytest.fixture(scope="module")
def sim():
    s = Simulator()
    s.artifact()
    return s


@pytest.fixture(scope="module")
def table(sim):
    return {r.name: r for r in sim.run_all()}


def scipy_reference(
    method: str,
    payload: float,
    digits: int | None,
    delay_mode: str = "none",
    delay: float = 0.05,
    horizon: float = 2.0,
    rtol: float = 1e-10,
):
    """The closed loop from the paper's equations: roboticstoolbox arm, NumPy control law.

    Written independently of acm_design's controller, closed loop, delay history
    and RK4: the nonlinear feedback (3.7) ``tau = N_o(q_m, qdot_m) + D_o(q_m) ubar``,
    the compensator (3.9) ``ubar = qddot_d + K_v edot + K_p e + gamma (edot + beta x_f) - u``
    with e of (3.10) and the filter (3.11) ``x_f' = -alpha x_f + K_v edot + K_p e``,
    the adaptive robust control (2.6)-(2.10) ``u = -rho sat(eta)``,
    ``eta = rho B^T P x / eps``, ``rho = theta_hat^T phi``, the adaptive law (2.7)
    ``theta_hat' = -lambda theta_hat + L phi ||B^T P x||`` with zeta, phi of
    (3.20)-(3.21), P from SciPy's Lyapunov solver (2.5), and the true arm (3.1)
    ``D(q) qddot + N(q, qdot) = tau``; integrated by solve_ivp (DOP853).

    Parameters
    ----------
    method : {"ACM", "CTM"}
        The CTM is (3.7), (3.9) with gamma = 0 and u = 0.
    payload : float
        Payload of the true arm [kg].
    digits : int or None
        Significant digits of the nominal model's parameters.
    delay_mode : {"none", "model", "sampled"}
        ``none``: q_m = q.  ``model``: N_o, D_o of (3.7) at the state T old,
        ``(q_m, qdot_m)(t) = (q, qdot)(t - T)``, with the rest state
        ``(q_d(0), 0)`` for t < T; (3.9)-(3.11) and (2.6)-(2.7) act on the
        current state.  A delay-differential equation solved by the method of
        steps: one solve_ivp per interval [k T, (k + 1) T] reading the delayed
        state from the dense output of the interval before (restarting at every
        k T also handles the derivative jumps the rest history propagates
        there).  ``sampled``: sampled-data control with period T: at
        t_k = k T the controller is evaluated from the state (q, qdot, x_f,
        theta_hat)(t_k) and q_d(t_k); its torque tau_k is held on
        [t_k, t_k + T) (zero-order hold) while solve_ivp integrates (3.1) for
        (q, qdot); x_f and theta_hat advance with the derivatives of (3.11) and
        (2.7) at t_k, held (forward Euler over the period, linear in between).
    delay : float
        T [s].
    horizon : float
        Final time [s].
    rtol : float
        solve_ivp's relative tolerance (absolute: rtol / 100).

    Returns
    -------
    callable
        ``hand_error(t)``: P_e = |hand(q_d(t)) - hand(q(t))| [mm].
    """
    if delay_mode not in ("none", "model", "sampled"):
        raise ValueError(delay_mode)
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
    zero3 = np.zeros(3)

    def full(v):
        return np.concatenate((v, zero3))

    def control(t, x, x_model):
        """tau of (3.7), x_f' of (3.11), theta_hat' of (2.7); D_o, N_o at x_model."""
        q, qd, xf, th = x[0:3], x[3:6], x[6:9], x[9:12]
        qr, vr, ar = traj(t)
        e, ed = qr - q, vr - qd
        z = np.concatenate((e, ed, xf))
        a_vec = (P @ z)[3:6]  # B^T P x
        zeta = ar + (kv + gamma * I3) @ ed + kp @ e + beta * gamma * xf
        phi = np.array([np.sum(qd**2), np.linalg.norm(zeta), 1.0])
        rho = th @ phi
        eta = rho * a_vec / eps
        norm = np.linalg.norm(eta)
        u = -rho * (eta if norm <= 1 else eta / norm)
        ubar = ar + kv @ ed + kp @ e + gamma * (ed + beta * xf) - u
        qm, qdm = full(x_model[0:3]), full(x_model[3:6])
        tau = nominal.rne(qm, qdm, np.zeros(6))[:3] + nominal.inertia(qm)[:3, :3] @ ubar
        return tau, -alpha * xf + kv @ ed + kp @ e, -lam * th + L @ phi * np.linalg.norm(a_vec)

    def arm(y, tau):
        """(q, qdot)' of the true arm (3.1) under the torque tau."""
        q, qd = full(y[0:3]), full(y[3:6])
        D = plant.inertia(q)[:3, :3]
        N = plant.rne(q, qd, np.zeros(6))[:3]
        return np.concatenate((y[3:6], np.linalg.solve(D, tau - N)))

    def closed_loop(t, x, x_model):
        tau, xf_dot, th_dot = control(t, x, x_model)
        return np.concatenate((arm(x, tau), xf_dot, th_dot))

    opts = dict(method="DOP853", rtol=rtol, atol=rtol / 100, dense_output=True)
    x0 = np.r_[traj(0.0)[0], np.zeros(9)]
    if delay_mode == "none":
        sol = solve_ivp(lambda t, x: closed_loop(t, x, x), (0, horizon), x0, **opts)
        assert sol.success
        starts, pieces = [0.0], [sol.sol]
    else:
        starts, pieces = [], []

        def past(s):  # the delayed state before t = T: at rest (model mode)
            return x0

        x_k = x0
        for k in range(int(np.ceil(horizon / delay - 1e-9))):
            t_k, t_next = k * delay, min((k + 1) * delay, horizon)
            if delay_mode == "model":
                sol = solve_ivp(
                    lambda t, x, past=past: closed_loop(t, x, past(t - delay)),
                    (t_k, t_next),
                    x_k,
                    **opts,
                )
                assert sol.success
                piece = past = sol.sol
                x_k = sol.y[:, -1]
            else:
                tau_k, xf_dot_k, th_dot_k = control(t_k, x_k, x_k)
                sol = solve_ivp(lambda t, y, tau=tau_k: arm(y, tau), (t_k, t_next), x_k[:6], **opts)
                assert sol.success
                held = np.concatenate((xf_dot_k, th_dot_k))

                def piece(t, arm_sol=sol.sol, t_k=t_k, x_k=x_k, held=held):
                    return np.concatenate((arm_sol(t), x_k[6:] + (t - t_k) * held))

                x_k = piece(t_next)
            starts.append(t_k)
            pieces.append(piece)
    robot = rtb_puma()

    def hand_error(t):
        q = pieces[max(0, np.searchsorted(starts, t, side="right") - 1)](t)[:3]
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


# name, payload [kg], digits, delay mode, compared horizon [s] (the motion ends at 1 s)
DELAYED = [
    ("ACM/PD", 0.0, 2, "model", 2.0),
    ("ACM/LD", 5.0, None, "model", 1.0),
    ("CTM/LD", 5.0, None, "sampled", 2.0),
    ("ACM/LD", 5.0, None, "sampled", 0.1),  # unstable at t = 0.15 s: compared before that
]


@pytest.mark.parametrize("name,payload,digits,mode,horizon", DELAYED)
def test_delay_modes_agree_with_scipy_reference(sim, name, payload, digits, mode, horizon):
    assert sim.suite.delay_seconds == 0.05  # the reference's T (Section 4)
    res = sim.run(name, delay_mode=mode)
    assert res.delay_mode == mode
    assert res.unstable_at is None or res.unstable_at > horizon
    # rtol 1e-9: the same differences as rtol 1e-10 (the simulator's RK4 error), in 2/3 the time
    ref = scipy_reference(name.split("/")[0], payload, digits, mode, horizon=horizon, rtol=1e-9)
    t = res.signals["t"][0][::10]
    keep = t <= horizon + 1e-9
    ours = res.signals["hand_error"][0][::10][keep]
    theirs = np.array([ref(ti) for ti in t[keep]])
    # measured <= 4.4e-8 mm; reading the history one step late (delay T - h) moves P_e of
    # ACM/PD by 4.3e-4 mm (its max by 0.8 %) and of ACM/LD by 1.4e-4 mm
    assert np.abs(ours - theirs).max() < 1e-6  # mm


def test_sampled_mode_advances_controller_states_with_held_derivatives(sim):
    M = 100  # 0.05 s / 0.5 ms
    for name in ("PID/LD", "ACM/LD"):
        res = sim.run(name, delay_mode="sampled")
        for key in sim.controller(name.split("/")[0]).states.names:
            v = res.signals[key][:, : 2 * M + 1]  # two periods, before ACM/LD diverges
            steps = []
            for k in (0, M):  # affine on each period, continuous at the sampling instant
                steps.append(v[:, k + 1] - v[:, k])
                line = v[:, k : k + 1] + np.arange(M + 1) * steps[-1][:, None]
                assert np.abs(v[:, k : k + M + 1] - line).max() <= 1e-12 * np.abs(v).max()
            assert np.abs(steps[1] - steps[0]).max() > 0, (name, key)  # new derivative at t_1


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
        ours, halved = getattr(coarse.metrics, key), getattr(fine.metrics, key)
        assert halved == pytest.approx(ours, rel=1e-3), key


@pytest.mark.parametrize("name", ["ACM/P", "ACM/L", "ACM/LP"])
def test_theorem_2_1_envelopes_hold(sim, table, name):
    check = theorem_check(sim, sim.suite.get(name), table[name])
    assert check.holds
    assert np.all(check.x_norm <= check.x_bound) and np.all(
        check.theta_error_norm <= check.theta_bound
    )
    assert check.conservatism > 1


def test_paper_claims_on_reproduced_table(sim, table):
    rows = table_rows(sim.suite, list(table.values()))
    ratios = method_ratios(rows, "ACM", "CTM")
    assert set(ratios) == {"P", "PD", "L", "LD", "LP", "LPD"}
    for env, ratio in ratios.items():
        assert ratio is not None and ratio <= 1 / 5, env  # ACM at least 5x smaller than CTM
    assert table["ACM/L"].metrics.pe_2 < 0.05
    for env in ratios:
        acm, ctm = table[f"ACM/{env}"].metrics, table[f"CTM/{env}"].metrics
        for a, c in zip(acm.tau_max, ctm.tau_max, strict=True):
            assert a <= 1.1 * c, env


def test_ctm_is_its_own_controller_without_states(sim, table):
    ctm = table["CTM/L"].signals
    assert set(ctm) == {"t", "q", "qdot", "e", "edot", "tau", "hand_error"}
    assert sim.controller("CTM").states.names == () and sim.controller("CTM").key == "ctm"
    acm = table["ACM/L"].signals
    assert {"xf", "theta_hat", "u", "rho"} <= set(acm)


def test_full_loop_delay_is_reported_unstable(sim):
    res = sim.run("ACM/LD", delay_mode="loop")
    assert res.unstable_at is not None and 0 < res.unstable_at < 2
    assert res.metrics is None and res.status.startswith("unstable at t = ")
    row = table_rows(sim.suite, [res])[0]
    assert row["max_pe"] is None and row["status"].startswith("unstable")


def test_delay_modes_differ(sim, table):
    model = table["ACM/LD"]
    assert model.delay_mode == "model"
    none = sim.run("ACM/LD", delay_mode="none")
    assert none.metrics.max_pe == pytest.approx(table["ACM/L"].metrics.max_pe, rel=1e-12)
    assert model.metrics.max_pe != none.metrics.max_pe
    # delayed model terms: the torque at t < T uses the rest state, so it differs at once
    assert not np.allclose(model.signals["tau"][:, 1:100], none.signals["tau"][:, 1:100])


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(step=0.0), r"step h = 0\.0 s: must be in \[1e-06, 0\.01\] s"),
        (dict(step=-1e-3), r"must be in \[1e-06"),
        (dict(horizon=0.0), r"horizon = 0\.0 s: must be in \(0, 10000\] s"),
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
