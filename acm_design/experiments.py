"""The experiments of Section 4 (Tables 1 and 2) as data.

``models/paper_experiments.toml`` names six environments -- payload (L),
uncertain inertial parameters (P), computational delay (D) and their
combinations P, PD, L, LD, LP, LPD -- each run with ACM and with CTM: twelve
experiments, named ``ACM/L``, ``CTM/LPD`` and so on.  The paper's Table 2
values are stored beside them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from acm_design.design import read_experiments, table_of
from acm_design.errors import InputError
from acm_design.limits import check_number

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


ENVIRONMENT_FLAGS = ("payload", "rounded", "delay")
TABLE2_FIGURES = ("max", "at1", "at2")


def load_experiments(name_or_path: str | Path = "paper_experiments") -> ExperimentSuite:
    """Read the environments, the delay and Table 2 from the experiments file.

    Every field is validated: environments are tables of three booleans,
    ``delay.seconds`` a number in the range of ``limits.RANGES["delay"]``,
    Table 2 a table ``[table2.METHOD]`` of ``ENV = {max, at1, at2}`` positive
    numbers for known methods and environments.
    """
    data, path = read_experiments(name_or_path)
    where = path.name
    envs = table_of(data, "environments", where)
    if not envs:
        raise InputError(f"{where}: [environments] is empty")
    environments = {}
    for name, _ in envs.items():
        table = table_of(envs, name, where, ENVIRONMENT_FLAGS, parent="environments.")
        flags = {}
        for key in ENVIRONMENT_FLAGS:
            value = table.get(key)
            if not isinstance(value, bool):
                raise InputError(
                    f"{where}: environments.{name}.{key} = {value!r}: expected true/false"
                )
            flags[key] = value
        key = name.upper()
        if key in environments:
            raise InputError(f"{where}: environments.{name}: defined twice (names ignore case)")
        environments[key] = Environment(name=key, **flags)
    delay_table = table_of(data, "delay", where, ("seconds",))
    if "seconds" not in delay_table:
        raise InputError(f"{where}: [delay]: missing field 'seconds'")
    delay = check_number(delay_table["seconds"], "delay", f"{where}: delay.seconds")
    table2 = {}
    t2 = table_of(data, "table2", where, METHODS, required=False)
    for method in t2:
        rows = table_of(t2, method, where, tuple(environments), parent="table2.")
        table2[method] = {}
        for env in rows:
            fw = f"{where}: table2.{method}.{env}"
            row = table_of(rows, env, where, TABLE2_FIGURES, parent=f"table2.{method}.")
            for fig in TABLE2_FIGURES:
                value = row.get(fig)
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise InputError(f"{fw}.{fig} = {value!r}: expected a number [mm]")
                if not math.isfinite(value) or value <= 0:
                    raise InputError(f"{fw}.{fig} = {value!r}: must be a finite number > 0 [mm]")
            table2[method][env.upper()] = {k: float(row[k]) for k in TABLE2_FIGURES}
    return ExperimentSuite(environments, float(delay), table2, path)
