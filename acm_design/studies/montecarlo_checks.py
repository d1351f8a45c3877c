"""The sampled check of Assumptions 3.1 and 2.2 for a Monte Carlo sample's arm.

:func:`check_function` evaluates, at fixed (q, u) points of the design's
search box (:func:`check_points`: q uniform over the joints that enter D and
N, u a unit direction, drawn once from ``default_rng(CHECK_SEED)``), the
uncertainty terms of one true arm against the nominal model and reduces them
over the points inside one compiled call: max ``||D^-1 dD||``, max
``||D^-1||``, max ``||dN(q, u) - dN(q, 0)||``, max ``||dg||`` and min
``1 + lambda_m(sym(-D^-1 dD))`` -- the 2-norms and eigenvalues of matrices of
up to 3 x 3 in closed form (:func:`symmetric_eigen_range`); for a larger arm the
compiled call returns the matrices and :func:`reduced_outputs` takes their
eigenvalues with NumPy.
:func:`sampled_constants` turns them into c, b2-b4 and theta of Lemma 3.2
(:class:`SampledConstants`).  These are maxima over the points, not the
guaranteed worst cases of ``analyze`` (no IPOPT refinement): a cheap check
per sample, documented as sampled.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from acm_design.errors import InputError
from acm_design.model.dynamics import build_functions

CHECK_SEED = 0  # the fixed (q, u) points of the sampled assumption check


def symmetric_eigen_range(A):
    """(smallest, largest) eigenvalue of a symmetric SX matrix of size 1-3, in closed form.

    Size 3: the trigonometric solution of the characteristic cubic
    (O. K. Smith, CACM 4(4), 1961), exact to a few ulps of the matrix's norm.
    """
    n = A.size1()
    if n == 1:
        return A[0, 0], A[0, 0]
    if n == 2:
        m, d = 0.5 * (A[0, 0] + A[1, 1]), 0.5 * (A[0, 0] - A[1, 1])
        r = ca.sqrt(d * d + A[0, 1] ** 2)
        return m - r, m + r
    if n != 3:
        raise InputError(f"the sampled assumption check supports 1-3 driven joints, not {n}")
    q = (A[0, 0] + A[1, 1] + A[2, 2]) / 3
    off = A[0, 1] ** 2 + A[0, 2] ** 2 + A[1, 2] ** 2
    p = ca.sqrt(((A[0, 0] - q) ** 2 + (A[1, 1] - q) ** 2 + (A[2, 2] - q) ** 2 + 2 * off) / 6)
    safe = ca.if_else(p > 0, p, 1)
    r = ca.fmin(1, ca.fmax(-1, ca.det((A - q * ca.SX.eye(3)) / safe) / 2))
    phi = ca.acos(r) / 3
    high = ca.if_else(p > 0, q + 2 * p * ca.cos(phi), q)
    low = ca.if_else(p > 0, q + 2 * p * ca.cos(phi + 2 * np.pi / 3), q)
    return low, high


CHECK_OUTPUTS = ("DinvdD", "Dinv", "dNc", "dg", "lemma_3_1")
#: the largest arm whose check reduces in closed form (:func:`symmetric_eigen_range`); a
#: larger one returns its matrices and :func:`reduced_outputs` takes their eigenvalues
CLOSED_FORM_JOINTS = 3


def check_function(geometry_key, n_params: int, points: int) -> ca.Function:
    """``mc_check_p<points>``: the sampled uncertainty constants of one arm at ``points`` pairs.

    Inputs ``q``, ``u`` (n x points), ``p_true``, ``p_nom``; outputs (scalars,
    over the points) ``DinvdD`` = max ||D^-1 dD|| (2-norm), ``Dinv`` = max
    ||D^-1||, ``dNc`` = max ||dN(q, u) - dN(q, 0)||, ``dg`` = max ||dg||,
    ``lemma_3_1`` = min 1 + lambda_m(sym(-D^-1 dD)) (3.18).
    """
    dyn = build_functions(geometry_key, n_params)
    n = len(geometry_key[2])
    q, u = ca.SX.sym("q", n), ca.SX.sym("u", n)
    pt, pn = ca.SX.sym("p_true", n_params), ca.SX.sym("p_nom", n_params)
    D = dyn["inertia"](q, pt)
    M = ca.solve(D, D - dyn["inertia"](q, pn))  # D^-1 dD of (3.4)
    dg = dyn["gravity"](q, pt) - dyn["gravity"](q, pn)
    dNc = dyn["bias"](q, u, pt) - dyn["bias"](q, u, pn) - dg
    Dinv = ca.inv(D)
    if n > CLOSED_FORM_JOINTS:  # the matrices; their eigenvalues in NumPy (reduced_outputs)
        names = ["M", "Dinv_sym", "dNc", "dg"]
        values = [M, 0.5 * (Dinv + Dinv.T), ca.norm_2(dNc), ca.norm_2(dg)]
    else:
        names = list(CHECK_OUTPUTS)
        values = [
            ca.sqrt(ca.fmax(0, symmetric_eigen_range(M.T @ M)[1])),
            symmetric_eigen_range(0.5 * (Dinv + Dinv.T))[1],
            ca.norm_2(dNc),
            ca.norm_2(dg),
            1 + symmetric_eigen_range(-0.5 * (M + M.T))[0],  # (3.18)
        ]
    one = ca.Function("mc_check", [q, u, pt, pn], values, ["q", "u", "p_true", "p_nom"], names)
    mapped = one.map(points)
    ins = [ca.MX.sym("q", n, points), ca.MX.sym("u", n, points)]
    ins += [ca.MX.sym("p_true", n_params), ca.MX.sym("p_nom", n_params)]
    rows = mapped.call(ins)
    outs = [
        r if r.size1() > 1 else ca.mmin(r) if name == "lemma_3_1" else ca.mmax(r)
        for name, r in zip(names, rows, strict=True)
    ]
    return ca.Function(f"mc_check_p{points}", ins, outs, ["q", "u", "p_true", "p_nom"], names)


def path_inertia_function(geometry_key, n_params: int, points: int) -> ca.Function:
    """``mc_path_D_p<points>``: D(q) of (3.1) of one arm at ``points`` configurations.

    Inputs ``q`` (n x points) and ``params``; output ``D`` (n x n points, the
    matrices side by side): the friction check along the reference, compiled.
    """
    inertia = build_functions(geometry_key, n_params)["inertia"]
    n = len(geometry_key[2])
    q, p = ca.MX.sym("q", n, points), ca.MX.sym("params", n_params)
    D = inertia.map(points)(q, p)
    return ca.Function(f"mc_path_D_p{points}", [q, p], [D], ["q", "params"], ["D"])


def reduced_outputs(outputs: dict, n: int, arms: int) -> dict:
    """:data:`CHECK_OUTPUTS` of each of ``arms`` arms from the check's outputs, by name.

    ``outputs``: the check mapped over the arms.  An arm of at most
    :data:`CLOSED_FORM_JOINTS` joints gives them already (one entry per arm);
    a larger one gives, per arm and point, D^-1 dD and sym(D^-1) side by side,
    whose extreme eigenvalues are taken here (``numpy.linalg``).

    Returns
    -------
    dict
        Name -> one value per arm.
    """
    if n <= CLOSED_FORM_JOINTS:
        return {k: np.asarray(outputs[k]).reshape(-1) for k in CHECK_OUTPUTS}

    def stack(name):  # n x (n points arms), matrices side by side -> (arms, points, n, n)
        return (
            np.asarray(outputs[name]).reshape(n, -1, n).transpose(1, 0, 2).reshape(arms, -1, n, n)
        )

    M, S = stack("M"), stack("Dinv_sym")
    per_arm = lambda x: np.asarray(x).reshape(arms, -1)  # noqa: E731
    return {
        "DinvdD": np.linalg.norm(M, 2, axis=(-2, -1)).max(axis=1),  # max ||D^-1 dD|| (3.4)
        "Dinv": np.linalg.eigvalsh(S)[..., -1].max(axis=1),  # max ||D^-1|| (3.5)
        "dNc": per_arm(outputs["dNc"]).max(axis=1),
        "dg": per_arm(outputs["dg"]).max(axis=1),
        "lemma_3_1": 1 + np.linalg.eigvalsh(-0.5 * (M + M.swapaxes(-1, -2)))[..., 0].min(axis=1),
    }


def check_points(box: np.ndarray, searched, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The fixed (q, u) points (n x count each): q uniform over ``searched`` joints of ``box``."""
    n = box.shape[0]
    rng = np.random.default_rng(CHECK_SEED)
    q = np.tile(box.mean(axis=1)[:, None], (1, count))
    for j in searched:
        q[j] = rng.uniform(box[j, 0], box[j, 1], count)
    u = rng.standard_normal((n, count))
    return q, u / np.linalg.norm(u, axis=0, keepdims=True)


