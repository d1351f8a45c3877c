"""The exported controller in a second physics engine: its loop closed around MuJoCo.

For each case (a design, one of its experiments) :func:`mujoco_check`

1. builds the experiment's true arm as MJCF from the toolkit's model
   (:mod:`acm_design.simulation.mjcf`: one body per link, the payload lumped in the
   hand's link, ``Jm G^2`` as ``armature``, friction as ``damping`` and
   ``frictionloss``, RK4 at the toolkit's step h, no contacts, no joint limits);
2. checks MuJoCo's mass matrix (``mj_fullM``) and bias (``qfrc_bias``) and the
   hand site against the toolkit's D(q), N(q, qdot) and hand point at random
   states (an independent check of the MJCF);
3. closes the loop of the exported C controller (``export-c``, loaded with
   ctypes: ``controller_for``, from :mod:`acm_design.outputs.export_c_ctypes`)
   around MuJoCo: the step at every M-th grid point from MuJoCo's q, qdot, its
   torque held as ``qfrc_applied`` while ``mj_step`` integrates M steps of h;
   P_e from MuJoCo's hand site at q(t) and at q_d(t);
4. compares max P_e (and P_e(1), P_e(2)) with the toolkit's own sampled-data run
   of the same experiment (``Simulator.run(..., sample_rate=RATE)``).

Without Coulomb friction both engines integrate the same ODE with the same RK4
and the same held torque, so the figures agree to round-off amplified by the
loop.  With Coulomb friction they do not model the same thing: the toolkit's
friction is a smooth sign ``tanh(qdot / v_s)`` with no stiction (and an
asymmetric ``Tc+ != -Tc-``), MuJoCo's ``frictionloss`` a symmetric dry-friction
constraint solved each step (soft, with stiction); the difference measures that
modelling choice, not an error (:attr:`MujocoCase.note`).  To show it, a
case with Coulomb friction also runs MuJoCo with ``frictionloss`` off and the
toolkit's smooth Coulomb term added to ``qfrc_passive`` by MuJoCo's
``mjcb_passive`` callback (at every RK4 stage, written here in NumPy):
:attr:`MujocoCase.mujoco_smooth` agrees with the toolkit as the runs without
Coulomb friction do.

MuJoCo is the optional extra ``mujoco`` (``pip install ".[mujoco]"``).
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from acm_design.model.friction import FrictionMode
from acm_design.simulation import mjcf
from acm_design.simulation.mjcf import build_mjcf, mujoco_model, require_mujoco

#: Random states of the D/N check per case
STATES = 50
#: |qdot| [rad/s] beyond which the MuJoCo loop counts as diverged
DIVERGED = 1e3
#: Why the engines differ with Coulomb friction
COULOMB_NOTE = (
    "Coulomb friction: the toolkit's smooth sign tanh(qdot/v_s) without stiction "
    "(asymmetric Tc+/Tc-) vs MuJoCo's symmetric frictionloss constraint with stiction; "
    "not the same friction model, so not expected within the target"
)
#: The agreement target without Coulomb friction (relative difference of max P_e)
TARGET = 0.01


@dataclass(frozen=True)
class DynamicsAgreement:
    """MuJoCo's model against the toolkit's at random states (largest errors).

    Attributes
    ----------
    states : int
    inertia : float
        max |M_mujoco - D| / max |D| over the states.
    bias : float
        max |qfrc_bias - N| / max |N|.
    hand : float
        max |site - hand point| [m].
    """

    states: int
    inertia: float
    bias: float
    hand: float


@dataclass(frozen=True)
class MujocoCase:
    """One experiment in both engines.

    Attributes
    ----------
    design, arm, experiment, friction : str
        What ran (``paper``, ``puma560``, ``ACM/L``, ``none``).
    rate_hz : float
        The exported controller's rate [Hz].
    toolkit, mujoco : dict
        ``max_pe``, ``pe_1``, ``pe_2`` [mm] and ``tau_max`` [N m] of each engine
        (MuJoCo's figures None when its loop diverged).
    relative_difference : float or None
        ``|max_pe_mujoco - max_pe_toolkit| / max_pe_toolkit``.
    within_target : bool
        Relative difference <= :data:`TARGET`.
    mujoco_smooth : dict or None
        With Coulomb friction: MuJoCo's figures with the toolkit's smooth Coulomb
        term (``mjcb_passive``) instead of ``frictionloss`` (module doc); else None.
    relative_difference_smooth : float or None
        Its relative difference of max P_e to the toolkit's.
    dynamics : DynamicsAgreement
    mapping : dict
        ``armature``, ``damping``, ``frictionloss``, ``coulomb_offset`` per joint,
        the bodies whose MJCF inertial is a proxy.
    note : str
        Why the engines may differ (Coulomb friction) or ``""``.
    seconds : dict
        Wall time of the export and build, the MuJoCo loop and the toolkit run.
    """

    design: str
    arm: str
    experiment: str
    friction: str
    rate_hz: float
    toolkit: dict
    mujoco: dict
    relative_difference: float | None
    within_target: bool
    mujoco_smooth: dict | None
    relative_difference_smooth: float | None
    dynamics: DynamicsAgreement
    mapping: dict
    note: str
    seconds: dict


@dataclass(frozen=True)
class MujocoCheck:
    """:func:`mujoco_check`'s result (JSON: :meth:`to_json`, no NaN).

    Attributes
    ----------
    cases : tuple of MujocoCase
    mujoco_version : str
    step : float
        h [s] of both engines.
    target : float
        :data:`TARGET`.
    settings : dict
        Horizon, the integrator, what the MJCF disables.
    """

    cases: tuple
    mujoco_version: str
    step: float
    target: float
    settings: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        """The result as plain JSON types."""

        def plain(obj):
            if isinstance(obj, (DynamicsAgreement, MujocoCase)):
                return {k: plain(v) for k, v in vars(obj).items()}
            if isinstance(obj, dict):
                return {str(k): plain(v) for k, v in obj.items()}
            if isinstance(obj, (list, tuple)):
                return [plain(v) for v in obj]
            if isinstance(obj, (float, np.floating)):
                return float(obj) if math.isfinite(obj) else None
            if isinstance(obj, np.integer):
                return int(obj)
            return obj

        return {
            "mujoco_version": self.mujoco_version,
            "step": self.step,
            "target": self.target,
            "settings": plain(self.settings),
            "cases": [plain(c) for c in self.cases],
        }


def dynamics_agreement(model, mj_model, rng, states: int = STATES) -> DynamicsAgreement:
    """MuJoCo's M, qfrc_bias and hand site against ``model``'s D, N, hand at random states."""
    mj = require_mujoco()
    data = mj.MjData(mj_model)
    n = model.n
    M = np.zeros((n, n))
    worst = None
    for _ in range(states):
        q, qdot = rng.uniform(-math.pi, math.pi, n), rng.uniform(-3.0, 3.0, n)
        data.qpos[:], data.qvel[:] = q, qdot
        mj.mj_forward(mj_model, data)
        mj.mj_fullM(mj_model, data, M)
        D = np.asarray(model.inertia(q))
        N = np.asarray(model.bias(q, qdot)).ravel()
        hand = np.asarray(model.hand_position(q)).ravel()
        errors = (
            np.abs(M - D).max() / np.abs(D).max(),
            np.abs(data.qfrc_bias - N).max() / max(np.abs(N).max(), 1e-300),
            np.abs(data.site("hand").xpos - hand).max(),
        )
        worst = np.asarray(errors) if worst is None else np.maximum(worst, errors)
    return DynamicsAgreement(states, float(worst[0]), float(worst[1]), float(worst[2]))


def _figures(ts, pe, taus) -> dict:
    return {
        "max_pe": float(pe.max()),
        "pe_1": float(np.interp(1.0, ts, pe)) if ts[-1] >= 1.0 else None,
        "pe_2": float(np.interp(2.0, ts, pe)) if ts[-1] >= 2.0 else None,
        "tau_max": np.abs(taus).max(axis=1).tolist(),
    }


def smooth_coulomb(loss, offset, v_s: float):
    """An ``mjcb_passive`` callback: the toolkit's smooth Coulomb friction into ``qfrc_passive``.

    ``-(loss s + offset s^2)``, ``s = tanh(qdot / v_s)``: the Coulomb part of
    :mod:`acm_design.model.friction`'s ``tau_f`` (``loss = |G| (Tc+ - Tc-) / 2``,
    ``offset = |G| (Tc+ + Tc-) / 2``).
    """
    loss, offset = np.asarray(loss, dtype=float), np.asarray(offset, dtype=float)

    def passive(_model, data):
        s = np.tanh(data.qvel / v_s)
        data.qfrc_passive[:] -= loss * s + offset * s * s

    return passive


def mujoco_loop(
    mj_model, controller, t0: float, q0, qdot0, reference, steps: int, passive=None
) -> dict:
    """The exported controller around MuJoCo for ``steps`` steps of h (module doc, item 3).

    Parameters
    ----------
    mj_model : mujoco.MjModel
        The arm (:func:`~acm_design.simulation.mjcf.mujoco_model`), RK4 at h.
    controller : CtypesController
        ``new_state()``, ``step(state, t, q, qdot)``, ``steps_per_sample``.
    t0 : float
        Initial time [s].
    q0, qdot0 : array_like
        Initial joint state.
    reference : callable
        ``reference(ts) -> q_d`` (n x len(ts)).
    steps : int
        Steps of h.
    passive : callable, optional
        MuJoCo's ``mjcb_passive`` during the loop (:func:`smooth_coulomb`); reset after.

    Returns
    -------
    dict
        :func:`_figures`' keys, or ``{"diverged_at": t}``.
    """
    mj = require_mujoco()
    data = mj.MjData(mj_model)
    h, M, n = mj_model.opt.timestep, controller.steps_per_sample, mj_model.nv
    ts = t0 + np.arange(steps + 1) * h
    qs, taus = np.zeros((n, steps + 1)), np.zeros((n, steps + 1))
    data.qpos[:], data.qvel[:], data.time = q0, qdot0, t0
    state, tau = controller.new_state(), np.zeros(n)
    mj.set_mjcb_passive(passive)
    try:
        figures = _run(mj, mj_model, data, controller, state, tau, ts, qs, taus, M)
    finally:
        mj.set_mjcb_passive(None)
    if figures is not None:
        return figures
    hands = []
    for q in (np.asarray(reference(ts)), qs):
        points = np.zeros((3, steps + 1))
        for j in range(steps + 1):
            data.qpos[:] = q[:, j]
            mj.mj_kinematics(mj_model, data)
            points[:, j] = data.site("hand").xpos
        hands.append(points)
    pe = 1000.0 * np.linalg.norm(hands[0] - hands[1], axis=0)
    return _figures(ts, pe, taus)


def _run(mj, mj_model, data, controller, state, tau, ts, qs, taus, M):
    """The stepping of :func:`mujoco_loop`: None, or ``{"diverged_at": t}``."""
    steps = len(ts) - 1
    for j in range(steps + 1):
        if j % M == 0:
            tau = controller.step(state, ts[j], data.qpos, data.qvel)
        qs[:, j], taus[:, j] = data.qpos, tau
        if not (np.all(np.isfinite(data.qvel)) and np.abs(data.qvel).max() < DIVERGED):
            return {"diverged_at": float(ts[j])}
        if j < steps:
            data.qfrc_applied[:] = tau
            mj.mj_step(mj_model, data)
    return None


def _reference(sim):
    traj = sim.trajectory.function()

    def q_d(ts):
        return np.asarray(traj.map(len(ts))(np.asarray(ts)[None, :])[0])

    return q_d


def _toolkit_figures(m) -> dict:
    """``max_pe``, ``pe_1``, ``pe_2``, ``tau_max`` of the toolkit's Metrics (None: unstable)."""
    if m is None:
        return {"max_pe": None, "pe_1": None, "pe_2": None, "tau_max": None}
    return {"max_pe": m.max_pe, "pe_1": m.pe_1, "pe_2": m.pe_2, "tau_max": list(m.tau_max)}


