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

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from acm_design.errors import InputError
from acm_design.params import model_path, read_toml


def as_matrix(value, n: int, name: str) -> np.ndarray:
    """A scalar (times I), a length-n list (diagonal) or an n x n matrix, as n x n.

    Raises
    ------
    InputError
        If the value has another shape or non-finite entries.
    """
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
    return arr


def is_diagonal(mat: np.ndarray) -> bool:
    """Whether every off-diagonal entry of a square matrix is exactly zero."""
    mat = np.asarray(mat)
    return not np.count_nonzero(mat - np.diag(np.diag(mat)))


def check_spd(mat: np.ndarray, name: str, why: str) -> None:
    """Raise a one-line InputError unless ``mat`` is symmetric positive definite."""
    if not np.allclose(mat, mat.T, rtol=1e-12, atol=1e-12):
        raise InputError(f"{name} = {mat.tolist()}: must be symmetric ({why})")
    eig = np.linalg.eigvalsh(0.5 * (mat + mat.T))
    if eig.min() <= 0:
        raise InputError(
            f"{name} has eigenvalue {eig.min():.6g}: must be positive definite ({why})"
        )


def _short(mat: np.ndarray) -> str:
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
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise InputError(
                    f"{name} = {value!r}: must be >= 0 ((3.9)-(3.11): alpha, beta, gamma in R+)"
                )
        kp, kv = np.asarray(self.kp, float), np.asarray(self.kv, float)
        if kp.shape != kv.shape or kp.ndim != 2 or kp.shape[0] != kp.shape[1]:
            raise InputError(f"Kp {kp.shape} and Kv {kv.shape}: expected two n x n matrices")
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
            "Kp": _short(self.kp),
            "Kv": _short(self.kv),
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
        if not np.isfinite(self.eps) or self.eps <= 0:
            raise InputError(
                f"eps = {self.eps!r}: must be > 0 (epsilon of (2.9) is a positive design parameter)"
            )
        if not np.isfinite(self.leakage) or self.leakage <= 0:
            raise InputError(
                f"leakage = {self.leakage!r}: must be > 0 "
                "(lambda of (2.7) is a positive design parameter)"
            )
        L = np.asarray(self.L, float)
        check_spd(L, "L", "(2.7): L is a positive-definite design matrix")
        Q = np.asarray(self.Q, float)
        check_spd(Q, "Q", "(2.5): Q must be positive definite")
        theta0 = np.asarray(self.theta0, float).reshape(-1)
        if theta0.size != L.shape[0] or not np.all(np.isfinite(theta0)):
            raise InputError(f"theta0 = {theta0.tolist()}: expected {L.shape[0]} finite numbers")
        object.__setattr__(self, "L", L)
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "theta0", theta0)

    def describe(self) -> dict:
        """Human-readable summary."""
        return {
            "design set": self.name,
            "eps": self.eps,
            "leakage (lambda)": self.leakage,
            "L": _short(self.L),
            "Q": _short(self.Q),
            "theta0": self.theta0.tolist(),
        }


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
    samples : int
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
    samples: int
    refine_starts: int
    seed: int

    def __post_init__(self):
        if not np.isfinite(self.payload) or self.payload < 0:
            raise InputError(f"payload = {self.payload!r} kg: must be >= 0")
        if self.digits is not None and (isinstance(self.digits, bool) or self.digits < 1):
            raise InputError(
                f"digits = {self.digits!r}: the number of significant digits must be >= 1"
            )
        if self.box not in ("trajectory", "joint_limits"):
            raise InputError(f"box = {self.box!r}: expected 'trajectory' or 'joint_limits'")
        if not np.isfinite(self.box_margin_deg) or self.box_margin_deg < 0:
            raise InputError(f"box_margin_deg = {self.box_margin_deg!r}: must be >= 0")
        if self.samples < 10:
            raise InputError(f"samples = {self.samples!r}: must be >= 10")
        if self.refine_starts < 0:
            raise InputError(f"refine_starts = {self.refine_starts!r}: must be >= 0")


@dataclass(frozen=True)
class Design:
    """Everything the analysis needs: gains, adaptive parameters, settings, data names."""

    gains: Gains
    adaptive: AdaptiveParameters
    settings: AnalysisSettings
    model: str
    trajectory: str
    source: str


def read_experiments(name_or_path: str | Path = "paper_experiments") -> tuple[dict, Path]:
    """Read the experiments file (``models/paper_experiments.toml`` by default)."""
    path = model_path(name_or_path)
    data = read_toml(path)
    for key in ("gains", "design_sets", "analysis"):
        if key not in data:
            raise InputError(f"{path.name}: missing table [{key}]")
    return data, path


