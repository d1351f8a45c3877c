"""Reference trajectory files: the 4-3-4, via points, or a CSV of samples, for any n.

:func:`load_trajectory` is the one place a name or path becomes a reference:

* a trajectory file (TOML) with a ``[trajectory]`` table::

      [trajectory]
      kind = "4-3-4"              # default; or "quintic", "cubic", "csv"
      times = [0.0, 0.2, 0.8, 1.0]            # s
      positions_deg = [[...], ...]            # one row per time, deg
      # or positions = [[...], ...] with units = "rad" | "deg" | "m" | "mm"
      #    (one unit, or one per joint: a prismatic joint's in m or mm)
      hold_until = 2.0                        # s (default: the last time)

  ``4-3-4`` takes exactly four times (start, lift-off, set-down, end;
  :mod:`acm_design.model.trajectory`); ``quintic`` and ``cubic`` any number
  of via points from two (:func:`acm_design.model.piecewise.via_points`);
  ``csv`` reads ``file = "motion.csv"`` (beside the TOML file) with
  ``units``, ``knot_spacing`` [s] and ``tolerance`` (in ``units``) of the fit
  (:func:`acm_design.model.piecewise.fitted_samples`);
* a ``.csv`` path: its columns ``t, q1..qn`` in s and SI units (rad, or m
  for a prismatic joint), with the default knot spacing and tolerance.

Every reference has a :meth:`key` (everything its compiled Function depends
on); :func:`reference_function` rebuilds the Function from a key alone (the
compiled loops are cached by key).
"""

from __future__ import annotations

import csv
import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from acm_design.errors import InputError
from acm_design.limits import check_entries
from acm_design.model.data_files import model_path, read_toml
from acm_design.model.params import Fields
from acm_design.model.piecewise import (
    DEGREES,
    MIN_SPACING,
    PiecewiseTrajectory,
    fitted_samples,
    piecewise_function,
    via_points,
)
from acm_design.model.trajectory import Trajectory, reference_434

#: a reference trajectory: the 4-3-4 or a piecewise polynomial (the same interface)
Reference = Trajectory | PiecewiseTrajectory
#: the kinds of a trajectory file
KINDS = ("4-3-4", *DEGREES, "csv")
#: a position unit: its factor to SI and what it measures
UNITS = {
    "rad": (1.0, "angle"),
    "deg": (np.pi / 180, "angle"),
    "m": (1.0, "length"),
    "mm": (1e-3, "length"),
}
#: a CSV's smoothing when the file does not say: knots every 50 ms
KNOT_SPACING_S = 0.05
#: a CSV's largest accepted departure of the fit from a sample [rad or m]
TOLERANCE_SI = 1e-2
#: the fields of each kind's [trajectory] table
FIELDS = {
    "4-3-4": {"kind", "times", "positions_deg", "positions", "units", "hold_until"},
    "quintic": {"kind", "times", "positions_deg", "positions", "units", "hold_until"},
    "cubic": {"kind", "times", "positions_deg", "positions", "units", "hold_until"},
    "csv": {"kind", "file", "units", "knot_spacing", "tolerance", "hold_until"},
}


def reference_function(key: tuple):
    """The CasADi reference ``trajectory(t) -> (q_d, qdot_d, qddot_d)`` of a reference's key."""
    if key and key[0] == "piecewise":
        return piecewise_function(key)
    return reference_434(key)


def load_trajectory(name_or_path: str | Path = "paper_trajectory"):
    """The reference of a shipped name, a trajectory file (TOML) or a CSV file (module doc).

    Returns
    -------
    Trajectory or PiecewiseTrajectory
        Both have ``n``, ``times``, ``hold_until``, ``units``, ``key()``,
        ``function()``, ``__call__(t)`` and ``positions_at(times)``.

    Raises
    ------
    InputError
        One line naming the file, the field and the value.
    """
    text = str(name_or_path)
    if text.lower().endswith(".csv"):
        path = Path(text)
        if not path.is_file():
            raise InputError(f"trajectory file not found: {text}")
        return _csv_reference(path, "rad", KNOT_SPACING_S, None, None, path.name, bare=True)
    path = model_path(name_or_path, "trajectory")
    data = read_toml(path)
    where = path.name
    unknown = sorted(set(data) - {"trajectory", "source", "name", "description"})
    if unknown:
        raise InputError(f"{where}: unknown top-level key(s) {', '.join(unknown)}")
    table = data.get("trajectory")
    if not isinstance(table, dict):
        raise InputError(f"{where}: missing table [trajectory]")
    kind = table.get("kind", "4-3-4")
    if kind not in KINDS:
        raise InputError(f"{where}: trajectory.kind = {kind!r}: expected one of {', '.join(KINDS)}")
    unknown = sorted(set(table) - FIELDS[kind])
    if unknown:
        raise InputError(
            f"{where}: trajectory: unknown field(s) {', '.join(unknown)} for kind {kind!r} "
            f"(known: {', '.join(sorted(FIELDS[kind]))})"
        )
    f = Fields(table, f"{where}: trajectory")
    hold = f.number("hold_until") if "hold_until" in table else None
    if hold is not None:
        check_entries([hold], "t", f"{where}: trajectory.hold_until")
    if kind == "csv":
        return _csv_file(table, f, path, hold)
    times = _times(f, table, where, 4 if kind == "4-3-4" else None)
    positions, units = _positions(table, f, where, len(times))
    if kind == "4-3-4":
        return Trajectory(
            times=times,
            positions=positions,
            hold_until=times[-1] if hold is None else hold,
            source=str(path),
            units=units,
        )
    out = via_points(times, positions, kind, hold, source=str(path))
    return _with_units(out, units)


