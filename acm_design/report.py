"""``acm-design report``: the design report (Markdown, self-contained HTML, PNGs, JSON).

:func:`compute_results` runs everything -- the design analysis first (it stops
on a violated assumption before any simulation), then the twelve experiments,
the delay interpretations, the design-set sensitivity and a what-if study of
the model choices -- and returns one JSON-ready dict.  :func:`write_report`
draws the figures, lays the report out (:mod:`acm_design.report_text`) and
writes ``design-report.md``, ``design-report.html``, the PNGs, ``results.json``
and ``run.json``.

Files
-----
``results.json`` (``"schema": "acm-design-report/2"``) holds every number the
report shows and nothing that changes from one run to the next: two runs of
the same command on the same machine give byte-identical ``results.json``,
Markdown, HTML and PNGs.  Keys:

* ``design`` -- gains, adaptive parameters, settings, experiments file;
* ``model`` -- parameter source, variants, rounding, armature, hand point;
* ``analysis`` -- the output of ``acm-design analyze --json``;
* ``theorem_check`` -- per no-delay ACM experiment: holds, conservatism, d0,
  d1, d2, mu, c, theta, peaks (an unstable run: ``holds`` false and a ``note``);
* ``simulation`` -- settings, ``rows`` of Table 2 (a figure of an unstable run
  is null, its ``status`` says why), ``acm_ctm_ratio``;
* ``delay_modes`` (mode -> experiment -> figures with ``status``),
  ``sensitivity`` (design set -> eps, leakage, L, ``runs``), ``what_if``;
* ``claims`` -- statement, confirmed, evidence (a null figure comes with a
  ``note``);
* ``figures`` -- the PNG file names;
* ``environment`` -- ``command``, ``versions``, ``platform`` (system,
  architecture, C library; not the kernel build) and ``artifact``
  (``compiled``: compiled C or CasADi's VM, ``library``: its file name, a hash
  of the code, compiler and flags).  Stable on one machine; it describes the
  machine, so a comparison across machines leaves it out.

``run.json`` (``"schema": "acm-design-run/1"``) holds what changes with every
run: ``date``, ``timings`` (seconds per phase), ``wall_s`` and ``cache``
(``built_now``: whether this run compiled the library).  A report folder that
is new or holds only a report gets a ``.gitignore`` naming it (an existing
``.gitignore`` is kept as it is), so a committed report stays clean.

All JSON goes through :func:`acm_design.files.dumps`: a non-finite float is
written as null, never ``NaN``/``Infinity``.

Schema history: ``acm-design-report/1`` had a ``run`` section with date,
timings and cache use beside the versions; ``/2`` keeps the stable part as
``environment`` and moves the rest to ``run.json``.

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

import json
import os
import platform
import shutil
import signal
import stat
import time
from contextlib import contextmanager
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from acm_design import plots
from acm_design.analysis import analyze
from acm_design.design import Design, load_design
from acm_design.errors import CheckFailed, InputError
from acm_design.files import check_output_dir, dumps, write_text
from acm_design.guarantees import theorem_check
from acm_design.robot import load_model
from acm_design.simulate import Simulator
from acm_design.table import method_ratios, table_rows

SCHEMA = "acm-design-report/2"
RUN_SCHEMA = "acm-design-run/1"
# files a report writes under fixed names (the PNGs are listed in results.json "figures")
REPORT_FILES = ("design-report.md", "design-report.html", "results.json", "run.json")
GITIGNORE = ".gitignore"
GITIGNORE_TEXT = "run.json\n"
_BACKUP = ".previous"  # inside the temporary folder: the files a one-by-one install replaced
FORMATS = ("md", "html")
DESIGN_SETS = ("*", "+", "#")
DELAY_MODES_SHOWN = ("none", "model", "loop", "sampled")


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


def _figures_of(res) -> dict:
    m = res.metrics
    return {
        "status": "stable" if m else "unstable",
        "unstable_at": res.unstable_at,
        "max_pe": m and m["max_pe"],
        "pe_1": m and m["pe_1"],
        "pe_2": m and m["pe_2"],
    }


def compute_results(design: Design, progress=None):
    """Everything the report shows, as (results dict, runs for the figures).

    Raises
    ------
    InputError
        Before any simulation, if an assumption of the paper fails.
    """
    say = progress or (lambda _m: None)
    timings = {}
    start = time.perf_counter()
    say("design analysis (poles, Lyapunov, uncertainty constants)")
    analysis = analyze(design)
    if not analysis.passed:  # a design that fails an assumption is not simulated
        raise CheckFailed(analysis.failure())
    timings["analysis_s"] = time.perf_counter() - start

    sim = Simulator(design=design, progress=say, lyapunov=analysis.lyapunov)
    t0 = time.perf_counter()
    artifact = sim.artifact()
    timings["compile_s"] = artifact.compile_seconds
    timings["build_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    results = []
    for exp in sim.suite.experiments():
        say(f"simulating {exp.name}")
        results.append(sim.run(exp))
    by_name = {r.name: r for r in results}
    rows = table_rows(sim, results)
    timings["simulations_s"] = time.perf_counter() - t0

    say("Theorem 2.1 along the no-delay ACM runs")
    checks = {}
    for name in ("ACM/P", "ACM/L", "ACM/LP"):
        res = by_name[name]
        if res.metrics is None:
            checks[name] = {"holds": False, "note": res.status}
            continue
        chk = theorem_check(sim, sim.suite.get(name), res)
        checks[name] = {
            "holds": chk.holds,
            "conservatism": chk.conservatism,
            "d0": chk.bounds.d0,
            "d1": chk.bounds.d1,
            "d2": chk.bounds.d2,
            "mu": chk.bounds.mu,
            "c": chk.constants.c,
            "theta": chk.constants.theta.tolist(),
            "theta_norm": float(np.linalg.norm(chk.constants.theta)),
            "max_x_norm": float(chk.x_norm.max()),
            "max_theta_error": float(chk.theta_error_norm.max()),
            "_check": chk,
        }

    say("delay interpretations")
    delay_runs = {
        mode: {n: sim.run(n, delay_mode=mode) for n in ("ACM/LD", "CTM/LD")}
        for mode in DELAY_MODES_SHOWN
    }
    delay = {
        mode: {n: _figures_of(r) for n, r in runs.items()} for mode, runs in delay_runs.items()
    }

    say("design-set sensitivity")
    sensitivity = {}
    for name in DESIGN_SETS:
        a = load_design(design.source, design_set=name).adaptive
        a = replace(a, Q=design.adaptive.Q, theta0=design.adaptive.theta0)
        sensitivity[name] = {
            "eps": a.eps,
            "leakage": a.leakage,
            "L": float(np.diag(a.L)[0]),
            "runs": {
                e.name: _figures_of(sim.run(e, adaptive=a))
                for e in sim.suite.experiments()
                if e.method == "ACM"
            },
        }

    say("what-if: rounding rule and armature inertia")
    what_if = []
    for digits in (2, 1):
        for armature in (True, False):
            d = replace(design, settings=replace(design.settings, digits=digits))
            w = Simulator(
                design=d,
                model=load_model(design.model).with_armature(armature),
                lyapunov=analysis.lyapunov,
            )
            what_if.append(
                {
                    "digits": digits,
                    "armature": armature,
                    "runs": {
                        n: _figures_of(w.run(n)) for n in ("ACM/P", "CTM/P", "ACM/L", "CTM/L")
                    },
                }
            )

    results_dict = {
        "schema": SCHEMA,
        "design": {
            "gains": design.gains.describe(),
            "adaptive": {
                k: (v.tolist() if isinstance(v, np.ndarray) else v)
                for k, v in design.adaptive.describe().items()
            },
            "settings": {
                k: getattr(design.settings, k) for k in design.settings.__dataclass_fields__
            },
            "experiments_file": Path(design.source).name,
        },
        "model": model_section(sim, analysis),
        "analysis": analysis.as_dict(),
        "theorem_check": {
            k: {kk: vv for kk, vv in v.items() if not kk.startswith("_")} for k, v in checks.items()
        },
        "simulation": {
            "step": sim.settings.step,
            "horizon": sim.settings.horizon,
            "delay_mode": sim.settings.delay_mode,
            "delay_seconds": sim.suite.delay_seconds,
            "integrator": "classical RK4, fixed step",
            "rows": rows,
            "acm_ctm_ratio": method_ratios(rows),
        },
        "delay_modes": delay,
        "sensitivity": sensitivity,
        "what_if": what_if,
    }
    results_dict["claims"] = claims(results_dict)
    timings["total_s"] = time.perf_counter() - start
    runs = {
        "results": by_name,
        "checks": checks,
        "delay": delay_runs,
        "analysis": analysis,
        "artifact": artifact,
        "timings": timings,
        "simulator": sim,
    }
    return results_dict, runs


def model_section(sim: Simulator, analysis) -> dict:
    """Parameter source, variants and the deliberate choices."""
    arm = sim.model.arm
    worst = analysis.uncertainty.worst["DinvdD"]
    return {
        "name": arm.name,
        "file": Path(arm.path).name,
        "source": arm.source,
        "variants": {
            "true": sim.model.describe(),
            "payload": sim.model.with_payload(sim.design.settings.payload).describe(),
            "nominal": (
                sim.model.rounded(sim.design.settings.digits).describe()
                if sim.design.settings.digits
                else sim.model.describe()
            ),
        },
        "payload_kg": sim.design.settings.payload,
        "rounding": {
            "digits": sim.design.settings.digits,
            "rule": "significant digits, half away from zero on the decimal value; "
            "masses, centres of mass, inertia entries, motor inertias",
        },
        "armature": sim.model.armature,
        "hand_point": {"frame": arm.hand_frame + 1, "tool_offset_m": list(arm.tool_offset)},
        "frozen_joints_rad": list(arm.frozen_rad),
        "max_DinvdD": worst.value,
        "max_DinvdD_q_deg": np.degrees(worst.q).tolist(),
    }


def claims(r: dict) -> list[dict]:
    """The paper's claims checked against our numbers."""
    rows = {row["experiment"]: row for row in r["simulation"]["rows"]}
    ratio = r["simulation"]["acm_ctm_ratio"]
    ok_ratio = all(v is not None and v <= 0.2 for v in ratio.values())
    torque_ok, worst_torque = True, 0.0
    for env in ratio:
        a, c = rows[f"ACM/{env}"].get("tau_max"), rows[f"CTM/{env}"].get("tau_max")
        if a is None or c is None:
            torque_ok = False
            continue
        worst_torque = max(worst_torque, max(x / y for x, y in zip(a, c, strict=True)))
        torque_ok &= all(x <= 1.1 * y for x, y in zip(a, c, strict=True))
    growth = {}
    for base in ("P", "L", "LP"):
        a, d = rows[f"ACM/{base}"]["max_pe"], rows[f"ACM/{base}D"]["max_pe"]
        growth[base] = None if a is None or d is None else d / a
    delay_ok = all(g is not None and 2 <= g <= 3 for g in growth.values())
    still_smaller = all(ratio.get(f"{b}D") is not None and ratio[f"{b}D"] < 1 for b in growth)
    paper_l = rows["ACM/L"].get("ratio_max_pe")
    out = [
        {
            "claim": "ACM gives much smaller tracking errors than CTM under uncertain environments",
            "confirmed": ok_ratio,
            "evidence": {
                "max_acm_ctm_ratio": max((v for v in ratio.values() if v is not None), default=None)
            },
        },
        {
            "claim": "ACM does not require larger input torque than CTM",
            "confirmed": torque_ok,
            "evidence": {"max_peak_torque_ratio": worst_torque},
        },
        {
            "claim": "with the computational delay the maximum error of ACM grows 2-3 times",
            "confirmed": delay_ok,
            "evidence": {"growth": growth},
        },
        {
            "claim": "with the delay ACM's error is still much smaller than CTM's",
            "confirmed": still_smaller,
            "evidence": {"ratios": {f"{b}D": ratio.get(f"{b}D") for b in growth}},
        },
        {
            "claim": "ACM/L magnitude reproduces Table 2 (max P_e within a factor 1.5)",
            "confirmed": paper_l is not None and 1 / 1.5 <= paper_l <= 1.5,
            "evidence": {"ratio_to_paper": paper_l},
        },
    ]
    unstable = [name for name, row in rows.items() if row["max_pe"] is None]
    for claim in out:
        if _has_none(claim["evidence"]):
            claim["evidence"]["note"] = (
                f"null where a run is unstable ({', '.join(unstable) or 'none here'}) "
                "or the paper gives no value"
            )
    return out


