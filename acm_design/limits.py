"""Valid ranges of every number a user gives, checked before any computation.

One table, :data:`RANGES`, holds every range: an option's is declared with the
option (:attr:`acm_design.options.Option.valid`), a file field's that is no
option in :data:`FIELD_RANGES` here.  The command-line options, the
experiments file and the Python API all validate through :func:`check_number`,
and the docs' "Valid ranges" table lists the same entries (a test keeps the
two equal).  The ranges are wide -- well beyond any
sensible design of this arm -- and exist so that absurd values (1e308, a
29-digit rounding, a 10^9-step horizon) stop with one line naming the field
instead of an overflow deep inside a solver.

Memory: a simulation keeps every step's signals; :func:`check_memory` refuses
a run whose arrays would exceed :data:`MAX_BYTES` before anything is
allocated, naming the size.
"""

from __future__ import annotations

import math

import numpy as np

from acm_design.errors import InputError
from acm_design.options import Range, declared_ranges

MAX_BYTES = 2 * 1024**3  # 2 GiB: the largest array set one command may allocate


#: ranges of the fields that are not options (file fields, the Python API's values)
FIELD_RANGES: dict[str, Range] = {
    # baselines (experiments file, [methods.*])
    "sl_gain": Range(
        -1e4, 1e4, why="entries of Slotine-Li's Lambda, K_D", where="`methods.SL.Lambda`, `.KD`"
    ),
    "sl_adaptation": Range(
        0, 1e6, why="Slotine-Li's adaptation gain Gamma (x I)", where="`methods.SL.Gamma`"
    ),
    # environment and analysis
    "payload_offset": Range(
        -1,
        1,
        unit="m",
        why="payload offset from the hand point, hand frame",
        where="`montecarlo --payload-position`, `[montecarlo.payload] position`",
    ),
    "perturbation_scale": Range(
        1e-3,
        1e3,
        why="factor on a body's mass or inertia of the true arm",
        where="a perturbation file's `mass_scale`, `inertia_scale`",
    ),
    "body_mass": Range(
        0,
        1e3,
        unit="kg",
        why="point mass on a body of the true arm",
        where="a perturbation file's `[[perturbation.payload]] mass`",
    ),
    "body_offset": Range(
        -10,
        10,
        unit="m",
        why="position of a point mass in its body's frame",
        where="a perturbation file's `[[perturbation.payload]] offset`",
    ),
    # Monte Carlo studies
    "check_points": Range(
        1,
        1_000_000,
        integer=True,
        why="(q, u) points of the sampled assumption check",
        where="`[montecarlo] check_points`",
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
}

#: every valid range by name: the options' (declared with them, acm_design.options), then
#: the file fields'
RANGES: dict[str, Range] = {**declared_ranges(), **FIELD_RANGES}


def ranges_table() -> str:
    """The docs' "Valid ranges" table (Markdown), generated from :data:`RANGES`."""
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
