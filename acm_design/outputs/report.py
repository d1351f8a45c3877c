"""``acm-design report``: the design report (Markdown, self-contained HTML, PNGs, JSON).

:func:`compute_results` runs everything -- the design analysis first (it stops
on a violated assumption before any simulation), then the twelve experiments,
the delay interpretations, the design-set sensitivity and a what-if study of
the model choices -- and returns one JSON-ready dict.  :func:`write_report`
draws the figures, lays the report out (:mod:`acm_design.outputs.report_text`) and
writes ``design-report.md``, ``design-report.html``, the PNGs, ``results.json``
and ``run.json``.

Files
-----
``results.json`` (``"schema": "acm-design-report/4"``) holds every number the
report shows and nothing that changes from one run to the next: two runs of
the same command on the same machine give byte-identical ``results.json``,
Markdown, HTML and PNGs.  Keys:

* ``design`` -- gains, adaptive parameters, settings, experiments file,
  ``is_papers_design`` (false: a design of your own, reported without the
  paper's figures and beside the paper's design instead);
* ``model`` -- parameter source, variants, rounding, armature, hand point;
* ``analysis`` -- the output of ``acm-design analyze --json``;
* ``roles`` -- which method and environment plays which part (from the
  experiments file): ``proposed``, ``baseline``, ``methods``, ``payload_env``,
  ``rounded_env``, ``delay_env``, ``no_delay``, ``delay_twins``;
* ``theorem_check`` -- per no-delay experiment of the proposed method: holds,
  conservatism, d0, d1, d2, mu, c, theta, peaks, ``why`` (the envelope far above
  the error: why, in a sentence; else null) (an unstable run: ``holds`` false and
  a ``note``);
* ``simulation`` -- settings, ``rows`` of Table 2 (each with ``method`` and
  ``environment``; a figure of an unstable run is null, its ``status`` says
  why), ``ratio`` (per environment: max P_e of the proposed method / of the
  baseline), ``papers_design`` (your design only: experiment -> figures of
  the paper's design on it; null for the paper's design);
* ``baselines`` -- every method of the experiments file on every environment:
  ``methods`` (controller, description), ``rows`` (as above),
  ``relative_max_pe`` (method -> environment -> max P_e / the proposed's);
* ``delay_modes`` (mode -> experiment -> figures with ``status``: ``stable``,
  ``unstable`` or ``marginal``, with ``verdict``, ``margin`` and
  ``amplification`` of :mod:`acm_design.simulation.verdict`; figures only for
  a stable verdict; the delay sweep's and the rate sweep's runs carry the same),
  ``sensitivity`` (design set -> eps, leakage, L, ``runs``), ``what_if``;
* ``interpretations`` -- the report's grid of :mod:`acm_design.studies.reproduce`
  (``count``, ``top`` rows with ``rank``, ``label``, ``distance``, ``unstable``,
  ``claims``; ``best_rows``; ``default``: its rank and distance) and
  ``delay_sweep`` (:mod:`acm_design.studies.delay_sweep`); both null for a
  design that is not the paper's; ``tightest_guarantee``
  (:func:`acm_design.studies.tighten_study.tighten_study`: the Q optimisation
  and ``before``/``after`` bounds and runs);
* ``claims`` -- ``id``, statement, confirmed, evidence (a null figure comes
  with a ``note``);
* ``joint_scaling`` -- :mod:`acm_design.studies.joint_scaling` on the reference arms
  (the 3- and 6-joint PUMA 560, UR5, Panda): the parameters each method estimates and
  its states per arm; the regressor's rank and the maximum hand errors only with
  ``--joint-scaling`` (``errors_measured``);
* ``second_engine`` -- :func:`acm_design.studies.mujoco_check.report_section`: the
  exported controller around MuJoCo for the proposed method and the baseline on the
  payload environment (``ran``, ``why_not``, ``mujoco_version``, ``rate_hz``,
  ``target``, per case the two max P_e, their relative difference, ``within_target``
  and the MJCF's D and N against the toolkit's);
* ``realism`` -- :func:`acm_design.studies.realism_study.realism_study` (every method
  with each actuator and sensor setting alone and all together, the proposed method's
  envelope verdict with its margin, and the proposed method over noise seeds);
* ``realism_urdf`` -- with ``--realism-urdf``, the same study on the URDF arm of
  :data:`acm_design.studies.realism_study.URDF_DESIGN` (the UR5), when the design's arm
  is not read from URDF; else null (its libraries would double a cold report's compile
  time);
* ``figures`` -- the PNG file names;
* ``environment`` -- ``command`` (the command line, or for a report made from
  Python the call that makes it again: ``acm_design.write_report(...)``),
  ``versions``, ``platform`` (system, architecture, C library; not the kernel
  build) and ``artifact``
  (``compiled``: compiled C or CasADi's VM, ``library``: its file name, a hash
  of the code, compiler and flags).  Stable on one machine; it describes the
  machine, so a comparison across machines leaves it out.

``run.json`` (``"schema": "acm-design-run/1"``) holds what changes with every
run: ``date``, ``timings`` (seconds per phase of the computation, ``total_s``
for all of it, ``figures_s`` for drawing the figures, ``compile_s`` for the
compilers of every library built in this run, which run beside the phases, and
the Q optimiser's evaluation and iteration counts: its path, which round-off
moves), ``wall_s`` and ``cache`` (``built_now``: whether this run compiled the
proposed method's library; ``compiled_ahead``: how many libraries the report
started compiling in the background, beside its computations;
``compiled_on_demand``: the names of those it compiled only when a section
asked; ``compiled``: how many libraries this run built) and
``analysis_stages``: the design analysis (the phase ``analysis_s``) stage by
stage, as ``acm-design analyze`` prints it (:mod:`acm_design.analysis.stages`:
``key``, ``label``, ``seconds``, ``detail`` -- the samples, the joints
searched, what IPOPT refined -- and ``depth``, 1 or 2 for a part of the stage
above it).  A report folder that
is new or holds only a report gets a ``.gitignore`` naming it (an existing
``.gitignore`` is kept as it is), so a committed report stays clean.

All JSON goes through :func:`acm_design.files.dumps`: a non-finite float is
written as null, never ``NaN``/``Infinity``.

Schema history: ``acm-design-report/1`` had a ``run`` section with date,
timings and cache use beside the versions; ``/2`` keeps the stable part as
``environment`` and moves the rest to ``run.json``; ``/3`` adds ``roles`` and
``baselines``, names rows by ``method`` and ``environment``, renames
``simulation.acm_ctm_ratio`` to ``simulation.ratio`` and gives each claim an
``id``; later additions (``design.is_papers_design``,
``simulation.papers_design``, ``interpretations``, ``delay_sweep``,
``tightest_guarantee``, ``joint_scaling``) only add
keys; ``/4`` renames ``design.settings.samples`` to ``search_samples`` (the
option ``--samples`` of the worst-case searches became ``--search-samples``).

Output safety
-------------
Everything is written into a temporary folder beside ``--out`` (same parent,
``.<name>.tmp-<pid>``), then moved into place while SIGINT/SIGTERM are held
back for those few renames (an interrupt meanwhile takes effect once the new
report is in place); an error or an interrupt before that leaves the previous
report as it was and removes the temporary folder (and any parent folders this
run created).

* ``--out`` does not exist: the temporary folder is renamed to it.
* ``--out`` is empty or holds only files a report writes
  (``design-report.md``, ``design-report.html``, ``results.json``,
  ``run.json``, ``.gitignore`` and the PNGs named in its ``results.json``
  ``figures``): the folder is replaced as a whole (old folder renamed aside,
  new one renamed into place, old one deleted), so no file of an older report
  is left among the new ones.  Its ``.gitignore`` and permissions are kept.
* Otherwise (``--out .``, a home folder, a folder with the user's own files;
  also the current folder or one of its ancestors, or where renaming the
  folder is not possible): the new files are moved in one by one
  (``os.replace``); a previous report's files that this run does not produce
  (``design-report.md``/``.html``, ``results.json``, ``run.json`` and the PNGs
  named in the old ``results.json`` if its schema is ``acm-design-report/*``)
  are removed; nothing else is touched and no ``.gitignore`` is written.  The
  replaced files are kept aside until the end and put back if a move fails.
"""

