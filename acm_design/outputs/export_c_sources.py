"""The hand-written parts of an exported C controller: wrapper, example, Makefile, README.

Pure text generation from a :class:`CLayout` (what the wrapper must know
about the generated step Function); :mod:`acm_design.outputs.export_c`
generates the CasADi parts and writes the folder.  Everything written here
is C89/C99 (no ``//`` comments, declarations first, no VLAs, no
``long long``) and allocates nothing.  The fixed text of ``NAME.h`` is the
template ``c_templates/NAME.h`` (:mod:`.export_c_templates`).
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass

from acm_design.controllers.base import Field
from acm_design.outputs.export_c_templates import render

UNITS = {"rad": "rad", "rad_s": "rad/s", "rad_s2": "rad/s^2", "Nm": "N m", "mm": "mm", "s": "s"}


@dataclass(frozen=True)
class CField(Field):
    """One member of a C struct: a named block of doubles (a Field with a C declaration)."""

    def declaration(self) -> str:
        dims = "" if self.size == 1 else f"[{self.size}]"
        shape = f"; {self.rows} x {self.cols}, column-major" if self.cols > 1 else ""
        unit = UNITS.get(self.unit, self.unit) or "-"
        return f"    double {self.name}{dims}; /* {self.doc} [{unit}]{shape} */"

    def pointer(self, struct: str) -> str:
        return f"&{struct}->{self.name}" if self.size == 1 else f"{struct}->{self.name}"


@dataclass(frozen=True)
class CLayout:
    """What the hand-written C needs to know (filled by ``export_c``).

    Attributes
    ----------
    name : str
        The symbol prefix NAME (``acm``); macros use ``NAME.upper()``.
    step_fn : str
        The CasADi-generated step function (``NAME_discrete``).
    inputs, outputs : tuple of str
        The step Function's input and output names, in order.
    input_fields, output_fields, state_fields : tuple of CField
        The members of ``NAME_input``, ``NAME_output``, ``NAME_state``.
    x0 : tuple of float
        The design's initial controller state, packed.
    """

    name: str
    step_fn: str
    inputs: tuple
    outputs: tuple
    input_fields: tuple
    output_fields: tuple
    state_fields: tuple
    x0: tuple
    n: int
    sample_time: float
    rate_hz: float
    steps_per_sample: int
    step: float
    horizon: float
    t0: float
    method: str
    description: str
    environment: str
    environment_text: str
    discretization: str
    trajectory: str
    generator: str
    parameters: tuple = ()
    joints: tuple = ()  # (name, "revolute" or "prismatic"), base to tip

    @property
    def baked(self) -> str:
        """What is built in, as a phrase (``kp, kv, ..., P (of (2.5))``)."""
        names = ", ".join("P (of (2.5))" if p == "P" else p for p in self.parameters)
        return f"the design's parameters ({names}) and the nominal model's parameters"

    @property
    def macro(self) -> str:
        return self.name.upper()

    @property
    def n_state(self) -> int:
        return sum(f.size for f in self.state_fields)


def c_number(x: float) -> str:
    """A C double literal that reads back to the same float."""
    text = repr(float(x))
    return text if any(c in text for c in ".en") else text + ".0"


def comment_lines(text: str, width: int = 88) -> list[str]:
    """``text`` wrapped as the lines `` * ...`` of a C block comment."""
    return [f" * {line}" for line in textwrap.wrap(text, width - 3)]


def wrapper_header(c: CLayout) -> str:
    """``NAME.h``: the structs with units, the sizes and the three calls.

    Parameters
    ----------
    c : CLayout
        The export's layout.

    Returns
    -------
    str
        The C header (``c_templates/NAME.h`` filled in).
    """
    states = _declarations(c.state_fields) or "    /* (this controller has no states of its own) */"
    return render(
        "NAME.h",
        name=c.name,
        macro=c.macro,
        method=c.method,
        about="\n".join(comment_lines(_header_about(c))),
        usage="\n".join(
            [*comment_lines(_header_usage(c)), " *", *comment_lines(_header_conventions(c))]
        ),
        step_fn=c.step_fn,
        sample_time=c_number(c.sample_time),
        rate_hz=c_number(c.rate_hz),
        n=c.n,
        n_state=c.n_state,
        embedded=int(c.trajectory == "embedded"),
        input_fields=_declarations(c.input_fields),
        output_fields=_declarations(c.output_fields),
        state_fields=states,
    )


def _declarations(fields) -> str:
    """The member lines of a struct, one per field (empty for no fields).

    Parameters
    ----------
    fields : sequence of CField

    Returns
    -------
    str
    """
    return "\n".join(f.declaration() for f in fields)


def _header_about(c: CLayout) -> str:
    """The header comment's first paragraph: what was generated, by what, with which settings.

    Parameters
    ----------
    c : CLayout
        The export's layout.

    Returns
    -------
    str
    """
    return (
        f"{c.description}. Generated by {c.generator} for environment {c.environment} "
        f"({c.environment_text}); sampling period T = {c.sample_time:g} s ({c.rate_hz:g} Hz), "
        f"discretization '{c.discretization}', reference trajectory '{c.trajectory}'. "
        f"{c.baked[0].upper()}{c.baked[1:]} are constants inside {c.step_fn}.c."
    )


def _header_usage(c: CLayout) -> str:
    """The header comment's second paragraph: how to call the library every T.

    Parameters
    ----------
    c : CLayout
        The export's layout.

    Returns
    -------
    str
    """
    N = c.name
    return (
        f"Every T seconds: fill the {N}_input from the sampled joint state, call {N}_step and "
        "hold output.tau until the next sample (zero-order hold). Reentrant: everything that "
        f"changes lives in the caller's {N}_state (one per controller instance); no global "
        "variable changes, nothing is allocated."
    )


def _header_conventions(c: CLayout) -> str:
    """The header comment's third paragraph: the joints, their units, sign and zero; the
    reference after its end."""
    joints = ", ".join(
        f"{k + 1}: {name} ({kind}, q in {'m' if kind == 'prismatic' else 'rad'})"
        for k, (name, kind) in enumerate(c.joints)
    )
    return (
        f"Conventions. The joints, in the order of q, qdot and tau (base to tip): {joints}. "
        "Each q is the joint coordinate of the arm's model file: its zero and its positive "
        "sense are the file's (a DH model's theta_i, a URDF joint's position along or about "
        "its <axis>); qdot in rad/s (m/s), tau in N m (N) acting in the sense of positive q. "
        "t is the time of the reference, from its start; after the reference's end q_d holds "
        "its final point (zero qdot_d, qddot_d)."
    )


def _pack(fields, vector: str, struct: str, into_vector: bool) -> list[str]:
    """Copy loops between struct members and a packed vector (one line per member)."""
    lines, offset = [], 0
    for f in fields:
        member = f"{struct}->{f.name}"
        if f.size == 1:
            a, b = f"{vector}[{offset}]", member
        else:
            a, b = f"{vector}[{offset} + i]", f"{member}[i]"
        copy = f"{a} = {b};" if into_vector else f"{b} = {a};"
        lines.append(f"    {copy}" if f.size == 1 else f"    for (i = 0; i < {f.size}; ++i) {copy}")
        offset += f.size
    return lines


def wrapper_source(c: CLayout) -> str:
    """``NAME.c``: pack the state, call the generated step, unpack.

    Parameters
    ----------
    c : CLayout
        The export's layout.

    Returns
    -------
    str
        The C source: the initial state, ``NAME_initialize``, ``NAME_step``,
        ``NAME_terminate``.
    """
    N = c.name
    lines = [
        f"/* {N}.c -- see {N}.h.  Generated by {c.generator}. */",
        f'#include "{N}.h"',
        "",
        *_initial_state(c),
        *_initialize_function(c),
        "",
        *_step_function(c),
        "",
        *_terminate_function(c),
        "",
    ]
    return "\n".join(lines)


def _initial_state(c: CLayout) -> list[str]:
    """The constant ``NAME_x0``: the design's initial state, packed (no lines without states).

    Parameters
    ----------
    c : CLayout
        The export's layout.

    Returns
    -------
    list of str
        The lines of C, a blank line last.
    """
    if not c.n_state:
        return []
    values = ", ".join(c_number(v) for v in c.x0)
    return [
        "/* the design's initial controller state, packed in the order of the state struct */",
        f"static const double {c.name}_x0[{c.n_state}] = {{{values}}};",
        "",
    ]


def _initialize_function(c: CLayout) -> list[str]:
    """``NAME_initialize``: the states from ``NAME_x0``, the work arrays zeroed.

    Parameters
    ----------
    c : CLayout
        The export's layout.

    Returns
    -------
    list of str
        The lines of C.
    """
    N, M = c.name, c.macro
    return [
        f"void {N}_initialize({N}_state* state) {{",
        "    int i;",
        *_pack(c.state_fields, f"{N}_x0", "state", into_vector=False),
        f"    for (i = 0; i < {M}_SZ_IW; ++i) state->iw[i] = 0;",
        f"    for (i = 0; i < {M}_SZ_W; ++i) state->w[i] = 0.0;",
        "}",
    ]


def _step_function(c: CLayout) -> list[str]:
    """``NAME_step``: pack the state, point the arguments, call the generated step, unpack.

    Parameters
    ----------
    c : CLayout
        The export's layout.

    Returns
    -------
    list of str
        The lines of C.
    """
    N, M = c.name, c.macro
    finite = "(v - v == 0.0)"  # false for NaN and +-inf, without <math.h>
    nx = c.n_state
    return [
        f"int {N}_step({N}_state* state, const {N}_input* input, {N}_output* output) {{",
        *_step_locals(c),
        "    /* every input finite, else nothing is computed (the input struct: doubles only) */",
        f"    for (k = 0; k < (int) (sizeof({N}_input) / sizeof(double)); ++k) {{",
        "        double v = ((const double*) input)[k];",
        f"        if (!{finite}) return {M}_NONFINITE_INPUT;",
        "    }",
        *_pack(c.state_fields, "x", "state", into_vector=True),
        *_step_pointers(c),
        f"    status = {c.step_fn}(arg, res, state->iw, state->w, 0);",
        f"    if (status != 0) return {M}_STEP_FAILED;",
        "    /* the torque and the next state finite, else the state is kept */",
        f"    for (k = 0; k < (int) (sizeof({N}_output) / sizeof(double)); ++k) {{",
        "        double v = ((const double*) output)[k];",
        f"        if (!{finite}) return {M}_DIVERGED;",
        "    }",
        *(
            [
                f"    for (k = 0; k < {nx}; ++k) {{",
                "        double v = x_next[k];",
                f"        if (!{finite}) return {M}_DIVERGED;",
                "    }",
            ]
            if nx
            else []
        ),
        *_pack(c.state_fields, "x_next", "state", into_vector=False),
        f"    return {M}_OK;",
        "}",
    ]


def _step_locals(c: CLayout) -> list[str]:
    """The local variables of ``NAME_step``: argument and result pointers, packed states.

    Parameters
    ----------
    c : CLayout
        The export's layout.

    Returns
    -------
    list of str
        The declarations (C89: before any statement).
    """
    nx = c.n_state
    lines = [
        f"    const casadi_real* arg[{c.macro}_SZ_ARG];",
        f"    casadi_real* res[{c.macro}_SZ_RES];",
    ]
    if nx:
        lines += [
            f"    casadi_real x[{nx}]; /* x_k, packed */",
            f"    casadi_real x_next[{nx}]; /* x_(k+1), packed */",
        ]
    lines.append("    int status;")
    lines.append("    int k; /* the finiteness checks' counter */")
    if any(f.size > 1 for f in c.state_fields):  # a copy loop needs its counter
        lines.append("    int i;")
    return lines


def _step_pointers(c: CLayout) -> list[str]:
    """``arg[i]``, ``res[i]`` of the generated step: the struct members, or the packed states.

    Parameters
    ----------
    c : CLayout
        The export's layout.

    Returns
    -------
    list of str
        The assignments, in the order of the step Function's inputs, then outputs (a
        stateless controller's state input and output are null pointers).
    """
    nx = c.n_state
    inputs = {f.name: f for f in c.input_fields}
    outputs = {f.name: f for f in c.output_fields}
    lines = []
    for i, name in enumerate(c.inputs):
        where = "x" if name == "state" else inputs[name].pointer("input")
        lines.append(f"    arg[{i}] = {where if nx or name != 'state' else '0'};")
    for i, name in enumerate(c.outputs):
        where = "x_next" if name == "state_next" else outputs[name].pointer("output")
        lines.append(f"    res[{i}] = {where if nx or name != 'state_next' else '0'};")
    return lines


def _terminate_function(c: CLayout) -> list[str]:
    """``NAME_terminate``: the whole state zeroed byte by byte.

    Parameters
    ----------
    c : CLayout
        The export's layout.

    Returns
    -------
    list of str
        The lines of C.
    """
    N = c.name
    return [
        f"void {N}_terminate({N}_state* state) {{",
        "    unsigned char* p = (unsigned char*) state;",
        "    unsigned long i;",
        f"    for (i = 0; i < (unsigned long) sizeof({N}_state); ++i) p[i] = 0;",
        "}",
    ]


def makefile(c: CLayout) -> str:
    """``Makefile``: targets all, run, clean; CC and CFLAGS overridable."""
    N = c.name
    lib_objs = f"{N}.o {N}_discrete.o"
    ex_objs = f"example.o {N}_arm.o {N}_reference.o"
    return "\n".join(
        [
            f"# Makefile of the exported controller {N} (generated by {c.generator}).",
            "#   make          the static library lib" + N + ".a and the closed-loop ./example",
            "#   make run      run the example: one JSON line (exit status 1: it diverged)",
            "#   make clean    remove what make built",
            "# Override the compiler and its flags: make CC=clang CFLAGS='-O3 -std=c99'",
            "CFLAGS ?= -O2 -std=c99",
            "LDLIBS ?= -lm",
            "",
            "all: lib" + N + ".a example",
            "",
            f"lib{N}.a: {lib_objs}",
            f"\t$(AR) rcs $@ {lib_objs}",
            "",
            f"example: {ex_objs} lib{N}.a",
            f"\t$(CC) $(CFLAGS) $(LDFLAGS) -o $@ {ex_objs} lib{N}.a $(LDLIBS)",
            "",
            f"{N}.o: {N}.c {N}.h {N}_discrete.h",
            f"\t$(CC) $(CFLAGS) -c {N}.c",
            f"{N}_discrete.o: {N}_discrete.c {N}_discrete.h",
            f"\t$(CC) $(CFLAGS) -c {N}_discrete.c",
            f"{N}_arm.o: {N}_arm.c {N}_arm.h",
            f"\t$(CC) $(CFLAGS) -c {N}_arm.c",
            f"{N}_reference.o: {N}_reference.c {N}_reference.h",
            f"\t$(CC) $(CFLAGS) -c {N}_reference.c",
            f"example.o: example.c {N}.h {N}_discrete.h {N}_arm.h {N}_reference.h",
            "\t$(CC) $(CFLAGS) -c example.c",
            "",
            "run: example",
            "\t./example",
            "",
            "clean:",
            f"\trm -f example lib{N}.a {lib_objs} {ex_objs}",
            "",
            ".PHONY: all run clean",
            "",
        ]
    )
