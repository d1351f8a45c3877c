"""Installing a finished report folder in place: atomically, without losing anything.

The report is written into a temporary *stage* folder beside ``--out``;
:func:`install` moves it into place while SIGINT/SIGTERM are held back for the
few renames (see *Output safety* in :mod:`acm_design.outputs.report`).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import stat
from contextlib import contextmanager
from pathlib import Path

from acm_design.errors import InputError, stop_if_signalled
from acm_design.files import write_text

SCHEMA_PREFIX = "acm-design-report/"
REPORT_FILES = ("design-report.md", "design-report.html", "results.json", "run.json")
GITIGNORE = ".gitignore"
GITIGNORE_TEXT = "run.json\n"
_BACKUP = ".previous"  # inside the temporary folder: the files a one-by-one install replaced


@contextmanager
def signals_held():
    """Hold SIGINT and SIGTERM back (delivered on exit) while files are moved.

    A signal the command already received (one a library call swallowed,
    :func:`~acm_design.errors.stop_if_signalled`) stops it here: nothing is moved.
    """
    stop_if_signalled()
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - not POSIX
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def make_parents(target: Path) -> list[Path]:
    """Create the missing parents of ``target``; returns them, innermost first."""
    missing = []
    parent = target.parent
    while not parent.exists():
        missing.append(parent)
        parent = parent.parent
    if missing:
        target.parent.mkdir(parents=True, exist_ok=True)
    return missing


def remove_empty(folders: list[Path]) -> None:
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


def make_stage(target: Path) -> tuple[Path, bool]:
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


def normal_modes(stage: Path) -> None:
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
    if not isinstance(old, dict) or not str(old.get("schema", "")).startswith(SCHEMA_PREFIX):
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


def install(stage: Path, target: Path, beside: bool) -> bool:
    """Move the finished report from ``stage`` into ``target``.

    Returns True if ``stage`` itself became ``target`` (nothing left to delete).
    """
    if not os.path.lexists(target):
        write_text(stage / GITIGNORE, GITIGNORE_TEXT)
        normal_modes(stage)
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
            normal_modes(stage)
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
