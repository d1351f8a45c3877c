"""The checked options of a C export and the run they name (:class:`ExportPlan`).

:func:`plan_export` checks the options of
:func:`~acm_design.outputs.export_c.export_c` -- the cheap ones (discretization,
trajectory mode, rate, prefix) before anything is loaded -- and resolves the
method and environment into the run ``METHOD/ENV`` every file of the export
is generated from.  A bad option is a one-line
:class:`~acm_design.errors.InputError`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from acm_design.analysis.design_files import design_file_text
from acm_design.controllers.discrete import DISCRETIZATIONS, TRAJECTORY_MODES
from acm_design.controllers.hardware import Hardware, initial_io
from acm_design.errors import InputError
from acm_design.simulation.runspec import SimSettings
from acm_design.simulation.simulate import Simulator

PREFIX = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,31}$")
#: prefixes whose files would be the export's own (example.c), compared case-insensitively
RESERVED_PREFIXES = ("example",)


def check_rate(rate_hz, step: float) -> tuple[float, int]:
    """The sampling period T = M h of a rate, M a whole number >= 1 (else one-line InputError).

    Parameters
    ----------
    rate_hz : float
        Sampling rate [Hz].
    step : float
        The integration step h [s] of the example and the Python simulation.

    Returns
    -------
    (float, int)
        T [s] (exactly ``M * step``) and M.
    """
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float, np.integer, np.floating)):
        raise InputError(f"--rate = {rate_hz!r}: expected a number of Hz")
    rate = float(rate_hz)
    if not math.isfinite(rate) or rate <= 0:
        raise InputError(f"--rate = {rate_hz!r} Hz: must be finite and > 0")
    m = 1.0 / (rate * step)
    if round(m) < 1 or abs(m - round(m)) > 1e-9 * m:
        fastest = 1.0 / step
        hint = ", ".join(f"{fastest / k:g}" for k in (1, 2, 4, 5, 10, 20))
        raise InputError(
            f"--rate = {rate_hz!r} Hz: its period {1.0 / rate:.6g} s is not a whole multiple of "
            f"the step h = {step:g} s (rates {fastest:g}/k Hz work: {hint}, ...)"
        )
    return round(m) * step, int(round(m))


def check_prefix(prefix: str) -> str:
    """A C identifier of up to 32 characters that does not start with ``casadi``."""
    if not isinstance(prefix, str) or not PREFIX.match(prefix):
        raise InputError(
            f"--prefix = {prefix!r}: expected a C identifier (a letter, then letters, digits "
            "or _; at most 32 characters)"
        )
    if prefix.lower().startswith("casadi"):
        raise InputError(f"--prefix = {prefix!r}: must not start with 'casadi' (CasADi's own)")
    if prefix.lower() in RESERVED_PREFIXES:
        raise InputError(
            f"--prefix = {prefix!r}: reserved ({prefix}.c would be the closed-loop example "
            "program's own file)"
        )
    return prefix


@dataclass(frozen=True)
class ExportPlan:
    """The checked choices of one export (:func:`plan_export`), what every file is generated from.

    Attributes
    ----------
    sim : Simulator
        Design, model and settings (h, horizon).
    spec : RunSpec
        The run ``METHOD/ENV``: controller, parameters, nominal and true arm, start.
    name, method, environment : str
        The symbol prefix NAME, the method, the environment's key.
    env : Environment
        The environment (payload, rounded nominal model; no delay).
    rate_hz, sample_time : float
        The sampling rate [Hz] and period T = M h [s].
    steps_per_sample : int
        M.
    step : float
        The integration step h [s].
    discretization, trajectory : str
        As :func:`~acm_design.outputs.export_c.export_c`.
    hardware : Hardware
        Torque limits, anti-windup and the velocity estimate around the step
        (:mod:`acm_design.controllers.hardware`; default: none).
    """

    sim: object
    spec: object
    name: str
    method: str
    environment: str
    env: object
    rate_hz: float
    sample_time: float
    steps_per_sample: int
    step: float
    discretization: str
    trajectory: str
    hardware: Hardware = field(default_factory=Hardware)

    @property
    def ctrl(self):
        """The controller of the run."""
        return self.spec.controller

    @property
    def x0(self):
        """The design's initial controller state, packed (with hardware: its ``io`` after
        it, at rest on the reference's first point)."""
        x0 = self.ctrl.states.pack({s: self.spec.initial_state[s] for s in self.ctrl.states.names})
        if not self.hardware.active:
            return x0
        io = initial_io(self.spec.initial_state["q"], self.spec.t0, self.sample_time)
        return np.r_[x0, io]

    @property
    def environment_text(self) -> str:
        """The true arm and the nominal model of the environment, as a phrase."""
        s = self.sim.design.settings
        loaded = self.env.payload and s.payload > 0
        true = f"true arm with a {s.payload:g} kg payload at the hand" if loaded else "true arm"
        rounded = (
            f"parameters rounded to {s.digits} significant digits"
            if self.env.rounded and s.digits
            else "exact parameters"
        )
        return f"{true}; nominal model without payload, {rounded}"


