"""The compiled closed loop against the number of joints n, beside Pinocchio (``bench``).

The arms (:func:`scaling_arms`): the Panda with its first k joints driven and
the others locked at its reference's start (the "ready" pose; the hand stays
at the TCP), for k = 1 to all of its joints, each following the first k
columns of the Panda's reference; then the shipped designs of the other arms
(the paper's 3-joint PUMA 560, the 6-joint PUMA 560, the UR5).  Each runs the
design's ACM on its ``L`` environment (2 s, h = 0.5 ms, RK4: 4 right-hand
sides per step).  Per arm (:func:`arm_figures`):

* the compiled run's median time and its time per right-hand side (the run
  over 4 x steps: controller, arm, reference, signals and the chunk calls);
* Pinocchio's ``rnea`` + ``aba`` per call pair for the same arm
  (:mod:`~acm_design.studies.bench_pinocchio`), after both dynamics agreed to
  1e-9 at random states, and the ratio;
* the SX instructions of one RK4 step (expanded,
  :func:`~acm_design.studies.bench_startup.step_instructions`), of the arm's
  forward dynamics ``D^-1 (tau - N)`` (CasADi's symbolic solve) and of its
  inverse dynamics (the RNE), and the size of the generated C of the chunk.

The forward dynamics are CasADi's symbolic ``solve(D, tau - N)``
(:func:`~acm_design.model.dynamics.equations_of_motion`), not an
articulated-body algorithm: the figures tell whether that stays fast as n grows.
"""

from __future__ import annotations

import json
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from acm_design.analysis.design import Design, load_design
from acm_design.analysis.design_files import load_design_file
from acm_design.errors import InputError
from acm_design.model.dynamics import build_functions
from acm_design.model.trajectory_files import load_trajectory
from acm_design.model.urdf import locked_text
from acm_design.simulation.closed_loop import chunk_function
from acm_design.simulation.codegen import Toolchain, generate_c
from acm_design.simulation.runspec import SimSettings
from acm_design.simulation.simulate import Simulator
from acm_design.studies.bench_pinocchio import (
    agreement,
    import_pinocchio,
    pinocchio_arm,
    rnea_aba_seconds,
)
from acm_design.studies.bench_startup import step_instructions
from acm_design.studies.bench_timing import EXPERIMENT, load_average, machine, timed

#: the family's arm, its design file and its reference
FAMILY = ("panda", "panda_design", "panda_trajectory")
#: the shipped designs of the other arms (None: the paper's design of the experiments file)
SHIPPED = (None, "puma560_6dof_design", "ur5_design")
#: right-hand sides per RK4 step
RHS_PER_STEP = 4


@dataclass(frozen=True)
class ScalingPlan:
    """Which arms the study measures.

    Attributes
    ----------
    joints : tuple of int or None
        The Panda family's driven joints (None: 1 to all of its joints).
    shipped : tuple
        Shipped designs of other arms (None: the paper's design).
    """

    joints: tuple | None = None
    shipped: tuple = SHIPPED


#: the study's default arms: the Panda family, 1 to all of its joints, and :data:`SHIPPED`
ALL_ARMS = ScalingPlan()


@dataclass(frozen=True)
class ScalingArm:
    """One arm of the study: its label, design and the URDF joints it locks beyond its file.

    Attributes
    ----------
    label : str
        ``panda 1-3`` (a family member: its driven joints) or the arm's name.
    design : Design
        The design simulated (its ``L`` environment).
    locked : dict
        {joint: value} locked beyond the model file's (the family's), for Pinocchio.
    target : bool
        A shipped design file's arm (the 6-joint PUMA, the UR5, the Panda): its
        RHS must be no slower than Pinocchio's.
    """

    label: str
    design: Design
    locked: dict
    target: bool = False


