"""The example and the README of an exported C controller (see :mod:`.export_c_sources`).

``example.c`` closes the loop in C -- the controller against the true arm's
forward dynamics, RK4 at h, the controller every T with a zero-order hold --
and prints one JSON line; the README tells how to call the library from one's
own loop and how to regenerate it.  C89/C99, nothing allocated.  Their fixed
text is in ``c_templates/example.c`` and ``c_templates/README.md``
(:mod:`.export_c_templates`); this module computes what fills them.
"""

from __future__ import annotations

import textwrap

from acm_design.outputs.export_c_sources import CLayout, c_number
from acm_design.outputs.export_c_templates import render

#: the instants [s] at which the example reads P_e (Table 2's P_e(1), P_e(2))
READS = (1.0, 2.0)


def example_source(c: CLayout) -> str:
    """``example.c``: the closed loop in C, one JSON line (module doc of ``export_c``).

    Parameters
    ----------
    c : CLayout
        The export's layout.

    Returns
    -------
    str
        The C source (``c_templates/example.c`` filled in).
    """
    fill_reference = ""
    if c.trajectory == "input":  # the step takes the reference: the loop computes it
        fill_reference = "            status |= reference(t, in.q_d, in.qdot_d, in.qddot_d);\n"
    return render(
        "example.c",
        name=c.name,
        macro=c.macro,
        method=c.method,
        environment=c.environment,
        environment_text=c.environment_text,
        generator=c.generator,
        step=f"{c.step:g}",
        h=c_number(c.step),
        horizon=f"{c.horizon:g}",
        n_steps=int(round(c.horizon / c.step)),
        t0=c_number(c.t0),
        steps_per_sample=c.steps_per_sample,
        read_1=c_number(READS[0]),
        read_2=c_number(READS[1]),
        fill_reference=fill_reference,
        discretization=c.discretization,
        trajectory=c.trajectory,
    )


def readme(c: CLayout, files: dict, command: str) -> str:
    """``README.md`` of the exported folder: build, call from a loop, regenerate.

    Parameters
    ----------
    c : CLayout
        The export's layout.
    files : dict of str to str
        File name -> what it is (the table of files, in this order).
    command : str
        The ``acm-design export-c`` command that regenerates the folder.

    Returns
    -------
    str
        The Markdown (``c_templates/README.md`` filled in).
    """
    reference_line = ""
    if c.trajectory == "input":  # the caller's loop gives the reference
        reference_line = "    your_reference(in.t, in.q_d, in.qdot_d, in.qddot_d);\n"
    return render(
        "README.md",
        name=c.name,
        macro=c.macro,
        method=c.method,
        rate_hz=f"{c.rate_hz:g}",
        intro=_intro(c),
        example=_example_paragraph(c),
        table=_file_table(files),
        reference_line=reference_line,
        structs=_structs_paragraph(c),
        semantics=_step_paragraph(c),
        command=command,
    )


def _file_table(files: dict) -> str:
    """The rows ``| `name` | what |`` of the README's table of files.

    Parameters
    ----------
    files : dict of str to str
        File name -> what it is.

    Returns
    -------
    str
    """
    return "\n".join(f"| `{name}` | {what} |" for name, what in files.items())


def _intro(c: CLayout) -> str:
    """The README's first paragraph: what was exported, with which settings, in which C.

    Parameters
    ----------
    c : CLayout
        The export's layout.

    Returns
    -------
    str
    """
    return _fill(
        f"{c.description}, exported by {c.generator} for environment {c.environment} "
        f"({c.environment_text}), sampled at {c.rate_hz:g} Hz (`{c.macro}_SAMPLE_TIME` = "
        f"{c.sample_time:g} s), controller states advanced by `{c.discretization}`, reference "
        f"trajectory `{c.trajectory}`. Plain C99 (also C89), no heap (no malloc/calloc/free), "
        f"no global variable that changes, every exported symbol starts with `{c.name}_`."
    )


def _example_paragraph(c: CLayout) -> str:
    """The README's paragraph on ``example``: the closed loop it runs and the line it prints.

    Parameters
    ----------
    c : CLayout
        The export's layout.

    Returns
    -------
    str
    """
    N = c.name
    return _fill(
        f"`example` closes the loop in C: the true arm's forward dynamics (3.1) (`{N}_arm.c`, "
        f"its parameters built in) integrated by RK4 at h = {c.step:g} s for {c.horizon:g} s "
        f"from rest on the trajectory, `{N}_step` called every {c.steps_per_sample} steps with "
        "the torque held in between (zero-order hold). Its line holds `max_pe`, `pe_1`, `pe_2` "
        "(hand position error P_e [mm]: maximum, at 1 s and 2 s), `tau_max` (peak |tau| per "
        f"joint [N m]), `step_us_mean` and `step_us_max` (wall time of one `{N}_step` call "
        "[us]), `stable` and `unstable_at`. `make CC=clang CFLAGS='-O3 -std=c99'` overrides "
        "the compiler and flags; `make clean` removes the build."
    )


def _structs_paragraph(c: CLayout) -> str:
    """The README's paragraph on the three structs: their members, where units are.

    Parameters
    ----------
    c : CLayout
        The export's layout.

    Returns
    -------
    str
    """
    N, M = c.name, c.macro
    inputs = ", ".join(f"`{f.name}`" for f in c.input_fields)
    outputs = ", ".join(f"`{f.name}`" for f in c.output_fields)
    states = ", ".join(f"`{f.name}`" for f in c.state_fields) or "none"
    return _fill(
        f"`{N}_input` holds {inputs}; `{N}_output` holds {outputs}; `{N}_state` holds the "
        f"controller's states ({states}) and the work arrays of the generated code "
        f"(`{M}_SZ_IW`, `{M}_SZ_W`, from the size macros of `{N}_discrete.h`). Units are in "
        f"the comments of `{N}.h`."
    )


def _step_paragraph(c: CLayout) -> str:
    """The README's paragraph on what one step computes (torque, next state, constants).

    Parameters
    ----------
    c : CLayout
        The export's layout.

    Returns
    -------
    str
    """
    rk4 = (
        "the reference at t_k, t_k + T/2, t_k + T"
        if c.trajectory == "embedded"
        else "the given reference held over the period"
    )
    return _fill(
        "At the sample t_k with measured q_k, qdot_k and controller state x_k: `tau = "
        "tau(t_k, x_k, q_k, qdot_k, r(t_k))` (held on [t_k, t_k + T)), the model terms "
        "evaluated at the sampled state, and the next state from xdot = f(t, x) with q, qdot "
        "held at the sample: `euler`: x_(k+1) = x_k + T f(t_k, x_k); `rk4`: classical RK4 "
        f"over one period with {rk4}. {c.baked[0].upper()}{c.baked[1:]} are constants "
        f"inside `{c.name}_discrete.c`; `export.json` "
        "lists them and every setting of this export."
    )


def _fill(text: str) -> str:
    """``text`` as one paragraph of lines of at most 88 characters (words kept whole).

    Parameters
    ----------
    text : str

    Returns
    -------
    str
    """
    return textwrap.fill(text, 88, break_on_hyphens=False, break_long_words=False)
