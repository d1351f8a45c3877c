"""codegen.py: compile once, reuse across processes, survive corruption and faults.

Everything but one test uses a tiny hand-made Function (compiles in a fraction
of a second); the closed loop is exercised once, through ``Simulator``, with a
failing compiler (nothing is compiled; compiled vs VM agreement of the closed
loop is ``test_simulate.py``'s, on the session-wide cache of ``tests/conftest.py``).
"""

from __future__ import annotations

import inspect
import json
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from acm_design import load_model
from acm_design.errors import InputError
from acm_design.simulation import build_folders, codegen, toolchain
from acm_design.simulation.simulate import Simulator


def tiny(name="tiny", scale=1.0):
    """A small Function with two inputs and two outputs (``scale`` changes its code)."""
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 2)
    y = ca.vertcat(ca.sin(x[0]) * p[0] + x[1] ** 2, scale * ca.exp(-x[2]) + p[1] * x[0])
    return ca.Function(name, [x, p], [y, ca.dot(x, x) * p[1]], ["x", "p"], ["y", "s"])


CHILD = (
    "import casadi as ca\n"
    + textwrap.dedent(inspect.getsource(tiny))
    + """
import json, os, time
import numpy as np
from acm_design.simulation import build_folders, codegen, toolchain
time.sleep(max(0.0, float(os.environ.get("GO_AT", "0")) - time.time()))
art = codegen.compiled(tiny())
y, s = art.function(np.array([0.3, -1.2, 0.7]), np.array([1.5, -0.4]))
print(json.dumps({"built": art.built, "compiled": art.compiled, "lib": str(art.library),
                  "out": np.concatenate([y.full().ravel(), s.full().ravel()]).tolist()}))
"""
)


def child_env(cache, **extra):
    return dict(os.environ, ACM_DESIGN_CACHE=str(cache), **extra)


def run_child(cache):
    proc = subprocess.run(
        [sys.executable, "-c", CHILD], capture_output=True, text=True, env=child_env(cache)
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def outputs(fn, n=5, seed=7):
    """Outputs of a tiny()-shaped Function at ``n`` random inputs (one flat array)."""
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n):
        y, s = fn(rng.normal(size=3), rng.normal(size=2))
        rows.append(np.concatenate([y.full().ravel(), s.full().ravel()]))
    return np.array(rows)


def sh_script(path: Path, body: str) -> str:
    """An executable shell script (a fake compiler); its path."""
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(0o755)
    return str(path)


def leftovers(folder: Path):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".build-"))


@pytest.fixture(autouse=True)
def fresh_warnings(monkeypatch):
    """Each test starts with no warning given yet (they are given once per process) and
    from the default build: the user's own ACM_DESIGN_MARCH / ACM_DESIGN_CFLAGS (the rest
    of the suite runs with them) are not the flags these tests set and check."""
    monkeypatch.setattr(codegen.STORE, "warned", set())
    monkeypatch.delenv("ACM_DESIGN_MARCH", raising=False)
    monkeypatch.delenv("ACM_DESIGN_CFLAGS", raising=False)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("ACM_DESIGN_CACHE", str(folder))
    return folder


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """tiny() compiled with the real compiler and the default flags, in its own cache."""
    old = os.environ.get("ACM_DESIGN_CACHE")
    os.environ["ACM_DESIGN_CACHE"] = str(tmp_path_factory.mktemp("reference-cache"))
    try:
        art = codegen.compiled(tiny())
    finally:
        if old is None:
            os.environ.pop("ACM_DESIGN_CACHE", None)
        else:
            os.environ["ACM_DESIGN_CACHE"] = old
    assert art.compiled, "these tests need a working C compiler"
    return outputs(art.function)


# --------------------------------------------------------------- the cache


def test_second_process_reuses_the_library(tmp_path):
    first = run_child(tmp_path)
    second = run_child(tmp_path)
    assert first["compiled"] and first["built"]
    assert second["compiled"] and not second["built"]  # no compile in the second process
    assert first["lib"] == second["lib"]
    assert first["out"] == second["out"]  # the same library: bit-identical


