"""C code generation, compilation and an on-disk cache of compiled Functions.

:func:`compiled` turns a CasADi Function into C with CasADi's code generator,
compiles it with the system C compiler into a shared library and loads it
back with ``ca.external``.  Libraries are cached by the SHA-256 of the
generated code together with the compiler and its flags:

* cache folder: ``$ACM_DESIGN_CACHE``, else ``$XDG_CACHE_HOME/acm-design``,
  else ``~/.cache/acm-design``;
* safe when two processes build at once: each compiles into its own temporary
  file and renames it into place atomically (the first rename wins, the
  content is identical);
* safe against a corrupt cached file: a sidecar holds the library's own
  SHA-256, checked before loading; a mismatch or a failing load rebuilds.

With no C compiler (``$CC``, ``cc``, ``gcc``, ``clang``), the Function runs on
CasADi's virtual machine instead -- one warning, identical results.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

DEFAULT_CFLAGS = ("-O2", "-fPIC", "-shared")


def compiler_flags() -> tuple[str, ...]:
    """Flags for the C compiler: ``$ACM_DESIGN_CFLAGS`` (split on spaces) or the defaults."""
    env = os.environ.get("ACM_DESIGN_CFLAGS")
    return tuple(env.split()) if env else DEFAULT_CFLAGS


@dataclass(frozen=True)
class Artifact:
    """A loaded Function and where it came from.

    Attributes
    ----------
    function : casadi.Function
        The compiled (``ca.external``) or, without a compiler, the original Function.
    compiled : bool
        Whether it runs compiled code.
    built : bool
        Whether this call compiled it (False: loaded from the cache).
    library : Path or None
        The shared library.
    key : str
        Hash of the generated code, compiler and flags.
    compile_seconds : float
        Time spent compiling in this call (0 when cached).
    """

    function: ca.Function
    compiled: bool
    built: bool
    library: Path | None
    key: str
    compile_seconds: float = 0.0


def cache_dir() -> Path:
    """Folder of the compiled-library cache (see module doc)."""
    if os.environ.get("ACM_DESIGN_CACHE"):
        return Path(os.environ["ACM_DESIGN_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "acm-design"


def find_compiler() -> str | None:
    """The C compiler to use: ``$CC`` if set, else cc, gcc or clang on PATH."""
    env = os.environ.get("CC")
    if env:
        return shutil.which(env.split()[0]) and env
    for name in ("cc", "gcc", "clang"):
        if shutil.which(name):
            return name
    return None


def generate_c(function: ca.Function) -> str:
    """The C source of ``function`` from CasADi's code generator (deterministic)."""
    gen = ca.CodeGenerator(f"{function.name()}.c", {"with_header": False, "verbose": False})
    gen.add(function)
    with tempfile.TemporaryDirectory() as tmp:
        gen.generate(tmp + os.sep)
        return (Path(tmp) / f"{function.name()}.c").read_text()


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


_WARNED = False


def compiled(function: ca.Function, cflags=None, progress=None) -> Artifact:
    """``function`` compiled to a shared library (cached), or on the VM without a compiler.

    Parameters
    ----------
    function : casadi.Function
        Function to generate (its name names the library's entry point).
    cflags : sequence of str, optional
        Compiler flags (part of the cache key); default :func:`compiler_flags`.
    progress : callable, optional
        ``progress(message)`` before a compilation starts.
    """
    global _WARNED
    cflags = tuple(cflags) if cflags is not None else compiler_flags()
    source = generate_c(function)
    compiler = find_compiler()
    key = hashlib.sha256(
        "\0".join([source, str(compiler), *cflags, ca.__version__]).encode()
    ).hexdigest()[:24]
    if compiler is None:
        if not _WARNED:
            warnings.warn(
                "acm-design: no C compiler found (set CC or install gcc); running the "
                "simulation on CasADi's virtual machine (same results, slower)",
                RuntimeWarning,
                stacklevel=2,
            )
            _WARNED = True
        return Artifact(function, compiled=False, built=False, library=None, key=key)

    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    library = folder / f"{function.name()}-{key}.so"
    sidecar = library.with_suffix(".json")
    loaded = _load(function.name(), library, sidecar)
    if loaded is not None:
        return Artifact(loaded, compiled=True, built=False, library=library, key=key)

    if progress:
        progress(f"compiling {function.name()} ({len(source) // 1024} kB of C) with {compiler}")
    import time

    start = time.perf_counter()
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        c_file = Path(tmp) / f"{function.name()}.c"
        c_file.write_text(source)
        out = Path(tmp) / library.name
        cmd = [*compiler.split(), *cflags, str(c_file), "-o", str(out), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"C compilation failed ({' '.join(cmd)}):\n{proc.stderr[-2000:]}")
        digest = _sha256(out)
        os.replace(out, library)  # atomic: concurrent builders write identical files
        tmp_side = Path(tmp) / sidecar.name
        tmp_side.write_text(json.dumps({"sha256": digest, "key": key, "cflags": list(cflags)}))
        os.replace(tmp_side, sidecar)
    seconds = time.perf_counter() - start
    loaded = _load(function.name(), library, sidecar)
    if loaded is None:
        raise RuntimeError(f"compiled library {library} could not be loaded")
    return Artifact(
        loaded, compiled=True, built=True, library=library, key=key, compile_seconds=seconds
    )


def _load(name: str, library: Path, sidecar: Path) -> ca.Function | None:
    """Load a cached library if it exists and matches its recorded hash."""
    if not (library.is_file() and sidecar.is_file()):
        return None
    try:
        recorded = json.loads(sidecar.read_text())["sha256"]
    except (OSError, ValueError, KeyError):
        return None
    if recorded != _sha256(library):
        return None
    try:
        return ca.external(name, str(library))
    except RuntimeError:
        return None
