"""realism.py and hardware.py: each actuator and sensor setting acts as stated, checked from
the run's own signals against a plain NumPy recomputation; all off is the ideal loop."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from acm_design import InputError
from acm_design.cli import main
from acm_design.simulation.realism import Realism, realism_for
from acm_design.simulation.simulate import Simulator

RATE = 1000.0
LIMIT = [60.0, 100.0, 40.0]  # N m: joint 3 needs about 49 N m on ACM/L, the others less


@pytest.fixture(scope="module")
def sim():
    return Simulator()


@pytest.fixture(scope="module")
def ideal(sim):
    return sim.run("ACM/L", sample_rate=RATE)


def run(sim, **settings):
    return sim.run("ACM/L", sample_rate=RATE, realism=realism_for(sim.model.arm, **settings))


def samples(result):
    """Each signal at the sample instants (held signals are constant over a period)."""
    t = result.signals["t"][0]
    first = np.r_[True, np.diff(np.floor((t - t[0]) * RATE + 1e-9)) > 0]
    return {k: v[:, first] for k, v in result.signals.items()}


def test_all_off_is_the_ideal_loop_bit_for_bit(sim, ideal):
    off = sim.run("ACM/L", sample_rate=RATE, realism=Realism())
    same = run(sim)  # every setting at its default
    for result in (off, same):
        assert set(result.signals) == set(ideal.signals)
        for key, value in ideal.signals.items():
            assert np.array_equal(result.signals[key], value), key
    assert "realism" not in same.sampling


def test_saturation_bounds_the_torque_and_binds(sim, ideal):
    limited = run(sim, torque_limit=LIMIT)
    tau = limited.signals["tau"]
    assert np.all(np.abs(tau) <= np.array(LIMIT)[:, None] + 1e-12)
    assert np.abs(ideal.signals["tau"][2]).max() > LIMIT[2]  # it binds on joint 3 ...
    assert limited.metrics.max_pe > 2 * ideal.metrics.max_pe  # ... and the run differs
    s = samples(limited)
    command = s["tau_command"]
    expected = np.clip(command, -np.array(LIMIT)[:, None], np.array(LIMIT)[:, None])
    np.testing.assert_array_equal(s["tau"], expected)  # the applied torque: the clipped one
    bound = (np.abs(command) > np.array(LIMIT)[:, None]).any(axis=0)
    np.testing.assert_array_equal(s["limited"][0] > 0, bound)
    record = limited.sampling["realism"]
    assert record["samples_limited"] == int(bound.sum()) > 0
    loose = run(sim, torque_limit=[1e4])  # never binds: the same run
    assert np.array_equal(loose.signals["hand_error"], ideal.signals["hand_error"])


def test_anti_windup_holds_the_states_while_limited(sim):
    held = samples(run(sim, torque_limit=LIMIT, anti_windup="hold"))
    free = samples(run(sim, torque_limit=LIMIT, anti_windup="none"))
    theta = held["theta_hat"]
    limited = held["limited"][0] > 0
    # a sample's states are those before its step: after a limited sample they did not move
    after = np.flatnonzero(limited[:-1]) + 1
    np.testing.assert_array_equal(theta[:, after], theta[:, after - 1])
    assert not np.array_equal(free["theta_hat"], held["theta_hat"])


def test_rate_limit(sim):
    rate = 2000.0  # N m/s: 2 N m per 1 ms sample
    s = samples(run(sim, torque_rate=[rate]))
    steps = np.abs(np.diff(np.c_[np.zeros(3), s["tau"]], axis=1))  # from rest, unpowered
    assert steps.max() <= rate / RATE + 1e-12
    assert s["limited"].sum() > 0
    # where the rate does not bind, the torque is the command bit for bit and the sample
    # is not flagged (a flag from round-off would hold the states: the anti-windup)
    prev = np.c_[np.zeros(3), s["tau"][:, :-1]]
    free = (np.abs(s["tau_command"] - prev) <= rate / RATE * (1 - 1e-9)).all(axis=0)
    assert free.sum() > 100
    np.testing.assert_array_equal(s["tau"][:, free], s["tau_command"][:, free])
    assert not s["limited"][0, free].any()


def test_encoder_quantisation(sim, ideal):
    counts = 4096
    result = run(sim, encoder_counts=counts)
    gears = np.array([abs(lk.gear_ratio) for lk in sim.model.arm.links[:3]])
    resolution = 2 * np.pi / (counts * gears)
    s = samples(result)
    ticks = s["q_seen"] / resolution[:, None]
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-6)  # whole counts
    assert np.abs(s["q_seen"] - s["q"]).max() <= 0.5 * resolution.max() * (1 + 1e-9)
    assert not np.array_equal(result.signals["hand_error"], ideal.signals["hand_error"])
    on_joint = samples(run(sim, encoder_counts=counts, encoder_side="joint"))  # 2 pi / counts
    ticks = on_joint["q_seen"] / (2 * np.pi / counts)
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-6)
    assert np.abs(on_joint["q_seen"] - on_joint["q"]).max() > 0.5 * resolution.max()


def test_noise_is_seeded_and_of_its_size(sim):
    sigma = 1e-4
    a = samples(run(sim, q_noise=sigma, seed=7))
    b = samples(run(sim, q_noise=sigma, seed=7))
    c = samples(run(sim, q_noise=sigma, seed=8))
    np.testing.assert_array_equal(a["q_seen"], b["q_seen"])
    assert not np.array_equal(a["q_seen"], c["q_seen"])
    err = (a["q_seen"] - a["q"]).ravel()
    # 6003 draws: the sample standard deviation is within 5 % of sigma with overwhelming odds
    assert abs(err.std() / sigma - 1) < 0.05 and abs(err.mean()) < 5 * sigma / np.sqrt(err.size)


def test_velocity_estimate_is_the_filtered_difference(sim):
    cutoff = 50.0
    s = samples(run(sim, velocity_cutoff_hz=cutoff))
    T = 1 / RATE
    a = 1 - np.exp(-2 * np.pi * cutoff * T)
    q = s["q_seen"]
    v = np.zeros(3)
    previous = q[:, 0]
    expected = []
    for k in range(q.shape[1]):  # the recursion in NumPy, from the positions seen
        v = v + a * ((q[:, k] - previous) / T - v)
        previous = q[:, k]
        expected.append(v)
    np.testing.assert_allclose(s["qdot_seen"], np.array(expected).T, rtol=1e-9, atol=1e-9)


def test_dropped_samples_hold_the_torque(sim):
    p = 0.1
    result = run(sim, drop_probability=p, seed=3)
    s = samples(result)
    dropped = s["dropped"][0] > 0
    assert not dropped[0]
    k = np.flatnonzero(dropped)
    np.testing.assert_array_equal(s["tau"][:, k], s["tau"][:, k - 1])
    n = dropped.size - 1  # the first sample is never dropped
    # the count is binomial(n, p): within 5 standard deviations
    assert abs(dropped.sum() - n * p) < 5 * np.sqrt(n * p * (1 - p))
    assert result.sampling["realism"]["samples_dropped"] == int(dropped.sum())


def test_command_line(tmp_path, capsys):
    code = main(["simulate", "ACM/L", "--torque-limit", "60"])
    err = capsys.readouterr().err
    assert code == 2 and "give its rate, --sample-rate HZ" in err and err.count("\n") == 1
    code = main(
        ["simulate", "ACM/L", "--sample-rate", "1000", "--torque-limit", "effort", "--json"]
    )
    record = json.loads(capsys.readouterr().out)["sampling"]["realism"]
    assert code == 0 and record["torque_limit"] == [97.6, 186.4, 89.4]  # puma560.toml's [WEB]
    code = main(["simulate", "ACM/L", "--sample-rate", "1000", "--torque-limit", "1,2"])
    assert code == 2 and "expected one value or 3" in capsys.readouterr().err
    code = main(
        [
            "simulate",
            "ACM/L",
            "--sample-rate",
            "1000",
            "--torque-limit",
            "60,100,40",
            "--encoder-counts",
            "4096",
            "--q-noise",
            "1e-5",
            "--drop-probability",
            "0.02",
            "--json",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0 and "NaN" not in out and "Infinity" not in out
    data = json.loads(out)
    record = data["sampling"]["realism"]
    assert record["torque_limit"] == LIMIT and record["samples"] == 2001
    assert data["paper"] is None  # not the paper's ideal controller: nothing to compare


def test_effort_limits_of_a_urdf_arm():
    from acm_design import load_model

    arm = load_model("ur5").arm
    r = realism_for(arm, torque_limit="effort")
    assert r.hardware.torque_limit == (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
    with pytest.raises(InputError, match="drop-probability"):
        realism_for(arm, drop_probability=1.0)
    puma = load_model("puma560").arm
    assert realism_for(puma, torque_limit="effort").hardware.torque_limit == (97.6, 186.4, 89.4)
    links = list(puma.links)
    links[1] = dataclasses.replace(links[1], limits=None)  # a model file without joint 2's
    with pytest.raises(InputError, match="gives no effort limit for joint 2"):
        realism_for(dataclasses.replace(puma, links=tuple(links)), torque_limit="effort")


def test_velocity_estimate_across_dropped_samples(sim):
    """After a dropped sample the difference is over the time since the last sample the
    controller ran (2 T, 3 T, ...), as the filter's coefficient."""
    cutoff = 50.0
    s = samples(run(sim, velocity_cutoff_hz=cutoff, drop_probability=0.2, seed=5))
    dropped = s["dropped"][0] > 0
    assert dropped.sum() > 10
    T = 1 / RATE
    q, t = s["q_seen"], s["t"][0]
    v, previous, t_prev = np.zeros(3), q[:, 0], t[0] - T
    for k in range(q.shape[1]):
        if dropped[k]:
            continue
        dt = t[k] - t_prev
        a = 1 - np.exp(-2 * np.pi * cutoff * dt)
        v = v + a * ((q[:, k] - previous) / dt - v)
        previous, t_prev = q[:, k], t[k]
        np.testing.assert_allclose(s["qdot_seen"][:, k], v, rtol=1e-9, atol=1e-9)