def _relative(ours: dict | None, theirs: dict) -> float | None:
    """|max P_e ours - theirs| / theirs (None when either is missing)."""
    if ours is None or not theirs["max_pe"] or ours.get("max_pe") is None:
        return None
    return abs(ours["max_pe"] - theirs["max_pe"]) / theirs["max_pe"]


def check_case(sim, design: str, experiment: str, controller_for, rate_hz: float, folder, rng):
    """One :class:`MujocoCase` (module doc); ``controller_for`` as :func:`mujoco_check`'s."""
    exp = sim.suite.get(experiment)
    true, _nominal = sim.models(exp)
    friction = sim.settings.friction
    h = sim.settings.step
    arm = build_mjcf(true, h, friction)
    mj_model = mujoco_model(arm)
    dyn = dynamics_agreement(true, mj_model, rng)
    clock = time.perf_counter()
    ctrl = controller_for(sim, exp.method, exp.environment.name, rate_hz, folder)
    built = time.perf_counter()
    spec = sim.spec(exp)
    steps = int(round(sim.settings.horizon / h))
    ours = mujoco_loop(
        mj_model,
        ctrl,
        spec.t0,
        spec.initial_state["q"],
        spec.initial_state["qdot"],
        _reference(sim),
        steps,
    )
    smooth = None
    if any(arm.frictionloss):
        viscous = FrictionMode.parse(friction).viscous
        plain = mujoco_model(build_mjcf(true, h, "viscous" if viscous else "none"))
        v_s = spec.friction_info["v_s"]
        smooth = mujoco_loop(
            plain,
            ctrl,
            spec.t0,
            spec.initial_state["q"],
            spec.initial_state["qdot"],
            _reference(sim),
            steps,
            smooth_coulomb(arm.frictionloss, arm.coulomb_offset, v_s),
        )
    looped = time.perf_counter()
    res = sim.run(exp, sample_rate=rate_hz)
    done = time.perf_counter()
    theirs = _toolkit_figures(res.metrics)
    rel, rel_smooth = _relative(ours, theirs), _relative(smooth, theirs)
    note = COULOMB_NOTE if any(arm.frictionloss) else ""
    return MujocoCase(
        design=design,
        arm=true.arm.name,
        experiment=exp.name,
        friction=friction,
        rate_hz=float(rate_hz),
        toolkit=theirs,
        mujoco=ours,
        relative_difference=rel,
        within_target=rel is not None and rel <= TARGET,
        mujoco_smooth=smooth,
        relative_difference_smooth=rel_smooth,
        dynamics=dyn,
        mapping={
            "armature": list(arm.armature),
            "damping": list(arm.damping),
            "frictionloss": list(arm.frictionloss),
            "coulomb_offset": list(arm.coulomb_offset),
            "proxy_inertials": list(arm.proxies),
        },
        note=note,
        seconds={
            "export_and_build": built - clock,
            "mujoco_loop": looped - built,
            "toolkit_run": done - looped,
        },
    )


