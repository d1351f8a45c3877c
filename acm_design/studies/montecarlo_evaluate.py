"""Evaluating a Monte Carlo study's samples: draws, checks, compiled runs, one result each.

:class:`StudyEvaluator` holds what every task of a study shares (the
simulator, the nominal model, the compiled batch runner and the sampled
check's points) and turns samples into :class:`SampleResult` s in three steps
-- :meth:`~StudyEvaluator.prepare` (Python: draws, checks, packing),
:meth:`~StudyEvaluator.compute` (the compiled calls, without the GIL) and
:meth:`~StudyEvaluator.finish`; :func:`evaluate_samples` is all three, the
unit of work of either engine (:mod:`acm_design.studies.montecarlo`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from acm_design.analysis.bounds import theorem_bounds
from acm_design.analysis.environments import search_box
from acm_design.analysis.uncertainty import entering_joints
from acm_design.controllers.base import ESTIMATE_STATE, FILTER_STATE
from acm_design.errors import InputError
from acm_design.files import JsonDocument, finite
from acm_design.model.friction import check_step
from acm_design.simulation.batch import BatchRunner, envelope_input
from acm_design.simulation.codegen import STORE
from acm_design.simulation.realism import LIMITED_SHARE
from acm_design.simulation.runspec import SimSettings, build_run_spec
from acm_design.simulation.simulate import Simulator
from acm_design.studies.montecarlo_checks import (
    CHECK_OUTPUTS,
    SampledConstants,
    check_function,
    check_points,
    envelope_applies,
    path_inertia_function,
    reduced_outputs,
    sampled_constants,
)
from acm_design.studies.montecarlo_draws import SampleArm, sample_arm
from acm_design.studies.montecarlo_sampled import (
    check_sampling,
    run_sampled,
    sampled_study_jobs,
    study_realism,
)

if TYPE_CHECKING:  # the context is built in acm_design.studies.montecarlo
    from acm_design.studies.montecarlo import StudyContext


def check_document(data, keys, kind: str, where: str = "") -> None:
    """One line (:class:`~acm_design.errors.InputError`) unless ``data`` is a JSON object
    with exactly ``keys``, worded as :meth:`JsonDocument.from_json` words it.

    Parameters
    ----------
    data : object
        The document read.
    keys : sequence of str
        Its keys, in their documented order.
    kind : str
        The result's class name (``"SampleResult"``).
    where : str
        What it came from, for messages (default: ``kind``).
    """
    label = where or kind
    if not isinstance(data, dict):
        raise InputError(f"{label}: expected a JSON object, not {type(data).__name__}")
    unknown = sorted(set(data) - set(keys))
    missing = [k for k in keys if k not in data]
    if unknown or missing:
        parts = ([f"unknown key(s) {', '.join(unknown)}"] if unknown else []) + (
            [f"missing key(s) {', '.join(missing)}"] if missing else []
        )
        raise InputError(f"{label}: not a {kind} document ({'; '.join(parts)})")


@dataclass(frozen=True)
class SampleResult(JsonDocument):
    """One sample run by one method (module doc).

    Its document (:meth:`to_json`, one element of a study's ``samples``) has
    the fields and, after ``method``, the derived ``status`` (``"stable"`` or
    ``"unstable at t = ... s"``); :meth:`from_json` reads it back.  The fields
    hold plain Python values (a non-finite number: None), ``tau_max`` and
    ``tau_rms`` tuples.

    Attributes
    ----------
    index : int
        Sample index.
    method : str
        Method name.
    drawn : dict
        The drawn values (payload, the factors of the active groups).
    unstable_at : float or None
        Divergence time [s] (None: stable).
    max_pe, pe_1, pe_2 : float or None
        [mm] (None when unstable, or a time past the horizon).
    tau_max, tau_rms : tuple of float or None
        Peak |tau_i| and RMS tau_i [N m].
    failed : bool
        Unstable, or max P_e above the study's tolerance.
    c : float
        1 - sampled max ||D^-1 dD||.
    assumption_3_1, assumption_2_2 : bool
        Sampled (module doc).
    envelope_held : bool or None
        Theorem 2.1 (module doc); None where it does not apply.
    envelope_ratio : float or None
        max over t of the larger of ||x|| / (2.17) and ||theta err|| / (2.18).
    envelope_confirmed : bool or None
        Only for a sampled violation (``envelope_held`` False with both
        assumptions holding): whether the run also leaves the envelope of the
        guaranteed constants of ``analyze`` for its arm (True: a counterexample
        to Theorem 2.1; False: the sampled constants were too tight, or the
        guaranteed check finds an assumption failing);
        :mod:`acm_design.studies.montecarlo_confirm`.  None otherwise.
    limited_share : float or None
        A sampled-data study with torque limits: the share of the samples whose torque
        a limit changed (above :data:`~acm_design.simulation.realism.LIMITED_SHARE`:
        ``failed``); None otherwise.
    """

    index: int
    method: str
    drawn: dict
    unstable_at: float | None
    max_pe: float | None
    pe_1: float | None
    pe_2: float | None
    tau_max: tuple | None
    tau_rms: tuple | None
    failed: bool
    c: float
    assumption_3_1: bool
    assumption_2_2: bool
    envelope_held: bool | None
    envelope_ratio: float | None
    envelope_confirmed: bool | None = None
    limited_share: float | None = None

    def __post_init__(self):  # plain numbers as in the document; the torques stay tuples
        for f in fields(self):
            value = finite(getattr(self, f.name))
            object.__setattr__(self, f.name, tuple(value) if isinstance(value, list) else value)

    @property
    def stable(self) -> bool:
        """Whether the run stayed bounded."""
        return self.unstable_at is None

    @property
    def assumptions_hold(self) -> bool:
        """Assumptions 3.1 and 2.2 over the sampled points."""
        return self.assumption_3_1 and self.assumption_2_2

    @property
    def peak_tau(self) -> float | None:
        """max_i peak |tau_i| [N m]."""
        return None if self.tau_max is None else max(self.tau_max)

    def to_json(self) -> dict:
        """The document: the fields, ``status`` after ``method``, ``drawn`` last."""
        return {
            "index": self.index,
            "method": self.method,
            "status": "stable" if self.stable else f"unstable at t = {self.unstable_at:.4f} s",
            "unstable_at": self.unstable_at,
            "max_pe": self.max_pe,
            "pe_1": self.pe_1,
            "pe_2": self.pe_2,
            "tau_max": None if self.tau_max is None else list(self.tau_max),
            "tau_rms": None if self.tau_rms is None else list(self.tau_rms),
            "failed": self.failed,
            "c": self.c,
            "assumption_3_1": self.assumption_3_1,
            "assumption_2_2": self.assumption_2_2,
            "envelope_held": self.envelope_held,
            "envelope_ratio": self.envelope_ratio,
            "envelope_confirmed": self.envelope_confirmed,
            "limited_share": self.limited_share,
            "drawn": dict(self.drawn),
        }

    @classmethod
    def from_json(cls, data, where: str = "") -> SampleResult:
        """The result of a document :meth:`to_json` wrote (one-line InputError otherwise).

        Parameters
        ----------
        data : dict
            The document (e.g. one element of ``json.loads(...)["samples"]``).
        where : str
            What it came from, for messages.
        """
        label = where or cls.__name__
        names = [f.name for f in fields(cls)]
        check_document(data, ["status", *names], cls.__name__, label)
        try:
            result = cls(**{n: data[n] for n in names})
            status = result.to_json()["status"]  # unstable_at a number (or null)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{label}: not a {cls.__name__} document ({exc})") from None
        if data["status"] != status:
            raise InputError(
                f"{label}: status {data['status']!r} disagrees with unstable_at = "
                f"{data['unstable_at']!r} ({status!r})"
            )
        return result


# ------------------------------------------------------------------------- evaluation


class StudyEvaluator:
    """What every task of a study shares: base specs per method, check points, runner.

    Parameters
    ----------
    ctx : StudyContext
        The study.
    threads, batch : int
        Threads and runs of each compiled call.

    Attributes
    ----------
    sim : Simulator
        Controllers and the trajectory.
    specs : dict of str to RunSpec
        Each method's run on the model file's arm (a sample replaces its
        ``p_true`` and friction).
    runner : BatchRunner
        The compiled batches.
    """

    def __init__(self, ctx: StudyContext, threads: int, batch: int):
        st = ctx.study
        mode = st.delay_mode if st.delay > 0 else "none"
        settings = SimSettings(
            step=st.step, horizon=st.horizon, friction=st.friction, friction_vs=st.friction_vs
        )
        self.sim = Simulator(
            design=ctx.design,
            suite=ctx.suite,
            settings=settings,
            model=ctx.model,
            toolchain=ctx.toolchain,
            compile=ctx.toolchain is not None,
        )
        self.ctx, self.base = ctx, ctx.model
        s = ctx.design.settings
        # the designer's model: the design's nominal arm (another file's, if the true arm is)
        self.nominal = self.base.nominal(s.digits if st.nominal == "rounded" else None)
        self.specs = {}
        for method in st.methods:
            self.specs[method] = build_run_spec(
                f"{method}/mc",
                self.sim.controller(method),
                ctx.design,
                self.base,
                self.nominal,
                self.sim.trajectory,
                settings,
                delay_mode=mode,
                delay=st.delay,
            )
        box = self.box = search_box(s, self.sim.trajectory, self.base)
        searched = entering_joints([self.base, self.nominal], box)
        self.q, self.u = (ca.DM(x) for x in check_points(box, searched, st.check_points))
        arm = self.base.arm
        key = ("mc_check", arm.geometry_key(), arm.n_params, st.check_points)
        build = lambda: check_function(arm.geometry_key(), arm.n_params, st.check_points)  # noqa: E731
        self._check_job = (key, build)
        self._check = None
        k, geometry = self.FRICTION_CHECK_POINTS, arm.geometry_key()
        self._path_job = (
            ("mc_path_D", geometry, arm.n_params, k),
            lambda: path_inertia_function(geometry, arm.n_params, k),
        )
        self._path_inertia = None
        self._checks = {}
        self._friction_q = None
        self.runner = BatchRunner(self.sim.trajectory, ctx.toolchain, batch, threads)
        check_sampling(st)  # a sampled-data study: its rate fits the step, its realism the arm
        self.realism = study_realism(st, self.base.arm)
        self.lyapunov = {}  # lambda_m(P), lambda_m(P^-1 Q) of (2.5), ||x(t0)||, theta_hat(t0)
        for method, spec in self.specs.items():
            if spec.controller.theorem_2_1:
                P = np.asarray(spec.parameters["P"])
                q_d, qdot_d, _ = self.sim.trajectory(spec.t0)
                x0 = spec.initial_state
                x = np.r_[q_d - x0["q"], qdot_d - x0["qdot"], np.ravel(x0[FILTER_STATE])]  # (3.16)
                self.lyapunov[method] = (
                    float(np.linalg.eigvalsh(P).min()),
                    float(np.linalg.eigvals(np.linalg.solve(P, ctx.design.adaptive.Q)).real.min()),
                    float(np.linalg.norm(x)),
                    np.ravel(x0[ESTIMATE_STATE]),
                )

    @property
    def check(self) -> ca.Function:
        """The compiled check of the sampled arms (:func:`check_function`), loaded on first use."""
        if self._check is None:
            self._check = STORE.load(*self._check_job, self.ctx.toolchain).function
        return self._check

    @property
    def path_inertia(self) -> ca.Function:
        """The compiled D(q) along the reference (:func:`path_inertia_function`), on first use."""
        if self._path_inertia is None:
            self._path_inertia = STORE.load(*self._path_job, self.ctx.toolchain).function
        return self._path_inertia

    def jobs(self) -> list[tuple]:
        """``(key, build)`` of every compiled Function the study runs, for the artifact store."""
        friction = next(iter(self.specs.values())).friction is not None
        path = [self._path_job] if friction else []
        st = self.ctx.study
        if st.sample_rate is not None:
            runs = sampled_study_jobs(st, self.specs.values(), self.sim.trajectory, self.realism)
        else:
            runs = self.runner.jobs(self.specs.values())
        return [self._check_job, *path, *runs]

    def constants(self, arms) -> list[SampledConstants]:
        """The sampled uncertainty constants of each arm: one compiled call for all.

        Serial: it runs beside the previous task's threaded compiled runs.
        """
        if len(arms) not in self._checks:  # the compiled check mapped over the arms
            self._checks[len(arms)] = self.check.map(len(arms))
        out = self._checks[len(arms)](
            q=self.q,
            u=self.u,
            p_true=np.column_stack([a.parameters() for a in arms]),
            p_nom=self.nominal.parameters(),
        )
        columns = reduced_outputs(out, self.base.n, len(arms))
        return [
            sampled_constants({k: columns[k][j] for k in CHECK_OUTPUTS}) for j in range(len(arms))
        ]

    def envelope(self, spec, const: SampledConstants):
        """The envelope input of an ACM-like run (None where Theorem 2.1 does not apply)."""
        if spec.controller.name not in self.lyapunov:
            return None
        if not envelope_applies(self.ctx.study, spec.controller):  # outside Theorem 2.1
            return None
        if not (const.assumption_3_1 and const.assumption_2_2):
            return envelope_input(spec.controller)
        a = self.ctx.design.adaptive
        lp, lpq, x_norm, theta0 = self.lyapunov[spec.controller.name]
        b = theorem_bounds(a.eps, a.leakage, a.L, lp, lpq, const.c, const.theta)
        z0 = float(np.hypot(x_norm, np.linalg.norm(theta0 - const.theta)))
        return envelope_input(spec.controller, b, z0, const.theta, spec.t0)

    #: configurations along the reference where a sample's friction is checked (as
    #: build_run_spec checks the base arm's)
    FRICTION_CHECK_POINTS = 21

    def _check_frictions(self, arms, base) -> None:
        """Each sample's friction on its arm must suit the step (as build_run_spec's).

        A drawn friction too stiff for RK4 would show as a false "unstable":
        refused, naming the sample (one line).  D(q) of an arm at the
        :data:`FRICTION_CHECK_POINTS` configurations comes from one compiled call
        (:attr:`path_inertia`).
        """
        k = self.FRICTION_CHECK_POINTS
        if self._friction_q is None:  # the reference's configurations, once per study
            traj = self.sim.trajectory
            times = np.linspace(traj.times[0], traj.times[-1], k)
            self._friction_q = np.column_stack([traj(t)[0] for t in times])
        n, path = self.base.n, self.path_inertia
        for arm in arms:
            D = np.asarray(path(self._friction_q, arm.parameters())).reshape(n, k, n)
            inertias = [D[:, i, :] for i in range(k)]  # the blocks, column-major
            try:
                check_step(
                    self._friction(base, arm),
                    inertias,
                    self.ctx.study.step,
                    base.friction_info["v_s"],
                )
            except InputError as exc:
                raise InputError(
                    f"sample {arm.index} (its drawn friction): {exc}; use a smaller --step or a "
                    "smaller [montecarlo.friction] spread"
                ) from None

    def spec(self, method: str, arm: SampleArm):
        """The run spec of a sample for a method."""
        base = self.specs[method]
        return replace(
            base,
            name=f"{method}/mc{arm.index}",
            p_true=arm.parameters(),
            friction=self._friction(base, arm),
            labels={"sample": arm.index},
        )

    def _friction(self, base, arm: SampleArm):
        """The sample's friction input: the base arm's coefficients times the drawn factors."""
        if base.friction is None:
            return None
        n = self.base.n
        friction = np.asarray(base.friction, float).copy()
        friction[: 3 * n] *= arm.factors["friction"].ravel()  # B, Tc+, Tc-; then 1 / v_s
        return friction

    def prepare(self, indices) -> list:
        """Draws, checks and the packed compiled calls of samples ``indices`` (no runs yet)."""
        st = self.ctx.study
        arms = [sample_arm(st, self.base, int(i)) for i in indices]
        base = next(iter(self.specs.values()))  # every method's true arm has the same friction
        if base.friction is not None:
            self._check_frictions(arms, base)
        consts = self.constants(arms)
        work = []
        for method in st.methods:
            specs = [self.spec(method, arm) for arm in arms]
            envs = [self.envelope(s, c) for s, c in zip(specs, consts, strict=True)]
            if st.sample_rate is not None:  # sampled-data runs, here in the caller's thread
                runs = [
                    run_sampled(
                        st,
                        spec,
                        arm.index,
                        self.sim.trajectory,
                        self.ctx.toolchain,
                        self.realism,
                        env,
                    )
                    for spec, arm, env in zip(specs, arms, envs, strict=True)
                ]
                work.append((arms, consts, envs, runs))
                continue
            work.append((arms, consts, envs, self.runner.plan(specs, envs)))
        return work

    def compute(self, work) -> list:
        """The compiled calls of :meth:`prepare`'s work (they run without the GIL); nothing
        for a sampled-data study (its runs are :meth:`prepare`'s: CasADi's VM glue is not
        thread-safe)."""
        if self.ctx.study.sample_rate is not None:
            return [None for _ in work]
        return [[self.runner.execute(call) for call in calls] for *_, calls in work]

    def finish(self, work, outputs) -> list[SampleResult]:
        """The :class:`SampleResult` of each sample and method from :meth:`compute`'s outputs."""
        out = []
        for (arms, consts, envs, calls), raw in zip(work, outputs, strict=True):
            runs = calls if raw is None else self.runner.results(calls, raw, len(arms))
            for arm, const, env, res in zip(arms, consts, envs, runs, strict=True):
                out.append(_sample_result(self.ctx.study, arm, const, env, res))
        return out

    def run(self, indices) -> list[SampleResult]:
        """The samples ``indices`` run by every method (method by method, then index)."""
        work = self.prepare(indices)
        return self.finish(work, self.compute(work))