def _with_units(trajectory: PiecewiseTrajectory, units) -> PiecewiseTrajectory:
    return replace(trajectory, units=tuple(units))


def _times(f: Fields, table: dict, where: str, count: int | None) -> tuple[float, ...]:
    """The via points' times [s]: exactly ``count`` of them, or any number from two."""
    raw = f.get("times")
    if not isinstance(raw, list) or (count is not None and len(raw) != count) or len(raw) < 2:
        expected = f"{count}" if count is not None else "at least 2"
        raise InputError(f"{where}: trajectory.times = {raw!r}: expected {expected} times [s]")
    times = f.vector("times", len(raw))
    check_entries(times, "t", f"{where}: trajectory.times")
    return times


def _unit_list(value, n: int, label: str) -> tuple[str, ...]:
    """``units``: one unit for every joint or one per joint (:data:`UNITS`)."""
    units = [value] * n if isinstance(value, str) else value
    if isinstance(units, list | tuple) and len(units) == 1:
        units = list(units) * n
    if not isinstance(units, list | tuple) or len(units) != n:
        raise InputError(
            f"{label} = {value!r}: expected one unit or {n} (one per joint) of {', '.join(UNITS)}"
        )
    for u in units:
        if u not in UNITS:
            raise InputError(f"{label} = {value!r}: unknown unit {u!r} (known: {', '.join(UNITS)})")
    return tuple(units)


def _positions(table: dict, f: Fields, where: str, rows_expected: int):
    """(positions in SI, units) of ``positions_deg`` or ``positions`` + ``units``."""
    if ("positions_deg" in table) == ("positions" in table):
        raise InputError(
            f"{where}: trajectory: give positions_deg (deg) or positions with units, one of them"
        )
    key = "positions_deg" if "positions_deg" in table else "positions"
    rows = f.get(key)
    if (
        not isinstance(rows, list)
        or len(rows) != rows_expected
        or not all(isinstance(r, list) for r in rows)
    ):
        raise InputError(
            f"{where}: trajectory.{key} = {rows!r}: expected {rows_expected} rows "
            "(one per time) of joint positions"
        )
    width = len(rows[0])
    if width < 1:
        raise InputError(f"{where}: trajectory.{key}: rows must not be empty")
    pos = Fields({str(i): r for i, r in enumerate(rows)}, f"{where}: trajectory.{key}")
    values = np.array([pos.vector(str(i), width) for i in range(rows_expected)])
    if key == "positions_deg":
        if "units" in table:
            raise InputError(f"{where}: trajectory.units: goes with positions, not positions_deg")
        units = ("deg",) * width
    else:
        units = _unit_list(f.get("units"), width, f"{where}: trajectory.units")
    check_entries(_as_degrees(values, units), "q_deg", f"{where}: trajectory.{key}")
    return values * np.array([UNITS[u][0] for u in units]), units


def _as_degrees(values: np.ndarray, units) -> np.ndarray:
    """Positions in deg (a length: in m times 180/pi, as a model file's limits), for the
    range check; values in deg are returned as they are (messages show the file's)."""
    factor = np.array([1.0 if u == "deg" else UNITS[u][0] * 180 / np.pi for u in units])
    return values if np.all(factor == 1.0) else values * factor


def _csv_file(table: dict, f: Fields, path: Path, hold):
    """A ``kind = "csv"`` trajectory file: its CSV beside it, with units and smoothing."""
    where = path.name
    name = f.get("file")
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"{where}: trajectory.file = {name!r}: expected a CSV file's path")
    csv_path = path.parent / name
    if not csv_path.is_file():
        raise InputError(f"{where}: trajectory.file = {name!r}: no such file ({csv_path})")
    spacing = f.number("knot_spacing", default=KNOT_SPACING_S, minimum=MIN_SPACING)
    units = table.get("units", "rad")
    tolerance = table.get("tolerance")
    if tolerance is not None:
        items = tolerance if isinstance(tolerance, list) else [tolerance]
        sub = Fields({str(i): v for i, v in enumerate(items)}, f"{where}: trajectory.tolerance")
        tolerance = np.array([sub.number(str(i), minimum=0.0) for i in range(len(items))])
    return _csv_reference(csv_path, units, spacing, tolerance, hold, f"{where}: {csv_path.name}")


