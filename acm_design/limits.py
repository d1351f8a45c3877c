"""Valid ranges of every number a user gives, checked before any computation.

One table, :data:`RANGES`, is the source of truth: the command-line options,
the experiments file and the Python API all validate through
:func:`check_number`, and the README's "Valid ranges" table lists the same
entries (a test keeps the two equal).  The ranges are wide -- well beyond any
sensible design of this arm -- and exist so that absurd values (1e308, a
29-digit rounding, a 10^9-step horizon) stop with one line naming the field
instead of an overflow deep inside a solver.

Memory: a simulation keeps every step's signals; :func:`check_memory` refuses
a run whose arrays would exceed :data:`MAX_BYTES` before anything is
allocated, naming the size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acm_design.errors import InputError

MAX_BYTES = 2 * 1024**3  # 2 GiB: the largest array set one command may allocate


@dataclass(frozen=True)
class Range:
    """A closed or half-open interval with a unit and a reason.

    Attributes
    ----------
    low, high : float
        Bounds.
    low_open : bool
        ``low`` itself is excluded (``(low, high]``).
    integer : bool
        Only whole numbers.
    unit : str
        Unit shown in messages (``"s"``, ``"kg"``).
    why : str
        The assumption or reason behind the bound, shown in messages.
    where : str
        The options and file fields it applies to (for the README).
    """

    low: float
    high: float
    low_open: bool = False
    integer: bool = False
    unit: str = ""
    why: str = ""
    where: str = ""

    def text(self) -> str:
        """The interval as text, e.g. ``(0, 1e+06]``."""
        return f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}]"


RANGES: dict[str, Range] = {
    # gains of the compensator (3.9)-(3.11): matrix entries
    "kp": Range(
        -1e6,
        1e6,
        why="entries of K_p; K_p must also be positive definite (3.11)",
        where="`--kp`, `gains.kp`",
    ),
    "kv": Range(
        -1e6,
        1e6,
        why="entries of K_v; K_v must also be positive definite (3.11)",
        where="`--kv`, `gains.kv`",
    ),
    "Lambda": Range(
        1e-6,
        1e3,
        low_open=False,
        why="Theorem 3.1: Lambda = diag(lambda_i), lambda_i > 0",
        where="`--Lambda`",
    ),
    "filter_pole": Range(
        0,
        1e4,
        why="alpha of the filter (3.11), alpha in R+",
        where="`--filter-pole`, `gains.filter_pole`",
    ),
    "beta": Range(0, 1e4, why="beta of (3.9), beta in R+", where="`--beta`, `gains.beta`"),
    "gamma": Range(0, 1e4, why="gamma of (3.9), gamma in R+", where="`--gamma`, `gains.gamma`"),
    # adaptive law (2.6)-(2.10) and the Lyapunov equation (2.5)
    "eps": Range(
        1e-9,
        1e6,
        low_open=False,
        why="epsilon of (2.9) is a positive design parameter",
        where="`--eps`, `design_sets.*.eps`",
    ),
    "leakage": Range(
        1e-9,
        1e6,
        low_open=False,
        why="lambda of (2.7) is a positive design parameter",
        where="`--leakage`, `design_sets.*.leakage`",
    ),
    "L": Range(
        -1e9,
        1e9,
        why="entries of L; L must also be positive definite (2.7)",
        where="`--L`, `design_sets.*.L`",
    ),
    "Q": Range(
        -1e9,
        1e9,
        why="entries of Q; Q must also be positive definite (2.5)",
        where="`--Q`, `analysis.Q`",
    ),
    "theta0": Range(-1e9, 1e9, why="theta_hat(t0) of (2.7)", where="`analysis.theta0` (3 entries)"),
    # baselines (experiments file, [methods.*])
    "sl_gain": Range(
        -1e4, 1e4, why="entries of Slotine-Li's Lambda, K_D", where="`methods.SL.Lambda`, `.KD`"
    ),
    "sl_adaptation": Range(
        0, 1e6, why="Slotine-Li's adaptation gain Gamma (x I)", where="`methods.SL.Gamma`"
    ),
    # environment and analysis
    "payload": Range(
        0,
        1e3,
        unit="kg",
        why="point-mass payload at the hand (3.2)",
        where="`--payload`, `analysis.payload`",
    ),
    "payload_offset": Range(
        -1,
        1,
        unit="m",
        why="payload offset from the hand point, hand frame",
        where="`montecarlo --payload-position`, `[montecarlo.payload] position`",
    ),
    "digits": Range(
        1,
        15,
        integer=True,
        why="significant digits of a float64 (1..15)",
        where="`--digits` (or `none`), `analysis.digits`",
    ),
    "box_margin_deg": Range(
        0,
        180,
        unit="deg",
        why="margin around the trajectory's box",
        where="`--box-margin`, `analysis.box_margin_deg`",
    ),
    "samples": Range(
        10,
        1e6,
        integer=True,
        why="dense samples per worst-case search",
        where="`--samples`, `analysis.samples`",
    ),
    "refine_starts": Range(
        0, 100, integer=True, why="IPOPT refinements per search", where="`analysis.refine_starts`"
    ),
    "seed": Range(
        0,
        2**63 - 1,
        integer=True,
        why="seed of the sampling",
        where="`analysis.seed`, `montecarlo --seed`, `[montecarlo] seed`",
    ),
    # Monte Carlo studies
    "mc_samples": Range(
        1,
        10_000_000,
        integer=True,
        why="drawn arms of a study",
        where="`montecarlo --samples`, `[montecarlo] samples`",
    ),
    "check_points": Range(
        1,
        1_000_000,
        integer=True,
        why="(q, u) points of the sampled assumption check",
        where="`[montecarlo] check_points`",
    ),
    "batch": Range(
        1,
        100_000,
        integer=True,
        why="runs per compiled call, samples per task",
        where="`montecarlo --batch`",
    ),
    "workers": Range(
        1,
        256,
        integer=True,
        why="threads of a compiled call, or Dask worker processes",
        where="`montecarlo --workers`",
    ),
    # states and times
    "q_deg": Range(
        -3600,
        3600,
        unit="deg",
        why="joint angle (ten turns either way)",
        where="`model --q`, trajectory `positions_deg`",
    ),
    "qdot_deg_s": Range(-1e5, 1e5, unit="deg/s", why="joint velocity", where="`model --qdot`"),
    "t": Range(-1e6, 1e6, unit="s", why="time", where="`trajectory --t`, trajectory `times`"),
    # simulation
    "step": Range(1e-6, 0.01, unit="s", why="RK4 step h", where="`--step`"),
    "horizon": Range(0, 1e4, low_open=True, unit="s", why="final time", where="`--horizon`"),
    "delay": Range(
        0,
        1,
        low_open=True,
        unit="s",
        why="computational delay T (Section 4: 0.05 s)",
        where="`--delay`, `delay.seconds`",
    ),
    "sample_rate": Range(
        0,
        1e6,
        low_open=True,
        unit="Hz",
        why="controller sampling rate; its period must be a whole number of steps h",
        where="`--sample-rate`",
    ),
    "friction_vs": Range(
        0,
        10,
        low_open=True,
        unit="rad/s",
        why="velocity scale v_s of the true arm's smooth Coulomb sign tanh(qdot / v_s)",
        where="`friction.v_s` (model file)",
    ),
    "repeats": Range(
        1, 1000, integer=True, why="timed runs per benchmark variant", where="`bench --repeats`"
    ),
}


def ranges_table() -> str:
    """The README's "Valid ranges" table (Markdown), generated from :data:`RANGES`."""
    lines = ["| option / file field | valid range | meaning |", "|---|---|---|"]
    for rng in RANGES.values():
        unit = f" {rng.unit}" if rng.unit else ""
        whole = ", whole numbers" if rng.integer else ""
        lines.append(f"| {rng.where} | {rng.text()}{unit}{whole} | {rng.why} |")
    return "\n".join(lines)