def _reference_file(folder: Path, joints: int) -> Path:
    """The family's reference for its first ``joints`` joints: a trajectory file in ``folder``."""
    full = load_trajectory(FAMILY[2])
    rows = np.degrees(full.positions[:, :joints]).tolist()
    path = folder / f"{FAMILY[0]}_{joints}_trajectory.toml"
    text = (
        f"# the first {joints} joints of {FAMILY[2]}.toml (acm-design bench)\n[trajectory]\n"
        f"times = {json.dumps([float(t) for t in full.times])}\n"
        f"positions_deg = {json.dumps(rows)}\nhold_until = {full.hold_until!r}\n"
    )
    path.write_text(text, encoding="utf-8")
    return path


def family_arm(joints: int, folder: Path) -> ScalingArm:
    """The Panda with its first ``joints`` joints driven, the rest locked at its reference's start.

    Parameters
    ----------
    joints : int
        Driven joints (1 to all of the Panda's).
    folder : Path
        Where the reference of the driven joints is written (kept while it is used).
    """
    design = load_design_file(FAMILY[1])
    full = load_trajectory(design.trajectory)
    names = [joint.name for joint in design.true_arm().arm.chain.joints]
    if not 1 <= joints <= len(names):
        raise InputError(f"joints = {joints!r}: the {FAMILY[0]} drives 1 to {len(names)} joints")
    if joints == len(names):
        return ScalingArm(FAMILY[0], design, {}, target=True)
    locked = {name: float(full.positions[0, j]) for j, name in enumerate(names) if j >= joints}
    reference = str(_reference_file(folder, joints))
    design = load_design_file(FAMILY[1], locked=locked_text(locked), reference=reference)
    return ScalingArm(f"{FAMILY[0]} 1-{joints}" if joints > 1 else f"{FAMILY[0]} 1", design, locked)


def shipped_arm(design_name: str | None) -> ScalingArm:
    """The arm of a shipped design (None: the paper's design), labelled by its arm."""
    design = load_design() if design_name is None else load_design_file(design_name)
    return ScalingArm(design.true_arm().arm.name, design, {}, target=design_name is not None)


def scaling_arms(folder: Path, joints=None, shipped=SHIPPED) -> list[ScalingArm]:
    """The study's arms: the Panda family (``joints``; default 1 to all), then ``shipped``."""
    if joints is None:
        joints = range(1, load_design_file(FAMILY[1]).true_arm().n + 1)
    return [family_arm(k, folder) for k in joints] + [shipped_arm(d) for d in shipped]


def _pinocchio_figures(pin, why, sim: Simulator, arm: ScalingArm) -> dict:
    """Pinocchio's agreement with the arm's dynamics and, when they agree, its rnea + aba time."""
    if pin is None:
        return {"skipped": why}
    base = sim.model.without_payload()
    model = pinocchio_arm(pin, base, arm.locked)
    agree = agreement(pin, model, base)
    if not agree["agrees"]:
        return {"skipped": f"the dynamics disagree ({agree})", "agreement": agree}
    return {"skipped": None, "agreement": agree, "rhs_s": rnea_aba_seconds(pin, model)}


def _graph_figures(sim: Simulator) -> dict:
    """Instructions of one RK4 step and of the arm's dynamics; size of the chunk's C."""
    ctrl = sim.controller(sim.suite.proposed)
    dyn = build_functions(sim.model.arm.geometry_key(), sim.model.arm.n_params)
    source = generate_c(chunk_function(ctrl, sim.trajectory.key(), sim.settings.chunk))
    return {
        "step_instructions": step_instructions(sim),
        "forward_dynamics_instructions": int(dyn["forward_dynamics_lumped"].n_instructions()),
        "inverse_dynamics_instructions": int(dyn["inverse_dynamics_lumped"].n_instructions()),
        "c_kB": len(source.encode()) / 1024,
    }