def read_samples(path: Path, where: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """``(t, q, names)`` of a CSV file with columns ``t, q1..qn`` (a header row optional).

    Raises
    ------
    InputError
        Not text, a row of another length, an entry that is not a finite number
        (naming its row and column), fewer than two rows.
    """
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:  # a BOM is not a header
            rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    except UnicodeDecodeError:
        raise InputError(f"{where}: not UTF-8 text (expected a CSV of t, q1..qn)") from None
    except OSError as exc:
        raise InputError(f"{where}: cannot read: {exc.strerror}") from None
    if not rows:
        raise InputError(f"{where}: empty (expected a CSV of t, q1..qn)")
    header = None
    try:
        float(rows[0][0])
    except ValueError:
        header, rows = [c.strip() for c in rows[0]], rows[1:]
    width = len(header) if header else len(rows[0]) if rows else 0
    if width < 2:
        raise InputError(f"{where}: expected columns t, q1..qn (at least 2), found {width}")
    values = np.empty((len(rows), width))
    for i, row in enumerate(rows):
        line = i + 1 + (header is not None)
        if len(row) != width:
            raise InputError(f"{where}: row {line} has {len(row)} columns, expected {width}")
        for j, cell in enumerate(row):
            try:
                values[i, j] = float(cell) if "_" not in cell else np.nan
            except ValueError:
                values[i, j] = np.nan
            if not np.isfinite(values[i, j]):
                raise InputError(
                    f"{where}: row {line}, column {j + 1} = {cell.strip()!r}: "
                    "expected a finite number"
                )
    if values.shape[0] < 2:
        raise InputError(f"{where}: expected at least 2 rows of samples")
    names = header[1:] if header else [f"q{j}" for j in range(1, width)]
    return values[:, 0], values[:, 1:], names


def _csv_reference(path: Path, units, spacing, tolerance, hold, where: str, bare: bool = False):
    """The smoothed reference of a CSV of samples in ``units`` (``bare``: a CSV path given
    directly, in SI units with the default smoothing)."""
    t, q, names = read_samples(path, where)
    n = q.shape[1]
    units = _unit_list(units, n, f"{where}: units")
    _check_header_units(names, units, where, bare)
    scale = np.array([UNITS[u][0] for u in units])
    check_entries(t, "t", f"{where}: t")
    check_entries(_as_degrees(q, units), "q_deg", f"{where}: positions")
    if tolerance is None:
        tol_si = np.full(n, TOLERANCE_SI)
    elif tolerance.size in (1, n):
        tol_si = np.broadcast_to(tolerance, (n,)) * scale
    else:
        raise InputError(
            f"{where}: tolerance = {tolerance.tolist()}: expected one value or {n} (one per joint)"
        )
    if np.any(tol_si <= 0):
        raise InputError(f"{where}: tolerance = {tol_si.tolist()}: must be > 0")
    try:
        out = fitted_samples(
            t, q * scale, spacing, tol_si, hold, source=where, names=names, shown=(scale, units)
        )
    except InputError as exc:
        if not bare:
            raise
        raise InputError(
            f"{exc} (a CSV given directly is fitted with knot_spacing = {KNOT_SPACING_S} s and "
            f'tolerance = {TOLERANCE_SI} rad or m; a trajectory file of kind = "csv" sets both)'
        ) from None
    return _with_units(out, units)


#: a unit named at the end of a CSV column's name: ``q1_deg``, ``elbow [rad]``, ``x (mm)``
HEADER_UNIT = re.compile(r"(?:^|[_\s\[(])(deg|rad|mm|m)[\])]?$", re.IGNORECASE)


def _check_header_units(names, units, where: str, bare: bool) -> None:
    """A column whose name says its unit must be in that unit (a bare CSV: in rad or m)."""
    for name, unit in zip(names, units, strict=True):
        said = HEADER_UNIT.search(name.strip())
        if said and said.group(1).lower() != unit:
            fix = (
                "a CSV given directly is in rad and m: write a trajectory file with "
                'kind = "csv" and its units'
                if bare
                else "give the trajectory file's units as the columns are"
            )
            raise InputError(
                f"{where}: column {name!r} is in {said.group(1)}, read as {unit}: {fix}"
            )