def _has_none(obj) -> bool:
    if isinstance(obj, dict):
        return any(_has_none(v) for v in obj.values())
    return obj is None


def write_report(design: Design, out, formats=FORMATS, progress=None, command: str = "") -> dict:
    """Compute everything and write the report files into ``out``.

    The files are written into a temporary folder beside ``out`` and moved
    into place at the end (see *Output safety* in the module docstring): an
    error or an interrupt leaves the previous report intact and no temporary
    folder behind.

    Returns the results dict as written to ``results.json``, plus ``"run"``:
    the contents of ``run.json`` (date, timings, wall time, cache use).
    """
    from acm_design.report_text import build_document

    out = prepare_out(out)
    wall = time.perf_counter()
    results, runs = compute_results(design, progress)
    say = progress or (lambda _m: None)
    target = Path(os.path.realpath(out))
    created = _make_parents(target)
    try:
        stage, beside = _make_stage(target)
        try:
            say("drawing figures")
            figures = draw_figures(stage, results, runs, design)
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
            _normal_modes(stage)
            with _signals_held():
                if _install(stage, target, beside):
                    stage = None  # it is the report folder now
        finally:
            if stage is not None:
                with _signals_held():
                    shutil.rmtree(stage, ignore_errors=True)
    except BaseException:
        _remove_empty(created)
        raise
    results["run"] = run
    return results


