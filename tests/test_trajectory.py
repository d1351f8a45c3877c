"""trajectory.py: the 4-3-4 trajectory against an independent solve."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve

from acm_design import InputError, Trajectory, load_trajectory

DEG = np.pi / 180
POINTS = np.array([[0, 45, 45], [9, 36, 54], [81, -36, 126], [90, -45, 135]], float) * DEG
TIMES = (0.0, 0.2, 0.8, 1.0)


def independent_434(times, points, joint):
    """The 14 conditions in absolute time t with the power basis (test's own solve)."""
    t0, t1, t2, tf = times
    degrees = (4, 3, 4)
    cols = np.cumsum([0, 5, 4, 5])

    def basis(t, deg, k):  # k-th derivative of [1, t, t^2, ...]
        out = np.zeros(deg + 1)
        for j in range(k, deg + 1):
            out[j] = np.prod(np.arange(j, j - k, -1)) * t ** (j - k)
        return out

    rows, rhs = [], []

    def cond(pieces_terms, value):
        row = np.zeros(14)
        for piece, t, k, sign in pieces_terms:
            row[cols[piece] : cols[piece + 1]] += sign * basis(t, degrees[piece], k)
        rows.append(row)
        rhs.append(value)

    y = points[:, joint]
    cond([(0, t0, 0, 1)], y[0])
    cond([(0, t0, 1, 1)], 0)
    cond([(0, t0, 2, 1)], 0)
    cond([(0, t1, 0, 1)], y[1])
    cond([(1, t1, 0, 1)], y[1])
    cond([(1, t2, 0, 1)], y[2])
    cond([(2, t2, 0, 1)], y[2])
    cond([(2, tf, 0, 1)], y[3])
    cond([(2, tf, 1, 1)], 0)
    cond([(2, tf, 2, 1)], 0)
    for piece, t in ((0, t1), (1, t2)):
        for k in (1, 2):
            cond([(piece, t, k, 1), (piece + 1, t, k, -1)], 0)
    c = solve(np.array(rows), np.array(rhs))

    def evaluate(t, k):
        piece = 0 if t < t1 else 1 if t < t2 else 2
        return basis(t, degrees[piece], k) @ c[cols[piece] : cols[piece + 1]]

    return evaluate


@pytest.fixture(scope="module")
def paper():
    return load_trajectory()


def test_data_is_the_papers(paper):
    assert paper.times == TIMES
    np.testing.assert_allclose(paper.positions, POINTS, atol=1e-15)
    assert paper.hold_until == 2.0


def test_positions_exact_at_points(paper):
    for t, point in zip(TIMES, POINTS, strict=True):
        np.testing.assert_allclose(paper(t)[0], point, atol=1e-12)


def test_rest_at_start_and_end(paper):
    for t in (0.0, 1.0):
        q, v, a = paper(t)
        assert np.abs(v).max() < 1e-12 and np.abs(a).max() < 1e-10


def test_continuity_at_via_points(paper):
    pieces = paper.coefficients
    durations = np.diff(TIMES)
    for junction in (0, 1):
        left = pieces[junction]
        right = pieces[junction + 1]
        for k in range(3):
            l_val = [
                np.polynomial.polynomial.polyval(
                    durations[junction], np.polynomial.polynomial.polyder(c, k)
                )
                for c in left
            ]
            r_val = [
                np.polynomial.polynomial.polyval(0.0, np.polynomial.polynomial.polyder(c, k))
                for c in right
            ]
            np.testing.assert_allclose(l_val, r_val, atol=1e-10)
    # and through the CasADi Function, from both sides
    for t in (0.2, 0.8):
        below, above = paper(t - 1e-9), paper(t + 1e-9)
        for k, tol in ((0, 1e-9), (1, 1e-7), (2, 1e-5)):
            np.testing.assert_allclose(below[k], above[k], atol=tol)


def test_interior_values_equal_independent_solve(paper):
    for joint in range(3):
        ref = independent_434(TIMES, POINTS, joint)
        for t in np.linspace(0.013, 0.987, 40):
            q, v, a = paper(float(t))
            assert q[joint] == pytest.approx(ref(t, 0), abs=1e-10)
            assert v[joint] == pytest.approx(ref(t, 1), abs=1e-9)
            assert a[joint] == pytest.approx(ref(t, 2), abs=1e-7)


def test_paper_velocity_at_liftoff(paper):
    assert paper(0.2)[1][0] / DEG == pytest.approx(97.5, abs=1e-9)


def test_hold_after_final_time(paper):
    q, v, a = paper(1.7)
    np.testing.assert_allclose(q, POINTS[3], atol=1e-12)
    assert not v.any() and not a.any()


def test_any_joints_and_times():
    pts = np.array([[0.0, 1.0], [0.1, 1.2], [0.5, 2.0], [1.0, 2.5]])
    tr = Trajectory(times=(0.0, 0.5, 1.5, 3.0), positions=pts, hold_until=4.0)
    for t, p in zip(tr.times, pts, strict=True):
        np.testing.assert_allclose(tr(t)[0], p, atol=1e-12)
    ref = independent_434(tr.times, pts, 1)
    assert tr(1.1)[1][1] == pytest.approx(ref(1.1, 1), abs=1e-10)
    fn = tr.function()
    assert fn.name_in() == ["t"] and fn.name_out() == ["q_d", "qdot_d", "qddot_d"]


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(times=(0.0, 0.5, 0.4, 1.0)), "must increase by at least"),
        (dict(times=(0.0, 0.5, 1.0)), "expected 4 finite numbers"),
        (dict(hold_until=0.5), "hold_until"),
        (dict(positions=np.zeros((3, 3))), "4 rows"),
    ],
)
def test_bad_trajectory(kwargs, match):
    args = dict(times=TIMES, positions=POINTS, hold_until=2.0) | kwargs
    with pytest.raises(InputError, match=match):
        Trajectory(**args)


def test_bad_time(paper):
    with pytest.raises(InputError, match="finite time"):
        paper(float("nan"))
