"""The experiments of Section 4 (Tables 1 and 2) as data.

``models/paper_experiments.toml`` names the control methods (``[methods.*]``,
each with its controller module), six environments -- payload (L), uncertain
inertial parameters (P), computational delay (D) and their combinations P,
PD, L, LD, LP, LPD -- and the paper's comparison (``[comparison]``: ACM, the
proposed method, against CTM, its baseline): experiments are named
``METHOD/ENV`` (``ACM/L``, ``SL/LPD``).  The paper's Table 2 values are
stored beside them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from acm_design.analysis.experiments_file import read_experiments, table_of
from acm_design.errors import InputError
from acm_design.limits import check_number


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
    arm, reference, true_arm : str
        The file's ``model``, ``trajectory`` and ``true_model`` (empty: the arm
        itself): the task Table 2's numbers are of.
    """

    environments: dict
    delay_seconds: float
    table2: dict
    path: Path
    methods: dict
    compared: tuple
    proposed: str
    baseline: str
    arm: str = "puma560"
    reference: str = "paper_trajectory"
    true_arm: str = ""

    def for_task(self, arm: str, reference: str, true_arm: str = "") -> ExperimentSuite:
        """This suite for a design on ``arm`` and ``reference`` (simulating ``true_arm``, empty:
        the arm itself): without Table 2 unless they are the file's own (the paper's numbers
        are of the PUMA 560 on its trajectory, not of another arm's or task's)."""
        if (arm, reference, true_arm) == (self.arm, self.reference, self.true_arm):
            return self
        return replace(self, table2={})

    def experiments(self, methods=None) -> list[Experiment]:
        """Experiments of ``methods`` (default: the paper's comparison), method by method."""
        methods = self.compared if methods is None else self.check_methods(methods)
        return [Experiment(m, env) for m in methods for env in self.environments.values()]

    def check_methods(self, methods) -> tuple[str, ...]:
        """Method names normalised (upper case), each one known, or a one-line error."""
        out = []
        for m in methods:
            name = str(m).strip().upper()
            if name not in self.methods:
                raise InputError(f"unknown method {m!r} (known: {', '.join(self.methods)})")
            if name not in out:
                out.append(name)
        if not out:
            raise InputError(f"no method given (known: {', '.join(self.methods)})")
        return tuple(out)

    def get(self, name: str) -> Experiment:
        """The experiment called ``name`` (``ACM/L``, ``sl/lp``; case-insensitive)."""
        method, sep, env = name.strip().partition("/")
        method, env = method.strip().upper(), env.strip().upper()
        if not sep or method not in self.methods or env not in self.environments:
            raise InputError(
                f"unknown experiment {name!r} (METHOD/ENV with METHOD one of "
                f"{', '.join(self.methods)} and ENV one of {', '.join(self.environments)})"
            )
        return Experiment(method, self.environments[env])

    def environment(self, payload: bool, rounded: bool, delay: bool) -> Environment:
        """The first environment with these flags (one-line error if there is none)."""
        for env in self.environments.values():
            if (env.payload, env.rounded, env.delay) == (payload, rounded, delay):
                return env
        raise InputError(
            f"{self.path.name}: no environment with payload = {str(payload).lower()}, "
            f"rounded = {str(rounded).lower()}, delay = {str(delay).lower()} "
            "(the report needs one)"
        )

    def paper_value(self, experiment: Experiment) -> dict | None:
        """The paper's Table 2 row of an experiment, or None."""
        return self.table2.get(experiment.method, {}).get(experiment.environment.name)


ENVIRONMENT_FLAGS = ("payload", "rounded", "delay")
TABLE2_FIGURES = ("max", "at1", "at2")


def _environments(data: dict, where: str) -> dict:
    """``[environments.NAME]``: each a table of the three booleans of
    :data:`ENVIRONMENT_FLAGS` (names upper case, unique ignoring case)."""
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
    return environments


def _methods(data: dict, where: str) -> dict:
    """``[methods.NAME]``: each names its controller module (its own fields are checked by
    that controller)."""
    methods = {}
    for name, _ in table_of(data, "methods", where).items():
        entry = table_of(data["methods"], name, where, parent="methods.")
        if not isinstance(entry.get("controller"), str):
            raise InputError(
                f"{where}: methods.{name}.controller = {entry.get('controller')!r}: expected "
                "the name of a module of acm_design/controllers"
            )
        methods[name.upper()] = dict(entry)
    return methods