def draw_figures(out: Path, results: dict, runs: dict, design: Design) -> dict:
    """All PNGs of the report; returns {key: path}."""
    a = runs["analysis"]
    by = runs["results"]
    f = {
        "poles": plots.pole_map(a.poles.poles, out / "poles.png"),
        "bode": plots.bode_compensator(design.gains, out / "bode-compensator.png"),
        "fig1": plots.time_series(
            by["ACM/L"],
            "e",
            out / "fig1-acm-l-joint-errors.png",
            "Fig. 1: position errors for ACM/L [deg]",
            "position error e [deg]",
            "joint {i}",
            degrees=True,
        ),
        "fig2": plots.time_series(
            by["CTM/L"],
            "e",
            out / "fig2-ctm-l-joint-errors.png",
            "Fig. 2: position errors for CTM/L [deg]",
            "position error e [deg]",
            "joint {i}",
            degrees=True,
        ),
        "fig3": plots.time_series(
            by["ACM/L"],
            "theta_hat",
            out / "fig3-acm-l-estimates.png",
            "Fig. 3: parameter estimates for ACM/L",
            "estimate [-]",
            "theta_hat_{i}",
        ),
        "hand": plots.hand_errors_all(list(by.values()), out / "hand-errors-all.png"),
        "torques": plots.torque_bars(results["simulation"]["rows"], out / "torques.png"),
        "delay": plots.delay_modes(runs["delay"], out / "delay-modes.png"),
    }
    chk = runs["checks"].get("ACM/L", {}).get("_check")
    if chk is not None:
        f["theorem"] = plots.theorem_envelopes(chk, out / "theorem-2-1-acm-l.png", "ACM/L")
    return f