def test_concurrent_builds_give_one_library_and_no_temporary_folders(tmp_path):
    env = child_env(tmp_path, GO_AT=str(time.time() + 0.8))  # all start compiling together
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", CHILD],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for _ in range(3)
    ]
    outs = [p.communicate() for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1] for o in outs]
    results = [json.loads(o[0].strip().splitlines()[-1]) for o in outs]
    assert all(r["compiled"] for r in results)
    assert len({json.dumps(r["out"]) for r in results}) == 1  # identical libraries
    assert len(list(tmp_path.glob("*.so"))) == 1
    assert len(list(tmp_path.glob("*.json"))) == 1
    assert not [p for p in tmp_path.iterdir() if p.is_dir()]  # no temporary folders left
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("victim", ["library", "sidecar"])
def test_corrupt_cache_file_is_rebuilt(tmp_path, victim):
    first = run_child(tmp_path)
    lib = Path(first["lib"])
    target = lib if victim == "library" else lib.with_suffix(".json")
    garbage = tmp_path / "garbage"
    garbage.write_bytes(b"not a shared library")
    os.replace(garbage, target)  # corrupt on disk (a new file, as a crash or bad copy leaves)
    second = run_child(tmp_path)
    assert second["built"] and second["compiled"]
    np.testing.assert_allclose(second["out"], first["out"], rtol=0, atol=1e-12)
    assert not run_child(tmp_path)["built"]


def test_key_changes_with_the_code_and_the_flags(cache):
    a = codegen.compiled(tiny())
    b = codegen.compiled(tiny(scale=2.0))
    c = codegen.compiled(tiny(), cflags=["-O1"])  # -fPIC -shared are added
    assert a.compiled and b.compiled and c.compiled
    assert len({a.key, b.key, c.key}) == 3
    assert len({a.library, b.library, c.library}) == 3
    again = codegen.compiled(tiny())
    assert again.key == a.key and not again.built
    np.testing.assert_allclose(outputs(c.function), outputs(a.function), rtol=0, atol=1e-12)


def test_cflags_add_to_the_required_flags(cache, monkeypatch, reference):
    default_key = codegen.compiled(tiny()).key
    monkeypatch.setenv("ACM_DESIGN_CFLAGS", "-O3 -DACM_TEST='1'")
    flags = toolchain.compiler_flags()
    assert {"-fPIC", "-shared", "-DACM_TEST=1"} <= set(flags)
    assert flags.index("-O3") > flags.index("-O2")  # the later -O wins
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        art = codegen.compiled(tiny())
    assert art.compiled and art.built and art.key != default_key
    np.testing.assert_allclose(outputs(art.function), reference, rtol=0, atol=1e-12)


def test_stale_build_folders_are_removed_by_the_next_build(cache):
    cache.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    host, alive = build_folders.HOST, os.getppid()
    stale = [f".build-{dead.pid}-{host}-dead", f".build-{alive}-{host}-old", ".build-7-x-old"]
    kept = [f".build-{alive}-{host}-busy", f".build-{dead.pid}-otherhost-busy"]
    for name in stale + kept:
        (cache / name).mkdir()
        (cache / name / "half.c").write_text("/* interrupted */")
    old = time.time() - 2 * build_folders.STALE_SECONDS
    for name in stale[1:]:
        os.utime(cache / name, (old, old))
    assert codegen.compiled(tiny()).built
    assert leftovers(cache) == sorted(kept)  # in progress elsewhere: left alone


def test_a_killed_build_leaves_nothing_behind_after_the_next_build(cache, tmp_path):
    hang = sh_script(tmp_path / "hang-cc", "exec sleep 30\n")
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD],
        env=child_env(cache, CC=hang),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.time() + 20
        while not (cache.is_dir() and leftovers(cache)) and time.time() < deadline:
            time.sleep(0.02)
        assert leftovers(cache), "the child never started its build"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the child and its "compiler", mid-build
        proc.wait()
    assert codegen.compiled(tiny()).built
    assert leftovers(cache) == []


