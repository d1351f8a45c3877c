"""Design files (``--design FILE``): any subset of the design options, kept and reused.

:func:`read_design_file` reads and type-checks one (the values are validated
by :func:`acm_design.analysis.design.load_design` like command-line
options); :func:`design_file_text` writes a design back as such a file.
"""

from __future__ import annotations

import json
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from acm_design.analysis.design import (
    OVERRIDES,
    THETA_SIZE,
    AdaptiveParameters,
    AnalysisSettings,
    Design,
    Gains,
    _has_non_number,
    digits_value,
    field_value,
    is_diagonal,
    load_design,
    load_design_options,
    matrix_text,
)
from acm_design.analysis.experiments_file import read_experiments, renamed
from acm_design.errors import InputError
from acm_design.limits import check_number
from acm_design.model.data_files import beside, models_dir, read_toml, shown_path
from acm_design.model.urdf import locked_text, parse_locked
from acm_design.options import DESIGN_FIELDS, DESIGN_SOURCES, Option, design_field

#: fields a design file (``--design FILE``) may hold: the design fields by name
DESIGN_FILE_FIELDS = ("design_set", *OVERRIDES)
#: where each stored design field lives on a Design: the dataclass field of the same name
#: (Lambda is not stored: it sets kp and kv, Theorem 3.1)
STORED = {
    f.name: part
    for part, cls in (
        ("gains", Gains),
        ("adaptive", AdaptiveParameters),
        ("settings", AnalysisSettings),
    )
    for f in fields(cls)
    if f.name in OVERRIDES
}
#: the design fields that are files of the Design itself: the arm (its ``model``), its locked
#: joints, the true arm, the reference
FILES = {"arm": "model", "locked": "locked", "true_arm": "true_model", "reference": "trajectory"}


def check_field(option: Option, value, label: str) -> None:
    """The type of one design-file field by its declared kind (one-line error); the value
    itself is checked by :func:`load_design` like a command-line option."""
    if option.kind in ("matrix", "vector"):
        if isinstance(value, (str, bool, dict)) or _has_non_number(value):
            raise InputError(f"{label} = {value!r}: expected a number, a list or rows")
        if option.kind == "vector" and option.size == "p":  # its length is known here
            field_value(option, value, label, {"p": THETA_SIZE})
    elif option.kind == "whole_or_none":
        digits_value(value, label)
    elif option.kind in ("text", "choice"):
        if not isinstance(value, str):
            raise InputError(f"{label} = {value!r}: expected a name (text)")
        if option.choices and value not in option.choices:
            raise InputError(f"{label} = {value!r}: expected one of {', '.join(option.choices)}")
    else:
        check_number(value, option.range_key, label)


def shipped_designs() -> list[str]:
    """Names of the design files shipped in ``models/`` (``*_design.toml``)."""
    return sorted(p.stem for p in models_dir().glob("*_design.toml"))


def read_design_file(path) -> dict:
    """A design file: any subset of the design fields, as TOML (one-line errors).

    ``kp``, ``kv``, ``Lambda``, ``L``, ``Q`` are a number (x I), a list (a
    diagonal) or a list of rows; ``theta0`` a list of 3; ``digits`` a whole
    number or ``"none"``; ``design_set`` one of the experiments file's.  Unknown
    keys are refused; each field's type is checked by its declared kind
    (:data:`acm_design.options.DESIGN_FIELDS`) and its value by
    :func:`load_design` like the command-line options.  Command-line options
    override the file.

    Example::

        # my-design.toml
        Lambda = [25.0, 20.0, 20.0]
        gamma = 50.0
        eps = 0.05
        payload = 3.0
    """
    path = Path(path)
    shipped = models_dir() / f"{path}.toml"
    if path.suffix != ".toml" and not path.exists() and "/" not in str(path) and shipped.is_file():
        path = shipped  # a shipped design file by name (models/ur5_design.toml: "ur5_design")
    if path.suffix != ".toml" or not path.is_file():
        raise InputError(
            f"--design = {str(path)!r}: expected an existing .toml file or a shipped design's "
            f"name ({', '.join(shipped_designs())})"
        )
    old = {o.old_name for o in DESIGN_FIELDS if o.old_name}
    data = read_toml(path)
    unknown = sorted(set(data) - set(DESIGN_FILE_FIELDS) - old)
    if unknown:
        raise InputError(
            f"{path.name}: unknown design field(s) {', '.join(unknown)} "
            f"(known: {', '.join(DESIGN_FILE_FIELDS)})"
        )
    data = renamed(data, path.name)
    if "Lambda" in data and ("kp" in data or "kv" in data):
        raise InputError(f"{path.name}: give Lambda or kp/kv, not both (Theorem 3.1)")
    for key in ("arm", "true_arm", "reference"):  # a file beside the design file first
        if key in data:
            data[key] = beside(path.parent, data[key])
    if isinstance(data.get("locked"), dict):  # locked = {name = value} as a TOML table
        data["locked"] = locked_text(parse_locked(data["locked"], f"{path.name}: locked"))
    for key, value in data.items():  # types here, so that messages name the file's field
        option = DESIGN_SOURCES[2] if key == "design_set" else design_field(key)
        check_field(option, value, f"{path.name}: {key}")
    return data


