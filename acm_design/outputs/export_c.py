"""Export any designed controller as a standalone, allocation-free, sampled-data C library.

:func:`export_c` writes one folder (prefix ``NAME``, default the method's
name in lower case):

``NAME_discrete.c``, ``NAME_discrete.h``
    CasADi-generated C of the step Function
    :func:`acm_design.controllers.discrete.discrete_step` with the design's
    parameters (gains, P of (2.5)) and the nominal model's parameters baked
    in as constants; CodeGenerator options ``with_header`` (the size macros
    ``NAME_discrete_SZ_ARG/RES/IW/W``), ``prefix`` (internal helpers become
    ``NAME_discrete_i_*``), ``casadi_int = int``; no ``with_mem``.
``NAME.h``, ``NAME.c``
    The hand-written-style wrapper (:mod:`.export_c_sources`):
    ``NAME_initialize``, ``NAME_step``, ``NAME_terminate``, the structs
    ``NAME_input``, ``NAME_output``, ``NAME_state`` (the work arrays live in
    the state: reentrant, no globals that change), ``NAME_SAMPLE_TIME``.
``NAME_reference.c/.h``
    The reference trajectory ``NAME_reference(t) -> (q_d, qdot_d,
    qddot_d)`` (CasADi-generated; with ``trajectory="embedded"`` the step
    already contains it).
``NAME_arm.c/.h``
    The true arm of the chosen environment (ACM/L: 5 kg payload), its
    parameters baked in: ``NAME_arm_qddot(q, qdot, tau)`` (3.1) and
    ``NAME_arm_hand(q)``; used by ``example.c`` only.
``example.c``, ``Makefile``, ``README.md``, ``export.json``
    The closed loop in C (:mod:`.export_c_example`) printing one JSON line;
    ``make`` / ``make run`` / ``make clean``; how to call and regenerate; every
    setting and baked number.

The sampling period must be a whole multiple M of the simulation step h (the
example and the Python sampled-data simulation evaluate the controller on the
integration grid); ``NAME_SAMPLE_TIME`` is exactly ``M h``.  Generated code is
searched for ``malloc``/``calloc``/``realloc``/``free``; finding one is a bug
(``RuntimeError``).  Bad input (unknown method, a rate that is not positive
and finite or whose period is not a multiple of h, an unwritable ``out``, an
existing non-empty ``out`` without ``force``) is a one-line
:class:`~acm_design.errors.InputError` before anything is written.  The
folder is written into a temporary folder beside ``out`` and renamed into
place; with ``force`` an earlier export is replaced as a whole, and in any
other non-empty folder the files are replaced one by one (files of one's own
stay).  The options are checked and resolved by :mod:`.export_c_plan`; the
fixed text of ``NAME.h``, ``example.c`` and ``README.md`` is in template files
(:mod:`.export_c_templates`).
"""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from acm_design import __version__
from acm_design.controllers.discrete import discrete_step
from acm_design.controllers.hardware import IO_FIELDS, with_hardware
from acm_design.errors import CheckFailed
from acm_design.files import dumps
from acm_design.model.dynamics import build_functions
from acm_design.model.trajectory_limits import joint_names, prismatic_joints
from acm_design.outputs.export_c_example import example_source, readme
from acm_design.outputs.export_c_folder import SCHEMA, check_out, install
from acm_design.outputs.export_c_plan import ExportPlan, check_one_design, plan_export
from acm_design.outputs.export_c_sources import (
    CField,
    CLayout,
    makefile,
    wrapper_header,
    wrapper_source,
)
from acm_design.simulation.realism import Realism
from acm_design.simulation.simulate import Simulator

