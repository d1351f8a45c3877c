"""Kinematics of a standard-DH revolute chain (CasADi SX): link transforms and frames.

The geometry that :mod:`acm_design.model.dynamics` builds the equations of
motion (3.1) on: the DH link transform, the frames of every link in the base
frame, and the joint vector of a chain with driven and frozen joints.
"""

from __future__ import annotations

import math

import casadi as ca


def clean_trig(value: float) -> float:
    """Exact 0/+-1 for the cosines and sines of twists like pi/2 (6e-17 -> 0).

    Deliberate: the float ``cos(pi/2)`` is 6.1e-17, not 0; keeping it would
    change nothing measurable but would stop CasADi from dropping the zero
    terms, making every generated expression larger.
    """
    for exact in (0.0, 1.0, -1.0):
        if abs(value - exact) < 1e-12:
            return exact
    return value


def dh_transform(a: float, d: float, alpha: float, theta) -> ca.SX:
    """Standard DH link transform ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` (4x4)."""
    ct, st = ca.cos(theta), ca.sin(theta)
    cal, sal = clean_trig(math.cos(alpha)), clean_trig(math.sin(alpha))
    return ca.vertcat(
        ca.horzcat(ct, -st * cal, st * sal, a * ct),
        ca.horzcat(st, ct * cal, -ct * sal, a * st),
        ca.horzcat(0, sal, cal, d),
        ca.horzcat(0, 0, 0, 1),
    )


def full_joint_vector(q, active, frozen, n_links):
    """Place the active joint values and the frozen angles in one n_links vector."""
    frozen_iter = iter(frozen)
    entries = []
    for j in range(n_links):
        entries.append(q[active.index(j)] if j in active else next(frozen_iter))
    return entries


def link_frames(dh, q_all):
    """Rotations and origins of frames 0..n in the base frame.

    Parameters
    ----------
    dh : sequence of (a, d, alpha)
        Standard DH parameters per link.
    q_all : sequence
        Joint angles of every link (symbolic or numeric).

    Returns
    -------
    list of (R, o)
        ``R`` (3x3) and ``o`` (3x1) of frame i, i = 0..n (frame 0 is the base).
    """
    T = ca.SX.eye(4)
    frames = [(T[:3, :3], T[:3, 3])]
    for (a, d, alpha), theta in zip(dh, q_all, strict=True):
        T = T @ dh_transform(a, d, alpha, theta)
        frames.append((T[:3, :3], T[:3, 3]))
    return frames