def check_number(value, name: str, label: str | None = None) -> float:
    """``value`` as a float (or int) inside ``RANGES[name]``, else a one-line InputError.

    Parameters
    ----------
    value : object
        What the user gave (a number; bools and strings are refused).
    name : str
        Key of :data:`RANGES`.
    label : str, optional
        How the field is named in the message (``"--kp"``,
        ``"paper_experiments.toml: gains.kp"``); default ``name``.
    """
    rng = RANGES[name]
    label = label or name
    unit = f" {rng.unit}" if rng.unit else ""
    if isinstance(value, (np.integer, np.floating)):
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        kind = "a whole number" if rng.integer else "a number"
        raise InputError(f"{label} = {value!r}: expected {kind}")
    if isinstance(value, float) and not math.isfinite(value):
        raise InputError(f"{label} = {value!r}: must be finite (no NaN or inf)")
    if rng.integer and value != int(value):
        raise InputError(f"{label} = {value!r}: expected a whole number")
    inside = (value > rng.low if rng.low_open else value >= rng.low) and value <= rng.high
    if not inside:
        why = f" ({rng.why})" if rng.why else ""
        raise InputError(f"{label} = {value!r}{unit}: must be in {rng.text()}{unit}{why}")
    return int(value) if rng.integer else float(value)


def check_entries(values, name: str, label: str | None = None):
    """Every entry of an array-like inside ``RANGES[name]`` (one-line error on the first bad)."""
    arr = np.asarray(values, dtype=float)
    for x in arr.ravel():
        if not math.isfinite(x) or not RANGES[name].low <= x <= RANGES[name].high:
            rng = RANGES[name]
            why = f" ({rng.why})" if rng.why else ""
            raise InputError(
                f"{label or name} = {_short(values)}: entries must be finite and in "
                f"{rng.text()}{why}"
            )
    return arr


def _short(values) -> str:
    text = str(np.asarray(values).tolist())
    return text if len(text) <= 80 else text[:77] + "..."


def number_list(text: str, option: str, what: str) -> tuple[float, ...]:
    """``"50,100"`` -> (50.0, 100.0): comma-separated numbers of an option (one-line errors).

    ``what`` names the values with their unit for the messages (``"rates [Hz]"``).
    """
    items = [x.strip() for x in text.split(",")]
    if any(not x for x in items) and any(items):
        raise InputError(f"{option} = {text!r}: an empty entry")
    try:
        values = tuple(float(x) for x in items if x)
    except ValueError:
        raise InputError(f"{option} = {text!r}: expected comma-separated {what}") from None
    if not values:
        raise InputError(f"{option} = {text!r}: expected comma-separated {what}")
    return values


def check_memory(count: int, bytes_each: int, what: str) -> None:
    """Refuse before allocating when ``count * bytes_each`` exceeds :data:`MAX_BYTES`."""
    total = count * bytes_each
    if total > MAX_BYTES:
        raise InputError(
            f"{what}: {count:.4g} x {bytes_each} bytes = {_bytes(total)} would not fit "
            f"(limit {_bytes(MAX_BYTES)})"
        )


def _bytes(n: float) -> str:
    for unit in ("bytes", "kB", "MB", "GB", "TB", "PB"):
        if n < 1024 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PB"  # pragma: no cover
