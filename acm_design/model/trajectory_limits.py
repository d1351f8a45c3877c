"""Can the arm follow the reference?  Units, position, velocity and effort limits along q_d(t).

:func:`check_reference` refuses, in one line naming the joint and the time, a
reference whose

* units do not fit the joint (an angle for a prismatic joint, a length for a
  revolute one);
* positions leave the joint's limits, or whose speeds exceed its velocity
  limit (URDF ``<limit lower upper velocity>``);
* torques ``tau = D(q_d) qddot_d + N(q_d, qdot_d)`` of (3.1) -- what the arm
  needs to follow it exactly -- exceed its effort limit (URDF ``<limit
  effort>``), checked on the arm given (the simulations pass the true arm with
  the design's payload).

Limits an arm's file does not give are not checked (the paper's PUMA 560
model file gives none).  The reference is sampled every
:data:`SAMPLE_STEP_S` (at most :data:`MAX_SAMPLES` points: a longer one more
coarsely) and at its pieces' boundaries.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from acm_design.errors import InputError
from acm_design.model.dynamics import build_functions
from acm_design.model.trajectory_files import reference_function

#: the sampling of the reference for the checks [s] ...
SAMPLE_STEP_S = 1e-3
#: ... or this many points over a longer reference (about 200 s)
MAX_SAMPLES = 200_001
#: points per mapped call (the memory of one call stays small)
CHUNK = 20_000
#: room for round-off at a limit (relative): a reference that ends exactly on a limit passes
SLACK = 1e-9


def joint_names(arm) -> list[str]:
    """The driven joints' names: the URDF's, or ``joint k`` (k counted from 1) for a DH arm."""
    if arm.chain is not None:
        return [joint.name for joint in arm.chain.joints]
    return [f"joint {j + 1}" for j in arm.active]


def _joint(name: str) -> str:
    """``joint NAME`` of a URDF joint, the name itself of a DH arm's (``joint 3``)."""
    return name if name.startswith("joint ") else f"joint {name}"


def prismatic_joints(arm) -> list[bool]:
    """Which driven joints translate (q in m)."""
    if arm.chain is None:
        return [False] * arm.n_active
    return [joint.prismatic for joint in arm.chain.joints]


def _joint_limits(arm) -> list:
    """The driven joints' :class:`~acm_design.model.params.JointLimits` (None: not given)."""
    return [arm.links[j].limits for j in arm.active]


def check_units(arm, trajectory, where: str) -> None:
    """Each joint's unit in the trajectory file measures what the joint moves (module doc)."""
    units = getattr(trajectory, "units", ())
    if not units:
        return
    kinds = {"rad": "angle", "deg": "angle", "m": "length", "mm": "length"}
    for name, unit, prismatic in zip(joint_names(arm), units, prismatic_joints(arm), strict=True):
        wanted = "length" if prismatic else "angle"
        if kinds.get(unit) != wanted:
            kind = "prismatic" if prismatic else "revolute"
            fix = "m or mm" if prismatic else "rad or deg"
            raise InputError(
                f"{where}: joint {name} is {kind}, its reference is in {unit}: give it in {fix} "
                "(positions with units = [...], one per joint)"
            )


def sample_times(boundaries) -> np.ndarray:
    """Every :data:`SAMPLE_STEP_S` over the motion (at most :data:`MAX_SAMPLES` points),
    and its pieces' ``boundaries`` [s]."""
    b = np.asarray(boundaries, dtype=float)
    t0, tf = b[0], b[-1]
    count = min(MAX_SAMPLES, max(2, int(np.ceil((tf - t0) / SAMPLE_STEP_S)) + 1))
    return np.unique(np.concatenate([np.linspace(t0, tf, count), b]))


