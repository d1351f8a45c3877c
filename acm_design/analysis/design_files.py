"""Design files (``--design FILE``): any subset of the design options, kept and reused.

:func:`read_design_file` reads and type-checks one (the values are validated
by :func:`acm_design.analysis.design.load_design` like command-line
options); :func:`design_file_text` writes a design back as such a file.
"""

from __future__ import annotations

from pathlib import Path

from acm_design.analysis.design import OVERRIDES, Design, _digits, _has_non_number
from acm_design.errors import InputError
from acm_design.limits import check_number
from acm_design.model.params import read_toml

#: fields a design file (``--design FILE``) may hold: the design options by name
DESIGN_FILE_FIELDS = ("design_set", *OVERRIDES)


def read_design_file(path) -> dict:
    """A design file: any subset of the design options, as TOML (one-line errors).

    ``kp``, ``kv``, ``Lambda``, ``L``, ``Q`` are a number (x I), a list (a
    diagonal) or a list of rows; ``theta0`` a list of 3; ``digits`` a whole
    number or ``"none"``; ``design_set`` one of the experiments file's.  Unknown
    keys are refused; the values are validated by :func:`load_design` like the
    command-line options.  Command-line options override the file.

    Example::

        # my-design.toml
        Lambda = [25.0, 20.0, 20.0]
        gamma = 50.0
        eps = 0.05
        payload = 3.0
    """
    path = Path(path)
    if path.suffix != ".toml" or not path.is_file():
        raise InputError(f"--design = {str(path)!r}: expected an existing .toml file")
    data = read_toml(path)
    unknown = sorted(set(data) - set(DESIGN_FILE_FIELDS))
    if unknown:
        raise InputError(
            f"{path.name}: unknown design field(s) {', '.join(unknown)} "
            f"(known: {', '.join(DESIGN_FILE_FIELDS)})"
        )
    if "Lambda" in data and ("kp" in data or "kv" in data):
        raise InputError(f"{path.name}: give Lambda or kp/kv, not both (Theorem 3.1)")
    for key, value in data.items():  # types here, so that messages name the file's field
        label = f"{path.name}: {key}"
        if key in ("kp", "kv", "Lambda", "L", "Q", "theta0"):
            if isinstance(value, (str, bool, dict)) or _has_non_number(value):
                raise InputError(f"{label} = {value!r}: expected a number, a list or rows")
        elif key == "digits":
            _digits(value, label)
        elif key in ("design_set", "box"):
            if not isinstance(value, str):
                raise InputError(f"{label} = {value!r}: expected a name (text)")
        else:
            check_number(value, key, label)
    return data


def design_file_text(design: Design) -> str:
    """A design file that reproduces ``design`` (every option written out)."""
    g, a, s = design.gains, design.adaptive, design.settings

    def mat(m):
        rows = ("[" + ", ".join(repr(float(x)) for x in row) + "]" for row in m)
        return "[" + ", ".join(rows) + "]"

    lines = [
        "# acm-design design file: reproduces this design with --design FILE",
        f"kp = {mat(g.kp)}",
        f"kv = {mat(g.kv)}",
        f"filter_pole = {g.filter_pole!r}",
        f"beta = {g.beta!r}",
        f"gamma = {g.gamma!r}",
        f"eps = {a.eps!r}",
        f"leakage = {a.leakage!r}",
        f"L = {mat(a.L)}",
        f"Q = {mat(a.Q)}",
        f"theta0 = [{', '.join(repr(float(x)) for x in a.theta0)}]",
        f"payload = {s.payload!r}",
        f"digits = {s.digits!r}" if s.digits is not None else 'digits = "none"',
        f'box = "{s.box}"',
        f"box_margin_deg = {s.box_margin_deg!r}",
        f"samples = {s.samples!r}",
    ]
    return "\n".join(lines) + "\n"


def is_papers_design(design: Design) -> bool:
    """Whether ``design`` is its experiments file's own design in its own experiments.

    Gains, design parameters (Q, theta_0 included), payload and rounding count;
    how the analysis searches (box, margin, samples, seed) does not.
    """
    from dataclasses import replace

    from acm_design.analysis.design import load_design

    paper = load_design(design.source)
    same = replace(
        paper.settings,
        **{k: getattr(design.settings, k) for k in ("box", "box_margin_deg", "samples", "seed")},
    )
    return design_file_text(design) == design_file_text(replace(paper, settings=same))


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
    from acm_design.analysis.design import load_design_options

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
