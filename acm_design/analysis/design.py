"""Design settings: gains of the compensator and parameters of the adaptive law.

Frozen dataclasses with validation; their defaults live in one data file,
``models/paper_experiments.toml`` (see :func:`load_design`).  Names map to the
paper as follows:

=================  ==========================================================
``kp``, ``kv``     K_p, K_v of (3.9), (3.11) (positive definite)
``filter_pole``    alpha of the filter (3.11) -- not alpha(t, x) of (2.8)
``beta, gamma``    beta, gamma of (3.9)
``eps``            epsilon of (2.9) (> 0)
``leakage``        lambda of the adaptive law (2.7) (> 0) -- not Lambda's entries
``L``              adaptation gain L of (2.7) (positive definite)
``Q``              right-hand side of the Lyapunov equation (2.5) (positive
                   definite; the paper does not state it: identity by default)
``theta0``         initial estimate theta_hat(t0) of (2.7)
=================  ==========================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from acm_design.analysis.experiments_file import read_experiments, renamed
from acm_design.analysis.uncertainty import P_THETA
from acm_design.errors import InputError
from acm_design.limits import check_entries, check_number
from acm_design.model.arm_files import load_arm
from acm_design.model.data_files import beside
from acm_design.model.robot import RobotModel, check_same_joints, load_model
from acm_design.model.trajectory_limits import check_reference
from acm_design.model.urdf import locked_text, parse_locked
from acm_design.options import DESIGN_FIELDS, DESIGN_SOURCES, design_field


def as_matrix(value, n: int, name: str, limit: str | None = None) -> np.ndarray:
    """A scalar (times I), a length-n list (diagonal) or an n x n matrix, as n x n.

    Parameters
    ----------
    value : number, list or list of rows
        The matrix as a user writes it.
    n : int
        Size.
    name : str
        How the field is named in messages.
    limit : str, optional
        Key of :data:`acm_design.limits.RANGES` its entries must lie in.

    Raises
    ------
    InputError
        If the value has another shape, non-numeric or non-finite entries, or
        entries outside the range.
    """
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        value = value.tolist()  # a NumPy matrix from the Python API, checked like a list
    if isinstance(value, (str, bool, dict)) or _has_non_number(value):
        raise InputError(f"{name} = {value!r}: expected a number, a list or a matrix of numbers")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} = {value!r}: expected a number, a list or a matrix") from None
    if arr.ndim == 0:
        arr = arr * np.eye(n)
    elif arr.ndim == 1 and arr.size == n:
        arr = np.diag(arr)
    elif arr.shape != (n, n):
        raise InputError(
            f"{name} = {np.asarray(value).tolist()}: expected a scalar, {n} diagonal entries "
            f"or an {n}x{n} matrix"
        )
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} = {arr.tolist()}: entries must be finite")
    if limit is not None:
        check_entries(arr, limit, name)
    return arr


def _has_non_number(value) -> bool:
    """Whether a (nested) list holds anything but ints and floats (bools and strings count)."""
    if isinstance(value, (list, tuple)):
        return any(_has_non_number(v) for v in value)
    return isinstance(value, (bool, str, dict)) or not isinstance(value, (int, float, np.number))


def is_diagonal(mat: np.ndarray) -> bool:
    """Whether every off-diagonal entry of a square matrix is exactly zero."""
    mat = np.asarray(mat)
    return not np.count_nonzero(mat - np.diag(np.diag(mat)))


SPD_FLOOR = 1e-9  # smallest eigenvalue of a positive-definite design matrix, relative


def check_spd(mat: np.ndarray, name: str, why: str) -> None:
    """Raise a one-line InputError unless ``mat`` is symmetric positive definite."""
    if not np.allclose(mat, mat.T, rtol=1e-12, atol=1e-12):
        raise InputError(f"{name} = {mat.tolist()}: must be symmetric ({why})")
    eig = np.linalg.eigvalsh(0.5 * (mat + mat.T))
    if eig.min() <= 0:
        raise InputError(
            f"{name} has eigenvalue {eig.min():.6g}: must be positive definite ({why})"
        )
    if eig.min() < SPD_FLOOR * max(1.0, eig.max()):
        raise InputError(
            f"{name} has eigenvalue {eig.min():.6g}: too close to singular for the bounds of "
            f"Theorem 2.1 (at least {SPD_FLOOR:g} x max(1, largest eigenvalue); {why})"
        )


def matrix_text(mat: np.ndarray) -> str:
    """Compact text of a matrix: 'a I', 'diag(...)' or the rows."""
    n = mat.shape[0]
    if np.allclose(mat, mat[0, 0] * np.eye(n), rtol=0, atol=0):
        return f"{mat[0, 0]:g} I"
    if is_diagonal(mat):
        return "diag(" + ", ".join(f"{x:g}" for x in np.diag(mat)) + ")"
    return str(mat.tolist())


@dataclass(frozen=True)
class Gains:
    """Gains of the linear compensator (3.9) and the filter (3.11).

    Attributes
    ----------
    kp, kv : ndarray (n, n)
        K_p and K_v (positive definite).
    filter_pole : float
        alpha of (3.11), >= 0.
    beta, gamma : float
        beta and gamma of (3.9), >= 0.
    """

    kp: np.ndarray
    kv: np.ndarray
    filter_pole: float
    beta: float
    gamma: float

    def __post_init__(self):
        for name in ("filter_pole", "beta", "gamma"):
            object.__setattr__(self, name, check_number(getattr(self, name), name))
        kp, kv = np.asarray(self.kp, float), np.asarray(self.kv, float)
        if kp.shape != kv.shape or kp.ndim != 2 or kp.shape[0] != kp.shape[1]:
            raise InputError(f"Kp {kp.shape} and Kv {kv.shape}: expected two n x n matrices")
        check_entries(kp, "kp", "Kp")
        check_entries(kv, "kv", "Kv")
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "kv", kv)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.kp.shape[0]

    @classmethod
    def from_lambda(cls, Lambda, n: int, filter_pole: float, beta: float, gamma: float) -> Gains:
        """Theorem 3.1: K_v = 2 Lambda, K_p = Lambda^2 with Lambda = diag(lambda_i) > 0."""
        lam = as_matrix(Lambda, n, "Lambda")
        if is_diagonal(lam):
            for x in np.diag(lam):
                check_number(float(x), "Lambda", "Lambda entry")
        if not is_diagonal(lam) or np.diag(lam).min() <= 0:
            raise InputError(
                f"Lambda = {lam.tolist()}: must be diagonal with positive entries (Theorem 3.1)"
            )
        return cls(kp=lam @ lam, kv=2 * lam, filter_pole=filter_pole, beta=beta, gamma=gamma)

    def check_positive_definite(self) -> None:
        """K_p and K_v positive definite, as (3.11) requires."""
        check_spd(self.kp, "Kp", "(3.11): K_p positive definite")
        check_spd(self.kv, "Kv", "(3.11): K_v positive definite")

    def describe(self) -> dict:
        """Human-readable summary of the gains."""
        return {
            "Kp": matrix_text(self.kp),
            "Kv": matrix_text(self.kv),
            "filter_pole (alpha)": self.filter_pole,
            "beta": self.beta,
            "gamma": self.gamma,
        }


@dataclass(frozen=True)
class AdaptiveParameters:
    """Design parameters of the adaptive law (2.6)-(2.10) and of (2.5).

    Attributes
    ----------
    eps : float
        epsilon of (2.9), > 0.
    leakage : float
        lambda of (2.7), > 0.
    L : ndarray (p, p)
        Adaptation gain of (2.7), symmetric positive definite.
    Q : ndarray (3n, 3n)
        Right-hand side of (2.5), symmetric positive definite.
    theta0 : ndarray (p,)
        theta_hat(t0) of (2.7).
    name : str
        Label of the design set ("*", "+", "#" or "custom").
    """

    eps: float
    leakage: float
    L: np.ndarray
    Q: np.ndarray
    theta0: np.ndarray = field(default_factory=lambda: np.zeros(3))
    name: str = "custom"

    def __post_init__(self):
        object.__setattr__(self, "eps", check_number(self.eps, "eps"))
        object.__setattr__(self, "leakage", check_number(self.leakage, "leakage"))
        L = check_entries(self.L, "L")
        if L.ndim != 2 or L.shape[0] != L.shape[1]:
            raise InputError(f"L has shape {L.shape}: expected a square matrix")
        check_spd(L, "L", "(2.7): L is a positive-definite design matrix")
        Q = check_entries(self.Q, "Q")
        if Q.ndim != 2 or Q.shape[0] != Q.shape[1]:
            raise InputError(f"Q has shape {Q.shape}: expected a square matrix")
        check_spd(Q, "Q", "(2.5): Q must be positive definite")
        theta0 = np.asarray(self.theta0, float).reshape(-1)
        if theta0.size != L.shape[0]:
            raise InputError(
                f"theta0 = {theta0.tolist()}: expected {L.shape[0]} numbers (p of Lemma 3.2)"
            )
        check_entries(theta0, "theta0")
        object.__setattr__(self, "L", L)
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "theta0", theta0)

    def describe(self) -> dict:
        """Human-readable summary."""
        return {
            "design set": self.name,
            "eps": self.eps,
            "leakage (lambda)": self.leakage,
            "L": matrix_text(self.L),
            "Q": matrix_text(self.Q),
            "theta0": self.theta0.tolist(),
        }


BOXES = design_field("box").choices  # the declared choices (acm_design.options)
DESIGN_SET = DESIGN_SOURCES[2]  # the design set's declaration (its fallback: "*")


def _numbers_of(settings) -> list[str]:
    """The fields of a settings dataclass declared as numbers (checked against their ranges)."""
    return [
        f.name
        for f in fields(settings)
        if f.name in OVERRIDES and design_field(f.name).kind in ("float", "int")
    ]


THETA_SIZE = P_THETA  # p of Lemma 3.2 (theta, phi of (3.21))


@dataclass(frozen=True)
class AnalysisSettings:
    """How the uncertainty of the analysed environment is set up and searched.

    Attributes
    ----------
    payload : float
        Payload of the true arm [kg] (the designer's nominal model has none).
    digits : int or None
        Significant digits of the nominal model's rounding (None: exact).
    box : str
        ``"trajectory"`` or ``"joint_limits"``.
    box_margin_deg : float
        Margin around the trajectory's box [deg].
    search_samples : int
        Dense samples of each worst-case search.
    refine_starts : int
        IPOPT refinements from the best samples.
    seed : int
        Seed of the sampling (results are deterministic).
    """

    payload: float
    digits: int | None
    box: str
    box_margin_deg: float
    search_samples: int
    refine_starts: int
    seed: int

    def __post_init__(self):
        if self.digits is not None:
            object.__setattr__(self, "digits", check_number(self.digits, "digits"))
        if self.box not in BOXES:
            raise InputError(f"box = {self.box!r}: expected one of {', '.join(BOXES)}")
        for name in _numbers_of(self):
            object.__setattr__(self, name, check_number(getattr(self, name), name))


@dataclass(frozen=True)
class Design:
    """Everything the analysis needs: gains, adaptive parameters, settings, data names.

    ``model`` and ``trajectory`` name the arm's (the designer's) and the
    reference's files; ``locked`` the arm's URDF joints held fixed
    (``"name=value,..."``, rad or m; empty for none); ``true_model`` the file of
    the simulated arm when it is not the designer's (empty: the same);
    ``source`` the experiments file.
    """

    gains: Gains
    adaptive: AdaptiveParameters
    settings: AnalysisSettings
    model: str
    trajectory: str
    source: str
    locked: str = ""
    true_model: str = ""

    def true_arm(self) -> RobotModel:
        """The simulated arm of this design, its designer's model attached.

        :attr:`model` with its URDF joints :attr:`locked` held fixed; with a
        :attr:`true_model`, that file's arm (the same joints locked) whose
        :meth:`~acm_design.model.robot.RobotModel.nominal` is :attr:`model`'s
        (the uncertainty of (3.3) is their difference, plus the environment's
        payload and rounding).
        """
        locked = parse_locked(self.locked)
        arm = load_model(self.model, locked=locked)
        if not self.true_model:
            return arm
        return load_model(self.true_model, locked=locked).with_nominal(arm.arm, OPTION["true_arm"])


#: the experiments file's keys that name the task's files
TASK_KEYS = ("model", "true_model", "trajectory")
#: the keywords of load_design: every design field by name (acm_design.options.DESIGN_FIELDS)
OVERRIDES = tuple(o.name for o in DESIGN_FIELDS)
#: how messages name each override: its flag, or its name for a file-only field
OPTION = {o.name: o.flag or o.name for o in DESIGN_FIELDS}


def digits_value(value, label: str) -> int | None:
    """``None``/``"none"``/``"exact"`` (true parameters) or a whole number in range."""
    if value is None or (isinstance(value, str) and value.strip().lower() in ("none", "exact")):
        return None
    if isinstance(value, str):
        try:
            value = float(value) if any(c in value for c in ".eE") else int(value)
        except ValueError:
            raise InputError(f"{label} = {value!r}: expected a whole number or 'none'") from None
    return check_number(value, "digits", label)


class _Sources:
    """Where each design field comes from: the overrides, else the file's table, else the
    declared fallback (:attr:`acm_design.options.Option.fallback`); with the label that
    names it in messages (``--kp``, ``paper_experiments.toml: gains.kp``)."""

    def __init__(self, overrides: dict, where: str):
        self.overrides = overrides
        self.where = where

    def value(self, table: dict, name: str, twhere: str):
        """(value, label) of the field ``name`` read from ``table`` (or an override)."""
        if name in self.overrides:
            return self.overrides[name], OPTION[name]
        if name in table:
            return table[name], f"{twhere}.{name}"
        fallback = design_field(name).fallback
        if fallback is None:
            raise InputError(f"{twhere}: missing field '{name}'")
        return fallback, f"{twhere}.{name} (default)"


def field_value(option, value, label: str, sizes: dict):
    """A design field's value checked by its declaration: kind, size and range.

    Parameters
    ----------
    option : Option
        The field's declaration (:data:`acm_design.options.DESIGN_FIELDS`).
    value : object
        As a file, an option or the API gives it.
    label : str
        How messages name it (``--kp``, ``paper_experiments.toml: gains.kp``).
    sizes : dict
        ``{"n": joints, "p": estimated parameters, "3n": error states}``.
    """
    if option.kind == "matrix":
        return as_matrix(value, sizes[option.size], label, limit=option.range_key)
    if option.kind == "vector":
        if isinstance(value, (str, bool, dict)) or _has_non_number(value):
            raise InputError(f"{label} = {value!r}: expected a list of numbers")
        arr = check_entries(np.atleast_1d(np.asarray(value, float)), option.range_key, label)
        if arr.ndim != 1 or arr.size != sizes[option.size]:
            raise InputError(
                f"{label} = {value!r}: expected {sizes[option.size]} numbers ({option.symbol})"
            )
        return arr
    if option.kind == "whole_or_none":
        return digits_value(value, label)
    if option.kind == "choice":
        if value not in option.choices:
            raise InputError(f"{label} = {value!r}: expected one of {', '.join(option.choices)}")
        return value
    return check_number(value, option.range_key, label)


def _part(cls, src: _Sources, tables: dict, sizes: dict, skip=()) -> dict:
    """The declared design fields of one of the Design's dataclasses, read and checked.

    ``tables`` maps an :attr:`~acm_design.options.Option.table` to (the file's
    table, its name in messages); every field of ``cls`` that is a declared
    design field comes from there (or an override, or its fallback).
    """
    out = {}
    for f in fields(cls):
        if f.name in OVERRIDES and f.name not in skip:
            option = design_field(f.name)
            table, twhere = tables[option.table]
            value, label = src.value(table, f.name, twhere)
            out[f.name] = field_value(option, value, label, sizes)
    return out


def _gains(data: dict, src: _Sources, sizes: dict) -> Gains:
    """Gains of (3.9)-(3.11) from ``[gains]``, ``--kp``/``--kv`` or ``--Lambda`` (Theorem 3.1)."""
    tables = {"gains": (data["gains"], f"{src.where}: gains")}
    if "Lambda" in src.overrides:
        if "kp" in src.overrides or "kv" in src.overrides:
            raise InputError(
                "--Lambda sets Kv = 2 Lambda and Kp = Lambda^2: do not also give --kp/--kv"
            )
        rest = _part(Gains, src, tables, sizes, skip=("kp", "kv"))
        return Gains.from_lambda(src.overrides["Lambda"], sizes["n"], **rest)
    return Gains(**_part(Gains, src, tables, sizes))


def _design_set(data: dict, design_set: str | None, where: str) -> tuple[str, dict]:
    """(name, table) of the chosen design set of Table 1 (``*``, ``+``, ``#``)."""
    a = data["analysis"]
    set_name = design_set if design_set is not None else a.get("design_set", DESIGN_SET.fallback)
    if not isinstance(set_name, str):
        raise InputError(f"{where}: analysis.design_set = {set_name!r}: expected a name (text)")
    sets = data["design_sets"]
    if set_name not in sets:
        known = ", ".join(repr(k) for k in sets)
        raise InputError(f"design set {set_name!r} unknown (known: {known})")
    return set_name, sets[set_name]


def _adaptive(data: dict, src: _Sources, sizes: dict, design_set: str | None):
    """epsilon, lambda, L of (2.7)-(2.9) from the design set, Q of (2.5), theta_hat(t0)."""
    set_name, ds = _design_set(data, design_set, src.where)
    tables = {
        "design_sets": (ds, f"{src.where}: design_sets.{set_name}"),
        "analysis": (data["analysis"], f"{src.where}: analysis"),
    }
    custom = any(k in src.overrides for k in OVERRIDES if design_field(k).table == "design_sets")
    return AdaptiveParameters(
        **_part(AdaptiveParameters, src, tables, sizes),
        name=f"{set_name} (modified)" if custom else set_name,
    )


def _settings(data: dict, src: _Sources, sizes: dict) -> AnalysisSettings:
    """The analysed environment (payload, rounding) and the worst-case searches' settings."""
    tables = {"analysis": (data["analysis"], f"{src.where}: analysis")}
    return AnalysisSettings(**_part(AnalysisSettings, src, tables, sizes))


def load_design(
    name_or_path: str | Path = "paper_experiments",
    n: int | None = None,
    design_set: str | None = None,
    **overrides,
) -> Design:
    """The paper's design from the experiments file, with optional overrides.

    Every field is validated (type, shape, finiteness, sign, its declared range
    in :data:`acm_design.limits.RANGES`) before anything is computed; a message
    names the file's field (``paper_experiments.toml: gains.kp``) or the option
    (``--kp``) that is wrong.

    Parameters
    ----------
    name_or_path : str or Path
        Experiments file.
    n : int, optional
        Number of joints (default: the driven joints of the file's ``model``).
    design_set : str, optional
        ``"*"``, ``"+"`` or ``"#"`` (default: the file's ``analysis.design_set``).
    **overrides
        Any design field of :data:`acm_design.options.DESIGN_FIELDS` by name
        (``kp, kv, Lambda, filter_pole, beta, gamma, eps, leakage, L, Q, theta0,
        payload, digits, box, box_margin_deg, search_samples, refine_starts,
        seed``); None means "keep the file's value".
    """
    data, path = read_experiments(name_or_path)
    ov = renamed({k: v for k, v in overrides.items() if v is not None}, "load_design")
    unknown = sorted(set(ov) - set(OVERRIDES))
    if unknown:
        raise InputError(
            f"unknown design option(s): {', '.join(unknown)} (known: {', '.join(OVERRIDES)})"
        )
    src = _Sources(ov, path.name)
    # the experiments file's own files: beside it first (as a design file's)
    data = {k: beside(path.parent, v) if k in TASK_KEYS else v for k, v in data.items()}
    model = _file_name(ov, "arm", data.get("model", "puma560"), f"{path.name}: model")
    trajectory = _file_name(
        ov, "reference", data.get("trajectory", "paper_trajectory"), f"{path.name}: trajectory"
    )
    locked = locked_text(parse_locked(ov.get("locked", data.get("locked", "")), OPTION["locked"]))
    arm = load_arm(model, parse_locked(locked))
    true_model = _true_model(ov, data, path, arm, locked)
    if n is None:  # the joint count comes from the arm
        n = len(arm.active)
    sizes = {"n": n, "p": THETA_SIZE, "3n": 3 * n}  # matrix and vector sizes (Option.size)
    return Design(
        gains=_gains(data, src, sizes),
        adaptive=_adaptive(data, src, sizes, design_set),
        settings=_settings(data, src, sizes),
        model=model,
        trajectory=trajectory,
        locked=locked,
        true_model=true_model,
        source=str(path),
    )


def _true_model(overrides: dict, data: dict, path: Path, arm, locked: str) -> str:
    """The true arm's file (``--true-arm``, else the experiments file's ``true_model``; empty:
    the arm itself), checked now against the designer's arm: the same joints and geometry."""
    given = "true_arm" in overrides
    value = overrides["true_arm"] if given else data.get("true_model", "")
    label = OPTION["true_arm"] if given else f"{path.name}: true_model"
    if not isinstance(value, str) or (given and not value.strip()):
        raise InputError(f"{label} = {value!r}: expected a model file's name or path")
    if value.strip():
        check_same_joints(load_arm(value.strip(), parse_locked(locked)), arm, label)
    return value.strip()


def _file_name(overrides: dict, name: str, default, label: str) -> str:
    """The arm's or the trajectory's file: the option's (``--arm``), else the experiments
    file's (a name or a path; whether it exists is checked where it is loaded)."""
    value = overrides.get(name, default)
    label = OPTION[name] if name in overrides else label
    if not isinstance(value, str) or not value.strip():
        raise InputError(f"{label} = {value!r}: expected a file's name or path")
    return value


def check_dimensions(design: Design, model, trajectory) -> None:
    """The arm, the trajectory and the gains must agree on the number of joints n."""
    n = model.n
    if trajectory.n != n:
        raise InputError(
            f"{Path(str(trajectory.source)).name}: the trajectory has {trajectory.n} joints, "
            f"the model {Path(model.arm.path).name} has {n} driven joints "
            f"(give a reference for {n} joints: --reference)"
        )
    if design.gains.n != n:
        raise InputError(
            f"{Path(design.source).name}: the gains are {design.gains.n}x{design.gains.n}, "
            f"the model {Path(model.arm.path).name} has {n} driven joints"
        )


def check_task(design: Design, model, trajectory) -> None:
    """:func:`check_dimensions`, then the reference within the arm's limits.

    The limits (:func:`acm_design.model.trajectory_limits.check_reference`) are
    checked on the arm carrying the design's payload: the heaviest arm the
    simulations follow the reference with.
    """
    check_dimensions(design, model, trajectory)
    payload = design.settings.payload
    loaded = model.with_payload(payload) if payload else model
    check_reference(loaded, trajectory, Path(str(trajectory.source)).name)


def load_design_options(name_or_path, options: dict) -> Design:
    """:func:`load_design` with every option in one dict (``design_set`` among them)."""
    rest = dict(options)
    design_set = rest.pop("design_set", None)
    return load_design(name_or_path, design_set=design_set, **rest)
