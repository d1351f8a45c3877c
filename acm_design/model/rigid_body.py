"""One rigid body's inertial parameters in the forms the recursions use.

The runtime layout of a link (:mod:`acm_design.model.params`: mass, centre of
mass, inertia about the centre of mass) is turned into the standard form the
Newton-Euler recursions of :mod:`acm_design.model.dh_chain` and
:mod:`acm_design.model.joint_chain` need (mass, first moment ``h = m c``,
inertia about the frame origin), or read directly in the barycentric form the
dynamics are linear in (Slotine and Li's regressor).  Pure functions on CasADi
SX; independent of the chain's geometry.
"""

from __future__ import annotations

import casadi as ca

from acm_design.model.params import PARAMS_PER_LINK


def skew_inertia_shift(m, h, o):
    """Inertia change when the reference point moves from o to the origin.

    For a body of mass m with first moment h about o (both in the same axes),
    J_origin = J_o + m (|o|^2 I - o o^T) + 2 (o . h) I - o h^T - h o^T.
    """
    eye = ca.SX.eye(3)
    return m * (ca.dot(o, o) * eye - o @ o.T) + 2 * ca.dot(o, h) * eye - o @ h.T - h @ o.T


def standard_body(p):
    """One link's 10 runtime parameters -> (m, h = m c, J about the frame origin).

    The runtime layout is (m, c, I about the centre of mass); the recursion uses
    the standard form, which is linear in the parameters and needs no division.
    """
    m, cx, cy, cz, ixx, iyy, izz, ixy, iyz, ixz = (p[k] for k in range(PARAMS_PER_LINK))
    c = ca.vertcat(cx, cy, cz)
    inertia_c = ca.vertcat(
        ca.horzcat(ixx, ixy, ixz),
        ca.horzcat(ixy, iyy, iyz),
        ca.horzcat(ixz, iyz, izz),
    )
    return m, m * c, inertia_c + m * (ca.dot(c, c) * ca.SX.eye(3) - c @ c.T)


def barycentric_body(p):
    """One link's 10 barycentric parameters -> (m, h, J about the frame origin).

    Layout ``(m, hx, hy, hz, Jxx, Jyy, Jzz, Jxy, Jyz, Jxz)`` with ``h = m c``
    and ``J`` the inertia about the link-frame origin: the parameters the
    dynamics are linear in (:func:`barycentric_vector`).
    """
    m, hx, hy, hz, jxx, jyy, jzz, jxy, jyz, jxz = (p[k] for k in range(PARAMS_PER_LINK))
    J = ca.vertcat(
        ca.horzcat(jxx, jxy, jxz),
        ca.horzcat(jxy, jyy, jyz),
        ca.horzcat(jxz, jyz, jzz),
    )
    return m, ca.vertcat(hx, hy, hz), J


def barycentric_vector(params, n_links: int):
    """Runtime parameters (m, c, I about the centre of mass) -> barycentric pi.

    Per link ``(m, m c, J_o)`` with ``J_o = I_c + m (|c|^2 I - c c^T)`` about the
    frame origin (:func:`barycentric_body`'s layout), then the armature
    entries unchanged.  The RNE torque is linear in pi, so the regressor of
    Slotine and Li is ``Y = d tau / d pi`` (:func:`regressor_functions`).
    """
    out = []
    for i in range(n_links):
        m, h, J = standard_body(params[PARAMS_PER_LINK * i :])
        out += [m, h, J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[1, 2], J[0, 2]]
    return ca.vertcat(*out, params[PARAMS_PER_LINK * n_links :])


def bodies_of(vector, n_bodies: int):
    """:func:`lumped_vector`'s layout -> (bodies for :func:`rne_bodies`, armature)."""
    bodies = [(i, *barycentric_body(vector[PARAMS_PER_LINK * i :])) for i in range(n_bodies)]
    return bodies, vector[PARAMS_PER_LINK * n_bodies :]
