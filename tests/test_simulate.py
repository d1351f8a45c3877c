"""simulate.py / closed_loop.py / controllers.py: the closed loop against independent references."""

from __future__ import annotations

import json
import math
from dataclasses import FrozenInstanceError

import numpy as np
import pytest
from conftest import rtb_puma
from scipy.integrate import solve_ivp
from scipy.linalg import solve_continuous_lyapunov

from acm_design import InputError, load_trajectory
from acm_design.cli import main
from acm_design.simulation.experiments import load_experiments
from acm_design.simulation.guarantees import theorem_check
from acm_design.simulation.metrics import Metrics, RunDocument
from acm_design.simulation.simulate import SimSettings, Simulator
from acm_design.studies.table import method_ratios, table_rows

NO_DELAY = ["ACM/P", "ACM/L", "ACM/LP", "CTM/P", "CTM/L", "CTM/LP"]


@pytest.fixture(scope="module")
def sim():
    s = Simulator()
    s.artifact()
    return s


@pytest.fixture(scope="module")
def table(sim):
    return {r.name: r for r in sim.run_all()}


def rtb_barycentric(robot) -> np.ndarray:
    """Barycentric parameters of a roboticstoolbox arm, in the toolkit's order.

    Per link, all six, ``(m, m r, J)`` in the link frame with
    ``J = I_c + m (|r|^2 I - r r^T)`` the inertia about the link-frame origin,
    entries ``(Jxx, Jyy, Jzz, Jxy, Jyz, Jxz)``; then ``Jm G^2`` of joints 1-3
    (63 entries).  The dynamics are linear in them.
    """
    out = []
    for lk in robot.links:
        m, r, inertia = float(lk.m), np.asarray(lk.r, float), np.asarray(lk.I, float)
        J = inertia + m * (r @ r * np.eye(3) - np.outer(r, r))
        out += [m, *(m * r), J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[1, 2], J[0, 2]]
    return np.array(out + [lk.Jm * lk.G**2 for lk in robot.links[:3]])


