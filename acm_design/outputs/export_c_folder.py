"""The folder an export is written to (:func:`~acm_design.outputs.export_c.export_c`):
checked before anything is generated, installed whole (a temporary folder beside it,
then moved into place), and its closed-loop example run (``make run``).

A folder that holds an earlier export (its ``export.json``) is swapped for the new
one; someone else's folder keeps its own files, ours replaced one by one.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from acm_design.errors import InputError
from acm_design.files import check_output_dir
from acm_design.outputs.report_install import make_parents, remove_empty, signals_held

SCHEMA = "acm-design-export-c/1"


def check_out(out_dir, force: bool) -> Path:
    """The folder to write, checked before anything is generated (else one-line InputError).

    Parameters
    ----------
    out_dir : path-like
        ``--out``: a new folder, an empty one, or (with ``force``) any folder.
    force : bool
        Accept a non-empty folder.

    Returns
    -------
    Path
    """
    value = str(out_dir)
    out = check_output_dir(out_dir, "--out")
    if out.exists() and any(out.iterdir()) and not force:
        raise InputError(f"--out = {value!r}: the folder exists and is not empty (use --force)")
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK) or not probe(parent):
        raise InputError(f"--out = {value!r}: cannot write beside it ({str(parent)!r})")
    return out


def probe(folder: Path) -> bool:
    """Whether a folder can be created (and removed) in ``folder``."""
    try:
        Path(tempfile.mkdtemp(prefix=".acm-design-probe-", dir=folder)).rmdir()
    except OSError:
        return False
    return True


def is_export(folder: Path) -> bool:
    """Whether ``folder`` holds an export (an ``export.json`` of this schema)."""
    try:
        return json.loads((folder / "export.json").read_text()).get("schema") == SCHEMA
    except (OSError, ValueError, AttributeError):
        return False


def install(files: dict, out: Path) -> None:
    """Write ``files`` into a temporary folder beside ``out``, then move it into place."""
    created = make_parents(out)
    try:
        stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.export-", dir=out.parent))
    except BaseException:
        remove_empty(created)
        raise
    try:
        _write_stage(files, stage, out)
        with signals_held():
            _move_into_place(files, stage, out)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        remove_empty(created)
        raise


def _write_stage(files: dict, stage: Path, out: Path) -> None:
    """Write ``files`` into the temporary folder ``stage``, given the umask's permissions.

    Parameters
    ----------
    files : dict of str to str
        File name -> text.
    stage : Path
        The temporary folder (``mkdtemp`` made it private).
    out : Path
        The folder it becomes (named in a failure's message).
    """
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(stage, 0o777 & ~umask)
    for fname, text in files.items():
        try:
            (stage / fname).write_text(text, encoding="utf-8")
        except OSError as exc:  # a full disk, a quota: name the file the user asked for
            raise InputError(f"cannot write {out / fname}: {exc.strerror or exc}") from None


def _move_into_place(files: dict, stage: Path, out: Path) -> None:
    """The written ``stage`` becomes ``out`` (module doc: swapped, or merged file by file).

    Parameters
    ----------
    files : dict of str to str
        The files in ``stage``.
    stage : Path
        The temporary folder beside ``out``.
    out : Path
        Missing or empty (renamed onto: atomic), an earlier export (the folders are
        swapped) or someone's folder (our files replace theirs, the others stay).
    """
    if not out.exists() or not any(out.iterdir()):
        os.rename(stage, out)  # onto a missing or an empty folder: atomic
    elif is_export(out):  # an earlier export: swap the folders
        aside = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        os.rename(out, aside / "old")
        try:
            os.rename(stage, out)
        except BaseException:
            os.rename(aside / "old", out)
            raise
        shutil.rmtree(aside, ignore_errors=True)
    else:  # someone's folder: replace our files one by one, keep the others
        for fname in files:
            os.replace(stage / fname, out / fname)
        stage.rmdir()


def run_example(folder, cflags: str | None = None, cc: str | None = None, timeout=600) -> dict:
    """``make run`` in an exported folder; its JSON line as a dict.

    Parameters
    ----------
    folder : path-like
        An :func:`export_c` folder.
    cflags, cc : str, optional
        ``CFLAGS``, ``CC`` for make (default: the Makefile's ``-O2 -std=c99`` and make's ``cc``).
    timeout : float
        Seconds.

    Raises
    ------
    RuntimeError
        make fails or prints no JSON line (the message quotes its last line); a
        run that diverged (the example's exit status 1) is returned with
        ``"stable": false``.
    """
    cmd = ["make", "-s", "-C", str(folder), "run"]
    if cflags is not None:
        cmd.append(f"CFLAGS={cflags}")
    if cc is not None:
        cmd.append(f"CC={cc}")
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    try:
        data = json.loads(lines[-1]) if lines else None
    except ValueError:
        data = None
    if data is not None and proc.returncode != 0 and data.get("stable") is False:
        if data.get("status") == 0:  # the example's exit status 1: the run diverged
            return data
    if proc.returncode != 0 or data is None:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
        raise RuntimeError(f"make run in {folder} failed ({proc.returncode}): {tail[0]}")
    return data
