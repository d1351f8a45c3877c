"""piecewise.py: via-point splines and fitted samples against closed forms and SciPy's
independent CubicSpline."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from acm_design import InputError
from acm_design.model.piecewise import fitted_samples, via_points

TIMES = np.array([0.0, 0.4, 1.1, 2.0])
POINTS = np.array([[0.0, 0.5, -0.2], [0.6, 0.1, 0.3], [0.2, -0.4, 0.9], [1.0, 0.0, 0.4]])


def min_jerk(s):
    """The rest-to-rest quintic 10 s^3 - 15 s^4 + 6 s^5 on [0, 1] and its two derivatives."""
    return (
        10 * s**3 - 15 * s**4 + 6 * s**5,
        30 * s**2 - 60 * s**3 + 30 * s**4,
        60 * s - 180 * s**2 + 120 * s**3,
    )


def test_two_point_quintic_is_the_minimum_jerk_closed_form():
    """Two via points, at rest at both: the unique quintic is 10 s^3 - 15 s^4 + 6 s^5."""
    q0, q1, T = np.array([0.2, -1.0]), np.array([1.4, 0.5]), 1.5
    tr = via_points([0.0, T], [q0, q1], "quintic", hold_until=2.0)
    for t in np.linspace(0, T, 13):
        s = t / T
        p, v, a = min_jerk(s)
        q, qd, qdd = tr(t)
        np.testing.assert_allclose(q, q0 + (q1 - q0) * p, atol=1e-12)
        np.testing.assert_allclose(qd, (q1 - q0) * v / T, atol=1e-11)
        np.testing.assert_allclose(qdd, (q1 - q0) * a / T**2, atol=1e-10)
    q, qd, qdd = tr(1.9)  # held after the end
    np.testing.assert_allclose(q, q1, atol=1e-12)
    assert not qd.any() and not qdd.any()


def test_cubic_equals_scipys_clamped_cubic_spline():
    """kind = "cubic" is the C2 spline with zero end velocities: SciPy's CubicSpline."""
    tr = via_points(TIMES, POINTS, "cubic")
    ref = CubicSpline(TIMES, POINTS, bc_type="clamped")
    for t in np.linspace(0, 2, 41):
        q, qd, qdd = tr(t)
        np.testing.assert_allclose(q, ref(t), atol=1e-12)
        np.testing.assert_allclose(qd, ref(t, 1), atol=1e-11)
        np.testing.assert_allclose(qdd, ref(t, 2), atol=1e-10)


def test_quintic_passes_the_points_smoothly_and_rests_at_the_ends():
    tr = via_points(TIMES, POINTS, "quintic")
    np.testing.assert_allclose(tr.positions_at(TIMES).T, POINTS, atol=1e-12)
    for t in (TIMES[0], TIMES[-1]):
        _q, qd, qdd = tr(t)
        np.testing.assert_allclose(qd, 0, atol=1e-12)
        np.testing.assert_allclose(qdd, 0, atol=1e-11)
    # C2 across each inner point: the values just before and after agree (finite differences)
    for t in TIMES[1:-1]:
        before, after = tr(t - 1e-9), tr(t + 1e-9)
        for k in range(3):
            np.testing.assert_allclose(before[k], after[k], atol=1e-6)
    # the velocity is the derivative of the position (central difference)
    t, h = 0.77, 1e-6
    fd = (tr(t + h)[0] - tr(t - h)[0]) / (2 * h)
    np.testing.assert_allclose(tr(t)[1], fd, rtol=1e-7, atol=1e-8)


def test_fitted_samples_recover_a_smooth_motion():
    """Samples of a rest-to-rest motion: the fit has its velocity and acceleration."""
    T = 2.0
    t = np.linspace(0, T, 2001)
    amplitude = np.array([1.0, -0.5])
    p, v, a = min_jerk(t / T)
    q = np.outer(p, amplitude)
    tr = fitted_samples(t, q, knot_spacing=0.1, tolerance=1e-4)
    assert tr.kind == "fitted" and len(tr.breaks) == 21
    for tt in (0.3, 1.0, 1.7):
        s = tt / T
        pp, vv, aa = min_jerk(s)
        q_, qd_, qdd_ = tr(tt)
        np.testing.assert_allclose(q_, amplitude * pp, atol=1e-9)
        np.testing.assert_allclose(qd_, amplitude * vv / T, atol=1e-8)
        np.testing.assert_allclose(qdd_, amplitude * aa / T**2, atol=1e-6)


def test_fitted_samples_smooth_noise_and_keep_rest():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 2, 1001)
    clean = np.sin(np.pi * t / 2)[:, None] ** 2
    noisy = clean + rng.normal(0, 1e-4, clean.shape)
    tr = fitted_samples(t, noisy, knot_spacing=0.1, tolerance=1e-3)
    assert np.max(np.abs(tr.positions_at(t).T - clean)) < 2e-4
    assert np.allclose(tr(0.0)[1], 0) and np.allclose(tr(2.0)[1], 0)


def test_a_fit_that_misses_names_the_joint_and_time():
    t = np.linspace(0, 1, 201)
    q = np.column_stack([np.zeros_like(t), t])  # the second joint does not start at rest
    with pytest.raises(InputError, match=r"m\.csv: elbow at t = (0|1) s: the smoothed reference"):
        fitted_samples(t, q, 0.05, 1e-3, source="m.csv", names=["shoulder", "elbow"])


@pytest.mark.parametrize(
    "times,positions,message",
    [
        ([0.0], [[0.0]], "at least 2 finite times"),
        ([0.0, 0.0005], [[0.0], [1.0]], "must increase by at least"),
        ([0.0, 1.0], [[0.0]], "expected 2 rows"),
        ([0.0, np.nan], [[0.0], [1.0]], "finite times"),
    ],
)
def test_bad_via_points(times, positions, message):
    with pytest.raises(InputError, match=message):
        via_points(times, positions, "quintic")


def test_too_few_samples_for_the_knots():
    t = np.linspace(0, 1, 5)
    with pytest.raises(InputError, match="5 samples for"):
        fitted_samples(t, np.zeros((5, 1)), 0.05, 1e-3)