from __future__ import annotations

import os
import platform
import shutil
import time
from dataclasses import fields
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from acm_design.analysis.design import Design
from acm_design.analysis.design_files import design_overrides
from acm_design.analysis.experiments_file import read_experiments
from acm_design.errors import InputError
from acm_design.files import check_output_dir, dumps, write_text
from acm_design.options import DESIGN_SOURCES
from acm_design.outputs.export_c_ctypes import exported_controller
from acm_design.outputs.report_figures import draw_figures
from acm_design.outputs.report_install import (
    install,
    make_parents,
    make_stage,
    normal_modes,
    remove_empty,
    signals_held,
)
from acm_design.outputs.report_text import build_document
from acm_design.simulation.runspec import SimSettings
from acm_design.studies.report_results import compute_results

SCHEMA = "acm-design-report/4"
RUN_SCHEMA = "acm-design-run/1"
# files a report writes under fixed names (the PNGs are listed in results.json "figures")
FORMATS = ("md", "html")


def parse_formats(text: str) -> tuple[str, ...]:
    """``"md,html"`` -> ("md", "html"), with a one-line error for anything else."""
    items = tuple(x.strip().lower() for x in text.split(",") if x.strip())
    bad = [x for x in items if x not in FORMATS]
    if not items or bad:
        raise InputError(f"--format = {text!r}: expected a comma-separated subset of md,html")
    return items