def _comparison(data: dict, where: str, methods: dict) -> dict:
    """``[comparison]``: the methods compared, the proposed one and its baseline."""
    comparison = table_of(data, "comparison", where, ("methods", "proposed", "baseline"))
    compared = comparison.get("methods")
    if not isinstance(compared, list) or not all(isinstance(m, str) for m in compared):
        raise InputError(f"{where}: comparison.methods = {compared!r}: expected a list of names")
    for key in ("proposed", "baseline"):
        value = comparison.get(key)
        if not isinstance(value, str) or value.upper() not in [m.upper() for m in compared]:
            raise InputError(
                f"{where}: comparison.{key} = {value!r}: expected one of comparison.methods"
            )
    unknown = [m for m in compared if m.upper() not in methods]
    if unknown:
        raise InputError(
            f"{where}: comparison.methods: unknown method(s) {', '.join(unknown)} "
            f"(known: {', '.join(methods)})"
        )
    return comparison


def _table2(data: dict, where: str, methods: dict) -> dict:
    """``[table2.METHOD]``: the paper's Table 2, ``ENV = {max, at1, at2}`` [mm], each > 0."""
    envs = data["environments"]
    table2 = {}
    t2 = table_of(data, "table2", where, tuple(methods), required=False)
    for method in t2:
        rows = table_of(t2, method, where, tuple(envs), parent="table2.")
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
    return table2


def load_experiments(name_or_path: str | Path = "paper_experiments") -> ExperimentSuite:
    """Read the environments, the delay and Table 2 from the experiments file.

    Every field is validated: environments are tables of three booleans,
    ``delay.seconds`` a number in the range of ``limits.RANGES["delay"]``,
    Table 2 a table ``[table2.METHOD]`` of ``ENV = {max, at1, at2}`` positive
    numbers for known methods and environments.
    """
    data, path = read_experiments(name_or_path)
    where = path.name
    environments = _environments(data, where)
    delay_table = table_of(data, "delay", where, ("seconds",))
    if "seconds" not in delay_table:
        raise InputError(f"{where}: [delay]: missing field 'seconds'")
    delay = check_number(delay_table["seconds"], "delay", f"{where}: delay.seconds")
    methods = _methods(data, where)
    comparison = _comparison(data, where, methods)
    return ExperimentSuite(
        environments,
        float(delay),
        _table2(data, where, methods),
        path,
        methods=methods,
        compared=tuple(m.upper() for m in comparison["methods"]),
        proposed=comparison["proposed"].upper(),
        baseline=comparison["baseline"].upper(),
        arm=str(data.get("model", "puma560")),
        reference=str(data.get("trajectory", "paper_trajectory")),
        true_arm=str(data.get("true_model", "")),
    )


@dataclass(frozen=True)
class Roles:
    """Which method and environment plays which part of the report.

    Attributes
    ----------
    proposed, baseline : str
        The paper's comparison (``[comparison]``: ACM against CTM).
    methods : tuple of str
        Every method of the experiments file (the baselines section).
    payload_env, rounded_env : str
        The environment with only the payload (Figs. 1-3: the paper's L) and
        with only rounded parameters (P).
    delay_env : str
        The payload environment with the delay (LD): the delay interpretations.
    no_delay : tuple of str
        Environments without delay (Theorem 2.1 along a run).
    delay_twins : dict of str to str
        No-delay environment -> the same environment with the delay.
    """

    proposed: str
    baseline: str
    methods: tuple
    payload_env: str
    rounded_env: str
    delay_env: str
    no_delay: tuple
    delay_twins: dict

    @classmethod
    def of(cls, suite) -> Roles:
        """The roles of an experiments file's methods and environments."""
        envs = suite.environments.values()
        twins = {}
        for e in envs:
            if not e.delay:
                for d in envs:
                    if d.delay and (d.payload, d.rounded) == (e.payload, e.rounded):
                        twins[e.name] = d.name
        return cls(
            proposed=suite.proposed,
            baseline=suite.baseline,
            methods=tuple(suite.methods),
            payload_env=suite.environment(payload=True, rounded=False, delay=False).name,
            rounded_env=suite.environment(payload=False, rounded=True, delay=False).name,
            delay_env=suite.environment(payload=True, rounded=False, delay=True).name,
            no_delay=tuple(e.name for e in envs if not e.delay),
            delay_twins=twins,
        )

    def to_json(self, suite=None) -> dict:
        """JSON-ready (with ``suite``: each environment's flags too)."""
        flags = {}
        if suite is not None:
            flags = {
                e.name: {"payload": e.payload, "rounded": e.rounded, "delay": e.delay}
                for e in suite.environments.values()
            }
        return {
            "environments": flags,
            "proposed": self.proposed,
            "baseline": self.baseline,
            "methods": list(self.methods),
            "payload_env": self.payload_env,
            "rounded_env": self.rounded_env,
            "delay_env": self.delay_env,
            "no_delay": list(self.no_delay),
            "delay_twins": dict(self.delay_twins),
        }
