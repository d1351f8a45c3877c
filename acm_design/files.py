"""Safe output: finite-only JSON, atomic writes and output paths checked up front.

Every file the toolkit writes goes through here:

* :class:`JsonDocument` -- the base of a result whose fields are the top-level
  keys of its documented JSON: ``to_json()`` and ``from_json()`` at the edge.
* :func:`dumps` -- JSON in which a non-finite float (NaN, inf) becomes
  ``null`` (never the invalid tokens ``NaN``/``Infinity``); numpy scalars and
  arrays become plain numbers and lists.  Callers that can say *why* a value is
  missing put a status beside it.
* :func:`write_text`, :func:`write_bytes` -- write into a temporary file in the
  target's folder, then rename it into place (``os.replace``, atomic on POSIX),
  so an error or an interrupt never leaves a half-written file.
* :func:`check_output_file`, :func:`check_output_dir` -- validate an output
  path *before* any computation: a folder where a file is expected, a missing
  or read-only folder, an unknown image format; one-line
  :class:`~acm_design.errors.InputError` naming the option.
"""

from __future__ import annotations

import copy
import json
import math
import os
import tempfile
from dataclasses import MISSING, fields
from pathlib import Path

import numpy as np

from acm_design.errors import InputError

IMAGE_FORMATS = ("png", "pdf", "svg")


def finite(obj):
    """A JSON-ready copy of ``obj``: numpy to Python, non-finite floats to None."""
    kind = type(obj)  # the common plain types first (a study's results are mostly these)
    if kind is float:
        return obj if math.isfinite(obj) else None
    if kind is str or kind is int or obj is None:
        return obj
    if isinstance(obj, dict):
        return {str(k): finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return finite(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


class JsonDocument:
    """Base of a frozen dataclass result whose fields are its JSON document's top-level keys.

    Each field holds its JSON form (:func:`finite` is applied on construction:
    numbers, strings, booleans, None, lists and dicts of them), so
    :meth:`to_json` is the documented document and :meth:`from_json` reads one
    back: ``type(r).from_json(r.to_json()) == r``.  A subclass whose fields are
    objects of their own overrides both.
    """

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, finite(getattr(self, f.name)))

    def to_json(self) -> dict:
        """The document: one key per field, in the fields' order (plain JSON values; a copy,
        so that changing it leaves the frozen result as it was)."""
        return copy.deepcopy({f.name: getattr(self, f.name) for f in fields(self)})

    @classmethod
    def from_json(cls, data, where: str = ""):
        """The result of a document :meth:`to_json` wrote (one-line InputError otherwise).

        Parameters
        ----------
        data : dict
            The document (e.g. ``json.loads`` of a file).
        where : str
            What it came from, for messages (a file name).
        """
        label = where or cls.__name__
        if not isinstance(data, dict):
            raise InputError(f"{label}: expected a JSON object, not {type(data).__name__}")
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(names))
        optional = {f.name for f in fields(cls) if f.default is not MISSING}
        missing = [n for n in names if n not in data and n not in optional]
        if unknown or missing:
            parts = ([f"unknown key(s) {', '.join(unknown)}"] if unknown else []) + (
                [f"missing key(s) {', '.join(missing)}"] if missing else []
            )
            raise InputError(f"{label}: not a {cls.__name__} document ({'; '.join(parts)})")
        return cls(**{n: data[n] for n in names if n in data})


def dumps(obj, **kwargs) -> str:
    """``json.dumps`` of :func:`finite` ``(obj)``; never emits NaN or Infinity."""
    return json.dumps(finite(obj), allow_nan=False, **kwargs)


def write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file in the same folder, then rename).

    A symbolic link is followed (its target is replaced, the link kept); a
    path that is not a regular file (``/dev/stdout``, a FIFO) is written in
    place -- never replaced by a file.  A failing write (a full disk) raises
    a one-line :class:`~acm_design.errors.InputError` naming the file; a closed
    pipe (``BrokenPipeError``) is raised as it is, so that the command ends as
    its own stdout would.
    """
    given = Path(path)
    try:
        if given.exists() and not given.is_file():  # a device, a FIFO, a pipe: write into it
            with open(given, "wb") as fh:
                fh.write(data)
            return given
        path = Path(os.path.realpath(given))  # a link to a regular file: replace its target
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    except BrokenPipeError:  # /dev/stdout into a closed pipe: the command ends as its stdout would
        raise
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # as open() would create it, not mkstemp's 0600
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException as exc:  # an error or an interrupt: leave nothing behind
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(path, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically (see :func:`write_bytes`)."""
    return write_bytes(path, text.encode("utf-8"))


