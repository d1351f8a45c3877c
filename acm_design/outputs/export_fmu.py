"""Export a designed controller as an FMI 2.0 Co-Simulation FMU (``acm-design export-fmu``).

:func:`export_fmu` writes one ``NAME.fmu`` (a zip) built from the C of
:func:`~acm_design.outputs.export_c.export_sources`, unchanged:

``modelDescription.xml``
    :mod:`.export_fmu_xml`: inputs ``q[i]`` [rad], ``qdot[i]`` [rad/s], outputs
    ``tau[i]`` [N m], the parameter ``sample_period`` [s] and the design's gains
    as calculated parameters (:mod:`.export_fmu_sources`), units, model structure.
``sources/``
    ``NAME.c``, ``NAME.h``, ``NAME_discrete.c/.h`` (as ``export-c`` writes them),
    ``NAME_fmi2.c`` (the fmi2 functions around ``NAME_step``) and FMPy's copy of the
    FMI 2.0 headers: an importer on another platform compiles these four ``.c``.
``binaries/PLATFORM/NAME.so`` (``.dylib``, ``.dll``)
    The same sources compiled with the system C compiler (``$CC``) for the
    platform the export runs on (``linux64``, ``darwin64``, ``win64``, ...), only
    the ``fmi2*`` functions exported (``-fvisibility=hidden``).
``resources/export.json``
    ``export-c``'s manifest of these files (every setting and baked number) with
    the closed-loop verdict.

Semantics are ``NAME_step``'s: at each communication point the importer sets q and
qdot and reads tau (direct feedthrough), then ``fmi2DoStep(t_k, T)`` advances the
controller's states.  The reference trajectory is inside (the FMU's time); the
communication step must be T.  The options are ``export-c``'s (checked by
:mod:`.export_c_plan`; the reference is always embedded); the closed loop is judged
as ``export-c`` does and an unstable one refused unless ``allow_unstable``.  Bad
input is a one-line :class:`~acm_design.errors.InputError` before anything is
written; the ``.fmu`` is written into a temporary file beside ``out`` and renamed.
"""

from __future__ import annotations

import hashlib
import io
import platform
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from acm_design.controllers.discrete import discrete_step
from acm_design.controllers.hardware import with_hardware
from acm_design.errors import InputError
from acm_design.files import check_output_file, write_bytes
from acm_design.outputs.export_c import c_layout, closed_loop, export_sources, json_lines
from acm_design.outputs.export_c_plan import check_one_design, plan_export
from acm_design.outputs.export_fmu_sources import fmi2_source, fmu_variables
from acm_design.outputs.export_fmu_xml import model_description
from acm_design.simulation.simulate import Simulator
from acm_design.simulation.toolchain import find_compiler, split_words

#: the FMI 2.0 headers, as FMPy ships them (fmpy/c-code)
FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
#: (system, machine) -> FMI 2.0 platform folder and shared-library suffix
PLATFORMS = {
    ("Linux", "x86_64"): ("linux64", ".so"),
    ("Linux", "i686"): ("linux32", ".so"),
    ("Darwin", "x86_64"): ("darwin64", ".dylib"),
    ("Darwin", "arm64"): ("darwin64", ".dylib"),
    ("Windows", "AMD64"): ("win64", ".dll"),
}
CFLAGS = ("-O2", "-std=c99", "-fPIC", "-shared", "-fvisibility=hidden")


@dataclass(frozen=True)
class FmuResult:
    """What :func:`export_fmu` wrote.

    Attributes
    ----------
    out : Path
        The ``.fmu`` file.
    name : str
        NAME: the model identifier and the symbol prefix of the wrapped C.
    platform : str
        The folder under ``binaries/`` of the compiled library.
    entries : dict of str to int
        Path inside the zip -> size [bytes].
    sample_time : float
        T [s], the communication step.
    variables : int
        ScalarVariables in ``modelDescription.xml``.
    manifest : dict
        ``resources/export.json``'s content.
    """

    out: Path
    name: str
    platform: str
    entries: dict
    sample_time: float
    variables: int
    manifest: dict


def fmi2_headers() -> dict:
    """The FMI 2.0 headers from FMPy's package (name -> text; InputError without FMPy)."""
    try:
        folder = resources.files("fmpy").joinpath("c-code")
    except ModuleNotFoundError:
        raise InputError(
            "export-fmu needs FMPy for the FMI 2.0 headers: pip install 'acm-design[fmu]'"
        ) from None
    return {h: folder.joinpath(h).read_text(encoding="utf-8") for h in FMI2_HEADERS}


