"""C code generation, compilation and an on-disk cache of compiled Functions.

:func:`compiled` turns a CasADi Function into C with CasADi's code generator,
compiles it with the system C compiler into a shared library and loads it
back with ``ca.external``.  Libraries are cached by the SHA-256 of the
generated code together with the compiler, its flags and the CasADi version.

The compiler and its flags are a :class:`~acm_design.simulation.toolchain.Toolchain`
(:mod:`acm_design.simulation.toolchain`); the cache folder and the build folders
in it are :mod:`acm_design.simulation.build_folders`.  The cache holds
``<name>-<key>.so`` and a ``.json`` sidecar recording the library's own
SHA-256; a read-only folder still serves the libraries already in it.

Concurrency, corruption and crashes
    Each build compiles in its own folder ``.build-<pid>-<host>-<random>``
    (``<host>``: a hash of the host name) inside the cache and renames the
    library and then its sidecar into place atomically (concurrent builders
    write identical files; the last rename wins).  The sidecar is checked
    before loading: a mismatch or a failing load rebuilds.  A build killed
    mid-way leaves its folder behind; the next build removes such folders once
    their process is gone (same host) or they are older than an hour
    (:data:`~acm_design.simulation.build_folders.STALE_SECONDS`).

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

import hashlib
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
import warnings
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from acm_design.simulation.build_folders import check_private, fallback_dir, make_build_dir
from acm_design.simulation.toolchain import (
    Toolchain,
    key_parts,
    split_words,
    toolchain_key,
    with_required,
)

_VM = "; running on CasADi's virtual machine instead (same results, slower)"


class ArtifactStore:
    """The toolkit's one module-level mutable state (:data:`STORE`).

    Attributes
    ----------
    loaded : dict
        Closed-loop Functions loaded in this process, keyed by everything they
        depend on (controller, arm geometry, trajectory, chunk length,
        toolchain); filled by :func:`acm_design.simulation.simulate.load_artifact`.
    pending : dict
        Compilations started by :meth:`prefetch` and not yet loaded, by the same keys.
    built_on_demand : list of str
        Functions :meth:`load` compiled when asked (not prefetched), in order.
    compile_log : list of (str, float)
        Every library this process built, with its compiler's seconds, in the order loaded.
    warned : set
        Compiler and cache problems already warned about (one warning each).
    """

    def __init__(self):
        self.loaded: dict = {}
        self.pending: dict = {}
        self.built_on_demand: list = []
        self.compile_log: list = []
        self.warned: set = set()
        self._pool: ThreadPoolExecutor | None = None

    def load(self, key: tuple, build, toolchain, progress=None) -> Artifact:
        """The artifact of ``key``: ``build()`` compiled with ``toolchain`` (None: the VM), once.

        ``key`` must name everything the Function depends on; the toolchain is
        added to it here.  A compilation :meth:`prefetch` started is waited for.
        """
        key = (*key, toolchain_key(toolchain))
        if key not in self.loaded:
            if key in self.pending:
                self.loaded[key] = art = _finish(self.pending.pop(key))
            elif toolchain is None:
                fn = build()
                self.loaded[key] = Artifact(fn, compiled=False, built=False, library=None, key="vm")
                return self.loaded[key]
            else:
                self.loaded[key] = art = compiled(build(), progress=progress, toolchain=toolchain)
                if art.built:
                    self.built_on_demand.append(art.function.name())
            if art.built:
                self.compile_log.append((art.function.name(), art.compile_seconds))
        return self.loaded[key]

    def prefetch(self, jobs, toolchain, progress=None) -> int:
        """Start compiling ``jobs`` in the background; :meth:`load` of one waits for it.

        Each job is ``(key, build)`` as :meth:`load` takes them.  The graphs and
        their C are made here, in the calling thread (CasADi's symbolic
        objects are not thread-safe); only the compilers run in the
        background, one thread per CPU, while the caller goes on computing.
        Libraries are loaded by :meth:`load`, in the caller's thread.  A job
        whose library is cached is simply loaded; nothing is done without a
        toolchain (CasADi's VM).

        Parameters
        ----------
        jobs : iterable of (tuple, callable)
            The artifacts' keys and builders.
        toolchain : Toolchain or None
            Compiler, flags and cache folder.
        progress : callable, optional
            ``progress(message)`` as each compilation starts.

        Returns
        -------
        int
            The compilations started.
        """
        if toolchain is None:
            return 0
        started = 0
        for key, build in jobs:
            full = (*key, toolchain_key(toolchain))
            if full in self.loaded or full in self.pending:
                continue
            step = _start(build(), None, progress, toolchain, self._executor())
            if isinstance(step, Artifact):
                self.loaded[full] = step
            else:
                self.pending[full] = step
                started += 1
        return started

    def _executor(self) -> ThreadPoolExecutor:
        if self._pool is None:
            usable = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
            workers = max(1, len(usable) if usable else os.cpu_count() or 1)
            self._pool = ThreadPoolExecutor(workers, thread_name_prefix="acm-design-cc")
        return self._pool

    def cancel(self) -> None:
        """Stop every compilation :meth:`prefetch` started and nobody loaded (an error or
        an interrupt): the queued ones are dropped, the running compilers killed (their
        build folders removed), so that the process exits at once instead of waiting for
        them.  Their artifacts are compiled again if asked for later."""
        pending, self.pending = self.pending, {}
        for job in pending.values():
            job.cancelled = True
            if job.result is not None and job.result.cancel():  # queued: never to run
                shutil.rmtree(job.build, ignore_errors=True)
            job.kill()  # running: its thread removes the build folder


#: the one documented artifact store of the process
STORE = ArtifactStore()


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


def _warn_once(key: tuple, message: str, stacklevel: int = 3) -> None:
    """Warn ``message`` once per ``key`` per process, attributed ``stacklevel`` frames up
    (3: the caller of the function calling this one, e.g. :func:`compiled`'s caller)."""
    if key in STORE.warned:
        return
    STORE.warned.add(key)
    warnings.warn(f"acm-design: {message}", RuntimeWarning, stacklevel=stacklevel)


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


def _first_line(text: str, build: Path) -> str:
    text = text.replace(str(build) + os.sep, "")
    line = next((s.strip() for s in text.splitlines() if s.strip()), "no error message")
    return line if len(line) <= 200 else line[:197] + "..."


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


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
    return _finish(_start(function, cflags, progress, toolchain, None))


@dataclass
class _Compilation:
    """One compilation under way (:func:`_start`): what it builds, and its result to come.

    ``result`` is a future of :func:`_build_library` (the library's SHA-256),
    or None for a compilation that runs when :func:`_finish` asks for it.
    """

    function: ca.Function
    name: str
    source: str
    compiler: str
    cflags: list
    key: str
    library: Path
    build: Path
    result: Future | None = None
    seconds: float = 0.0
    process: subprocess.Popen | None = None
    cancelled: bool = False

    def run(self) -> str:
        """Compile and move the library into place (thread-safe: files and a process only;
        ``function`` is not touched here)."""
        start = time.perf_counter()
        try:
            if self.cancelled:
                raise _CompilerFault("the compilation was cancelled")
            return _build_library(self)
        finally:
            self.seconds = time.perf_counter() - start

    def started(self, process: subprocess.Popen) -> None:
        """Record the compiler's process (:meth:`kill` ends it); one cancelled meanwhile is
        killed at once."""
        self.process = process
        if self.cancelled:
            self.kill()

    def kill(self) -> None:
        """End the compiler's process group, if it runs."""
        if self.process is not None and self.process.poll() is None:
            try:
                os.killpg(self.process.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass


def _start(function, cflags, progress, toolchain, pool) -> Artifact | _Compilation:
    """:func:`compiled` up to the compiler: a loaded or VM Artifact, or a compilation.

    With a ``pool`` (a thread pool) the compiler is started in it; without, the
    compilation runs in :func:`_finish`.
    """
    tc = toolchain or Toolchain.from_environment()
    cflags = with_required(cflags) if cflags is not None else with_required(tc.cflags)
    name = function.name()
    compiler = tc.compiler
    try:
        source = generate_c(function)
    except OSError as exc:
        _warn_once(("generate", name), f"cannot generate C for {name} ({_reason(exc)})" + _VM, 4)
        return _vm(function, "vm")
    key = _cache_key(source, compiler, cflags)
    if compiler is None:
        _warn_no_compiler(tc.cc_setting)
        return _vm(function, key)
    library, loaded, build = _library_place(name, key, Path(tc.cache))
    if loaded is not None:
        return Artifact(loaded, compiled=True, built=False, library=library, key=key)
    if build is None:
        return _vm(function, key)
    if progress:
        progress(f"compiling {name} ({len(source) // 1024} kB of C) with {compiler}")
    job = _Compilation(function, name, source, compiler, cflags, key, library, build)
    if pool is not None:
        job.result = pool.submit(job.run)
    return job


def _cache_key(source: str, compiler, cflags) -> str:
    """The library's key: SHA-256 of the generated C, the compiler and
    :func:`~acm_design.simulation.toolchain.key_parts` (flags, CasADi, the CPU)."""
    return hashlib.sha256(
        "\0".join([source, str(compiler), *key_parts(cflags)]).encode()
    ).hexdigest()[:24]


def _warn_no_compiler(cc_setting: str | None) -> None:
    """Warn (once) that there is no usable C compiler: ``$CC`` not a program, or none found."""
    if cc_setting:
        _warn_once(
            ("cc", cc_setting),
            f"the C compiler CC={cc_setting!r} is not an executable program" + _VM,
            stacklevel=5,
        )
    else:
        _warn_once(("cc", None), "no C compiler found (set CC or install gcc)" + _VM, stacklevel=5)


def _library_place(name: str, key: str, primary: Path) -> tuple:
    """Where the library of ``name`` and ``key`` is, or is to be built (module doc).

    Parameters
    ----------
    name : str
        The Function's name.
    key : str
        Its :func:`_cache_key`.
    primary : Path
        The cache folder.

    Returns
    -------
    tuple
        ``(library, loaded, build)``: the library's path and, if it is cached
        and loads, the loaded Function (``build`` None); else a fresh build
        folder next to it (``loaded`` None).  An unusable cache folder: the same
        in the per-user fallback folder (one warning); that unusable too: both
        None (one warning; the caller runs on the VM).
    """
    library = primary / f"{name}-{key}.so"
    loaded = _load(name, library)
    if loaded is not None:
        return library, loaded, None
    try:
        return library, None, make_build_dir(primary)
    except OSError as exc:
        fallback = fallback_dir()
        _warn_once(
            ("cache", str(primary)),
            f"cannot use the cache folder {primary} ({_reason(exc)}); using {fallback} instead",
            stacklevel=5,
        )
        library = fallback / library.name
        try:
            check_private(fallback)
            loaded = _load(name, library)
            if loaded is not None:
                return library, loaded, None
            return library, None, make_build_dir(fallback)
        except OSError as exc2:
            _warn_once(
                ("cache", str(fallback)),
                f"cannot use the fallback cache folder {fallback} ({_reason(exc2)})" + _VM,
                stacklevel=5,
            )
            return library, None, None


def _finish(step: Artifact | _Compilation) -> Artifact:
    """The Artifact of :func:`_start`'s step: the compilation waited for (or run) and loaded.

    Returns
    -------
    Artifact
        The library built (``built=True``, with its compile time), or after one
        warning per distinct compiler or cache-write problem the original
        Function on the VM.
    """
    if isinstance(step, Artifact):
        return step
    function, library, compiler = step.function, step.library, step.compiler
    try:
        digest = step.run() if step.result is None else step.result.result()
        loaded = _load_built(function.name(), library, digest, compiler, step.build)
    except _CompilerFault as fault:
        _warn_once(("compiler", compiler, step.cflags), f"{fault}" + _VM, stacklevel=4)
        return _vm(function, step.key)
    except OSError as exc:
        _warn_once(
            ("cache", str(library.parent), "write"),
            f"cannot write to the cache folder {library.parent} ({_reason(exc)})" + _VM,
            stacklevel=4,
        )
        return _vm(function, step.key)
    return Artifact(
        loaded,
        compiled=True,
        built=True,
        library=library,
        key=step.key,
        compile_seconds=step.seconds,
    )


COMPILE_TIMEOUT = 600.0  # s: a compiler that takes longer is given up (the VM runs instead)


def _run_compiler(cmd, started=None) -> subprocess.CompletedProcess:
    """Run the compiler in its own process group; on a timeout or an interrupt kill the group.

    Killing the group also ends the compiler's children (``cc1``, ``as``), which a
    signal to the driver alone would leave running with their temporary files.
    ``started(process)`` is told the compiler's process (a background compilation's
    :meth:`_Compilation.kill` ends it).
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
        if started is not None:
            started(proc)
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


def _build_library(job: _Compilation) -> str:
    """Compile ``job`` in its build folder (removed afterwards) and move the library into place.

    Returns the library's SHA-256.  Raises _CompilerFault for the compiler's
    faults, OSError for the file system's.
    """
    name, compiler, build, library = job.name, job.compiler, job.build, job.library
    sidecar = library.with_suffix(".json")
    try:
        c_file = build / f"{name}.c"
        c_file.write_text(job.source)
        out = build / library.name
        cmd = [*split_words(compiler), *job.cflags, str(c_file), "-o", str(out), "-lm"]
        try:
            proc = _run_compiler(cmd, job.started)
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
            json.dumps(
                {"sha256": digest, "key": job.key, "compiler": compiler, "cflags": job.cflags}
            )
        )
        os.replace(out, library)  # atomic: concurrent builders write identical files
        os.replace(tmp_side, sidecar)
    finally:
        shutil.rmtree(build, ignore_errors=True)
    return digest


def _load_built(name: str, library: Path, digest: str, compiler, build: Path) -> ca.Function:
    """Load a library just built; one that does not load is removed (_CompilerFault)."""
    sidecar = library.with_suffix(".json")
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