def mujoco_check(runs, controller_for, folder, rate_hz: float = 1000.0, seed: int = 0):
    """The exported controller around MuJoCo against the toolkit (module doc).

    Parameters
    ----------
    runs : sequence of (str, Simulator, str)
        ``(design label, simulator, experiment)``, e.g. ``("paper", sim, "ACM/L")``.
    controller_for : callable
        ``controller_for(sim, method, environment, rate_hz, folder)`` -> a loaded
        exported controller (:func:`acm_design.outputs.export_c_ctypes.exported_controller`).
    folder : path-like
        Where the exports and libraries are built (one subfolder per case).
    rate_hz : float
        The controller's rate [Hz] (its period a multiple of h).
    seed : int
        Seed of the D/N check's random states.

    Returns
    -------
    MujocoCheck

    Raises
    ------
    RuntimeError
        MuJoCo is not installed (:data:`acm_design.simulation.mjcf.MISSING`).
    """
    mj = require_mujoco()
    rng = np.random.default_rng(seed)
    cases = []
    for k, (label, sim, experiment) in enumerate(runs):
        sub = Path(folder) / f"case{k}"
        sub.mkdir(parents=True, exist_ok=True)
        cases.append(check_case(sim, label, experiment, controller_for, rate_hz, sub, rng))
    step = runs[0][1].settings.step if runs else 0.0
    horizon = runs[0][1].settings.horizon if runs else 0.0
    return MujocoCheck(
        cases=tuple(cases),
        mujoco_version=mj.__version__,
        step=float(step),
        target=TARGET,
        settings={
            "horizon": horizon,
            "integrator": "RK4",
            "contacts": "disabled",
            "joint_limits": "disabled",
            "torque": "qfrc_applied, held between samples (zero-order hold)",
        },
    )