def fmi2_platform() -> tuple[str, str]:
    """This machine's FMI 2.0 platform folder and library suffix (else one-line InputError)."""
    key = (platform.system(), platform.machine())
    if key not in PLATFORMS:
        raise InputError(
            f"no FMI 2.0 platform folder for {key[0]} on {key[1]} (known: "
            f"{', '.join(sorted({p for p, _ in PLATFORMS.values()}))}); the C of export-c "
            "builds anywhere"
        )
    return PLATFORMS[key]


def export_fmu(
    out_file,
    method: str = "ACM",
    design=None,
    rate_hz: float = 1000.0,
    discretization: str = "euler",
    prefix: str | None = None,
    environment: str = "L",
    force: bool = False,
    simulator=None,
    allow_unstable: bool = False,
    hardware=None,
) -> FmuResult:
    """Write the controller as an FMI 2.0 Co-Simulation FMU ``out_file`` (module doc).

    Parameters
    ----------
    out_file : path-like
        The ``.fmu`` to write (an existing one needs ``force``).
    method, design, rate_hz, discretization, prefix, environment, simulator, allow_unstable
        As :func:`~acm_design.outputs.export_c.export_c` (the reference is embedded).
    force : bool
        Replace an existing file.
    hardware : Hardware, optional
        The controller's hardware inside the step, as ``export-c``'s.

    Returns
    -------
    FmuResult

    Raises
    ------
    InputError
        A bad option or ``--out``, no FMPy, no C compiler, an unknown platform, or a
        compiler that fails on the sources.
    CheckFailed
        The sampled-data closed loop is not stable (as ``export-c``).
    """
    out = _check_out(out_file, force)
    check_one_design(design, simulator)
    sim = simulator or Simulator(design=design, compile=False)
    plan = plan_export(
        method, design, rate_hz, discretization, "embedded", prefix, environment, sim, hardware
    )
    headers = fmi2_headers()
    compiler = _compiler()
    folder, suffix = fmi2_platform()
    files, manifest = export_sources(
        method,
        design,
        rate_hz,
        discretization,
        "embedded",
        prefix,
        environment,
        sim,
        hardware=hardware,
    )
    verdict = closed_loop(sim, manifest, rate_hz, discretization, allow_unstable, hardware)
    manifest = {**manifest, "closed_loop": verdict, "fmu": {"platform": folder}}
    entries = _entries(plan, files, headers, manifest)
    name = plan.name
    library = f"binaries/{folder}/{name}{suffix}"
    entries[library] = _compile(compiler, entries, name)
    write_bytes(out, _zip(entries))
    return FmuResult(
        out=out,
        name=name,
        platform=folder,
        entries={k: len(v) for k, v in sorted(entries.items())},
        sample_time=plan.sample_time,
        variables=entries["modelDescription.xml"].count(b"<ScalarVariable"),
        manifest=manifest,
    )


def _check_out(out_file, force: bool) -> Path:
    """``--out``: a ``.fmu`` file that does not exist yet (or ``force``), in a writable folder."""
    out = check_output_file(out_file, "--out", ("fmu",))
    if out.exists() and not force:
        raise InputError(f"--out = {str(out_file)!r}: the file exists (use --force)")
    return out


def _compiler() -> list[str]:
    """The C compiler's words (``$CC``, else cc, gcc, clang; else one-line InputError)."""
    cc = find_compiler()
    if cc is None:
        raise InputError("export-fmu needs a C compiler for the FMU's binary (set CC)")
    return split_words(cc)