def prepare_out(out) -> Path:
    """Validate the output folder before any computation; creates nothing.

    It may not exist yet (its nearest existing parent must be writable);
    :func:`write_report` creates it at the very end.  One-line
    :class:`~acm_design.errors.InputError` otherwise.
    """
    return check_output_dir(out, "--out")


def write_report(
    design: Design,
    out,
    formats=FORMATS,
    progress=None,
    command: str | None = None,
    settings=None,
    scaling: bool = False,
    realism_urdf: bool = False,
) -> dict:
    """Compute everything and write the report files into ``out``.

    The files are written into a temporary folder beside ``out`` and moved
    into place at the end (see *Output safety* in the module docstring): an
    error or an interrupt leaves the previous report intact and no temporary
    folder behind.

    ``settings`` (:class:`~acm_design.simulation.runspec.SimSettings`) sets the
    true arm's friction (default: none, the paper's model); its other fields must
    keep their defaults (the report's studies run at Section 4's step and horizon:
    another value is refused, not ignored).  ``scaling`` (``--joint-scaling``)
    adds the joint-scaling study's runs to its counts; ``realism_urdf``
    (``--realism-urdf``) the actuator-and-sensor study of a URDF arm (the UR5) beside the
    design's.  ``command`` is what the
    report records as the command that made it (``acm-design report ...``);
    None (a call from Python) records the call, :func:`api_call`.

    Returns the results dict as written to ``results.json``, plus ``"run"``:
    the contents of ``run.json`` (date, timings, wall time, cache use).
    """
    check_report_settings(settings)
    if command is None:
        command = api_call(design, out, formats, settings, scaling, realism_urdf)
    out = prepare_out(out)
    wall = time.perf_counter()
    report, runs = compute_results(
        design, progress, settings, scaling, exported_controller, realism_urdf
    )
    results = report.to_json()
    say = progress or (lambda _m: None)
    target = Path(os.path.realpath(out))
    created = make_parents(target)
    try:
        stage, beside = make_stage(target)
        try:
            say("drawing figures")
            results["schema"] = SCHEMA
            t = time.perf_counter()
            figures = draw_figures(stage, results, runs, design)
            runs.timings["figures_s"] = time.perf_counter() - t  # drawing and saving the PNGs
            results["figures"] = [p.name for p in figures.values()]
            results["environment"] = environment_section(command, runs)
            doc = build_document(results, figures)
            if "md" in formats:
                write_text(stage / "design-report.md", doc.to_markdown())
            if "html" in formats:
                write_text(stage / "design-report.html", doc.to_html())
            write_text(stage / "results.json", dumps(results, indent=2, sort_keys=True) + "\n")
            run = run_section(runs, time.perf_counter() - wall)
            write_text(stage / "run.json", dumps(run, indent=2, sort_keys=True) + "\n")
            normal_modes(stage)
            with signals_held():
                if install(stage, target, beside):
                    stage = None  # it is the report folder now
        finally:
            if stage is not None:
                with signals_held():
                    shutil.rmtree(stage, ignore_errors=True)
    except BaseException:
        remove_empty(created)
        raise
    results["run"] = run
    return results