ALLOCATION = re.compile(r"\b(malloc|calloc|realloc|free)\s*\(")
BUILD_PRODUCTS = ("example", "*.o", "lib*.a")


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_c` wrote.

    Attributes
    ----------
    out : Path
        The folder.
    name : str
        The symbol prefix NAME.
    files : dict of str to int
        File name -> size [bytes].
    sample_time : float
        T = M h [s].
    steps_per_sample : int
        M = T / h.
    work : dict of str to int
        ``sz_arg``, ``sz_res``, ``sz_iw``, ``sz_w`` of the step Function.
    manifest : dict
        The content of ``export.json``.
    """

    out: Path
    name: str
    files: dict
    sample_time: float
    steps_per_sample: int
    work: dict
    manifest: dict

    @classmethod
    def of(cls, out: Path, files: dict, manifest: dict) -> ExportResult:
        """The result of writing ``files`` (name -> text) with ``manifest`` into ``out``."""
        return cls(
            out=out,
            name=manifest["name"],
            files={f: len(text.encode()) for f, text in sorted(files.items())},
            sample_time=manifest["sample_time"],
            steps_per_sample=manifest["steps_per_sample"],
            work=manifest["work"],
            manifest=manifest,
        )

    @property
    def c_bytes(self) -> int:
        """Bytes of C (``.c`` and ``.h``) of the controller library alone."""
        lib = (f"{self.name}.c", f"{self.name}.h", f"{self.name}_discrete.c")
        return sum(self.files[f] for f in (*lib, f"{self.name}_discrete.h"))


def find_allocations(text: str) -> list[str]:
    """The calls of malloc/calloc/realloc/free in C source text (none expected)."""
    return sorted({m.group(1) for m in ALLOCATION.finditer(text)})


def _generate(functions, file_stem: str, prefix: str) -> dict[str, str]:
    """CasADi C of ``functions`` in one file pair ``file_stem.c/.h`` (module doc)."""
    opts = {"with_header": True, "prefix": prefix, "casadi_int": "int", "verbose": False}
    gen = ca.CodeGenerator(f"{file_stem}.c", opts)
    for fn in functions:
        gen.add(fn)
    with tempfile.TemporaryDirectory() as tmp:
        gen.generate(tmp + os.sep)
        return {
            f"{file_stem}{ext}": (Path(tmp) / f"{file_stem}{ext}").read_text()
            for ext in (".c", ".h")
        }


def _renamed(fn: ca.Function, name: str) -> ca.Function:
    """The same (SX) Function under another name (no extra call level), outputs dense."""
    ins = fn.sx_in()
    outs = [ca.densify(v) for v in fn.call(ins)]
    return ca.Function(name, ins, outs, fn.name_in(), fn.name_out())


def _c_fields(fields, docs=None) -> tuple:
    """The controller's Fields as C struct members (a field without a doc: ``docs`` or its name)."""
    return tuple(
        CField(f.name, f.rows, f.cols, f.unit, f.doc or (docs or {}).get(f.name, f.name))
        for f in fields
    )


def export_sources(
    method: str = "ACM",
    design=None,
    rate_hz: float = 1000.0,
    discretization: str = "euler",
    trajectory: str = "embedded",
    prefix: str | None = None,
    environment: str = "L",
    simulator=None,
    out_name: str | None = None,
    hardware=None,
) -> tuple[dict, dict]:
    """Every file of an export as text, nothing written (arguments as :func:`export_c`).

    Returns
    -------
    (dict, dict)
        File name -> text, and the manifest (``export.json``'s content).
    """
    plan = plan_export(
        method,
        design,
        rate_hz,
        discretization,
        trajectory,
        prefix,
        environment,
        simulator,
        hardware,
    )
    generator = f"acm-design {__version__} (CasADi {ca.__version__})"
    files, step_fn = _casadi_files(plan)
    layout = c_layout(plan, step_fn, generator)
    files.update(_hand_written(layout))
    _check_allocations(files)
    command = _command(plan, out_name)
    manifest = _manifest(plan, files, generator, command)
    files["README.md"] = readme(layout, _file_roles(plan.name, plan.sim.trajectory.kind), command)
    manifest["files"] = {f: len(files[f].encode()) for f in sorted(files)}
    files["export.json"] = json_lines(manifest)
    return files, manifest


def _casadi_files(plan: ExportPlan) -> tuple[dict, ca.Function]:
    """The CasADi-generated C: the step, the reference, the true arm (module doc).

    Returns
    -------
    (dict, casadi.Function)
        File name -> text, and the step Function ``NAME_discrete``.
    """
    name, spec = plan.name, plan.spec
    traj = plan.sim.trajectory.function()
    step_fn = discrete_step(
        plan.ctrl,
        traj,
        plan.sample_time,
        plan.discretization,
        spec.parameters,
        spec.p_nom,
        plan.trajectory,
        f"{name}_discrete",
    )
    if plan.hardware.active:  # saturation, anti-windup, velocity estimate around the step
        step_fn = with_hardware(step_fn, plan.ctrl, plan.hardware, f"{name}_discrete")
    reference = _renamed(traj, f"{name}_reference")
    dyn = _arm_functions(plan.ctrl, spec.p_true, name)
    files = {}
    files.update(_generate([step_fn], f"{name}_discrete", f"{name}_discrete_i"))
    files.update(_generate([reference], f"{name}_reference", f"{name}_reference_i"))
    files.update(_generate(dyn, f"{name}_arm", f"{name}_arm_i"))
    return files, step_fn


def _io_fields(ctrl, trajectory: str, hardware: bool = False) -> tuple[list, list]:
    """The members of ``NAME_input`` (the sample; the reference too if an input) and
    ``NAME_output`` (the torque, then the controller's diagnostics).

    Returns
    -------
    (list of CField, list of CField)
    """
    inputs = [
        CField("t", 1, unit="s", doc="sampling instant t_k"),
        CField("q", ctrl.n, unit="rad", doc="measured joint angles q(t_k)"),
        CField("qdot", ctrl.n, unit="rad_s", doc="measured joint velocities qdot(t_k)"),
    ]
    if trajectory == "input":
        inputs += [
            CField("q_d", ctrl.n, unit="rad", doc="reference q_d(t_k)"),
            CField("qdot_d", ctrl.n, unit="rad_s", doc="reference velocity qdot_d(t_k)"),
            CField("qddot_d", ctrl.n, unit="rad_s2", doc="reference acceleration qddot_d(t_k)"),
        ]
    outputs = [CField("tau", ctrl.n, unit="Nm", doc="joint torques, held until the next sample")]
    if hardware:
        outputs += [
            CField("tau_command", ctrl.n, unit="Nm", doc="the controller's torque before limits"),
            CField("limited", 1, unit="-", doc="1: a torque limit made tau differ from it"),
            CField("qdot_used", ctrl.n, unit="rad_s", doc="the velocity the step used"),
        ]
    outputs += list(_c_fields(ctrl.diagnostics.fields))
    return inputs, outputs


def c_layout(plan: ExportPlan, step_fn: ca.Function, generator: str) -> CLayout:
    """What the hand-written C and the README need to know of the export.

    Parameters
    ----------
    plan : ExportPlan
    step_fn : casadi.Function
        The generated step (its input and output names, in order).
    generator : str
        ``acm-design VERSION (CasADi VERSION)``.

    Returns
    -------
    CLayout
    """
    ctrl = plan.ctrl
    inputs, outputs = _io_fields(ctrl, plan.trajectory, plan.hardware.active)
    states = _c_fields(ctrl.states.fields)
    if plan.hardware.active:
        states += tuple(
            CField(name, ctrl.n if size == "n" else size, unit=unit, doc=f"hardware: {doc}")
            for name, size, unit, doc in IO_FIELDS
        )
    return CLayout(
        name=plan.name,
        step_fn=f"{plan.name}_discrete",
        inputs=tuple(step_fn.name_in()),
        outputs=tuple(step_fn.name_out()),
        input_fields=tuple(inputs),
        output_fields=tuple(outputs),
        state_fields=states,
        x0=tuple(float(v) for v in plan.x0),
        n=ctrl.n,
        sample_time=plan.sample_time,
        rate_hz=plan.rate_hz,
        steps_per_sample=plan.steps_per_sample,
        step=plan.step,
        horizon=plan.sim.settings.horizon,
        t0=plan.spec.t0,
        method=plan.method,
        description=ctrl.description[:1].upper() + ctrl.description[1:],
        environment=plan.environment,
        environment_text=plan.environment_text,
        discretization=plan.discretization,
        trajectory=plan.trajectory,
        generator=generator,
        parameters=ctrl.parameters.names,
        joints=_joints(plan.sim.model.arm),
    )


def _joints(arm) -> tuple:
    """``(name, kind)`` of each driven joint, base to tip (the order of q and tau)."""
    kinds = ["prismatic" if p else "revolute" for p in prismatic_joints(arm)]
    return tuple(zip(joint_names(arm), kinds, strict=True))


def _hand_written(layout: CLayout) -> dict:
    """The wrapper ``NAME.h``, ``NAME.c``, the closed loop ``example.c`` and the ``Makefile``."""
    return {
        f"{layout.name}.h": wrapper_header(layout),
        f"{layout.name}.c": wrapper_source(layout),
        "example.c": example_source(layout),
        "Makefile": makefile(layout),
    }


def _check_allocations(files: dict) -> None:
    """``RuntimeError`` if any file calls malloc/calloc/realloc/free (a bug: module doc)."""
    for fname, text in files.items():
        found = find_allocations(text)
        if found:
            raise RuntimeError(f"{fname}: the generated C calls {', '.join(found)}")


def _command(plan: ExportPlan, out_name: str | None) -> str:
    """The ``acm-design export-c`` command that writes this export again (into ``out_name``)."""
    return (
        f"acm-design export-c --out {out_name or plan.name + '_c'} --method {plan.method} "
        f"--rate {plan.rate_hz:g} --discretization {plan.discretization} "
        f"--trajectory {plan.trajectory} --prefix {plan.name}"
        + (f" --environment {plan.environment}" if plan.environment != "L" else "")
    )


def _manifest(plan: ExportPlan, files: dict, generator: str, command: str) -> dict:
    """``export.json``'s content: every setting and baked number (``files`` still empty).

    Parameters
    ----------
    plan : ExportPlan
    files : dict of str to str
        The generated files so far (the step's header gives the work sizes).
    generator, command : str
        What generated the export, and how to generate it again.

    Returns
    -------
    dict
    """
    spec, ctrl = plan.spec, plan.ctrl
    return {
        "schema": SCHEMA,
        "generator": generator,
        "name": plan.name,
        "method": plan.method,
        "controller": ctrl.key,
        "environment": plan.environment,
        "rate_hz": plan.rate_hz,
        "sample_time": plan.sample_time,
        "steps_per_sample": plan.steps_per_sample,
        "step": plan.step,
        "horizon": plan.sim.settings.horizon,
        "discretization": plan.discretization,
        "trajectory": plan.trajectory,
        "hardware": plan.hardware.to_json() if plan.hardware.active else None,
        "work": _work(files[f"{plan.name}_discrete.h"], f"{plan.name}_discrete"),
        "state": {f.name: list(f.shape) for f in ctrl.states.fields},
        "initial_state": plan.x0,
        "parameters": {k: np.asarray(v, float).tolist() for k, v in spec.parameters.items()},
        "p_nom": spec.p_nom,
        "p_true": spec.p_true,
        "command": command,
        "files": {},
    }


def json_lines(manifest: dict) -> str:
    """JSON with one top-level entry per line (matrices stay on their line)."""
    rows = [f"  {dumps(key)}: {dumps(value)}" for key, value in manifest.items()]
    return "{\n" + ",\n".join(rows) + "\n}\n"


def _work(header: str, fn_name: str) -> dict:
    """``sz_arg``, ``sz_res``, ``sz_iw``, ``sz_w`` from the generated header's size macros.

    (The generated code's work sizes are its own: they can differ from the
    Function's ``sz_w()`` on CasADi's VM.)
    """
    out = {}
    for key in ("ARG", "RES", "IW", "W"):
        found = re.search(rf"^#define {fn_name}_SZ_{key} (\d+)$", header, re.MULTILINE)
        if found is None:
            raise RuntimeError(f"{fn_name}.h: no size macro {fn_name}_SZ_{key}")
        out[f"sz_{key.lower()}"] = int(found.group(1))
    return out


def _arm_functions(ctrl, p_true, name: str) -> list:
    """``NAME_arm_qddot(q, qdot, tau)`` (3.1) and ``NAME_arm_hand(q)``, true parameters built in."""
    dyn = build_functions(ctrl.geometry_key, ctrl.n_params)
    q, qd, tau = (ca.SX.sym(s, ctrl.n) for s in ("q", "qdot", "tau"))
    qdd = ca.densify(dyn["forward_dynamics"](q, qd, tau, ca.DM(np.asarray(p_true, float))))
    hand = ca.densify(dyn["hand_position"](q))
    return [
        ca.Function(f"{name}_arm_qddot", [q, qd, tau], [qdd], ["q", "qdot", "tau"], ["qddot"]),
        ca.Function(f"{name}_arm_hand", [q], [hand], ["q"], ["p"]),
    ]


def _file_roles(name: str, kind: str) -> dict:
    """File name -> what it is, in the order of the README's table of files (``kind``: the
    reference's, ``4-3-4``, ``quintic``, ...)."""
    return {
        f"{name}.h": "the library's interface: structs with units, sizes, the three calls",
        f"{name}.c": f"`{name}_initialize`, `{name}_step`, `{name}_terminate`",
        f"{name}_discrete.c": "the step, CasADi-generated, the design's numbers built in",
        f"{name}_discrete.h": "its declarations and size macros",
        f"{name}_reference.c": f"the reference trajectory ({kind}, CasADi-generated)",
        f"{name}_reference.h": "its declarations",
        f"{name}_arm.c": "the true arm (example only): forward dynamics (3.1), hand position",
        f"{name}_arm.h": "its declarations",
        "example.c": "the closed loop in C, one JSON line",
        "Makefile": "`make`, `make run`, `make clean`",
        "export.json": "every setting and baked number of this export",
        "README.md": "this file",
    }


def export_c(
    out_dir,
    method: str = "ACM",
    design=None,
    rate_hz: float = 1000.0,
    discretization: str = "euler",
    trajectory: str = "embedded",
    prefix: str | None = None,
    environment: str = "L",
    force: bool = False,
    simulator=None,
    allow_unstable: bool = False,
    hardware=None,
) -> ExportResult:
    """Write the exported C controller into ``out_dir`` (module doc).

    Parameters
    ----------
    out_dir : path-like
        The folder to create (or an empty one; a non-empty one needs ``force``).
    method : str
        A method of the experiments file (``ACM``, ``CTM``, ``PID``, ``SL``).
    design : Design, optional
        Gains and design parameters (default: the paper's; with ``simulator``: its design,
        and another one given here is refused).
    rate_hz : float
        Sampling rate [Hz]; its period must be a whole multiple of h (0.5 ms: 2000/k Hz).
    discretization : {"euler", "rk4"}
        How the controller's states advance over a period (:func:`discrete_step`).
    trajectory : {"embedded", "input"}
        Reference computed inside the step, or given at each sample.
    prefix : str, optional
        Symbol prefix NAME (default: the method in lower case).
    environment : str
        Environment of Table 1 whose true arm and nominal model are built in (no delay).
    force : bool
        Replace an existing non-empty folder (module doc).
    simulator : Simulator, optional
        Design, model, settings (h, horizon) to use (default: ``Simulator(design)``).
    allow_unstable : bool
        Export even when the closed-loop example is not stable (see Raises).
    hardware : Hardware, optional
        Torque saturation, rate limit, anti-windup and velocity estimate inside the step
        (:mod:`acm_design.controllers.hardware`; their state joins the controller's).

    Returns
    -------
    ExportResult

    Raises
    ------
    CheckFailed
        The sampled-data loop the example runs (``simulate METHOD/ENV --sample-rate
        RATE``, judged with its margin: :mod:`acm_design.simulation.verdict`) is not
        stable, unless ``allow_unstable``; then the verdict is in ``export.json``.
    """
    out = check_out(out_dir, force)
    check_one_design(design, simulator)
    sim = simulator or Simulator(design=design, compile=False)
    files, manifest = export_sources(
        method,
        design,
        rate_hz,
        discretization,
        trajectory,
        prefix,
        environment,
        sim,
        out_name=out.name,
        hardware=hardware,
    )
    verdict = closed_loop(sim, manifest, rate_hz, discretization, allow_unstable, hardware)
    manifest = {**manifest, "closed_loop": verdict}
    files = {**files, "export.json": json_lines(manifest)}
    install(files, out)
    return ExportResult.of(out, files, manifest)


def closed_loop(
    sim, manifest: dict, rate_hz, discretization: str, allow_unstable: bool, hardware=None
) -> dict:
    """The verdict on the sampled-data loop the example runs (``closed_loop`` of ``export.json``).

    Parameters
    ----------
    sim : Simulator
    manifest : dict
        The export's manifest (its method and environment name the run).
    rate_hz : float
        Sampling rate [Hz].
    discretization : str
        As :func:`export_c`.
    allow_unstable : bool
        Return the verdict of a loop that is not stable instead of refusing it.

    Returns
    -------
    dict
        ``run``, ``status`` and the verdict's fields.

    Raises
    ------
    CheckFailed
        The loop is not stable and not ``allow_unstable`` (the message tells how
        to replay it).
    """
    run = f"{manifest['method']}/{manifest['environment']}"
    realism = None if hardware is None else Realism(hardware=hardware)
    _res, verdict = sim.judge(
        run, sample_rate=rate_hz, discretization=discretization, realism=realism
    )
    if verdict.verdict != "stable" and not allow_unstable:
        replay = f"simulate {run} --sample-rate {rate_hz:g}" + (
            f" --discretization {discretization}" if discretization != "euler" else ""
        )
        raise CheckFailed(
            f"{run} at {rate_hz:g} Hz ({discretization}) is {verdict.status} in the closed-loop "
            f"example ({replay}); export it at a faster rate or with another design"
        )
    return {"run": run, "status": verdict.status, **verdict.to_json()}