def _skew(v):
    """The matrix of v x ."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _inertia_basis(v):
    """E_k v for the unit inertia tensors E_k of (Jxx, Jyy, Jzz, Jxy, Jyz, Jxz): 3 x 6."""
    x, y, z = v
    return np.array([[x, 0, 0, y, 0, z], [0, y, 0, x, z, 0], [0, 0, z, 0, y, x]])


def rtb_regressor(robot, q, qd, qd_r, qdd_r) -> np.ndarray:
    """Slotine and Li's Y with ``Y pi = D(q) qdd_r + C(q, qd) qd_r + G(q)``, in NumPy (3 x 63).

    Written here, independently of the toolkit's symbolic regressor: the
    Newton-Euler equations of roboticstoolbox's links (standard DH, all six
    links, joints 4-6 at rest), whose force ``m a + dw x h + w x (w x h)`` and
    moment ``J dw + w x (J w) + h x a`` (about the link origin, base axes) are
    linear in (m, h, J): column by column they give the regressor of
    :func:`rtb_barycentric`'s parameters.  C of the Christoffel symbols makes
    ``C(q, a) b`` a symmetric bilinear form B(a, b) and the RNE's velocity term
    is B(v, v), so by polarisation with the gravity and acceleration of each
    pass doubled, ``Y = (RNE(qd + qd_r, 2 qdd_r, 2 g) - RNE(qd - qd_r, -2 qdd_r, -2 g)) / 4``.
    Checked against roboticstoolbox's own RNE in
    :func:`test_reference_regressor_is_roboticstoolbox_rne`.
    """
    links = robot.links
    n = len(links)
    rest = np.zeros(n - 3)
    q_all = np.concatenate((q, rest))
    rotations, origins, axes = [], [np.zeros(3)], []
    R, o = np.eye(3), np.zeros(3)
    for i, lk in enumerate(links):
        axes.append(R[:, 2])  # joint i turns about z of frame i - 1
        ct, st, cal, sal = np.cos(q_all[i]), np.sin(q_all[i]), np.cos(lk.alpha), np.sin(lk.alpha)
        o = o + R @ np.array([lk.a * ct, lk.a * st, lk.d])
        R = R @ np.array([[ct, -st * cal, st * sal], [st, ct * cal, -ct * sal], [0, sal, cal]])
        rotations.append(R)
        origins.append(o)
    O = np.array(origins)
    F, M = np.zeros((n, 3, 10)), np.zeros((n, 3, 10))  # force, moment per parameter of each link
    for sign in (1.0, -1.0):
        v = np.concatenate((qd + sign * qd_r, rest))
        dv = np.concatenate((2 * sign * qdd_r, rest))
        w, dw, acc = np.zeros(3), np.zeros(3), -2 * sign * np.asarray(robot.gravity, float)
        c = sign / 4
        for i in range(n):
            z, R, r = axes[i], rotations[i], O[i + 1] - O[i]
            dw = dw + z * dv[i] + _skew(w) @ z * v[i]
            w = w + z * v[i]
            W, dW = _skew(w), _skew(dw)
            acc = acc + dW @ r + W @ (W @ r)  # of the origin of frame i
            F[i, :, 0] += c * acc  # m
            F[i, :, 1:4] += c * (dW + W @ W) @ R  # h = R e_k
            M[i, :, 1:4] -= c * _skew(acc) @ R
            wl, dwl = R.T @ w, R.T @ dw  # J in link axes
            M[i, :, 4:] += c * R @ (_inertia_basis(dwl) + _skew(wl) @ _inertia_basis(wl))
    Y = np.zeros((3, 10 * n + 3))
    for j in range(3):  # torque about joint j's axis of links j..n-1
        lever = np.cross(axes[j], O[j + 1 :] - O[j])
        Y[j, 10 * j : 10 * n] = (
            np.einsum("k,ikl->il", axes[j], M[j:]) + np.einsum("ik,ikl->il", lever, F[j:])
        ).ravel()
    Y[:, 10 * n :] = np.diag(qdd_r)  # armature Jm G^2
    return Y


def _gain(value, n=3):
    """A gain of the experiments file (scalar x I, diagonal or rows) as a matrix."""
    a = np.asarray(value, dtype=float)
    return a * np.eye(n) if a.ndim == 0 else np.diag(a) if a.ndim == 1 else a


def scipy_reference(
    method: str,
    payload: float,
    digits: int | None,
    delay_mode: str = "none",
    delay: float = 0.05,
    horizon: float = 2.0,
    rtol: float = 1e-10,
    friction=None,
):
    """The closed loop from the paper's equations: roboticstoolbox arm, NumPy control law.

    Written independently of acm_design's controller, closed loop, delay history
    and RK4.  ACM: the nonlinear feedback (3.7) ``tau = N_o(q_m, qdot_m) + D_o(q_m) ubar``,
    the compensator (3.9) ``ubar = qddot_d + K_v edot + K_p e + gamma (edot + beta x_f) - u``
    with e of (3.10) and the filter (3.11) ``x_f' = -alpha x_f + K_v edot + K_p e``,
    the adaptive robust control (2.6)-(2.10) ``u = -rho sat(eta)``,
    ``eta = rho B^T P x / eps``, ``rho = theta_hat^T phi``, the adaptive law (2.7)
    ``theta_hat' = -lambda theta_hat + L phi ||B^T P x||`` with zeta, phi of
    (3.20)-(3.21), P from SciPy's Lyapunov solver (2.5), and the true arm (3.1)
    ``D(q) qddot + N(q, qdot) = tau``; integrated by solve_ivp (DOP853).
    SL (Slotine and Li): with ``q~ = q - q_d``, ``s = q~' + Lambda q~``,
    ``qdot_r = qdot_d - Lambda q~``, ``qddot_r = qddot_d - Lambda q~'``,
    ``tau = Y a_hat - K_D s`` and ``a_hat' = -Gamma Y^T s``, Y of
    :func:`rtb_regressor` at (q_m, qdot_m), the gains of ``[methods.SL]`` in
    the experiments file and ``a_hat(0)`` the nominal arm's
    :func:`rtb_barycentric`; the 63 entries of a_hat are integrated with the arm.

    Parameters
    ----------
    method : {"ACM", "CTM", "PID", "SL"}
        The CTM is (3.7), (3.9) with gamma = 0 and u = 0; the PID (Remark 3.4)
        is (3.7), (3.9), (3.11) with u = 0 (L = 0 keeps theta_hat at
        theta_hat(0) = 0, so rho = 0 and u = 0).
    payload : float
        Payload of the true arm [kg].
    digits : int or None
        Significant digits of the nominal model's parameters.
    delay_mode : {"none", "model", "sampled"}
        ``none``: q_m = q.  ``model``: N_o, D_o of (3.7) at the state T old,
        ``(q_m, qdot_m)(t) = (q, qdot)(t - T)``, with the rest state
        ``(q_d(0), 0)`` for t < T; (3.9)-(3.11) and (2.6)-(2.7) act on the
        current state (SL: Y at the state T old, s and qdot_r of now).  A
        delay-differential equation solved by the method of steps: one
        solve_ivp per interval [k T, (k + 1) T] reading the delayed state from
        the dense output of the interval before (restarting at every k T also
        handles the derivative jumps the rest history propagates there).
        ``sampled``: sampled-data control with period T: at t_k = k T the
        controller is evaluated from the state (q, qdot and its own states)
        at t_k and q_d(t_k); its torque tau_k is held on [t_k, t_k + T)
        (zero-order hold) while solve_ivp integrates (3.1) for (q, qdot); the
        controller's states (x_f, theta_hat; SL's a_hat) advance with their
        derivatives at t_k, held (forward Euler over the period, linear in
        between).
    delay : float
        T [s].
    horizon : float
        Final time [s].
    rtol : float
        solve_ivp's relative tolerance (absolute: rtol / 100).
    friction : callable, optional
        ``tau_f(qdot)`` of the true arm's joint friction (tests/test_friction.py):
        the arm is then ``D(q) qddot + N(q, qdot) + tau_f(qdot) = tau``.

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
    gamma = 0.0 if method == "CTM" else 100.0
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
        return tau, np.r_[
            -alpha * xf + kv @ ed + kp @ e, -lam * th + L @ phi * np.linalg.norm(a_vec)
        ]

    controller_state0 = np.zeros(6)  # x_f(0) = 0, theta_hat(0) = 0 (the design's theta0)
    if method == "SL":
        sl = load_experiments().methods["SL"]  # the gains as the file has them now
        lam_sl, kd_sl, gam_sl = _gain(sl["Lambda"]), _gain(sl["KD"]), float(sl["Gamma"])
        controller_state0 = rtb_barycentric(nominal)

        def slotine_li(t, x, x_model):
            """tau = Y a_hat - K_D s and a_hat' = -Gamma Y^T s; Y at x_model."""
            q, qd, a_hat = x[0:3], x[3:6], x[6:]
            qr, vr, ar = traj(t)
            err, err_dot = q - qr, qd - vr
            s = err_dot + lam_sl @ err
            Y = rtb_regressor(
                nominal, x_model[0:3], x_model[3:6], vr - lam_sl @ err, ar - lam_sl @ err_dot
            )
            return Y @ a_hat - kd_sl @ s, -gam_sl * (Y.T @ s)

        control = slotine_li

    def arm(y, tau):
        """(q, qdot)' of the true arm (3.1) under the torque tau."""
        q, qd = full(y[0:3]), full(y[3:6])
        D = plant.inertia(q)[:3, :3]
        N = plant.rne(q, qd, np.zeros(6))[:3]
        if friction is not None:
            N = N + friction(y[3:6])
        return np.concatenate((y[3:6], np.linalg.solve(D, tau - N)))

    def closed_loop(t, x, x_model):
        tau, controller_dot = control(t, x, x_model)
        return np.concatenate((arm(x, tau), controller_dot))

    opts = dict(method="DOP853", rtol=rtol, atol=rtol / 100, dense_output=True)
    x0 = np.r_[traj(0.0)[0], np.zeros(3), controller_state0]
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
                tau_k, held = control(t_k, x_k, x_k)
                sol = solve_ivp(lambda t, y, tau=tau_k: arm(y, tau), (t_k, t_next), x_k[:6], **opts)
                assert sol.success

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