def check_report_settings(settings) -> None:
    """Only the friction fields of ``settings`` may differ from the defaults (one line)."""
    if settings is None:
        return
    default = SimSettings(friction=settings.friction, friction_vs=settings.friction_vs)
    for f in fields(SimSettings):
        if getattr(settings, f.name) != getattr(default, f.name):
            raise InputError(
                f"write_report: settings.{f.name} = {getattr(settings, f.name)!r}: the report "
                f"runs its studies at the default {f.name} ({getattr(default, f.name)!r}); "
                "only the friction settings are used (the others would be ignored)"
            )


def api_call(
    design: Design, out, formats=FORMATS, settings=None, scaling=False, realism_urdf=False
) -> str:
    """The Python call that makes this report, as the report records it (``Command``):
    ``acm_design.write_report(acm_design.load_design(gamma=40.0), 'my-report')``."""
    options = design_overrides(design)
    source = Path(design.source)
    paper = read_experiments(DESIGN_SOURCES[0].default)[1]  # the default experiments file
    args = [] if source.resolve() == Path(paper).resolve() else [repr(str(source))]
    args += [f"{k}={v!r}" for k, v in options.items()]
    call = [f"acm_design.load_design({', '.join(args)})", repr(str(out))]
    if tuple(formats) != FORMATS:
        call.append(f"formats={tuple(formats)!r}")
    if settings is not None and settings.friction != "none":
        vs = "" if settings.friction_vs is None else f", friction_vs={settings.friction_vs!r}"
        call.append(f"settings=SimSettings(friction={settings.friction!r}{vs})")
    if scaling:
        call.append("scaling=True")
    if realism_urdf:
        call.append("realism_urdf=True")
    return f"acm_design.write_report({', '.join(call)})"


def environment_section(command: str, runs: dict) -> dict:
    """Command, versions, platform and compiled artifact: stable on one machine."""
    import casadi
    import control
    import matplotlib
    import scipy

    from acm_design import __version__

    art = runs.artifact
    return {
        "command": command,
        "versions": {
            "acm-design": __version__,
            "python": platform.python_version(),
            "casadi": casadi.__version__,
            "control": control.__version__,
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "matplotlib": matplotlib.__version__,
        },
        "platform": _platform(),
        "artifact": {
            "compiled": art.compiled,
            "library": art.library.name if art.library else None,
        },
    }


def _platform() -> str:
    """Operating system, processor architecture and C library: ``Linux x86_64, glibc 2.36``.

    Not :func:`platform.platform`: its kernel build tag changes with a kernel
    update that changes no number of the report.
    """
    libc = " ".join(x for x in platform.libc_ver() if x)
    return ", ".join(x for x in (f"{platform.system()} {platform.machine()}", libc) if x)


def run_section(runs: dict, wall: float) -> dict:
    """``run.json``: date, timings, wall time and cache use (changes with every run)."""
    return {
        "schema": RUN_SCHEMA,
        "date": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
        "timings": {k: round(v, 3) for k, v in runs.timings.items()},
        "cache": {"built_now": runs.artifact.built, **(runs.builds or {})},
        "wall_s": round(wall, 3),
        "analysis_stages": [
            {**stage.to_json(), "seconds": round(stage.seconds, 3)}
            for stage in runs.analysis.stages
        ],
    }


# ------------------------------------------------------------ output safety