def arm_figures(arm: ScalingArm, settings, compile: bool, repeats: int, pinocchio, say) -> dict:
    """One arm's row: build, run and per-RHS times, Pinocchio's, instructions, size of the C.

    Parameters
    ----------
    arm : ScalingArm
        The arm and its design.
    settings : SimSettings
        Step and horizon of the runs.
    compile : bool
        Generated C (False: CasADi's VM).
    repeats : int
        Timed runs (median).
    pinocchio : tuple
        :func:`~acm_design.studies.bench_pinocchio.import_pinocchio`'s ``(module, why)``.
    say : callable
        ``say(message)`` before each arm.

    Returns
    -------
    dict
        ``arm``, ``n``, ``build_s``, ``built``, ``compiled``, ``run_s``,
        ``rhs_us``, ``pinocchio`` (``skipped``, ``agreement``, ``rhs_s``),
        ``ratio`` (ours over Pinocchio's per RHS, None without it) and the
        figures of the graph (module doc).
    """
    say(f"scaling: {arm.label}")
    sim = Simulator(design=arm.design, settings=settings, compile=compile)
    start = time.perf_counter()
    artifact = sim.artifact()
    build = time.perf_counter() - start
    sim.run(EXPERIMENT)  # warm-up
    run_s, _ = timed(lambda: sim.run(EXPERIMENT), repeats)
    rhs_us = run_s / (RHS_PER_STEP * sim.settings.n_steps) * 1e6
    pin = _pinocchio_figures(*pinocchio, sim, arm)
    theirs = pin.get("rhs_s")
    return {
        "arm": arm.label,
        "n": sim.model.n,
        "target": arm.target,
        "build_s": build,
        "built": artifact.built,
        "compiled": artifact.compiled,
        "run_s": run_s,
        "rhs_us": rhs_us,
        "pinocchio": pin,
        "ratio": None if theirs is None else rhs_us / (theirs * 1e6),
        **_graph_figures(sim),
    }


def scaling_figures(
    plan: ScalingPlan = ALL_ARMS,
    repeats: int = 5,
    horizon: float | None = None,
    compile: bool = True,
    progress=None,
) -> dict:
    """The study (module doc): one row per arm, and whether the large arms beat Pinocchio.

    Parameters
    ----------
    plan : ScalingPlan
        The arms (default :data:`ALL_ARMS`).
    repeats : int
        Timed runs per arm (median).
    horizon : float, optional
        A shorter horizon [s] for a quick check (the figures are for 2 s).
    compile : bool
        False runs on CasADi's VM.
    progress : callable, optional
        ``progress(message)`` before each arm.

    Returns
    -------
    dict
        ``experiment``, ``steps``, ``rows`` (:func:`arm_figures`),
        ``pinocchio`` (its version, or why it was skipped),
        ``forward_dynamics`` (how they are built) and ``targets_not_slower``:
        every :attr:`ScalingArm.target` arm no slower per RHS than Pinocchio
        (None: not measured).
    """
    say = progress or (lambda _m: None)
    settings = SimSettings() if horizon is None else SimSettings(horizon=horizon)
    pin, why = import_pinocchio()
    with tempfile.TemporaryDirectory() as tmp:
        arms = scaling_arms(Path(tmp), plan.joints, plan.shipped)
        rows = [arm_figures(a, settings, compile, repeats, (pin, why), say) for a in arms]
    ratios = [r["ratio"] for r in rows if r["target"]]
    return {
        "experiment": EXPERIMENT,
        "steps": settings.n_steps,
        "rows": rows,
        "pinocchio": {"version": None if pin is None else pin.__version__, "skipped": why},
        "forward_dynamics": "CasADi's symbolic solve(D, tau - N), no articulated-body algorithm",
        "targets_not_slower": None if None in ratios or not ratios else max(ratios) <= 1.0,
    }


def scaling_document(repeats: int = 5, progress=None, plan: ScalingPlan = ALL_ARMS) -> dict:
    """``acm-design bench --scaling-only``: the study alone, with where it ran.

    Parameters
    ----------
    repeats : int
        Timed runs per arm (median).
    progress : callable, optional
        ``progress(message)`` before each arm.
    plan : ScalingPlan
        The arms.

    Returns
    -------
    dict
        ``scaling`` (:func:`scaling_figures`) and ``machine`` (the benchmark's,
        with the 1-minute load average before and after).
    """
    before = load_average()
    figures = scaling_figures(plan, repeats, progress=progress)
    where = machine(Toolchain.from_environment(), None)
    return {
        "scaling": figures,
        "machine": {**where, "load_before": before, "load_after": load_average()},
    }