def hand_errors_beside_reference(res, name, payload, digits, mode, horizon):
    """P_e of a run and of the SciPy reference (rtol 1e-9) every 10th step up to ``horizon``."""
    ref = scipy_reference(name.split("/")[0], payload, digits, mode, horizon=horizon, rtol=1e-9)
    t = res.signals["t"][0][::10]
    keep = t <= horizon + 1e-9
    ours = res.signals["hand_error"][0][::10][keep]
    return ours, np.array([ref(ti) for ti in t[keep]])


@pytest.mark.parametrize("name,payload,digits,mode,horizon", DELAYED)
def test_delay_modes_agree_with_scipy_reference(sim, name, payload, digits, mode, horizon):
    assert sim.suite.delay_seconds == 0.05  # the reference's T (Section 4)
    res = sim.run(name, delay_mode=mode)
    assert res.delay_mode == mode
    assert res.unstable_at is None or res.unstable_at > horizon
    # rtol 1e-9: the same differences as rtol 1e-10 (the simulator's RK4 error), in 2/3 the time
    ours, theirs = hand_errors_beside_reference(res, name, payload, digits, mode, horizon)
    # measured <= 4.4e-8 mm; reading the history one step late (delay T - h) moves P_e of
    # ACM/PD by 4.3e-4 mm (its max by 0.8 %) and of ACM/LD by 1.4e-4 mm
    assert np.abs(ours - theirs).max() < 1e-6  # mm


