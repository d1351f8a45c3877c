"""The experiments of Section 4 (Tables 1 and 2) as data.

``models/paper_experiments.toml`` names six environments -- payload (L),
uncertain inertial parameters (P), computational delay (D) and their
combinations P, PD, L, LD, LP, LPD -- each run with ACM and with CTM: twelve
experiments, named ``ACM/L``, ``CTM/LPD`` and so on.  The paper's Table 2
values are stored beside them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from acm_design.design import read_experiments
from acm_design.errors import InputError

METHODS = ("ACM", "CTM")


@dataclass(frozen=True)
class Environment:
    """One column set of Table 1.

    Attributes
    ----------
    name : str
        "P", "PD", "L", "LD", "LP" or "LPD".
    payload : bool
        Unknown payload on the true arm.
    rounded : bool
        Designer's model with rounded inertial parameters.
    delay : bool
        Computational time delay.
    """

    name: str
    payload: bool
    rounded: bool
    delay: bool


@dataclass(frozen=True)
class Experiment:
    """A method in an environment, e.g. ``ACM/L``."""

    method: str
    environment: Environment

    @property
    def name(self) -> str:
        """``METHOD/ENV``."""
        return f"{self.method}/{self.environment.name}"


@dataclass(frozen=True)
class ExperimentSuite:
    """Everything the experiments file says about the simulations.

    Attributes
    ----------
    environments : dict of str to Environment
        Table 1's environments, in file order.
    delay_seconds : float
        The computational delay T [s].
    table2 : dict
        ``table2[method][env] = {"max", "at1", "at2"}`` in mm (the paper's).
    path : Path
        The file.
    """

    environments: dict
    delay_seconds: float
    table2: dict
    path: Path

    def experiments(self) -> list[Experiment]:
        """All experiments: ACM rows first, then CTM, in Table 2's order."""
        return [Experiment(m, env) for m in METHODS for env in self.environments.values()]

    def get(self, name: str) -> Experiment:
        """The experiment called ``name`` (``ACM/L``; case-insensitive)."""
        method, _, env = name.strip().partition("/")
        method, env = method.upper(), env.upper()
        if method not in METHODS or env not in self.environments:
            known = ", ".join(e.name for e in self.experiments())
            raise InputError(f"unknown experiment {name!r} (known: {known})")
        return Experiment(method, self.environments[env])

    def paper_value(self, experiment: Experiment) -> dict | None:
        """The paper's Table 2 row of an experiment, or None."""
        return self.table2.get(experiment.method, {}).get(experiment.environment.name)


def load_experiments(name_or_path: str | Path = "paper_experiments") -> ExperimentSuite:
    """Read the environments, the delay and Table 2 from the experiments file."""
    data, path = read_experiments(name_or_path)
    where = path.name
    envs = data.get("environments")
    if not isinstance(envs, dict) or not envs:
        raise InputError(f"{where}: missing table [environments]")
    environments = {}
    for name, table in envs.items():
        flags = {}
        for key in ("payload", "rounded", "delay"):
            value = table.get(key)
            if not isinstance(value, bool):
                raise InputError(
                    f"{where}: environments.{name}.{key} = {value!r}: expected true/false"
                )
            flags[key] = value
        environments[name.upper()] = Environment(name=name.upper(), **flags)
    delay = data.get("delay", {}).get("seconds")
    if isinstance(delay, bool) or not isinstance(delay, (int, float)) or delay <= 0:
        raise InputError(f"{where}: delay.seconds = {delay!r}: expected a positive number")
    return ExperimentSuite(environments, float(delay), data.get("table2", {}), path)