# --------------------------------------------------------------- faults


def compiler(kind: str, tmp_path: Path) -> str:
    """A broken value of CC."""
    if kind == "not-executable":
        path = tmp_path / "plain-file"
        path.write_text("int main;")
        path.chmod(0o644)
        return str(path)
    if kind == "error":
        return sh_script(tmp_path / "fail-cc", "echo 'fake-cc: fatal error: boom' >&2\nexit 3\n")
    if kind == "broken-library":  # writes junk to its -o argument
        return sh_script(
            tmp_path / "junk-cc",
            'while [ $# -gt 0 ]; do [ "$1" = -o ] && printf junk > "$2"; shift; done\n',
        )
    if kind == "no-library":
        return sh_script(tmp_path / "lazy-cc", "exit 0\n")
    return {"false": "false", "blank": " ", "missing": "/nonexistent/cc"}[kind]


@pytest.mark.parametrize(
    "kind",
    ["false", "blank", "missing", "not-executable", "error", "broken-library", "no-library"],
)
def test_broken_compiler_falls_back_to_vm_with_one_warning(
    kind, cache, tmp_path, monkeypatch, reference
):
    cc = compiler(kind, tmp_path)
    monkeypatch.setenv("CC", cc)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        art = codegen.compiled(tiny())
        other = codegen.compiled(tiny("other", scale=3.0))  # no second warning
    assert [w.category for w in caught] == [RuntimeWarning], [str(w.message) for w in caught]
    message = str(caught[0].message)
    assert repr(cc) in message and "virtual machine" in message
    if kind == "error":
        assert "fake-cc: fatal error: boom" in message
    assert not art.compiled and not other.compiled and art.library is None
    np.testing.assert_allclose(outputs(art.function), reference, rtol=0, atol=1e-12)
    assert not cache.exists() or not list(cache.iterdir())  # no junk library, no build folder


def test_no_compiler_on_path_falls_back_to_vm(cache, tmp_path, monkeypatch, reference):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))  # an empty folder
    assert toolchain.find_compiler() is None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        art = codegen.compiled(tiny())
        codegen.compiled(tiny("other"))
    assert [str(w.message).count("no C compiler") for w in caught] == [1]
    assert not art.compiled
    np.testing.assert_allclose(outputs(art.function), reference, rtol=0, atol=1e-12)


def fallback_of(temp: Path) -> Path:
    return temp / f"acm-design-cache-{os.getuid()}"


@pytest.mark.parametrize("where", ["file", "proc", "under-dev-null"])
def test_unusable_cache_falls_back_to_a_temporary_folder(where, tmp_path, monkeypatch, reference):
    if where == "file":
        path = tmp_path / "a-file"
        path.write_text("not a folder")
    elif where == "proc":
        if not Path("/proc/self").is_dir():
            pytest.skip("no /proc")
        path = Path("/proc/acm-cache")
    else:
        path = Path(os.devnull) / "acm-cache"
    temp = tmp_path / "tmp"
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    monkeypatch.setenv("ACM_DESIGN_CACHE", str(path))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        art = codegen.compiled(tiny())
        other = codegen.compiled(tiny("other"))
        again = codegen.compiled(tiny())
    assert len(caught) == 1 and caught[0].category is RuntimeWarning
    assert str(path) in str(caught[0].message)
    assert str(fallback_of(temp)) in str(caught[0].message)
    assert art.compiled and art.built and other.compiled and not again.built
    assert art.library.parent == fallback_of(temp)
    np.testing.assert_allclose(outputs(again.function), reference, rtol=0, atol=1e-12)