def test_reference_regressor_is_roboticstoolbox_rne():
    """rtb_regressor: ``Y pi`` = roboticstoolbox's RNE, and = D qdd_r + C qdot_r + G.

    pi is :func:`rtb_barycentric` of the arm; for qdot_r != qdot, C is built
    from central-difference Christoffel symbols of roboticstoolbox's D,
    ``C_ij = sum_k 1/2 (dD_ij/dq_k + dD_ik/dq_j - dD_jk/dq_i) qdot_k``.
    """
    rng = np.random.default_rng(7)
    robot = rtb_puma(payload=5.0)
    pi = rtb_barycentric(robot)
    rest, h = np.zeros(3), 1e-5

    def inertia(q):
        return robot.inertia(np.r_[q, rest])[:3, :3]

    for _ in range(5):
        q, qd, qd_r, qdd_r = rng.uniform(-2, 2, (4, 3))
        tau = robot.rne(np.r_[q, rest], np.r_[qd, rest], np.r_[qdd_r, rest])[:3]
        np.testing.assert_allclose(rtb_regressor(robot, q, qd, qd, qdd_r) @ pi, tau, atol=1e-12)
        dD = [(inertia(q + h * e) - inertia(q - h * e)) / (2 * h) for e in np.eye(3)]
        C = 0.5 * np.einsum("kij,k->ij", np.array(dD), qd)  # dD_ij/dq_k qdot_k
        C += 0.5 * np.einsum("jik,k->ij", np.array(dD), qd)  # dD_ik/dq_j qdot_k
        C -= 0.5 * np.einsum("ijk,k->ij", np.array(dD), qd)  # dD_jk/dq_i qdot_k
        gravity = robot.gravload(np.r_[q, rest])[:3]
        expected = inertia(q) @ qdd_r + C @ qd_r + gravity
        np.testing.assert_allclose(
            rtb_regressor(robot, q, qd, qd_r, qdd_r) @ pi, expected, atol=1e-7
        )


# name, payload [kg], digits, delay mode, compared horizon [s]: the baselines of the
# experiments file (PID: Remark 3.4; SL: Slotine-Li) against the same reference, over the
# motion only (1 s; the largest P_e is at 0.06 s for PID, 0.41 s for SL), which keeps each
# reference within ~2.5 s (SL's has 69 states and 1.3 ms per right-hand side)
BASELINES = [
    ("PID/L", 5.0, None, "none", 1.0),
    ("PID/LPD", 5.0, 2, "model", 1.0),
    ("SL/L", 5.0, None, "none", 1.0),
]


@pytest.mark.parametrize("name,payload,digits,mode,horizon", BASELINES)
def test_baselines_agree_with_scipy_reference(sim, name, payload, digits, mode, horizon):
    """P_e of PID and SL runs equals the SciPy reference's on every 10th step.

    Measured <= 2.7e-8 mm (SL/L; PID <= 5e-9 mm) against P_e of 1.6 mm (PID)
    and 4.5 mm (SL); the reference at rtol 1e-10 brings SL/L to 3.6e-9 mm, so
    the rest is the reference's own error at rtol 1e-9.
    """
    res = sim.run(name, delay_mode=mode if mode != "none" else None)
    assert res.delay_mode == mode and res.unstable_at is None
    ours, theirs = hand_errors_beside_reference(res, name, payload, digits, mode, horizon)
    assert np.abs(ours - theirs).max() < 1e-6  # mm


