"""A Monte Carlo study's uncertainty description and every sample's true arm.

The study is the ``[montecarlo]`` table of a TOML file (``models/montecarlo.toml``
holds the documented default); each field is checked (one-line
:class:`~acm_design.errors.InputError` naming the field and the value; unknown
keys refused) and the command line overrides any of them
(:func:`study_with`).

Distributions
    A drawn *value* (payload mass [kg], payload position [m]) is a table
    ``{distribution = ..., ...}``:

    * ``fixed``: ``value``;
    * ``uniform``: ``low``, ``high``;
    * ``log-uniform``: ``low > 0``, ``high`` (log of the value uniform);
    * ``normal``: ``mean``, ``std`` -- truncated at ``mean +- 3 std`` (clipped).

    The position's fields are a number (every axis) or a list of 3 (per axis of
    the hand frame); it is the payload's offset from the hand point.  A mass
    must stay >= 0 (a normal mass needs ``mean >= 3 std``).

    A parameter *factor* (groups ``mass``, ``com``, ``inertia``, ``armature``
    of ``[montecarlo.parameters]``; ``[montecarlo.friction] spread``) is
    ``{distribution = ..., spread = s}``; every parameter of the group gets its
    own factor f (the true value is the model file's times f):

    * ``fixed``: f = 1 (no uncertainty);
    * ``uniform``: f uniform in [1 - s, 1 + s] (s < 1);
    * ``normal``: f = 1 + s z, z standard normal clipped to +-3 (s < 1/3);
    * ``log-uniform``: log f uniform in [-log(1 + s), log(1 + s)] (s <= 9).

    Per link: the mass, each centre-of-mass coordinate (a zero stays zero),
    and three factors for the inertia tensor about the centre of mass,
    ``I' = S I S`` with ``S = diag(sqrt(f_x), sqrt(f_y), sqrt(f_z))`` (diagonal
    entries times f, products of inertia times sqrt(f_i f_j): the tensor stays
    positive semi-definite); per active joint the motor inertia Jm and, with
    friction on, its B, Tc+ and Tc- at the motor.

The draws of each sample are :mod:`acm_design.studies.montecarlo_draws`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.special import ndtri

from acm_design.controllers.discrete import DISCRETIZATIONS
from acm_design.errors import InputError
from acm_design.limits import check_number
from acm_design.model.data_files import models_dir, read_toml
from acm_design.model.friction import FrictionMode, check_mode
from acm_design.simulation.delay_mode import DelayMode
from acm_design.simulation.realism import REALISM_KEYS

DISTRIBUTIONS = ("fixed", "uniform", "normal", "log-uniform")
GROUPS = ("mass", "com", "inertia", "armature")
NOMINALS = ("rounded", "exact")
STUDY_DELAY_MODES = (DelayMode.MODEL.value, DelayMode.LOOP.value)  # a study runs continuous
CLIP = 3.0  # normal draws are clipped to +- CLIP standard deviations
MAX_LOG_SPREAD = 9.0
KNOWN = {
    "montecarlo": (
        "samples",
        "seed",
        "methods",
        "tolerance_mm",
        "nominal",
        "step",
        "horizon",
        "check_points",
        "payload",
        "parameters",
        "friction",
        "delay",
        "sampling",
        "realism",
    ),
    "payload": ("mass", "position"),
    "parameters": GROUPS,
    "friction": ("mode", "spread", "v_s"),
    "delay": ("seconds", "mode"),
    "sampling": ("rate_hz", "discretization"),
    "realism": REALISM_KEYS,
}
VALUE_FIELDS = {
    "fixed": ("value",),
    "uniform": ("low", "high"),
    "log-uniform": ("low", "high"),
    "normal": ("mean", "std"),
}


def _number(value, label: str, low=-math.inf, high=math.inf, low_open=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{label} = {value!r}: expected a number")
    if not math.isfinite(value):
        raise InputError(f"{label} = {value!r}: must be finite")
    if (value <= low if low_open else value < low) or value > high:
        lb = "(" if low_open else "["
        raise InputError(f"{label} = {value!r}: must be in {lb}{low:g}, {high:g}]")
    return float(value)


def _table(value, label: str, known) -> dict:
    if not isinstance(value, dict):
        raise InputError(f"{label} = {value!r}: expected a table")
    unknown = sorted(set(value) - set(known))
    if unknown:
        raise InputError(
            f"{label}: unknown field(s) {', '.join(unknown)} (known: {', '.join(known)})"
        )
    return value


@dataclass(frozen=True)
class ValueDistribution:
    """A drawn value or 3-vector (module doc): ``kind`` and its parameters (tuples of ``size``).

    Attributes
    ----------
    kind : str
        One of :data:`DISTRIBUTIONS`.
    a, b : tuple of float
        ``value`` (fixed; ``b`` unused), ``low, high``, or ``mean, std``.
    """

    kind: str
    a: tuple
    b: tuple

    def draw(self, u: np.ndarray) -> np.ndarray:
        """The values for uniform numbers ``u`` in [0, 1) (one per entry)."""
        a, b = np.asarray(self.a), np.asarray(self.b)
        if self.kind == "fixed":
            return a.copy()
        if self.kind == "uniform":
            return a + (b - a) * u
        if self.kind == "log-uniform":
            return np.exp(np.log(a) + (np.log(b) - np.log(a)) * u)
        return a + b * np.clip(ndtri(u), -CLIP, CLIP)

    @property
    def low(self) -> np.ndarray:
        """Smallest value it can take."""
        a, b = np.asarray(self.a), np.asarray(self.b)
        return a if self.kind in ("fixed", "uniform", "log-uniform") else a - CLIP * b

    def to_json(self) -> dict:
        """The TOML table of this distribution."""
        names = VALUE_FIELDS[self.kind]
        values = (self.a,) if self.kind == "fixed" else (self.a, self.b)
        out = {"distribution": self.kind}
        for name, v in zip(names, values, strict=False):
            out[name] = float(v[0]) if len(set(v)) == 1 else [float(x) for x in v]
        return out


def parse_value(
    table, label: str, size: int, limit: str, nonnegative: bool = False
) -> ValueDistribution:
    """A :class:`ValueDistribution` from its TOML table (one-line errors naming ``label``).

    Every number of the table must lie in ``RANGES[limit]``
    (:data:`acm_design.limits.RANGES`: ``payload`` or ``payload_offset``).
    """
    if isinstance(table, (int, float)) and not isinstance(table, bool):
        table = {"distribution": "fixed", "value": table}
    if not isinstance(table, dict):
        raise InputError(f"{label} = {table!r}: expected a table {{distribution = ...}}")
    kind = table.get("distribution", "fixed")
    if kind not in DISTRIBUTIONS:
        raise InputError(
            f"{label}.distribution = {kind!r}: unknown (known: {', '.join(DISTRIBUTIONS)})"
        )
    names = VALUE_FIELDS[kind]
    _table(table, label, ("distribution", *names))
    values = []
    for name in names:
        if name not in table:
            raise InputError(f"{label}: missing field '{name}' of a {kind} distribution")
        raw = table[name]
        entries = raw if isinstance(raw, list) else [raw] * size
        if len(entries) != size:
            raise InputError(f"{label}.{name} = {raw!r}: expected a number or {size} numbers")
        values.append(tuple(check_number(x, limit, f"{label}.{name}") for x in entries))
    a, b = values[0], values[1] if len(values) > 1 else values[0]
    if kind in ("uniform", "log-uniform") and any(lo > hi for lo, hi in zip(a, b, strict=True)):
        raise InputError(f"{label}: low = {list(a)} above high = {list(b)}")
    if kind == "log-uniform" and min(a) <= 0:
        raise InputError(f"{label}.low = {list(a)}: a log-uniform value needs low > 0")
    if kind == "normal" and min(b) < 0:
        raise InputError(f"{label}.std = {list(b)}: must be >= 0")
    dist = ValueDistribution(kind, a, b)
    if nonnegative and dist.low.min() < 0:
        raise InputError(
            f"{label} = {dist.to_json()}: can draw {dist.low.min():g} < 0 (a mass is >= 0; "
            f"a normal one is clipped at mean - {CLIP:g} std)"
        )
    return dist


@dataclass(frozen=True)
class FactorDistribution:
    """Factors f of a parameter group (module doc).

    Attributes
    ----------
    kind : str
        One of :data:`DISTRIBUTIONS`.
    spread : float
        s (ignored for ``fixed``).
    """

    kind: str = "fixed"
    spread: float = 0.0

    def draw(self, u: np.ndarray) -> np.ndarray:
        """Factors for uniform numbers ``u`` in [0, 1)."""
        s = self.spread
        if self.kind == "fixed" or s == 0:
            return np.ones_like(u)
        if self.kind == "uniform":
            return 1 + s * (2 * u - 1)
        if self.kind == "normal":
            return 1 + s * np.clip(ndtri(u), -CLIP, CLIP)
        return (1 + s) ** (2 * u - 1)

    @property
    def active(self) -> bool:
        """Whether it draws anything but 1."""
        return self.kind != "fixed" and self.spread > 0

    def to_json(self) -> dict:
        """The TOML table of this distribution."""
        return {"distribution": self.kind, "spread": self.spread}


def parse_factor(table, label: str) -> FactorDistribution:
    """A :class:`FactorDistribution` (a bare number: a uniform spread)."""
    if isinstance(table, (int, float)) and not isinstance(table, bool):
        table = {"distribution": "uniform", "spread": table}
    table = _table(table, label, ("distribution", "spread"))
    kind = table.get("distribution", "uniform")
    if kind not in DISTRIBUTIONS:
        raise InputError(
            f"{label}.distribution = {kind!r}: unknown (known: {', '.join(DISTRIBUTIONS)})"
        )
    spread = _number(table.get("spread", 0.0), f"{label}.spread", 0.0, MAX_LOG_SPREAD)
    limit = {"uniform": 1.0, "normal": 1.0 / CLIP}.get(kind)
    if limit is not None and spread >= limit:
        raise InputError(
            f"{label}.spread = {spread!r}: a {kind} factor needs spread < {limit:.4g} "
            "(factors must stay > 0)"
        )
    return FactorDistribution(kind, spread)


@dataclass(frozen=True)
class Study:
    """A Monte Carlo study: what is drawn, what is run, what counts as a failure.

    Attributes
    ----------
    samples, seed : int
        N and S of ``SeedSequence(S).spawn(N)``.
    methods : tuple of str
        Methods of the experiments file to run on every sample.
    tolerance_mm : float
        A stable sample fails when its max P_e exceeds this [mm].
    nominal : str
        The controllers' model: ``rounded`` (the design's ``digits``) or ``exact``
        (the model file's parameters).
    step, horizon : float
        RK4 step h and final time [s].
    check_points : int
        (q, u) points of the sampled assumption check (module doc of
        :mod:`acm_design.studies.montecarlo`).
    payload_mass, payload_position : ValueDistribution
        [kg] and the offset from the hand point in the hand frame [m].
    parameters : dict of str to FactorDistribution
        ``mass``, ``com``, ``inertia``, ``armature``.
    friction : str
        Friction mode of the true arms (:data:`~acm_design.model.friction.FRICTION_MODES`).
    friction_spread : FactorDistribution
        Factors of every friction coefficient.
    friction_vs : float or None
        v_s [rad/s] of the Coulomb term's smooth sign (None: the model file's).
    delay : float
        Computational delay T [s] (0: none).
    delay_mode : str
        ``model`` or ``loop`` (how the delay acts, as ``simulate``'s).
    sample_rate : float or None
        The controller's rate [Hz] of a sampled-data study (``[montecarlo.sampling]
        rate_hz``; None: the continuous loop, compiled in batches).
    discretization : str
        How a sampled controller's states advance over a period (``euler``, ``rk4``).
    realism : tuple of (str, value)
        Actuators and sensors of a sampled-data study (``[montecarlo.realism]``: the
        keywords of :func:`~acm_design.simulation.realism.realism_for`, each sample
        drawing its noise, drops and jitter from its own seed); empty: none.
    source : str
        The file the study came from (and ``+ command line`` when overridden).
    """

    # the defaults are the shipped models/montecarlo.toml's (a test keeps them equal): a
    # field or table a study file leaves out means what it means in the shipped study
    samples: int = 200
    seed: int = 2024
    methods: tuple = ("ACM", "CTM")
    tolerance_mm: float = 5.0
    nominal: str = "rounded"
    step: float = 0.0005
    horizon: float = 2.0
    check_points: int = 256
    payload_mass: ValueDistribution = ValueDistribution("uniform", (0.0,), (10.0,))
    payload_position: ValueDistribution = ValueDistribution("uniform", (-0.05,) * 3, (0.05,) * 3)
    parameters: dict = field(
        default_factory=lambda: {
            "mass": FactorDistribution("uniform", 0.1),
            "com": FactorDistribution("uniform", 0.1),
            "inertia": FactorDistribution("log-uniform", 0.2),
            "armature": FactorDistribution("normal", 0.05),
        }
    )
    friction: str = "none"
    friction_spread: FactorDistribution = FactorDistribution("uniform", 0.2)
    friction_vs: float | None = None
    delay: float = 0.0
    delay_mode: str = "model"
    sample_rate: float | None = None
    discretization: str = "euler"
    realism: tuple = ()
    source: str = ""

    def __post_init__(self):
        check_number(self.samples, "mc_samples", "samples")
        check_number(self.seed, "seed", "seed")
        check_number(self.check_points, "check_points", "check_points")
        if not self.methods or not all(isinstance(m, str) and m.strip() for m in self.methods):
            raise InputError(f"methods = {list(self.methods)!r}: expected method names")
        check_number(self.tolerance_mm, "tolerance_mm", "tolerance_mm")  # its declared range
        if self.nominal not in NOMINALS:
            raise InputError(f"nominal = {self.nominal!r}: expected one of {', '.join(NOMINALS)}")
        check_number(self.step, "step", "step")
        check_number(self.horizon, "horizon", "horizon")
        friction = FrictionMode.parse(self.friction)
        if self.friction_vs is not None:
            check_number(self.friction_vs, "friction_vs", "friction.v_s")
            if not friction.coulomb:
                raise InputError(
                    f"friction.v_s = {self.friction_vs!r} with friction mode {self.friction!r}: "
                    "it would be ignored (it shapes the Coulomb term of modes coulomb and full)"
                )
        if self.delay != 0:
            check_number(self.delay, "delay", "delay.seconds")
        if self.delay_mode not in STUDY_DELAY_MODES:
            raise InputError(
                f"delay.mode = {self.delay_mode!r}: expected one of {', '.join(STUDY_DELAY_MODES)}"
            )
        if sorted(self.parameters) != sorted(GROUPS):
            raise InputError(f"parameters: expected the groups {', '.join(GROUPS)}")
        if self.sample_rate is not None:
            check_number(self.sample_rate, "sample_rate", "sampling.rate_hz")
            if self.delay != 0:
                raise InputError(
                    f"sampling.rate_hz = {self.sample_rate:g} with delay.seconds = "
                    f"{self.delay:g}: a sampled-data study has no delay of its own to add "
                    "(the sampling is the delay); give one or the other"
                )
        if self.discretization not in DISCRETIZATIONS:
            raise InputError(
                f"sampling.discretization = {self.discretization!r}: expected one of "
                f"{', '.join(DISCRETIZATIONS)}"
            )
        unknown = sorted({k for k, _v in self.realism} - set(REALISM_KEYS))
        if unknown:
            raise InputError(f"realism: unknown key(s) {', '.join(unknown)}")
        if self.realism and self.sample_rate is None:
            raise InputError(
                "realism: actuators and sensors model the digital controller: give its rate "
                "(sampling.rate_hz, montecarlo --sample-rate HZ)"
            )

    def to_json(self) -> dict:
        """The study as the ``[montecarlo]`` table (JSON- and TOML-ready)."""
        return {
            "samples": self.samples,
            "seed": self.seed,
            "methods": list(self.methods),
            "tolerance_mm": self.tolerance_mm,
            "nominal": self.nominal,
            "step": self.step,
            "horizon": self.horizon,
            "check_points": self.check_points,
            "payload": {
                "mass": self.payload_mass.to_json(),
                "position": self.payload_position.to_json(),
            },
            "parameters": {g: self.parameters[g].to_json() for g in GROUPS},
            "friction": {
                "mode": self.friction,
                "spread": self.friction_spread.to_json(),
                **({} if self.friction_vs is None else {"v_s": self.friction_vs}),
            },
            "delay": {"seconds": self.delay, "mode": self.delay_mode},
            **(
                {}
                if self.sample_rate is None
                else {
                    "sampling": {
                        "rate_hz": self.sample_rate,
                        "discretization": self.discretization,
                    }
                }
            ),
            **(
                {"realism": {k: list(v) if isinstance(v, tuple) else v for k, v in self.realism}}
                if self.realism
                else {}
            ),
        }


def parse_study(data: dict, where: str) -> Study:
    """A :class:`Study` from a TOML document with a ``[montecarlo]`` table."""
    extra = sorted(set(data) - {"montecarlo"})
    if extra:
        raise InputError(
            f"{where}: unknown top-level key(s) {', '.join(extra)} (known: montecarlo)"
        )
    if "montecarlo" not in data:
        raise InputError(f"{where}: missing table [montecarlo]")
    mc = _table(data["montecarlo"], f"{where}: montecarlo", KNOWN["montecarlo"])
    lab = f"{where}: montecarlo"
    d = Study()
    pay = _table(mc.get("payload", {}), f"{lab}.payload", KNOWN["payload"])
    par = _table(mc.get("parameters", {}), f"{lab}.parameters", KNOWN["parameters"])
    fr = _table(mc.get("friction", {}), f"{lab}.friction", KNOWN["friction"])
    dl = _table(mc.get("delay", {}), f"{lab}.delay", KNOWN["delay"])
    methods = mc.get("methods", list(d.methods))
    if not isinstance(methods, list) or not all(isinstance(m, str) for m in methods):
        raise InputError(f"{lab}.methods = {methods!r}: expected a list of method names")
    mass = pay.get("mass", d.payload_mass.to_json())
    position = pay.get("position", d.payload_position.to_json())
    mode = fr.get("mode", "none")
    delay_mode = dl.get("mode", "model")
    sp = _table(mc.get("sampling", {}), f"{lab}.sampling", KNOWN["sampling"])
    re_ = _table(mc.get("realism", {}), f"{lab}.realism", KNOWN["realism"])
    return Study(
        samples=check_number(mc.get("samples", d.samples), "mc_samples", f"{lab}.samples"),
        seed=check_number(mc.get("seed", d.seed), "seed", f"{lab}.seed"),
        methods=tuple(methods),
        tolerance_mm=_number(
            mc.get("tolerance_mm", d.tolerance_mm), f"{lab}.tolerance_mm", 0.0, 1e6, low_open=True
        ),
        nominal=_choice(mc.get("nominal", d.nominal), f"{lab}.nominal", NOMINALS),
        step=check_number(mc.get("step", d.step), "step", f"{lab}.step"),
        horizon=check_number(mc.get("horizon", d.horizon), "horizon", f"{lab}.horizon"),
        check_points=check_number(
            mc.get("check_points", d.check_points), "check_points", f"{lab}.check_points"
        ),
        payload_mass=parse_value(mass, f"{lab}.payload.mass", 1, "payload", nonnegative=True),
        payload_position=parse_value(position, f"{lab}.payload.position", 3, "payload_offset"),
        parameters={
            g: parse_factor(par.get(g, d.parameters[g].to_json()), f"{lab}.parameters.{g}")
            for g in GROUPS
        },
        friction=check_mode(mode, f"{lab}.friction.mode"),
        friction_spread=parse_factor(
            fr.get("spread", d.friction_spread.to_json()), f"{lab}.friction.spread"
        ),
        friction_vs=None
        if fr.get("v_s") is None
        else check_number(fr["v_s"], "friction_vs", f"{lab}.friction.v_s"),
        delay=_delay(dl.get("seconds", 0.0), f"{lab}.delay.seconds"),
        delay_mode=_choice(delay_mode, f"{lab}.delay.mode", STUDY_DELAY_MODES),
        sample_rate=None
        if sp.get("rate_hz") is None
        else check_number(sp["rate_hz"], "sample_rate", f"{lab}.sampling.rate_hz"),
        discretization=_choice(
            sp.get("discretization", "euler"), f"{lab}.sampling.discretization", DISCRETIZATIONS
        ),
        realism=realism_items(re_, f"{lab}.realism"),
        source=where,
    )


def realism_items(table: dict, label: str) -> tuple:
    """``[montecarlo.realism]`` as sorted (key, value) pairs, each value's type checked (its
    range is checked against the arm by :func:`~acm_design.simulation.realism.realism_for`)."""
    out = []
    for key in sorted(table):
        value = table[key]
        if key in ("torque_limit", "torque_rate"):
            if key == "torque_limit" and value == "effort":
                out.append((key, value))
                continue
            values = list(value) if isinstance(value, (list, tuple)) else [value]
            if not values or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
            ):
                raise InputError(f"{label}.{key} = {value!r}: expected N m (one or per joint)")
            out.append((key, tuple(float(v) for v in values)))
        elif key == "anti_windup":
            out.append((key, _choice(value, f"{label}.{key}", ("hold", "none"))))
        elif key == "encoder_side":
            out.append((key, _choice(value, f"{label}.{key}", ("motor", "joint"))))
        elif key == "encoder_counts":
            out.append((key, check_number(value, "encoder_counts", f"{label}.{key}")))
        else:
            limit = {"velocity_cutoff_hz": "velocity_cutoff"}.get(key, key)
            out.append((key, float(check_number(value, limit, f"{label}.{key}"))))
    return tuple(out)


def _choice(value, label: str, known) -> str:
    if not isinstance(value, str) or value not in known:
        raise InputError(f"{label} = {value!r}: expected one of {', '.join(known)}")
    return value


def _delay(value, label: str) -> float:
    if isinstance(value, (int, float)) and not isinstance(value, bool) and value == 0:
        return 0.0
    return check_number(value, "delay", label)


def study_path(name_or_path: str | Path = "montecarlo") -> Path:
    """A shipped study (``models/<name>.toml``) or a TOML file path."""
    text = str(name_or_path)
    if not text.strip():
        raise InputError("--study: empty file name")
    path = Path(text)
    if path.suffix == ".toml" or "/" in text or path.exists():
        if not path.is_file():
            raise InputError(f"--study = {text!r}: not an existing TOML file")
        return path
    shipped = models_dir() / f"{text}.toml"
    if not shipped.is_file():
        raise InputError(f"--study = {text!r}: no shipped study of that name (give a .toml path)")
    return shipped


def load_study(name_or_path: str | Path = "montecarlo") -> Study:
    """Read and validate a study file (default: the shipped ``models/montecarlo.toml``)."""
    path = study_path(name_or_path)
    return parse_study(read_toml(path), path.name)


def study_with(study: Study, **changes) -> Study:
    """``study`` with fields replaced (None keeps one); checked like the file."""
    given = {k: v for k, v in changes.items() if v is not None}
    if not given:
        return study
    return replace(study, **given, source=f"{study.source} + command line")