@pytest.mark.parametrize("why", ["not-creatable", "others-can-write"])
def test_unusable_fallback_runs_on_the_vm(why, tmp_path, monkeypatch, reference):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("ACM_DESIGN_CACHE", str(blocker))
    if why == "not-creatable":
        temp = blocker
    else:
        temp = tmp_path / "tmp"
        fallback_of(temp).mkdir(parents=True)
        fallback_of(temp).chmod(0o777)
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        art = codegen.compiled(tiny())
        codegen.compiled(tiny("other"))
    messages = [str(w.message) for w in caught]
    assert len(messages) == 2  # the cache folder, then the fallback (once each)
    assert str(fallback_of(temp)) in messages[1] and "virtual machine" in messages[1]
    assert not art.compiled
    np.testing.assert_allclose(outputs(art.function), reference, rtol=0, atol=1e-12)


# --------------------------------------------------------------- compiling ahead


def test_prefetched_functions_compile_in_the_background_and_load_on_demand(cache, reference):
    """STORE.prefetch starts the compilers; load() waits for them: the same library, numbers."""
    store = codegen.ArtifactStore()
    tc = toolchain.Toolchain.from_environment()
    jobs = [(("tiny", k), lambda k=k: tiny(f"tiny{k}", 1.0 + k)) for k in range(3)]
    assert store.prefetch(jobs, tc) == 3 and len(store.pending) == 3
    assert store.prefetch(jobs, tc) == 0  # under way: not started twice
    arts = [store.load(key, build, tc) for key, build in jobs]
    assert store.pending == {} and store.built_on_demand == []
    assert all(a.compiled and a.built and a.library.is_file() for a in arts)
    assert all(a.compile_seconds > 0 for a in arts)
    np.testing.assert_allclose(outputs(arts[0].function), reference, rtol=0, atol=1e-12)
    again = codegen.ArtifactStore()  # a new process: the libraries come from the cache
    assert again.prefetch(jobs, tc) == 0 and again.load(*jobs[1], tc).built is False
    assert again.load(("tiny", "other"), lambda: tiny("other", 9.0), tc).built
    assert again.built_on_demand == ["other"]


def test_a_prefetched_function_whose_compiler_fails_runs_on_the_vm(cache, monkeypatch):
    """A compiler failing in the background: one warning when the artifact is loaded, the VM."""
    monkeypatch.setenv("CC", "false")
    store = codegen.ArtifactStore()
    tc = toolchain.Toolchain.from_environment()
    assert store.prefetch([(("tiny",), tiny)], tc) == 1
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        art = store.load(("tiny",), tiny, tc)
    assert not art.compiled and len(caught) == 1 and "'false'" in str(caught[0].message)
    assert not list(cache.glob("*.so"))


def test_cancelled_background_compilations_end_at_once_and_leave_nothing(
    cache, tmp_path, monkeypatch
):
    """An error or Ctrl-C after prefetch: STORE.cancel drops the queued compilations and kills
    the running compilers, so the process need not wait for them (30 s each here)."""
    slow = sh_script(tmp_path / "slow-cc", "sleep 30\n")
    monkeypatch.setenv("CC", slow)
    store = codegen.ArtifactStore()
    tc = toolchain.Toolchain.from_environment()
    jobs = [(("tiny", k), lambda k=k: tiny(f"tiny{k}", 1.0 + k)) for k in range(4)]
    assert store.prefetch(jobs, tc) == 4
    time.sleep(0.5)  # the first compilers run
    start = time.perf_counter()
    store.cancel()
    store._pool.shutdown(wait=True)  # what the interpreter waits for at exit
    assert time.perf_counter() - start < 10
    assert store.pending == {} and not list(cache.glob("*.so")) and leftovers(cache) == []
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        again = store.load(*jobs[0], toolchain.Toolchain("true", ("-O2",), cache, None))
    assert not again.compiled  # asked for later: compiled anew (here by a compiler that fails)


# --------------------------------------------------------------- the closed loop