def _writable_folder(folder: Path, option: str, value: str) -> None:
    if not folder.exists():
        raise InputError(f"{option} = {value!r}: folder {str(folder)!r} does not exist")
    if not folder.is_dir():
        raise InputError(f"{option} = {value!r}: {str(folder)!r} is not a folder")
    if not _can_create_in(folder):
        raise InputError(f"{option} = {value!r}: folder {str(folder)!r} is not writable")


def _can_create_in(folder: Path) -> bool:
    """Whether a file can be created in ``folder`` (tried, not guessed: root ignores modes)."""
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".acm-design-probe-")
    except OSError:
        return False
    os.close(fd)
    os.unlink(probe)
    return True


def check_output_file(path, option: str, formats: tuple[str, ...] | None = None) -> Path:
    """Validate a file to be written, before any computation.

    Parameters
    ----------
    path : path-like
        The file.
    option : str
        The option's name for the message (``"--csv"``).
    formats : tuple of str, optional
        Allowed suffixes (without dot); None allows any.

    Raises
    ------
    InputError
        Empty name, a folder at that path, a missing or unwritable folder, a
        read-only existing file, or a suffix outside ``formats``.
    """
    value = str(path)
    if not value.strip():
        raise InputError(f"{option}: empty file name")
    if value.endswith(os.sep):
        raise InputError(f"{option} = {value!r}: ends with {os.sep!r}, expected a file name")
    path = Path(value)
    if len(path.name.encode()) > 255:
        raise InputError(f"{option} = {value[:40]}...: the file name is longer than 255 bytes")
    if path.is_dir():
        raise InputError(f"{option} = {value!r}: is a folder, expected a file name")
    if formats is not None:
        suffix = path.suffix.lower().lstrip(".")
        if suffix not in formats:
            raise InputError(
                f"{option} = {value!r}: unknown format {suffix or '(none)'!r} "
                f"(known: {', '.join(formats)})"
            )
    if path.is_symlink() and not path.exists():  # a new file written through the link
        path = Path(os.path.realpath(path))
        if not path.parent.is_dir():
            raise InputError(f"{option} = {value!r}: a link into a missing folder ({path.parent})")
    _writable_folder(path.parent if str(path.parent) else Path("."), option, value)
    if path.exists() and not os.access(path, os.W_OK):
        raise InputError(f"{option} = {value!r}: the file exists and is read-only")
    return path


def check_distinct(paths: dict, inputs=()) -> None:
    """Output files must differ from each other and from the input files (one-line error).

    ``paths`` maps an option (``"--csv"``) to its path or None; ``inputs`` are
    the data files the command reads.
    """
    read = {os.path.realpath(src) for src in inputs if src}
    seen = {}
    for option, path in paths.items():
        if path is None:
            continue
        real = os.path.realpath(path)
        if real in read:
            raise InputError(f"{option} = {str(path)!r}: is an input file of this command")
        if real in seen:
            raise InputError(f"{option} and {seen[real]} name the same file {str(path)!r}")
        seen[real] = option


def check_output_dir(path, option: str) -> Path:
    """Validate an output folder (it may not exist yet; its nearest parent must be writable)."""
    value = str(path)
    if not value.strip():
        raise InputError(f"{option}: empty folder name")
    path = Path(value)
    if path.is_symlink() and not path.exists():
        raise InputError(f"{option} = {value!r}: a link to nothing ({os.readlink(path)!r})")
    if path.exists():
        if not path.is_dir():
            raise InputError(f"{option} = {value!r}: exists and is not a folder")
        if not _can_create_in(path):
            raise InputError(f"{option} = {value!r}: folder is not writable")
        return path  # an existing writable folder (its parent need not be writable)
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{option} = {value!r}: {str(parent)!r} is not a folder")
    if not _can_create_in(parent):
        raise InputError(
            f"{option} = {value!r}: cannot create it ({str(parent)!r} is not writable)"
        )
    return path