@dataclass(frozen=True)
class SampledConstants:
    """c, b2, b3, b4, theta and the Lemma 3.1 minimum over the check points."""

    c: float
    b2: float
    b3: float
    b4: float
    theta: np.ndarray
    lemma_3_1_min: float

    @property
    def assumption_3_1(self) -> bool:
        """c > 0 (3.4)."""
        return self.c > 0

    @property
    def assumption_2_2(self) -> bool:
        """1 + lambda_m(sym E) >= c at every point (Lemma 3.1)."""
        return self.lemma_3_1_min >= self.c - 1e-12


def sampled_constants(values: dict) -> SampledConstants:
    """:class:`SampledConstants` from the outputs of :func:`check_function` (by name)."""
    v = {k: float(np.asarray(x).reshape(())) for k, x in values.items()}
    c, b2, b3, b4 = 1.0 - v["DinvdD"], v["Dinv"], v["dNc"], v["dg"]
    theta = np.array([b2 * b3 / c, (1 - c) / c, b2 * b4 / c]) if c > 0 else np.full(3, np.inf)
    return SampledConstants(c, b2, b3, b4, theta, v["lemma_3_1"])


def envelope_applies(study, controller) -> bool:
    """Whether a study checks the Theorem 2.1 envelope (2.17)-(2.18) on ``controller``'s runs.

    Only a controller whose guarantee it is (``Controller.theorem_2_1``) has the
    envelope, and only in a study without delay and without friction (both
    outside (2.1)): elsewhere a run leaving it would not be a counterexample.
    """
    return controller.theorem_2_1 and study.delay == 0 and study.friction == "none"