def test_jitter_samples_late_and_splits_the_step(sim, ideal):
    """Each sample is taken delta_k late (uniform in [0, jitter T]): q and qdot seen are the
    arm's at t_k + delta_k under the torque held so far, and the arm reaches the next grid
    point under the new torque -- both recomputed by SciPy's DOP853 from the run's own
    grid states."""
    from scipy.integrate import solve_ivp

    jitter = 0.3
    result = run(sim, jitter=jitter, seed=3)
    s = samples(result)
    delay = s["sample_delay"][0]
    T, h = 1 / RATE, sim.settings.step
    assert np.all(delay >= 0) and np.all(delay <= jitter * T)
    assert delay.max() > 0.9 * jitter * T and abs(delay.mean() / (jitter * T) - 0.5) < 0.05
    assert result.sampling["realism"]["max_sample_delay_s"] == pytest.approx(delay.max())
    assert not np.array_equal(result.signals["hand_error"], ideal.signals["hand_error"])
    true, _nominal = sim.models(sim.suite.get("ACM/L"))

    def arm(tau):
        def rhs(_t, y):
            n = len(tau)
            return np.r_[y[n:], true.forward_dynamics(y[:n], y[n:], tau)]

        return rhs

    t = result.signals["t"][0]
    for k in (1, 250, 1200):  # a sample; its grid point is at step 2 k
        j = int(round((t[0] + k * T - t[0]) / h))
        assert t[j] == pytest.approx(t[0] + k * T, abs=1e-12)
        x_grid = np.r_[result.signals["q"][:, j], result.signals["qdot"][:, j]]
        before = solve_ivp(
            arm(s["tau"][:, k - 1]), (0, delay[k]), x_grid, "DOP853", rtol=1e-12, atol=1e-14
        )
        np.testing.assert_allclose(s["q_seen"][:, k], before.y[:3, -1], atol=1e-10)
        np.testing.assert_allclose(s["qdot_seen"][:, k], before.y[3:, -1], atol=1e-9)
        after = solve_ivp(
            arm(s["tau"][:, k]), (delay[k], h), before.y[:, -1], "DOP853", rtol=1e-12, atol=1e-14
        )
        np.testing.assert_allclose(result.signals["q"][:, j + 1], after.y[:3, -1], atol=1e-10)
    again = run(sim, jitter=jitter, seed=3)
    assert np.array_equal(again.signals["sample_delay"], result.signals["sample_delay"])


def test_jitter_beyond_one_step_is_refused(capsys):
    assert main(["simulate", "ACM/L", "--sample-rate", "1000", "--jitter", "0.6"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--jitter = 0.6" in err[0] and "h / T = 0.5" in err[0]
