"""The toolkit's data files: where the shipped ones are, how a name resolves, TOML reading.

A data file is named by its name in ``models/`` (``"puma560"``) or given by a
path; :func:`model_path` resolves either (one-line InputError for a missing or
unknown file, listing the shipped ones of that kind) and :func:`read_toml`
reads it (syntax and encoding errors in one line).
"""

from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path

from acm_design.errors import InputError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib


def models_dir() -> Path:
    """Folder of the shipped data files.

    In a source checkout this is the repository's ``models/``; in an installed
    toolkit, the same files shipped as the package ``acm_design.models``.
    """
    checkout = Path(__file__).resolve().parents[2] / "models"
    if (checkout / "puma560.toml").is_file():
        return checkout
    return Path(str(resources.files("acm_design.models")))


FILE_KINDS = {
    "model": (
        "link",
        "base",
        "urdf",
        "perturbation",
    ),  # a kind of data file and the top-level keys that mark it
    "experiments": ("gains",),
    "trajectory": ("trajectory",),
}


def model_path(name_or_path: str | Path, kind: str = "model") -> Path:
    """Resolve a data-file name (``"puma560"``) or a file path to a path.

    Parameters
    ----------
    name_or_path : str or Path
        A shipped file's name (``models/<name>.toml``) or a path.
    kind : str
        ``"model"``, ``"experiments"`` or ``"trajectory"``: names the file in
        messages and lists the shipped files of that kind.

    Raises
    ------
    InputError
        If neither a file of that path nor a shipped file of that name exists.
    """
    text = str(name_or_path)
    if not text.strip():
        raise InputError(f"{kind} file: empty name")
    path = Path(text)
    if path.suffix == ".toml" or path.exists() or "/" in text:
        if path.is_dir():
            raise InputError(f"{kind} file {text!r}: is a folder, expected a TOML file")
        if not path.is_file():
            raise InputError(f"{kind} file not found: {text}")
        return path
    shipped = models_dir() / f"{text}.toml"
    if not shipped.is_file():
        known = ", ".join(available_files(kind))
        raise InputError(f"unknown {kind} file {text!r} (shipped: {known}; or give a .toml path)")
    return Path(str(shipped))


def shown_path(name_or_path: str | Path, kind: str = "model") -> str:
    """How outputs name a data file in use: ``models/<file>`` for a shipped one, else its
    path as given (:func:`model_path` resolves it; a missing file is its one-line error)."""
    path = model_path(name_or_path, kind)
    try:
        return f"models/{path.resolve().relative_to(models_dir().resolve()).as_posix()}"
    except ValueError:  # not a shipped file
        return str(path)


def beside(folder: Path, value):
    """``value`` (a file's name or path, as a file field gives it) resolved beside the file
    that names it (``folder``) when a file of that name is there; else unchanged (a shipped
    name, or a path from the working folder)."""
    if isinstance(value, str) and value.strip() and not Path(value).is_absolute():
        there = Path(folder) / value
        if there.is_file():
            return str(there)
    return value


def available_files(kind: str = "model") -> list[str]:
    """Names of the shipped data files of one kind in ``models/``."""
    markers = FILE_KINDS[kind]
    return sorted(
        p.stem for p in models_dir().glob("*.toml") if any(_has_key(p, m) for m in markers)
    )


def available_models() -> list[str]:
    """Names of the model files shipped in ``models/``."""
    return available_files("model")


def _has_key(path: Path, key: str) -> bool:
    try:
        return key in tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False


def read_toml(path: Path) -> dict:
    """Read a TOML file, turning syntax errors into one-line InputErrors."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path.name}: not valid TOML: {exc}") from None
    except RecursionError:
        raise InputError(f"{path.name}: not valid TOML: nested too deeply") from None
    except UnicodeDecodeError as exc:
        raise InputError(
            f"{path.name}: not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset "
            f"{exc.start}); TOML files must be UTF-8"
        ) from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror}") from None