def report_section(sim, methods, environment: str, controller_for, rate_hz: float = 1000.0):
    """The report's "second physics engine": ``methods`` on ``environment`` in MuJoCo.

    Parameters
    ----------
    sim : Simulator
        The report's simulator (its design, arm and settings).
    methods : sequence of str
        The methods to check (the report's proposed method and its baseline).
    environment : str
        An environment without delay (the export's sampled-data loop).
    controller_for : callable or None
        As :func:`mujoco_check`'s (the report's writer passes the exported-C
        loader); None: not run.
    rate_hz : float
        The exported controller's rate [Hz].

    Returns
    -------
    tuple
        ``(section, seconds)``: the section's data for ``results.json`` -- ``ran``,
        ``why_not`` (None when it ran), ``mujoco_version``, ``rate_hz``,
        ``target`` and per case ``experiment``, ``toolkit_max_pe``,
        ``mujoco_max_pe`` [mm], ``within_target``, ``agreement`` (relative
        differences: ``max_pe``, and ``inertia``, ``bias`` of the MJCF's D and N
        against the toolkit's), ``note`` -- and the wall time [s] (for
        ``run.json``).
    """
    start = time.perf_counter()
    if mjcf.mujoco is None or controller_for is None:
        why = mjcf.MISSING if mjcf.mujoco is None else "no exported-controller loader given"
        return {"ran": False, "why_not": why, "target": TARGET, "cases": []}, 0.0
    runs = [("report", sim, f"{m}/{environment}") for m in methods]
    with tempfile.TemporaryDirectory(prefix="acm-mujoco-") as folder:
        result = mujoco_check(runs, controller_for, folder, rate_hz=rate_hz).to_json()
    cases = [
        {
            "experiment": c["experiment"],
            "toolkit_max_pe": c["toolkit"]["max_pe"],
            "mujoco_max_pe": c["mujoco"]["max_pe"],
            "within_target": c["within_target"],
            "agreement": {  # relative differences: round-off when the engines agree
                "max_pe": c["relative_difference"],
                "inertia": c["dynamics"]["inertia"],
                "bias": c["dynamics"]["bias"],
            },
            "note": c["note"],
        }
        for c in result["cases"]
    ]
    section = {
        "ran": True,
        "why_not": None,
        "mujoco_version": result["mujoco_version"],
        "rate_hz": float(rate_hz),
        "target": result["target"],
        "cases": cases,
    }
    return section, time.perf_counter() - start
