"""C code generation, compilation and an on-disk cache of compiled Functions.

:func:`compiled` turns a CasADi Function into C with CasADi's code generator,
compiles it with the system C compiler into a shared library and loads it
back with ``ca.external``.  Libraries are cached by the SHA-256 of the
generated code together with the compiler, its flags and the CasADi version.

Compiler and flags
    ``$CC`` (it may carry arguments, e.g. ``ccache gcc``), else the first of
    cc, gcc, clang on PATH.  Flags (:func:`compiler_flags`): ``-O2``, then
    ``$ACM_DESIGN_CFLAGS`` (shell-split; they add to the defaults, so a later
    ``-O3`` wins over ``-O2``), then ``-fPIC -shared``, which a shared library
    needs and which are therefore always present.

Cache folder (:func:`cache_dir`)
    ``$ACM_DESIGN_CACHE``, else ``$XDG_CACHE_HOME/acm-design``, else
    ``~/.cache/acm-design``.  It holds ``<name>-<key>.so`` and a ``.json``
    sidecar recording the library's own SHA-256.  A read-only folder still
    serves the libraries already in it.

Concurrency, corruption and crashes
    Each build compiles in its own folder ``.build-<pid>-<host>-<random>``
    (``<host>``: a hash of the host name) inside the cache and renames the
    library and then its sidecar into place atomically (concurrent builders
    write identical files; the last rename wins).  The sidecar is checked
    before loading: a mismatch or a failing load rebuilds.  A build killed
    mid-way leaves its folder behind; the next build removes such folders once
    their process is gone (same host) or they are older than an hour
    (:data:`STALE_SECONDS`).

Faults never raise
    Each one gives one ``RuntimeWarning`` per distinct problem per process (a
    failing compiler: once per compiler and flags, however many Functions) and
    degrades:

    * cache folder unusable (not creatable, not a folder, not writable): a
      per-user folder ``acm-design-cache-<uid>`` in :func:`tempfile.gettempdir`
      (used only if it is a folder of this user that nobody else can write);
      that unusable too: CasADi's virtual machine;
    * no C compiler, a compiler that cannot be run, fails (the warning names
      it and quotes the first line of its error), writes no library or one
      that does not load: CasADi's virtual machine.

    On the virtual machine the Artifact holds the original Function
    (``compiled=False``): identical results, slower.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shlex
import shutil
import signal
import socket
import stat
import subprocess
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from acm_design.errors import InputError

REQUIRED_CFLAGS = ("-fPIC", "-shared")
DEFAULT_CFLAGS = ("-O2", *REQUIRED_CFLAGS)
STALE_SECONDS = 3600.0
"""Age after which a leftover build folder is removed whatever its process."""

_BUILD_PREFIX = ".build-"
_HOST = hashlib.sha256(socket.gethostname().encode()).hexdigest()[:8]
_VM = "; running on CasADi's virtual machine instead (same results, slower)"


class ArtifactStore:
    """The toolkit's one module-level mutable state (:data:`STORE`).

    Attributes
    ----------
    loaded : dict
        Closed-loop Functions loaded in this process, keyed by everything they
        depend on (controller, arm geometry, trajectory, chunk length,
        toolchain); filled by :func:`acm_design.simulation.simulate.load_artifact`.
    warned : set
        Compiler and cache problems already warned about (one warning each).
    """

    def __init__(self):
        self.loaded: dict = {}
        self.warned: set = set()

    def load(self, key: tuple, build, toolchain, progress=None) -> Artifact:
        """The artifact of ``key``: ``build()`` compiled with ``toolchain`` (None: the VM), once.

        ``key`` must name everything the Function depends on; the toolchain is
        added to it here.
        """
        key = (*key, toolchain_key(toolchain))
        if key not in self.loaded:
            fn = build()
            if toolchain is None:
                self.loaded[key] = Artifact(fn, compiled=False, built=False, library=None, key="vm")
            else:
                self.loaded[key] = compiled(fn, progress=progress, toolchain=toolchain)
        return self.loaded[key]


def toolchain_key(toolchain) -> tuple | str:
    """What of a toolchain a loaded artifact depends on (``"vm"`` without one)."""
    if toolchain is None:
        return "vm"
    return (toolchain.compiler, toolchain.cflags, str(toolchain.cache))


#: the one documented artifact store of the process
STORE = ArtifactStore()


def _split(text: str) -> list[str]:
    """Shell-split ``text``; plain whitespace split if its quoting is broken."""
    try:
        return shlex.split(text)
    except ValueError:
        return text.split()


def _with_required(flags) -> tuple[str, ...]:
    flags = tuple(flags)
    return flags + tuple(f for f in REQUIRED_CFLAGS if f not in flags)


#: flags that make code for one CPU: a library built with them is keyed by the CPU model
CPU_SPECIFIC = ("-march", "-mcpu", "-mtune=native", "-mavx", "-mfma", "-msse", "-mbmi")


def compiler_flags() -> tuple[str, ...]:
    """Flags for the C compiler.

    Returns
    -------
    tuple of str
        ``-O2``, then ``$ACM_DESIGN_CFLAGS`` (shell-split, added to the
        defaults: a later ``-O`` wins), then ``-march=$ACM_DESIGN_MARCH`` when
        set (``native``, or a portable level such as ``x86-64-v3``), then
        ``-fPIC -shared`` unless already given.

    Raises
    ------
    InputError
        ``$ACM_DESIGN_MARCH`` is not a plain architecture name.
    """
    flags = ["-O2", *_split(os.environ.get("ACM_DESIGN_CFLAGS", ""))]
    march = os.environ.get("ACM_DESIGN_MARCH", "").strip()
    if march:
        if not march[0].isalnum() or not all(c.isalnum() or c in "._-" for c in march):
            raise InputError(
                f"ACM_DESIGN_MARCH = {march!r}: expected an architecture such as native or "
                "x86-64-v3"
            )
        flags.append(f"-march={march}")
    return _with_required(tuple(flags))


def cpu_identity() -> str:
    """The CPU for cache keys: machine, model name and a hash of its instruction-set flags.

    The flags (``/proc/cpuinfo``'s ``flags``/``Features``) are what ``-march=native``
    compiles for; a model name alone is too coarse (clouds report generic names).
    """
    import platform

    model, flags = platform.processor(), ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                key, _, value = line.partition(":")
                key = key.strip().lower()
                if key in ("model name", "cpu model", "hardware") and model == platform.processor():
                    model = value.strip()
                elif key in ("flags", "features") and not flags:
                    flags = " ".join(sorted(value.split()))
    except OSError:
        pass
    digest = hashlib.sha256(flags.encode()).hexdigest()[:12]
    return f"{platform.machine()} {model} flags={digest}"


def _key_parts(cflags) -> list[str]:
    """What beyond the source and the compiler a library depends on: the flags, CasADi, and
    the CPU model when a flag targets one CPU (a shared cache never loads it on another)."""
    parts = [*cflags, ca.__version__]
    if any(f.startswith(CPU_SPECIFIC) for f in cflags):
        parts.append("cpu=" + cpu_identity())
    return parts


@dataclass(frozen=True)
class Artifact:
    """A loaded Function and where it came from.

    Attributes
    ----------
    function : casadi.Function
        The compiled (``ca.external``) or, on the VM fallback, the original Function.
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
    """Folder of the compiled-library cache.

    Returns
    -------
    Path
        ``$ACM_DESIGN_CACHE``, else ``$XDG_CACHE_HOME/acm-design``, else
        ``~/.cache/acm-design`` (it need not exist or be usable: see the module doc).
    """
    if os.environ.get("ACM_DESIGN_CACHE"):
        return Path(os.environ["ACM_DESIGN_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "acm-design"


def find_compiler() -> str | None:
    """The C compiler to use.

    Returns
    -------
    str or None
        ``$CC`` if set and its first word is an executable program (None if
        not), else the first of cc, gcc, clang on PATH, else None.
    """
    env = os.environ.get("CC")
    if env:
        words = _split(env)
        return env if words and shutil.which(words[0]) else None
    for name in ("cc", "gcc", "clang"):
        if shutil.which(name):
            return name
    return None


def generate_c(function: ca.Function) -> str:
    """The C source of ``function`` from CasADi's code generator.

    Parameters
    ----------
    function : casadi.Function
        Function to generate.

    Returns
    -------
    str
        The C source (deterministic: the same Function gives the same text).
        Written through a temporary folder; if none is usable, CasADi's in-memory
        ``dump()`` of the same code (without the file's preamble).
    """
    gen = ca.CodeGenerator(f"{function.name()}.c", {"with_header": False, "verbose": False})
    gen.add(function)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            gen.generate(tmp + os.sep)
            return (Path(tmp) / f"{function.name()}.c").read_text()
    except OSError:  # no usable temporary folder: the same code without the file's preamble
        return gen.dump()


class _CompilerFault(Exception):
    """The compiler could not build a loadable library (message for the warning)."""


def _warn_once(key: tuple, message: str) -> None:
    if key in STORE.warned:
        return
    STORE.warned.add(key)
    warnings.warn(f"acm-design: {message}", RuntimeWarning, stacklevel=3)


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


def _first_line(text: str, build: Path) -> str:
    text = text.replace(str(build) + os.sep, "")
    line = next((s.strip() for s in text.splitlines() if s.strip()), "no error message")
    return line if len(line) <= 200 else line[:197] + "..."


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@dataclass(frozen=True)
class Toolchain:
    """How to build: the C compiler, its flags and the cache folder, passed as one object.

    Attributes
    ----------
    compiler : str or None
        Compiler command (None: no usable compiler, run on the VM).
    cflags : tuple of str
        Flags (``-fPIC -shared`` always among them).
    cache : Path
        Cache folder of compiled libraries.
    cc_setting : str or None
        ``$CC`` as given (for the warning when it is unusable).
    """

    compiler: str | None
    cflags: tuple
    cache: Path
    cc_setting: str | None = None

    @classmethod
    def from_environment(cls) -> Toolchain:
        """``$CC`` (else cc, gcc, clang), ``$ACM_DESIGN_CFLAGS``, ``$ACM_DESIGN_CACHE``."""
        return cls(find_compiler(), compiler_flags(), cache_dir(), os.environ.get("CC"))


def compiled(
    function: ca.Function, cflags=None, progress=None, toolchain: Toolchain | None = None
) -> Artifact:
    """``function`` compiled to a shared library (cached), or on the VM as a fallback.

    Parameters
    ----------
    function : casadi.Function
        Function to generate (its name names the library's entry point).
    cflags : sequence of str, optional
        Compiler flags replacing :func:`compiler_flags` (``-fPIC -shared`` are
        added if missing); part of the cache key.
    progress : callable, optional
        ``progress(message)`` before a compilation starts.
    toolchain : Toolchain, optional
        Compiler, flags and cache folder (default: :meth:`Toolchain.from_environment`).

    Returns
    -------
    Artifact
        Compiled, or (after one ``RuntimeWarning`` per distinct compiler or
        cache problem, see the module doc) the original Function on CasADi's VM.
        Compiler and cache faults never raise.
    """
    tc = toolchain or Toolchain.from_environment()
    cflags = _with_required(cflags) if cflags is not None else _with_required(tc.cflags)
    name = function.name()
    compiler = tc.compiler
    try:
        source = generate_c(function)
    except OSError as exc:
        _warn_once(("generate", name), f"cannot generate C for {name} ({_reason(exc)})" + _VM)
        return _vm(function, "vm")
    key = hashlib.sha256(
        "\0".join([source, str(compiler), *_key_parts(cflags)]).encode()
    ).hexdigest()[:24]
    if compiler is None:
        cc = tc.cc_setting
        if cc:
            _warn_once(("cc", cc), f"the C compiler CC={cc!r} is not an executable program" + _VM)
        else:
            _warn_once(("cc", None), "no C compiler found (set CC or install gcc)" + _VM)
        return _vm(function, key)

    primary = Path(tc.cache)
    library = primary / f"{name}-{key}.so"
    loaded = _load(name, library)
    if loaded is not None:
        return Artifact(loaded, compiled=True, built=False, library=library, key=key)
    try:
        build = _make_build_dir(primary)
    except OSError as exc:
        fallback = _fallback_dir()
        _warn_once(
            ("cache", str(primary)),
            f"cannot use the cache folder {primary} ({_reason(exc)}); using {fallback} instead",
        )
        library = fallback / library.name
        try:
            _check_private(fallback)
            loaded = _load(name, library)
            if loaded is not None:
                return Artifact(loaded, compiled=True, built=False, library=library, key=key)
            build = _make_build_dir(fallback)
        except OSError as exc2:
            _warn_once(
                ("cache", str(fallback)),
                f"cannot use the fallback cache folder {fallback} ({_reason(exc2)})" + _VM,
            )
            return _vm(function, key)

    if progress:
        progress(f"compiling {name} ({len(source) // 1024} kB of C) with {compiler}")
    start = time.perf_counter()
    try:
        loaded = _build(name, source, compiler, cflags, key, library, build)
    except _CompilerFault as fault:
        _warn_once(("compiler", compiler, cflags), f"{fault}" + _VM)
        return _vm(function, key)
    except OSError as exc:
        _warn_once(
            ("cache", str(library.parent), "write"),
            f"cannot write to the cache folder {library.parent} ({_reason(exc)})" + _VM,
        )
        return _vm(function, key)
    return Artifact(
        loaded,
        compiled=True,
        built=True,
        library=library,
        key=key,
        compile_seconds=time.perf_counter() - start,
    )


COMPILE_TIMEOUT = 600.0  # s: a compiler that takes longer is given up (the VM runs instead)


def _run_compiler(cmd) -> subprocess.CompletedProcess:
    """Run the compiler in its own process group; on a timeout or an interrupt kill the group.

    Killing the group also ends the compiler's children (``cc1``, ``as``), which a
    signal to the driver alone would leave running with their temporary files.
    """
    with subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
        text=True,
        errors="replace",
        start_new_session=True,
    ) as proc:
        try:
            out, err = proc.communicate(timeout=COMPILE_TIMEOUT)
        except BaseException:  # a timeout, SIGINT, SIGTERM: no compiler left behind
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            proc.communicate()
            raise
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def _vm(function: ca.Function, key: str) -> Artifact:
    return Artifact(function, compiled=False, built=False, library=None, key=key)


def _build(name, source, compiler, cflags, key, library: Path, build: Path) -> ca.Function:
    """Compile in ``build`` (removed afterwards), move into place and load.

    Raises _CompilerFault for the compiler's faults, OSError for the file system's.
    """
    sidecar = library.with_suffix(".json")
    try:
        c_file = build / f"{name}.c"
        c_file.write_text(source)
        out = build / library.name
        cmd = [*_split(compiler), *cflags, str(c_file), "-o", str(out), "-lm"]
        try:
            proc = _run_compiler(cmd)
        except OSError as exc:
            raise _CompilerFault(
                f"cannot run the C compiler {compiler!r} ({_reason(exc)})"
            ) from None
        except subprocess.TimeoutExpired:
            raise _CompilerFault(
                f"the C compiler {compiler!r} did not finish within {COMPILE_TIMEOUT:g} s"
            ) from None
        if proc.returncode != 0:
            first = _first_line(proc.stderr or proc.stdout, build)
            raise _CompilerFault(
                f"the C compiler {compiler!r} failed (exit status {proc.returncode}): {first}"
            )
        if not out.is_file():
            raise _CompilerFault(f"the C compiler {compiler!r} wrote no library")
        digest = _sha256(out)
        tmp_side = build / sidecar.name
        tmp_side.write_text(
            json.dumps({"sha256": digest, "key": key, "compiler": compiler, "cflags": cflags})
        )
        os.replace(out, library)  # atomic: concurrent builders write identical files
        os.replace(tmp_side, sidecar)
    finally:
        shutil.rmtree(build, ignore_errors=True)
    try:
        return ca.external(name, str(library))
    except Exception as exc:  # any load failure means a broken library
        try:
            if _sha256(library) == digest:  # ours, not a concurrent builder's good one
                sidecar.unlink(missing_ok=True)
                library.unlink(missing_ok=True)
        except OSError:
            pass
        first = _first_line(str(exc), build)
        raise _CompilerFault(
            f"the library built by the C compiler {compiler!r} does not load: {first}"
        ) from None


def _load(name: str, library: Path) -> ca.Function | None:
    """Load a cached library if it exists and matches its recorded hash."""
    try:
        recorded = json.loads(library.with_suffix(".json").read_text())["sha256"]
        if not library.is_file() or recorded != _sha256(library):
            return None
    except (OSError, ValueError, KeyError, TypeError):
        return None
    try:
        return ca.external(name, str(library))
    except Exception:  # unloadable: rebuild
        return None


def _fallback_dir() -> Path:
    """Per-user cache folder in the temporary folder."""
    try:
        base = tempfile.gettempdir()
    except OSError:
        base = os.sep + "tmp"
    user = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    return Path(base) / f"acm-design-cache-{user}"


def _check_private(folder: Path) -> None:
    """Create ``folder`` (mode 700); OSError unless it is this user's and nobody else's."""
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    st = os.lstat(folder)
    if not stat.S_ISDIR(st.st_mode):
        raise NotADirectoryError(f"{folder} is not a folder")
    if hasattr(os, "getuid") and (st.st_uid != os.getuid() or st.st_mode & 0o022):
        raise PermissionError(errno.EACCES, "not a folder of this user only")


def _make_build_dir(folder: Path) -> Path:
    """A fresh build folder in ``folder`` (created), after removing stale ones."""
    folder.mkdir(parents=True, exist_ok=True)
    _sweep(folder)
    return Path(tempfile.mkdtemp(prefix=f"{_BUILD_PREFIX}{os.getpid()}-{_HOST}-", dir=folder))


def _sweep(folder: Path) -> None:
    """Remove build folders left by killed builds (best effort)."""
    now = time.time()
    try:
        entries = [e for e in os.scandir(folder) if e.name.startswith(_BUILD_PREFIX)]
    except OSError:
        return
    for entry in entries:
        try:
            if not _is_stale(entry.name, entry.stat(follow_symlinks=False).st_mtime, now):
                continue
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path, ignore_errors=True)
            else:
                os.unlink(entry.path)
        except OSError:
            pass


def _is_stale(name: str, mtime: float, now: float) -> bool:
    if now - mtime > STALE_SECONDS:
        return True
    parts = name[len(_BUILD_PREFIX) :].split("-")
    if len(parts) >= 2 and parts[0].isdigit() and parts[1] == _HOST:
        return not _alive(int(parts[0]))
    return False  # another host's (or an unknown) build: only its age tells


def _alive(pid: int) -> bool:
    if pid == os.getpid() or os.name != "posix":  # os.kill(pid, 0) would kill on Windows
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. another user's process
        return True
    return True