def test_simulator_falls_back_to_vm_with_identical_results(monkeypatch):
    """The real closed loop with a failing compiler: one warning, then the VM.

    Compiled vs VM agreement of the closed loop is ``test_simulate.py``'s
    ``test_compiled_equals_vm``; here nothing is compiled (``false`` fails at once).
    """
    monkeypatch.setenv("CC", "false")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = Simulator()
        art = sim.artifact()
        assert sim.artifact() is art  # loaded once per process
    assert not art.compiled and art.library is None
    assert len(caught) == 1 and "'false'" in str(caught[0].message)
    res = sim.run("ACM/L")
    res_vm = Simulator(compile=False).run("ACM/L")
    for key in res.signals:
        np.testing.assert_allclose(res.signals[key], res_vm.signals[key], rtol=0, atol=1e-12)


# --------------------------------------------------------------- code and settings


def test_generated_code_is_deterministic():
    fn = load_model().functions["inertia"]
    assert codegen.generate_c(fn) == codegen.generate_c(fn)


def test_cache_dir_override(monkeypatch, tmp_path):
    monkeypatch.setenv("ACM_DESIGN_CACHE", str(tmp_path / "x"))
    assert build_folders.cache_dir() == tmp_path / "x"
    monkeypatch.delenv("ACM_DESIGN_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert build_folders.cache_dir() == tmp_path / "acm-design"


@pytest.mark.parametrize("method", ["ACM", "CTM", "PID", "SL"])
def test_controller_functions_are_named_and_codegen_ready(method):
    from acm_design.simulation.simulate import Simulator

    fn = Simulator(compile=False).controller(method).function
    name = fn.name()
    assert name.endswith("_controller") and fn.name_out()[0] == "tau"
    source = codegen.generate_c(fn)
    assert f"int {name}(" in source  # the entry point ca.external loads


def test_a_hanging_compiler_is_given_up_with_its_children(cache, tmp_path, monkeypatch, reference):
    """A compiler past COMPILE_TIMEOUT: one warning, the VM, and its process group killed."""
    marker = tmp_path / "child.pid"
    hang = sh_script(tmp_path / "hang-cc", f"sleep 60 &\necho $! > {marker}\nwait\n")
    monkeypatch.setenv("CC", hang)
    monkeypatch.setattr(codegen, "COMPILE_TIMEOUT", 1.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        art = codegen.compiled(tiny())
    messages = [str(w.message) for w in caught]
    assert len(messages) == 1 and "did not finish within 1 s" in messages[0], messages
    assert not art.compiled
    child = int(marker.read_text())
    time.sleep(0.2)
    assert _gone(child)  # the compiler's child (like cc1) is killed too
    assert leftovers(cache) == []
    np.testing.assert_allclose(outputs(art.function), reference, rtol=0, atol=1e-12)


def _gone(pid: int) -> bool:
    """No such process, or only a zombie waiting to be reaped (it no longer runs)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return True
    return "State:\tZ" in status


def test_a_cpu_specific_build_is_keyed_by_the_cpu(cache, monkeypatch, reference):
    """ACM_DESIGN_MARCH adds -march=...; such a library's key names the CPU model, so a
    shared cache never hands it to another CPU (same results to round-off)."""
    plain = codegen.compiled(tiny())
    monkeypatch.setenv("ACM_DESIGN_MARCH", "native")
    assert toolchain.compiler_flags()[-3:] == ("-march=native", "-fPIC", "-shared")
    art = codegen.compiled(tiny())
    assert art.compiled and art.key != plain.key
    np.testing.assert_allclose(outputs(art.function), reference, rtol=1e-12, atol=1e-12)
    monkeypatch.setattr(toolchain, "cpu_identity", lambda: "x86_64 Another CPU")
    assert codegen.compiled(tiny()).key != art.key  # same flags, another CPU: another library
    for bad in ("native; rm -rf /", "-O0", "-native"):  # a flag is not an architecture
        monkeypatch.setenv("ACM_DESIGN_MARCH", bad)
        with pytest.raises(InputError, match="ACM_DESIGN_MARCH"):
            toolchain.compiler_flags()