def _toml_value(option: Option, value) -> str:
    """One stored design field as TOML text, by its declared kind (exact floats: repr)."""
    if option.kind == "matrix":
        rows = ("[" + ", ".join(repr(float(x)) for x in row) + "]" for row in value)
        return "[" + ", ".join(rows) + "]"
    if option.kind == "vector":
        return "[" + ", ".join(repr(float(x)) for x in value) + "]"
    if option.kind == "whole_or_none":
        return '"none"' if value is None else repr(value)
    if option.kind in ("text", "choice"):
        return json.dumps(str(value))  # a TOML basic string: quotes, backslashes escaped
    return repr(value)


def stored_fields(design: Design):
    """``(option, value)`` of every stored design field of ``design``, in the declarations'
    order (:data:`acm_design.options.DESIGN_FIELDS`; no ``true_arm`` for the arm itself)."""
    for option in DESIGN_FIELDS:
        part = STORED.get(option.name)
        if option.name in FILES:
            value = getattr(design, FILES[option.name])
            if option.name == "true_arm" and not value:
                continue  # the arm itself: no line (an empty true_arm is refused)
        elif part is not None:
            value = getattr(getattr(design, part), option.name)
        else:
            continue
        yield option, value


def design_file_text(design: Design) -> str:
    """A design file that reproduces ``design``: every stored design field, in the
    declarations' order (:data:`acm_design.options.DESIGN_FIELDS`)."""
    lines = ["# acm-design design file: reproduces this design with --design FILE"]
    for option, value in stored_fields(design):
        lines.append(f"{option.name} = {_toml_value(option, value)}")
    return "\n".join(lines) + "\n"


def _option_value(option: Option, value):
    """A stored field's value as :func:`load_design` takes it, compactly: a matrix as a
    number (x I) or its diagonal where it is one, else lists; ``"none"`` for no rounding."""
    if option.kind == "matrix":
        mat = np.asarray(value, float)
        diag = np.diag(mat)
        if is_diagonal(mat):
            return float(diag[0]) if np.all(diag == diag[0]) else diag.tolist()
        return mat.tolist()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if option.kind == "whole_or_none" and value is None:
        return "none"
    return value


def _shown(option: Option, value) -> str:
    """A stored field's value in a message: a matrix compactly (``625 I``, ``diag(...)``)."""
    if option.kind == "matrix":
        return matrix_text(np.asarray(value))
    return repr(_option_value(option, value))


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.shape(a) == np.shape(b) and bool(np.array_equal(a, b))
    return a == b


def _design_set_of(design: Design, data: dict) -> str:
    """The design set a design's adaptive parameters start from (``"+ (modified)"``: ``+``)."""
    name = design.adaptive.name.split(" (")[0]
    if name in data.get("design_sets", {}):
        return name
    return data.get("analysis", {}).get("design_set", DESIGN_SOURCES[2].fallback)


def design_overrides(design: Design) -> dict:
    """The options that give ``design`` from its experiments file, and no more.

    ``design_set`` when it is not the file's own, and each stored design field
    whose value differs from that set's design; :func:`load_design_options` of
    ``design.source`` with them is ``design`` again (its :func:`design_file_text`).
    The paper's design gives ``{}``.
    """
    data, _path = read_experiments(design.source)
    default_set = data.get("analysis", {}).get("design_set", DESIGN_SOURCES[2].fallback)
    set_name = _design_set_of(design, data)
    out = {} if set_name == default_set else {"design_set": set_name}
    paper = load_design(design.source, design_set=set_name)
    reference = {o.name: v for o, v in stored_fields(paper)}
    for option, value in stored_fields(design):
        if option.name not in reference or not _same(value, reference[option.name]):
            out[option.name] = _option_value(option, value)
    return out