@pytest.mark.parametrize(
    "name",
    [
        "ACM/LD",
        "PID/LPD",
        "SL/LD",  # its history has structural zeros: the chunk's outputs are densified
    ],
)
def test_model_mode_evaluates_the_model_terms_at_the_state_T_old(sim, name):
    """Delay mode ``model``: the recorded tau(t_k) is the controller at (x(t_k), x(t_k - T)).

    The controller's Function is called by name on the recorded signals: q, qdot
    and its states at step k, q_model, qdot_model at step k - M (the rest state
    (q_d(0), 0) before t = T), q_d of the trajectory at t_k.
    """
    spec = sim.spec(name, delay_mode="model")
    res = sim.run(spec)
    controller, M, S = spec.controller, spec.delay_steps, res.signals
    for k in range(0, S["t"].shape[1], 97):
        j = k - M
        q_m, qd_m = (S["q"][:, j], S["qdot"][:, j]) if j >= 0 else (S["q"][:, 0], np.zeros(3))
        q_d, qdot_d, qddot_d = sim.trajectory(float(S["t"][0, k]))
        out = controller.function(
            t=S["t"][0, k],
            q=S["q"][:, k],
            qdot=S["qdot"][:, k],
            q_model=q_m,
            qdot_model=qd_m,
            q_d=q_d,
            qdot_d=qdot_d,
            qddot_d=qddot_d,
            p_nom=spec.p_nom,
            **{s: S[s][:, k] for s in controller.states.names},
            **spec.parameters,
        )
        tau = np.asarray(out["tau"]).ravel()
        np.testing.assert_allclose(S["tau"][:, k], tau, rtol=1e-9, atol=1e-9, err_msg=str(k))


def test_sampled_mode_holds_controller_states_and_steps_them_by_euler(sim):
    """Sampled data: x_f is held over each period and jumps by T * (3.11) at the sample.

    x_f(t_k + T) = x_f(t_k) + T (-alpha x_f(t_k) + K_v edot(t_k) + K_p e(t_k)), with the
    arm's errors at the sampling instant -- forward Euler of (3.11) with the arm held.
    """
    M, T = 100, 0.05  # 0.05 s / 0.5 ms
    g = sim.design.gains
    for name in ("PID/LD", "ACM/LD"):
        res = sim.run(name, delay_mode="sampled")
        xf, e, ed = res.signals["xf"], res.signals["e"], res.signals["edot"]
        for k in (0, M):  # two periods, before ACM/LD diverges
            block = xf[:, k : k + M]
            assert np.abs(block - block[:, :1]).max() == 0.0, name  # held (zero-order)
            want = xf[:, k] + T * (-g.filter_pole * xf[:, k] + g.kv @ ed[:, k] + g.kp @ e[:, k])
            np.testing.assert_allclose(xf[:, k + M], want, rtol=1e-12, atol=1e-12)


def test_compiled_equals_vm(sim):
    """The same graph on CasADi's VM and compiled: equal to round-off of each signal's size
    (bit for bit with the default flags; an FMA build, ACM_DESIGN_MARCH=native, contracts
    a*b+c and moves 9 % of the samples by ~1e-11 relative over the 2 s run)."""
    vm = Simulator(compile=False)
    for name in ("ACM/L", "ACM/LPD", "CTM/PD"):
        a, b = sim.run(name), vm.run(name)
        for key in a.signals:
            scale = max(1.0, float(np.abs(b.signals[key]).max()))
            np.testing.assert_allclose(a.signals[key], b.signals[key], rtol=0, atol=1e-10 * scale)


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


@pytest.mark.parametrize(
    "name,rate,horizon",
    [("ACM/L", 1000.0, 2.0), ("ACM/L", 200.0, 2.0), ("SL/L", 500.0, 0.3335), ("CTM/L", 20.0, 1.0)],
)
def test_sampled_periods_in_one_call_equal_one_period_at_a_time(
    sim, monkeypatch, name, rate, horizon
):
    """The sampled-data loop runs CALL_STEPS steps per call of a mapaccum'd periods Function:
    bit for bit what one period per call gives (CALL_STEPS = 1, the loop before), a run that
    diverges (200 Hz) and a horizon that is not a whole number of calls included."""
    from dataclasses import replace

    from acm_design.simulation import sampled

    spec = replace(sim.spec(name), settings=replace(sim.settings, horizon=horizon))
    many = sim.run(spec, sample_rate=rate)
    monkeypatch.setattr(sampled, "CALL_STEPS", 1)
    one = sim.run(spec, sample_rate=rate)
    assert many.unstable_at == one.unstable_at
    assert set(many.signals) == set(one.signals)
    for key in many.signals:
        np.testing.assert_array_equal(many.signals[key], one.signals[key], err_msg=key)