def _mapped(fn, *columns) -> list[np.ndarray]:
    """``fn`` at every column of ``columns`` (those as wide as the first; a one-column
    array is the same for all), :data:`CHUNK` at a time; its outputs side by side."""
    width = columns[0].shape[1]
    parts = []
    for start in range(0, width, CHUNK):
        stop = min(width, start + CHUNK)
        out = fn.map(stop - start)(
            *(c[:, start:stop] if c.shape[1] == width else c for c in columns)
        )
        parts.append([np.asarray(o) for o in (out if isinstance(out, tuple) else (out,))])
    return [np.hstack([p[k] for p in parts]) for k in range(len(parts[0]))]


def check_reference(model, trajectory, where: str) -> None:
    """Refuse a reference the arm cannot follow within its limits (module doc).

    Parameters
    ----------
    model : RobotModel
        The arm that has to follow it (with its payload, if any).
    trajectory : Trajectory or PiecewiseTrajectory
        The reference, n joints (checked by the caller).
    where : str
        The reference's file (messages).

    Raises
    ------
    InputError
        ``where: joint NAME at t = ... s ...``: the first limit broken (for the
        effort, the joint and time of the largest excess).
    """
    arm = model.arm
    check_units(arm, trajectory, where)
    limits = tuple(_joint_limits(arm))
    if all(lim is None for lim in limits):
        return
    problem = _first_problem(
        trajectory.key(),
        tuple(trajectory.times),
        arm.geometry_key(),
        arm.n_params,
        model.parameters().tobytes(),
        limits,
        tuple(joint_names(arm)),
        tuple(prismatic_joints(arm)),
        model.describe(),
    )
    if problem:
        raise InputError(f"{where}: {problem}")


@lru_cache(maxsize=64)
def _first_problem(
    trajectory_key, boundaries, geometry_key, n_params, p_bytes, limits, names, prismatic, described
) -> str | None:
    """The first limit the reference breaks, as a message without its file (None: none).

    Cached by everything it depends on: a simulator checks its reference once.
    """
    times = sample_times(boundaries)
    q, qd, qdd = _mapped(reference_function(trajectory_key), times.reshape(1, -1))
    unit = ["m" if p else "rad" for p in prismatic]
    for j, lim in enumerate(limits):
        if lim is None:
            continue
        for bound, below in ((lim.lower, True), (lim.upper, False)):
            if bound is None:
                continue
            over = (bound - q[j]) if below else (q[j] - bound)
            if np.max(over) > SLACK * max(1.0, abs(bound)):
                k = int(np.argmax(over))
                side = "lower" if below else "upper"
                return (
                    f"{_joint(names[j])} at t = {times[k]:.4g} s is at {q[j, k]:.5g} {unit[j]}, "
                    f"beyond its {side} limit {bound:.5g} {unit[j]}"
                )
        if lim.velocity is not None and np.max(np.abs(qd[j])) > lim.velocity * (1 + SLACK):
            k = int(np.argmax(np.abs(qd[j])))
            return (
                f"{_joint(names[j])} at t = {times[k]:.4g} s moves at {abs(qd[j, k]):.5g} "
                f"{unit[j]}/s, beyond its velocity limit {lim.velocity:.5g} {unit[j]}/s"
            )
    efforts = np.array(
        [np.inf if lim is None or lim.effort is None else lim.effort for lim in limits]
    )
    if np.all(np.isinf(efforts)):
        return None
    fn = build_functions(geometry_key, n_params)["inverse_dynamics"]
    p = np.frombuffer(p_bytes).reshape(-1, 1)
    (tau,) = _mapped(fn, q, qd, qdd, p)  # (3.1) along q_d
    ratio = np.abs(tau) / efforts[:, None]
    if np.max(ratio) <= 1 + SLACK:
        return None
    j, k = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    force = "N" if prismatic[j] else "N m"
    return (
        f"{_joint(names[j])} at t = {times[k]:.4g} s needs {abs(tau[j, k]):.5g} {force} to follow "
        f"the reference ({described}), beyond its effort limit {efforts[j]:.5g} {force}: "
        "give a slower reference"
    )
