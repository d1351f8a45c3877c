"""The experiments file (``models/paper_experiments.toml``): its tables and their fields.

:func:`read_experiments` checks the file's structure (the known top-level keys;
``[gains]``, ``[design_sets.*]``, ``[analysis]`` as tables of the declared
fields); the values are validated where they are used
(:func:`acm_design.analysis.design.load_design`,
:func:`acm_design.simulation.experiments.load_experiments`).  The fields of each
table come from the design fields' declarations
(:attr:`acm_design.options.Option.table`); a renamed field is read under its old
name with a warning (:func:`renamed`).
"""

from __future__ import annotations

import warnings
from pathlib import Path

from acm_design.errors import InputError
from acm_design.model.data_files import model_path, read_toml
from acm_design.options import DESIGN_FIELDS, DESIGN_SOURCES

TOP_LEVEL = (
    "model",
    "true_model",
    "trajectory",
    "gains",
    "design_sets",
    "analysis",
    "methods",
    "comparison",
    "environments",
    "delay",
    "table2",
)


def _fields_of(table: str) -> tuple[str, ...]:
    """The experiments file's fields of one table, from the declarations (old names too)."""
    fields = [o for o in (DESIGN_SOURCES[2], *DESIGN_FIELDS) if o.table == table]
    return tuple(o.name for o in fields) + tuple(o.old_name for o in fields if o.old_name)


GAIN_FIELDS = _fields_of("gains")
DESIGN_SET_FIELDS = _fields_of("design_sets")
ANALYSIS_FIELDS = _fields_of("analysis")


class DeprecatedName(FutureWarning):
    """An option, a design-file field or a keyword under its old name (renamed; one release)."""


def renamed(values: dict, where: str) -> dict:
    """``values`` with the old names of renamed design fields replaced by the new (warned).

    Parameters
    ----------
    values : dict
        Design fields by name (a design file, a table of the experiments file, keywords).
    where : str
        What holds them, for the warning (``"my.toml"``, ``"load_design"``).
    """
    out = dict(values)
    for o in DESIGN_FIELDS:
        if o.old_name and o.old_name in out:
            if o.name in out:
                raise InputError(f"{where}: {o.old_name} and {o.name} both given (the same field)")
            _warn_renamed(o, where)
            out[o.name] = out.pop(o.old_name)
    return out


def current_name(name: str, where: str) -> str:
    """The design field's name for ``name``: itself, or the new name of an old one (warned).

    For the places that name a field in text (``sweep samples=10:100:3``,
    ``explore --set samples=500``).
    """
    for o in DESIGN_FIELDS:
        if o.old_name and name == o.old_name:
            _warn_renamed(o, where)
            return o.name
    return name


def _warn_renamed(option, where: str) -> None:
    """One warning per holder and field (the same text from the same line: Python's
    warning filter shows it once, however many readers meet the file)."""
    warnings.warn(
        f"{where}: {option.old_name!r} is now {option.name!r} (the old name goes in the next "
        "release)",
        DeprecatedName,
        stacklevel=1,
    )


def table_of(
    data: dict, key: str, where: str, known=None, required: bool = True, parent: str = ""
) -> dict:
    """``data[key]`` as a TOML table (one-line error for a scalar or a missing table).

    ``where`` names the file, ``parent`` the enclosing tables (``"environments."``);
    ``known`` lists the allowed keys: anything else is refused (a typo would
    otherwise be silently ignored).
    """
    name = f"{parent}{key}"
    if key not in data:
        if required:
            raise InputError(f"{where}: missing table [{name}]")
        return {}
    table = data[key]
    if not isinstance(table, dict):
        raise InputError(f"{where}: {name} = {table!r}: expected a table [{name}]")
    if known is not None:
        unknown = sorted(set(table) - set(known))
        if unknown:
            raise InputError(
                f"{where}: [{name}] has unknown field(s) {', '.join(unknown)} "
                f"(known: {', '.join(known)})"
            )
    return table


def read_experiments(name_or_path: str | Path = "paper_experiments") -> tuple[dict, Path]:
    """Read the experiments file (``models/paper_experiments.toml`` by default).

    Checks the file's structure: the known top-level keys, and that each of
    ``[gains]``, ``[design_sets]``, ``[analysis]`` is a table.  The fields are
    validated where they are used (:func:`load_design`,
    :func:`acm_design.simulation.experiments.load_experiments`).
    """
    path = model_path(name_or_path, "experiments")
    data = read_toml(path)
    where = path.name
    unknown = sorted(set(data) - set(TOP_LEVEL))
    if unknown:
        raise InputError(
            f"{where}: unknown top-level key(s) {', '.join(unknown)} "
            f"(known: {', '.join(TOP_LEVEL)})"
        )
    table_of(data, "gains", where, GAIN_FIELDS)
    sets = table_of(data, "design_sets", where)
    for name in sets:
        table_of(sets, name, where, DESIGN_SET_FIELDS, parent="design_sets.")
    data["analysis"] = renamed(table_of(data, "analysis", where, ANALYSIS_FIELDS), where)
    for key in ("model", "true_model", "trajectory"):
        if key in data and (not isinstance(data[key], str) or not data[key].strip()):
            raise InputError(f"{where}: {key} = {data[key]!r}: expected a file name (text)")
    return data, path