def _digits(value) -> int | None:
    """``None``/``"none"``/``"exact"`` (true parameters) or a whole number."""
    if value is None or (isinstance(value, str) and value.lower() in ("none", "exact")):
        return None
    try:
        return int(value)
    except (TypeError, ValueError):
        raise InputError(f"digits = {value!r}: expected a whole number >= 1 or 'none'") from None


def _need(table: dict, key: str, where: str):
    if key not in table:
        raise InputError(f"{where}: missing field '{key}'")
    return table[key]


def load_design(
    name_or_path: str | Path = "paper_experiments",
    n: int = 3,
    design_set: str | None = None,
    **overrides,
) -> Design:
    """The paper's design from the experiments file, with optional overrides.

    Parameters
    ----------
    name_or_path : str or Path
        Experiments file.
    n : int
        Number of joints.
    design_set : str, optional
        ``"*"``, ``"+"`` or ``"#"`` (default: the file's ``analysis.design_set``).
    **overrides
        Any of ``kp, kv, Lambda, filter_pole, beta, gamma, eps, leakage, L, Q,
        theta0, payload, digits, box, box_margin_deg, samples, refine_starts,
        seed`` (None means "keep the file's value").
    """
    data, path = read_experiments(name_or_path)
    where = path.name
    ov = {k: v for k, v in overrides.items() if v is not None}
    unknown = set(ov) - {
        "kp",
        "kv",
        "Lambda",
        "filter_pole",
        "beta",
        "gamma",
        "eps",
        "leakage",
        "L",
        "Q",
        "theta0",
        "payload",
        "digits",
        "box",
        "box_margin_deg",
        "samples",
        "refine_starts",
        "seed",
    }
    if unknown:
        raise InputError(f"unknown design option(s): {', '.join(sorted(unknown))}")
    g = data["gains"]
    a = data["analysis"]
    gval = {k: ov.get(k, _need(g, k, f"{where}: gains")) for k in ("filter_pole", "beta", "gamma")}
    if "Lambda" in ov:
        if "kp" in ov or "kv" in ov:
            raise InputError(
                "--Lambda sets Kv = 2 Lambda and Kp = Lambda^2: do not also give --kp/--kv"
            )
        gains = Gains.from_lambda(ov["Lambda"], n, **gval)
    else:
        kp = as_matrix(ov.get("kp", _need(g, "kp", f"{where}: gains")), n, "Kp")
        kv = as_matrix(ov.get("kv", _need(g, "kv", f"{where}: gains")), n, "Kv")
        gains = Gains(kp=kp, kv=kv, **gval)

    set_name = design_set or a.get("design_set", "*")
    sets = data["design_sets"]
    if set_name not in sets:
        raise InputError(f"design set {set_name!r} unknown (known: {', '.join(sets)})")
    ds = sets[set_name]
    dwhere = f"{where}: design_sets.{set_name}"
    custom = any(k in ov for k in ("eps", "leakage", "L"))
    L_raw = ov.get("L", _need(ds, "L", dwhere))
    theta0 = np.asarray(ov.get("theta0", a.get("theta0", [0.0, 0.0, 0.0])), float)
    adaptive = AdaptiveParameters(
        eps=float(ov.get("eps", _need(ds, "eps", dwhere))),
        leakage=float(ov.get("leakage", _need(ds, "leakage", dwhere))),
        L=as_matrix(L_raw, theta0.size, "L"),
        Q=as_matrix(ov.get("Q", a.get("Q", 1.0)), 3 * n, "Q"),
        theta0=theta0,
        name=f"{set_name} (modified)" if custom else set_name,
    )
    digits = ov.get("digits", a.get("digits", 2))
    settings = AnalysisSettings(
        payload=float(ov.get("payload", a.get("payload", 5.0))),
        digits=_digits(digits),
        box=str(ov.get("box", a.get("box", "trajectory"))),
        box_margin_deg=float(ov.get("box_margin_deg", a.get("box_margin_deg", 5.0))),
        samples=int(ov.get("samples", a.get("samples", 10000))),
        refine_starts=int(ov.get("refine_starts", a.get("refine_starts", 6))),
        seed=int(ov.get("seed", a.get("seed", 1))),
    )
    return Design(
        gains=gains,
        adaptive=adaptive,
        settings=settings,
        model=str(data.get("model", "puma560")),
        trajectory=str(data.get("trajectory", "paper_trajectory")),
        source=str(path),
    )