def _sample_result(study, arm, const, env, res) -> SampleResult:
    m = res.metrics
    held = ratio = None
    if env is not None and env[0] > 0:
        e = res.envelope
        held = m is not None and e["violations"] == 0
        ratio = max(e["x_ratio"], e["theta_ratio"]) if m is not None else None
    return SampleResult(
        index=arm.index,
        method=res.method,
        drawn=arm.drawn(study),
        unstable_at=res.unstable_at,
        max_pe=None if m is None else m.max_pe,
        pe_1=None if m is None else m.pe_1,
        pe_2=None if m is None else m.pe_2,
        tau_max=None if m is None else m.tau_max,
        tau_rms=None if m is None else m.tau_rms,
        failed=m is None
        or m.max_pe > study.tolerance_mm
        or (res.limited_share is not None and res.limited_share > LIMITED_SHARE),
        c=const.c,
        assumption_3_1=const.assumption_3_1,
        assumption_2_2=const.assumption_2_2,
        envelope_held=held,
        envelope_ratio=ratio,
        limited_share=res.limited_share,
    )


def evaluate_samples(
    ctx: StudyContext, indices, threads: int = 1, batch: int | None = None
) -> list[SampleResult]:
    """One task: the samples ``indices`` run by every method of the study.

    The compiled batch holds ``batch`` runs (default ``len(indices)``; a shorter
    task is padded), evaluated on ``threads`` threads.  Loads (or builds) the
    compiled artifacts through the process's artifact store, so a worker
    process compiles or loads each one once.
    """
    indices = [int(i) for i in indices]
    if not indices:
        return []
    ev = StudyEvaluator(ctx, threads, batch or len(indices))
    return ev.run(indices)


# --------------------------------------------------------------------------- a study