def plan_export(
    method,
    design,
    rate_hz,
    discretization,
    trajectory,
    prefix,
    environment,
    simulator,
    hardware: Hardware | None = None,
) -> ExportPlan:
    """The export's options checked, the run they name resolved (arguments as
    :func:`~acm_design.outputs.export_c.export_c`).

    The cheap checks come first: nothing is loaded or computed for a bad option.

    Returns
    -------
    ExportPlan

    Raises
    ------
    InputError
        An unknown discretization, trajectory mode, method or environment, a bad
        rate or prefix, or an environment with a computational delay.
    """
    check_modes(discretization, trajectory)
    check_one_design(design, simulator)
    step = simulator.settings.step if simulator is not None else SimSettings().step
    T, M = check_rate(rate_hz, step)
    if prefix is not None:
        check_prefix(prefix)
    sim = simulator or Simulator(design=design, compile=False)
    method = sim.suite.check_methods([method])[0]
    name = check_prefix(method.lower() if prefix is None else prefix)
    env_key, env = check_environment(sim.suite, environment)
    return ExportPlan(
        sim=sim,
        spec=sim.spec(f"{method}/{env_key}"),
        name=name,
        method=method,
        environment=env_key,
        env=env,
        rate_hz=float(rate_hz),
        sample_time=T,
        steps_per_sample=M,
        step=step,
        discretization=discretization,
        trajectory=trajectory,
        hardware=hardware or Hardware(),
    )


def check_one_design(design, simulator) -> None:
    """``design=`` and ``simulator=`` name the same design, or only one is given (one line:
    the simulator's design would be exported, the other ignored)."""
    if design is None or simulator is None:
        return
    if design_file_text(design) != design_file_text(simulator.design):
        raise InputError(
            "export: design= differs from the design of simulator=; give one of them "
            "(simulator.variant(design=...) exports that design with the simulator's settings)"
        )


def check_modes(discretization: str, trajectory: str) -> None:
    """A known discretization and trajectory mode (else one-line InputError)."""
    if discretization not in DISCRETIZATIONS:
        raise InputError(
            f"--discretization = {discretization!r}: unknown (known: {', '.join(DISCRETIZATIONS)})"
        )
    if trajectory not in TRAJECTORY_MODES:
        raise InputError(
            f"--trajectory = {trajectory!r}: unknown (known: {', '.join(TRAJECTORY_MODES)})"
        )


def check_environment(suite, environment: str) -> tuple:
    """The key and the environment of the experiments file, one without delay (else InputError).

    Parameters
    ----------
    suite : ExperimentSuite
        The experiments file.
    environment : str
        An environment's key, any case.

    Returns
    -------
    (str, Environment)
    """
    env_key = str(environment).strip().upper()
    if env_key not in suite.environments:
        known = ", ".join(suite.environments)
        raise InputError(f"--environment = {environment!r}: unknown (known: {known})")
    env = suite.environments[env_key]
    if env.delay:
        plain = [e.name for e in suite.environments.values() if not e.delay]
        raise InputError(
            f"--environment = {env_key}: has a computational delay; the export is the "
            f"sampled-data controller itself (choose one of {', '.join(plain)})"
        )
    return env_key, env