def _through_json_text(doc: dict) -> dict:
    return json.loads(json.dumps(doc, allow_nan=False))  # NaN/inf would raise here


def _floats(obj):
    if isinstance(obj, dict):
        for v in obj.values():
            yield from _floats(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _floats(v)
    elif isinstance(obj, float):
        yield obj


def test_run_and_metrics_documents_come_back_from_json_text(sim, table):
    """SimResult.to_json() is its RunDocument (the keys of the run alone), Metrics.to_json()
    its figures: both read back through real JSON text; a wrong document is one line."""
    sampled = sim.run("ACM/L", sample_rate=500.0)
    for res in (table["ACM/L"], table["ACM/LD"], table["CTM/LD"], sampled):
        data = _through_json_text(res.to_json())
        assert list(data) == [
            "experiment",
            "status",
            "delay_mode",
            "method",
            "metrics",
            "friction",
            "sampling",
        ]
        assert RunDocument.from_json(data, "run.json") == res.to_document()
        assert RunDocument.from_json(data).to_json() == res.to_json()
        assert Metrics.from_json(data["metrics"]) == res.metrics
        assert Metrics.from_json(res.metrics.to_json()) == res.metrics
    assert sampled.to_json()["sampling"]["rate_hz"] == 500.0
    with pytest.raises(FrozenInstanceError):
        sampled.metrics = None  # a result is frozen: a changed run is a new one
    good = _through_json_text(table["ACM/L"].to_json())
    with pytest.raises(InputError, match=r"^run\.json: not a RunDocument document .unknown"):
        RunDocument.from_json({**good, "signals": []}, "run.json")
    bad = {**good, "metrics": {**good["metrics"], "tau_max": "big"}}
    with pytest.raises(InputError, match=r"^run\.json: metrics: not a Metrics .*tau_max"):
        RunDocument.from_json(bad, "run.json")
    with pytest.raises(InputError, match="missing key.s. max_pe"):
        Metrics.from_json({k: v for k, v in good["metrics"].items() if k != "max_pe"})


@pytest.mark.parametrize("rate", [None, 100.0])
def test_a_diverged_runs_document_has_no_nan(sim, rate):
    """A run that diverges (the whole torque late; a sampled ACM at 100 Hz): status with the
    time, metrics null, every number finite; it comes back from JSON text."""
    res = (
        sim.run("ACM/LD", delay_mode="loop") if rate is None else sim.run("ACM/L", sample_rate=rate)
    )
    assert res.unstable_at is not None
    doc = res.to_json()
    assert doc["metrics"] is None and doc["status"] == res.status
    assert doc["status"].startswith("unstable at t = ")
    assert all(math.isfinite(x) for x in _floats(doc))
    assert RunDocument.from_json(_through_json_text(doc)) == res.to_document()


def test_simulate_json_holds_the_runs_document(sim, table, capsys):
    """``simulate --json`` is the run's document with the command's own keys around it."""
    assert main(["simulate", "ACM/LD", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    run = _through_json_text(table["ACM/LD"].to_json())
    assert {k: printed[k] for k in run} == run
    assert set(printed) - set(run) == {
        "delay_seconds",
        "paper",
        "step",
        "horizon",
        "design_set",
        "arms",
        "reference",
        "continuous",
        "input_files",  # the experiments file, the arm, the reference in use (issue 22)
    }
    assert printed["input_files"]["experiments"] == "models/paper_experiments.toml"
    assert printed["arms"] == {
        "true": "puma560, true parameters, payload 5 kg, armature on",
        "nominal": "puma560, true parameters, armature on",
    }
    assert printed["reference"] == "paper_trajectory.toml"


def test_options_beside_a_run_spec_are_refused(sim):
    """A RunSpec holds its design, step, delay mode and friction: more beside it is refused."""
    spec = sim.spec("ACM/L")
    assert sim.run(spec).metrics.max_pe == sim.run("ACM/L").metrics.max_pe
    for option in ({"step": 0.001}, {"delay_mode": "loop"}, {"friction": "full"}):
        with pytest.raises(ValueError, match=r"ACM/L: a RunSpec holds .* would be ignored"):
            sim.run(spec, **option)
        with pytest.raises(ValueError, match=r"would be ignored"):
            sim.judge(spec, **option)
    with pytest.raises(ValueError, match=r"design given beside it would be ignored"):
        sim.jobs(spec, design=sim.design)