def environment_section(command: str, runs: dict) -> dict:
    """Command, versions, platform and compiled artifact: stable on one machine."""
    import casadi
    import control
    import matplotlib
    import scipy

    from acm_design import __version__

    art = runs["artifact"]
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
        "timings": {k: round(v, 3) for k, v in runs["timings"].items()},
        "cache": {"built_now": runs["artifact"].built},
        "wall_s": round(wall, 3),
    }


# ------------------------------------------------------------ output safety
@contextmanager
def _signals_held():
    """Hold SIGINT and SIGTERM back (delivered on exit) while files are moved."""
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - not POSIX
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _make_parents(target: Path) -> list[Path]:
    """Create the missing parents of ``target``; returns them, innermost first."""
    missing = []
    parent = target.parent
    while not parent.exists():
        missing.append(parent)
        parent = parent.parent
    if missing:
        target.parent.mkdir(parents=True, exist_ok=True)
    return missing


def _remove_empty(folders: list[Path]) -> None:
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            return


def _free_name(folder: Path, stem: str) -> Path:
    """``folder/stem``, or ``stem-1``, ``stem-2``, ... if taken."""
    candidate, i = folder / stem, 0
    while os.path.lexists(candidate):
        i += 1
        candidate = folder / f"{stem}-{i}"
    return candidate


