"""What one closed-loop run needs, as numbers, built by a pure function.

:class:`RunSpec` holds everything :func:`acm_design.simulation.simulate.execute`
needs besides the compiled Function: the true arm's parameter vector (any
vector -- an environment of Table 1 or a drawn sample), the nominal model's,
the controller's parameters (P of (2.5) solved for the design they belong to,
every time: nothing is cached across designs), the initial state and the
integration settings.  :func:`build_run_spec` makes one from loaded objects;
nothing here reads a file.

The true arm's joint friction (:mod:`acm_design.model.friction`; never in the
nominal model) is a setting of the whole simulation, ``SimSettings.friction``,
and reaches the compiled loop as the runtime input ``RunSpec.friction``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from acm_design.errors import InputError
from acm_design.limits import check_memory, check_number
from acm_design.model.friction import FrictionMode, check_mode, check_step
from acm_design.options import FRICTION_OPTIONS, RUN_OPTIONS, default
from acm_design.simulation.closed_loop import LoopLayout
from acm_design.simulation.delay_mode import DelayMode

# memory of one sample of the signals and the [x; f] history, per float64 row
BYTES_PER_ROW = 8


@dataclass(frozen=True)
class SimSettings:
    """Integration settings (defaults: Section 4's horizon, a 0.5 ms step).

    Attributes
    ----------
    step : float
        RK4 step h [s].
    horizon : float
        Final time [s] (the trajectory is held after its last point).
    delay_mode : str
        ``none``, ``model``, ``loop`` or ``sampled`` (used in the delay environments).
    chunk : int
        Steps per call of the compiled Function.
    friction : str
        Joint friction of the true arm: ``none`` (default: the paper's (3.1)),
        ``viscous``, ``coulomb`` or ``full`` (:mod:`acm_design.model.friction`).
    friction_vs : float or None
        Velocity scale v_s of the Coulomb term's smooth sign ``tanh(qdot / v_s)``
        [rad/s] (None: the model file's ``friction.v_s``).
    """

    step: float = default(RUN_OPTIONS, "step")  # declared once (acm_design.options)
    horizon: float = default(RUN_OPTIONS, "horizon")
    delay_mode: str = "model"
    chunk: int = 50
    friction: str = default(FRICTION_OPTIONS, "friction")
    friction_vs: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "step", check_number(self.step, "step", "step h"))
        object.__setattr__(self, "horizon", check_number(self.horizon, "horizon"))
        DelayMode.parse(self.delay_mode)
        check_mode(self.friction)
        if self.friction_vs is not None:
            vs = check_number(self.friction_vs, "friction_vs", "friction v_s")
            object.__setattr__(self, "friction_vs", vs)
        if self.horizon < self.step:
            raise InputError(
                f"horizon = {self.horizon!r} s: shorter than one step h = {self.step} s"
            )
        if abs(self.horizon / self.step - round(self.horizon / self.step)) > 1e-9:
            raise InputError(
                f"horizon = {self.horizon} s is not a multiple of the step h = {self.step} s"
            )
        # the smallest closed loop (q, qdot and the 7 common signals of 3 joints) as a floor
        check_memory(self.n_steps + 1, BYTES_PER_ROW * 40, self._memory_what())

    def _memory_what(self) -> str:
        return (
            f"horizon = {self.horizon:g} s at step h = {self.step:g} s "
            f"({self.n_steps + 1} samples of every signal)"
        )

    @property
    def n_steps(self) -> int:
        """Steps to the horizon."""
        return int(round(self.horizon / self.step))

    def delay_steps(self, delay: float) -> int:
        """M = T / h, checked to be a whole number >= 2."""
        delay = check_number(delay, "delay", "delay T")
        m = delay / self.step
        if abs(m - round(m)) > 1e-9:
            raise InputError(
                f"delay T = {delay} s is not a multiple of the step h = {self.step} s "
                "(the delay is simulated exactly on the integration grid)"
            )
        if round(m) < 2:
            raise InputError(f"delay T = {delay} s: must be at least 2 steps of h = {self.step} s")
        return int(round(m))

    def chunk_for(self, mode: str, delay_steps: int) -> int:
        """Steps per compiled call for a delay mode (module doc of ``closed_loop``)."""
        if mode == "sampled":  # chunks must not cross a sampling instant
            return math.gcd(delay_steps, self.chunk)
        # a chunk needs the history of K steps back: M > K
        return self.chunk if delay_steps == 0 or delay_steps > self.chunk else delay_steps - 1


@dataclass(frozen=True)
class RunSpec:
    """One closed-loop run, as numbers (module doc).

    Attributes
    ----------
    name : str
        Label (``ACM/L``).
    controller : Controller
        The method's controller (its graph is the compiled artifact).
    p_true, p_nom : ndarray
        Parameter vectors of the true arm and of the designer's nominal model.
    parameters : dict of str to ndarray
        The controller's runtime parameters by name.
    initial_state : dict of str to ndarray
        ``q``, ``qdot`` and the controller's states at t0.
    settings : SimSettings
        Step, horizon, chunk.
    delay_mode : str
        The mode this run uses (``none`` without delay).
    delay : float
        T [s] (0 with ``none``).
    t0 : float
        Initial time [s].
    labels : dict
        Free-form labels (``environment``).
    friction : ndarray or None
        The true arm's friction input
        (:func:`~acm_design.model.friction.friction_vector`; None: no friction).
    friction_info : dict
        What friction the run has: ``mode`` and ``v_s`` [rad/s] (None unless
        the Coulomb term is on); copied into the result.
    """

    name: str
    controller: object
    p_true: np.ndarray
    p_nom: np.ndarray
    parameters: dict
    initial_state: dict
    settings: SimSettings
    delay_mode: str = "none"
    delay: float = 0.0
    t0: float = 0.0
    labels: dict = field(default_factory=dict)
    friction: np.ndarray | None = None
    friction_info: dict = field(default_factory=lambda: {"mode": "none", "v_s": None})

    @property
    def layout(self) -> LoopLayout:
        """The closed loop's packed vectors."""
        return LoopLayout(self.controller)

    @property
    def friction_input(self) -> np.ndarray:
        """The runtime input ``friction`` of the compiled loop (zeros without friction)."""
        n = self.controller.n
        return np.zeros(3 * n + 1) if self.friction is None else np.asarray(self.friction, float)

    @property
    def delay_steps(self) -> int:
        """M = T / h (0 without delay)."""
        return 0 if self.delay_mode == "none" else self.settings.delay_steps(self.delay)


def build_run_spec(
    name: str,
    controller,
    design,
    true_model,
    nominal_model,
    trajectory,
    settings: SimSettings,
    delay_mode: str = "none",
    delay: float = 0.0,
    labels: dict | None = None,
) -> RunSpec:
    """A :class:`RunSpec` from loaded objects (pure: no file, no cache).

    Parameters
    ----------
    name : str
        Label of the run.
    controller : Controller
        The method.
    design : Design
        Gains, design parameters and settings the controller's parameters come from.
    true_model, nominal_model : RobotModel
        The arm that is simulated and the designer's model the controller uses.
    trajectory : Trajectory
        The reference (the run starts at rest on its first point).
    settings : SimSettings
        Step, horizon, chunk and the true arm's friction (mode, v_s).
    delay_mode : str
        ``none``, ``model``, ``loop`` or ``sampled``.
    delay : float
        T [s] (ignored with ``none``).

    Raises
    ------
    InputError
        A friction the model file has no data for, or one too stiff for the
        step (:func:`~acm_design.model.friction.check_step`).
    """
    DelayMode.parse(delay_mode)
    values = controller.parameter_values(design, nominal_model)
    controller.parameters.pack(values)  # every parameter, right shapes (fails loudly otherwise)
    t0 = trajectory.times[0]
    initial = {
        "q": trajectory(t0)[0],
        "qdot": np.zeros(controller.n),
        **controller.initial_state(design, nominal_model),
    }
    friction = true_model.friction_input(settings.friction, settings.friction_vs)
    v_s = None
    if FrictionMode(settings.friction).coulomb:
        v_s = settings.friction_vs or true_model.arm.friction.v_s
    if settings.friction != "none":  # RK4 must take it where the arm goes (along the reference)
        times = np.linspace(trajectory.times[0], trajectory.times[-1], 21)
        inertias = true_model.inertias(trajectory.positions_at(times))
        check_step(friction, inertias, settings.step, v_s)
    spec = RunSpec(
        name=name,
        controller=controller,
        p_true=true_model.parameters(),
        p_nom=nominal_model.parameters(),
        parameters=values,
        initial_state=initial,
        settings=settings,
        delay_mode=delay_mode,
        delay=float(delay) if delay_mode != "none" else 0.0,
        t0=float(t0),
        labels=dict(labels or {}),
        friction=friction,
        friction_info={"mode": settings.friction, "v_s": v_s},
    )
    lay = spec.layout
    check_memory(
        settings.n_steps + 1 + spec.delay_steps,
        BYTES_PER_ROW * (lay.signals.size + 2 * lay.nx),
        settings._memory_what() + f" for {controller.name}",
    )
    return spec