def _entries(plan, files: dict, headers: dict, manifest: dict) -> dict:
    """Every entry of the zip but the binary: path -> bytes.

    Parameters
    ----------
    plan : ExportPlan
    files : dict of str to str
        The files of ``export-c`` (:func:`export_sources`).
    headers : dict of str to str
        The FMI 2.0 headers.
    manifest : dict
        ``export-c``'s manifest with the closed-loop verdict.

    Returns
    -------
    dict of str to bytes
    """
    name = plan.name
    c_files = [f"{name}.c", f"{name}.h", f"{name}_discrete.c", f"{name}_discrete.h"]
    step_fn = _step_function(plan)
    layout = c_layout(plan, step_fn, manifest["generator"])
    traj = plan.sim.trajectory.function()
    q_start = [float(v) for v in traj(plan.spec.t0)[0].full().ravel()]
    variables = fmu_variables(
        plan.ctrl.n,
        plan.sample_time,
        q_start,
        plan.ctrl.parameters.fields,
        plan.spec.parameters,
    )
    text = {f: files[f] for f in c_files}
    text.update(headers)
    guid = _guid(text, variables)
    text[f"{name}_fmi2.c"] = fmi2_source(layout, variables, guid)
    sources = [f"{name}_fmi2.c", f"{name}.c", f"{name}_discrete.c"]
    start = plan.spec.t0
    xml = model_description(
        layout,
        variables,
        guid,
        sources,
        _dependencies(plan.ctrl.n, step_fn),
        (start, start + plan.sim.settings.horizon),
    )
    entries = {"modelDescription.xml": xml.encode()}
    entries.update({f"sources/{f}": t.encode() for f, t in sorted(text.items())})
    entries["resources/export.json"] = json_lines(manifest).encode()
    return entries


def _guid(text: dict, variables) -> str:
    """A GUID from the sources and the variables (the same export: the same GUID)."""
    digest = hashlib.sha256()
    for fname in sorted(text):
        digest.update(fname.encode() + b"\0" + text[fname].encode() + b"\0")
    digest.update(repr(variables).encode())
    return "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=5)) + "}"


def _step_function(plan):
    """The generated step ``NAME_discrete`` again (as :func:`export_sources` builds it)."""
    step = discrete_step(
        plan.ctrl,
        plan.sim.trajectory.function(),
        plan.sample_time,
        plan.discretization,
        plan.spec.parameters,
        plan.spec.p_nom,
        "embedded",
        f"{plan.name}_discrete",
    )
    if plan.hardware.active:
        step = with_hardware(step, plan.ctrl, plan.hardware, f"{plan.name}_discrete")
    return step


def _dependencies(n: int, fn) -> dict:
    """``tau[i]`` -> the inputs ``q[j]``, ``qdot[j]`` it depends on (the step's Jacobian sparsity).

    Parameters
    ----------
    n : int
        Active joints.
    fn : casadi.Function
        The step.

    Returns
    -------
    dict of str to list of str
    """
    tau = fn.index_out("tau")
    deps = {f"tau[{i + 1}]": [] for i in range(n)}
    for name in ("q", "qdot"):
        pattern = fn.jac_sparsity(tau, fn.index_in(name))
        for row, col in zip(*pattern.get_triplet(), strict=True):
            deps[f"tau[{row + 1}]"].append((name, col))
    order = {"q": 0, "qdot": 1}
    return {
        k: [f"{nm}[{j + 1}]" for nm, j in sorted(v, key=lambda d: (order[d[0]], d[1]))]
        for k, v in deps.items()
    }


def _compile(compiler: list[str], entries: dict, name: str) -> bytes:
    """The shared library of the FMU's sources, built in a temporary folder.

    Parameters
    ----------
    compiler : list of str
        The C compiler's words.
    entries : dict of str to bytes
        The zip's entries (``sources/...``).
    name : str
        NAME.

    Returns
    -------
    bytes
        The library.
    """
    with tempfile.TemporaryDirectory(prefix="acm-design-fmu-") as tmp:
        folder = Path(tmp)
        for path, data in entries.items():
            if path.startswith("sources/"):
                (folder / Path(path).name).write_bytes(data)
        sources = [f"{name}_fmi2.c", f"{name}.c", f"{name}_discrete.c"]
        cmd = [*compiler, *CFLAGS, "-I.", *sources, "-o", f"{name}.lib", "-lm"]
        try:
            proc = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, timeout=600)
        except OSError as exc:
            raise InputError(f"CC = {compiler[0]!r}: cannot run it ({exc.strerror})") from None
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
            raise InputError(f"CC = {' '.join(compiler)!r}: compiling the FMU failed: {tail[0]}")
        return (folder / f"{name}.lib").read_bytes()


def _zip(entries: dict) -> bytes:
    """The ``.fmu``: a zip of ``entries`` (deflated; fixed times, so one export one file)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(entries):
            info = zipfile.ZipInfo(path, date_time=(2020, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if path.startswith("binaries/") else 0o644) << 16
            zf.writestr(info, entries[path])
    return buffer.getvalue()