def options_over(design: Design, options: dict | None, who: str) -> dict:
    """``options`` (design options by name) over ``design``'s own (:func:`design_overrides`).

    An option that sets a field ``design`` already sets (away from its
    experiments file's value) to another value is refused, in one line naming
    both: it would be given twice.  ``Lambda`` sets ``kp`` and ``kv``, a
    ``design_set`` its ``eps``, ``leakage`` and ``L``.  Every other option is
    applied over the design.

    Parameters
    ----------
    design : Design
        The design given first (a Simulator's).
    options : dict or None
        The design options given beside it (``base=``).
    who : str
        How messages name the call (``"Explorer"``, ``"sweep"``).

    Returns
    -------
    dict
        The options of :func:`load_design_options` for the combined design.
    """
    own = design_overrides(design)
    options = renamed(dict(options or {}), who)
    mine = {o.name: v for o, v in stored_fields(design)}
    files = {k: v for k, v in own.items() if k in FILES}  # the arm sizes Lambda, kp, ...
    for key, value in options.items():
        if key == "design_set" and own.get("design_set", value) != value:
            raise InputError(
                f"{who}: design_set = {value!r} given beside a design of design set "
                f"{own['design_set']!r}: give each design option once"
            )
        alone = load_design_options(design.source, {**files, key: value})
        for option, set_to in stored_fields(alone):
            name = option.name
            if name in own and name in SETS.get(key, (key,)) and not _same(set_to, mine[name]):
                raise InputError(
                    f"{who}: {key} = {value!r} given beside a design whose {name} is "
                    f"{_shown(option, mine[name])}: give each design option once "
                    "(in the design or beside it)"
                )
    return merged_options(own, options)


#: the stored fields an option sets besides its own (Theorem 3.1; a design set of Table 1)
SETS = {"Lambda": ("kp", "kv"), "design_set": ("eps", "leakage", "L")}


#: the settings of how the analysis searches (not part of "the paper's design")
SEARCH_SETTINGS = tuple(o.name for o in DESIGN_FIELDS if o.search)


def is_papers_design(design: Design) -> bool:
    """Whether ``design`` is its experiments file's own design in its own experiments.

    Gains, design parameters (Q, theta_0 included), payload and rounding count;
    how the analysis searches (box, margin, samples, refinements, seed) does not.
    """
    paper = load_design(design.source)
    same = replace(paper.settings, **{k: getattr(design.settings, k) for k in SEARCH_SETTINGS})
    return design_file_text(design) == design_file_text(replace(paper, settings=same))


def papers_design_beside(design: Design) -> Design | None:
    """The paper's design to set beside ``design``: its experiments file's gains and design
    parameters on ``design``'s arm, reference and settings (payload, rounding, searches).

    None when ``design`` is that design (the paper's own, or the paper's gains in other
    experiments: the runs would be its own again).
    """
    paper = load_design(design.source, arm=design.model, reference=design.trajectory)
    reference = replace(paper, settings=design.settings)  # on your arm, with your reference
    if is_papers_design(design) or design_file_text(reference) == design_file_text(design):
        return None
    return reference


def load_design_file(path, experiments="paper_experiments", **options) -> Design:
    """The design of a design file, with ``options`` (``gamma=50``) overriding it.

    Parameters
    ----------
    path : path-like
        A design file (:func:`read_design_file`).
    experiments : str or path-like
        The experiments file the design belongs to (default: the paper's).
    **options
        Design options by name, as on the command line; they win over the file.
    """
    options = renamed(options, "load_design_file")  # old keyword names, as the file's
    return load_design_options(experiments, merged_options(read_design_file(path), options))


def merged_options(base: dict, changes: dict) -> dict:
    """``changes`` over ``base``: a changed Lambda replaces the base's kp/kv, and the reverse
    (as the command line's ``--Lambda`` replaces a design file's kp/kv)."""
    base = dict(base)
    if "Lambda" in changes:
        base = {k: v for k, v in base.items() if k not in ("kp", "kv")}
    if "kp" in changes or "kv" in changes:
        base.pop("Lambda", None)
    return {**base, **changes}


def files_in_use(design: Design, design_file=None) -> dict:
    """The files a design is made of, as outputs name them (:func:`shown_path`): the
    experiments file, the arm, the true arm (when it is another file), the reference and
    the design file (``design_file``, when one is given)."""
    files = {"experiments": shown_path(design.source, "experiments")}
    if design_file is not None:
        files["design"] = str(design_file)
    files["arm"] = shown_path(design.model, "model")
    if design.true_model:
        files["true arm"] = shown_path(design.true_model, "model")
    files["reference"] = shown_path(design.trajectory, "trajectory")
    return files


def files_text(files: dict) -> str:
    """``files: experiments models/paper_experiments.toml, arm models/puma560.toml, ...``"""
    return "files: " + ", ".join(f"{kind} {path}" for kind, path in files.items())
