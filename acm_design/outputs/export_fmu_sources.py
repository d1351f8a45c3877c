"""The FMI 2.0 interface of an exported controller: ``NAME_fmi2.c`` and its variables.

The FMU of :mod:`acm_design.outputs.export_fmu` wraps the files of ``export-c``
unchanged (``NAME.h``, ``NAME.c``, ``NAME_discrete.c/.h``); this module writes the
one file it adds, the ``fmi2Functions`` implementation (the template
``fmu_templates/fmi2.c`` filled in), and lists the FMU's variables, which both that
file and ``modelDescription.xml`` (:mod:`.export_fmu_xml`) are generated from:

value reference 0
    ``sample_period`` [s]: a parameter (variability fixed) whose only accepted value
    is the exported T (it is built into the discretized step);
1 .. n, n+1 .. 2n
    the inputs ``q[i]`` [rad] and ``qdot[i]`` [rad/s];
2n+1 .. 3n
    the outputs ``tau[i]`` [N m];
3n+1 ..
    the design's gains (``kp[1,1]``, ..., ``gamma``, ``P[9,9]``): calculated
    parameters (read-only; the generated step has them built in).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from importlib import resources
from string import Template

import numpy as np

from acm_design.outputs.export_c_sources import c_number

PACKAGE = "acm_design.outputs"
FOLDER = "fmu_templates"
#: the template files of an FMU
TEMPLATES = ("fmi2.c",)


@dataclass(frozen=True)
class Variable:
    """One ScalarVariable of the FMU (all are Real).

    Attributes
    ----------
    name : str
        Its name, structured (``q[1]``, ``kp[2,3]``).
    vr : int
        Its value reference.
    causality, variability : str
        As FMI 2.0 (``parameter``/``fixed``, ``input``/``continuous``, ...).
    description : str
    unit : str
        A unit of the UnitDefinitions (empty: none).
    start : float or None
        The start value (parameters and inputs), or None (calculated).
    value : float or None
        A calculated parameter's value (what fmi2GetReal returns).
    """

    name: str
    vr: int
    causality: str
    variability: str
    description: str
    unit: str = ""
    start: float | None = None
    value: float | None = None


def fmu_variables(n: int, sample_time: float, q_start, fields, values: dict) -> list[Variable]:
    """Every variable of the FMU in value-reference order (module doc).

    Parameters
    ----------
    n : int
        Active joints.
    sample_time : float
        T [s].
    q_start : array_like
        The start values of ``q[i]`` [rad] (the reference at t0).
    fields : sequence of Field
        The controller's parameters (name, shape, doc), in order.
    values : dict
        Parameter name -> value (the design's, as built into the step).

    Returns
    -------
    list of Variable
    """
    out = [
        Variable("sample_period", 0, "parameter", "fixed", "sampling period T", "s", sample_time)
    ]
    for name, unit, what in (
        ("q", "rad", "measured joint angle"),
        ("qdot", "rad/s", "measured joint velocity"),
    ):
        for i in range(n):
            start = float(q_start[i]) if name == "q" else 0.0
            out.append(
                Variable(f"{name}[{i + 1}]", len(out), "input", "continuous", what, unit, start)
            )
    for i in range(n):
        out.append(
            Variable(
                f"tau[{i + 1}]", len(out), "output", "discrete", "joint torque, held over T", "N.m"
            )
        )
    for f in fields:
        value = np.asarray(values[f.name], float).reshape(f.rows, f.cols, order="F")
        for r in range(f.rows):
            for c in range(f.cols):
                name = f.name if f.size == 1 else f"{f.name}[{r + 1},{c + 1}]"
                what = f"{f.doc} (built into the step)"
                out.append(
                    Variable(
                        name,
                        len(out),
                        "calculatedParameter",
                        "fixed",
                        what,
                        value=float(value[r, c]),
                    )
                )
    return out


@cache
def template(name: str) -> Template:
    """The template file ``fmu_templates/<name>``, read once (package data)."""
    if name not in TEMPLATES:
        raise ValueError(f"{name!r}: no such template (known: {', '.join(TEMPLATES)})")
    path = resources.files(PACKAGE).joinpath(FOLDER).joinpath(name)
    return Template(path.read_text(encoding="utf-8"))


def fmi2_source(layout, variables: list[Variable], guid: str) -> str:
    """``NAME_fmi2.c``: the fmi2 functions around ``NAME_step`` (template filled in).

    Parameters
    ----------
    layout : CLayout
        The export's layout (name, method, generator).
    variables : list of Variable
        :func:`fmu_variables`' list.
    guid : str
        The FMU's GUID (fmi2Instantiate refuses another).

    Returns
    -------
    str
    """
    gains = [v.value for v in variables if v.causality == "calculatedParameter"]
    q_start = [v.start for v in variables if v.name.startswith("q[")]
    return template("fmi2.c").substitute(
        name=layout.name,
        macro=layout.macro,
        method=layout.method,
        generator=layout.generator,
        guid=guid,
        n_gains=len(gains),
        gains_size=max(len(gains), 1),
        gains=", ".join(c_number(g) for g in gains) or "0.0",
        q_start=", ".join(c_number(q) for q in q_start),
    )