def _make_stage(target: Path) -> tuple[Path, bool]:
    """The temporary folder: beside ``target`` if possible, else inside it
    (``target`` is the root, a mount point, or its parent is not writable).

    Returns (folder, beside).
    """
    same_device = not target.is_dir() or target.stat().st_dev == target.parent.stat().st_dev
    if target.parent != target and same_device:  # not the root, nor a mount point
        try:
            stage = _free_name(target.parent, f".{target.name}.tmp-{os.getpid()}")
            os.mkdir(stage)
            return stage, True
        except PermissionError:
            if not target.is_dir():
                raise
    stage = _free_name(target, f".acm-design-report.tmp-{os.getpid()}")
    os.mkdir(stage)
    return stage, False


def _normal_modes(stage: Path) -> None:
    """Files as a plain ``open()`` would create them (the umask, no execute bits)."""
    mode = stat.S_IMODE(stage.stat().st_mode) & 0o666  # the folder was made with 0o777 & ~umask
    for entry in os.scandir(stage):
        if entry.is_file(follow_symlinks=False):
            os.chmod(entry.path, mode)


def _previous_figures(target: Path) -> set[str]:
    """PNG names listed in an earlier report's ``results.json`` (plain names only)."""
    try:
        old = json.loads((target / "results.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return set()
    if not isinstance(old, dict) or not str(old.get("schema", "")).startswith("acm-design-report/"):
        return set()
    figures = old.get("figures")
    if not isinstance(figures, list):
        return set()
    return {
        f
        for f in figures
        if isinstance(f, str)
        and f.endswith(".png")
        and not f.startswith(".")
        and Path(f).name == f
        and "\\" not in f
    }


def _holds_cwd(target: Path) -> bool:
    try:
        cwd = Path.cwd().resolve()
    except OSError:
        return False
    return cwd == target or target in cwd.parents


def _install(stage: Path, target: Path, beside: bool) -> bool:
    """Move the finished report from ``stage`` into ``target``.

    Returns True if ``stage`` itself became ``target`` (nothing left to delete).
    """
    if not os.path.lexists(target):
        write_text(stage / GITIGNORE, GITIGNORE_TEXT)
        _normal_modes(stage)
        os.rename(stage, target)
        return True
    previous = set(REPORT_FILES) | _previous_figures(target)
    entries = list(os.scandir(target))
    only_report = all(
        e.name in previous | {GITIGNORE} and not e.is_dir(follow_symlinks=False) for e in entries
    )
    if beside and only_report and not _holds_cwd(target):
        if (target / GITIGNORE).exists():
            shutil.copy2(target / GITIGNORE, stage / GITIGNORE)
        else:
            write_text(stage / GITIGNORE, GITIGNORE_TEXT)
            _normal_modes(stage)
        os.chmod(stage, stat.S_IMODE(target.stat().st_mode))
        aside = _free_name(target.parent, f".{target.name}.old-{os.getpid()}")
        try:
            os.rename(target, aside)
        except OSError:  # e.g. a folder in use or a sticky parent: one file at a time below
            (stage / GITIGNORE).unlink()
        else:
            try:
                os.rename(stage, target)
            except BaseException:
                os.rename(aside, target)
                raise
            shutil.rmtree(aside, ignore_errors=True)
            return True
    _install_files(stage, target, previous)
    return False


def _install_files(stage: Path, target: Path, previous: set[str]) -> None:
    """Move the new files in one by one; remove the previous report's other files.

    Replaced and removed files wait in ``stage/.previous`` and are put back if
    any move fails.
    """
    new = sorted(n for n in os.listdir(stage) if n != _BACKUP)
    for name in new:
        if (target / name).is_dir() and not (target / name).is_symlink():
            raise InputError(f"--out = {str(target)!r}: {name!r} is a folder, not a report file")
    stale = sorted(
        n for n in previous - set(new) if os.path.lexists(target / n) and not (target / n).is_dir()
    )
    backup = stage / _BACKUP
    os.mkdir(backup)
    moved, installed = [], []
    try:
        for name in new:
            if os.path.lexists(target / name):
                os.replace(target / name, backup / name)
                moved.append(name)
            os.replace(stage / name, target / name)
            installed.append(name)
        for name in stale:
            os.replace(target / name, backup / name)
            moved.append(name)
    except BaseException:
        for name in reversed(installed):
            os.replace(target / name, stage / name)
        for name in reversed(moved):
            os.replace(backup / name, target / name)
        raise
