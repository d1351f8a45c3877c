"""The exported C controller (issue 10): strict compilation, C = CasADi, closed loop in C = Python.

* every exported ``.c`` compiles with ``-std=c99 -pedantic -Wall -Wextra -Werror
  -Wno-unused-parameter`` and with ``-std=c89`` (both pass);
* the step in C -- the CasADi-generated function and the ``NAME_step`` wrapper,
  built as a shared library from the exported sources and called with ctypes
  (not ``ca.external``) -- equals :func:`discrete_step` evaluated by CasADi at
  1,000 random inputs to 1e-12 relative;
* ``make run`` prints one JSON line whose max_pe, pe_1, pe_2 and peak torques
  equal a sampled-data loop written here (NumPy RK4 of the true arm with the
  held torque, CasADi's step at each sample) to 1e-9 relative, for ACM, CTM,
  PID, SL and the RK4 / reference-input variant; the Euler export also equals
  the simulator's ``sampled`` delay mode with T = 1/rate;
* no allocation (``nm`` and grep), no mutable globals, only prefixed exported symbols;
* bad input: one-line InputError, nothing written;
* the text templates (``c_templates/``) are package data: found by importlib.resources
  and named by pyproject's ``[tool.setuptools.package-data]`` (a wheel carries them).

Without a C compiler (or make, nm) the compiling tests skip with the reason.
"""

from __future__ import annotations

import ctypes
import json
import os
import re
import shlex
import shutil
import subprocess
from dataclasses import replace
from fnmatch import fnmatch
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from acm_design.analysis.design_files import load_design_file
from acm_design.controllers.discrete import discrete_step
from acm_design.errors import CheckFailed, InputError
from acm_design.model.dynamics import build_functions
from acm_design.outputs.export_c import export_c, export_sources, find_allocations
from acm_design.outputs.export_c_folder import run_example
from acm_design.outputs.export_c_templates import FOLDER, PACKAGE, TEMPLATES, render
from acm_design.simulation.simulate import Simulator
from acm_design.simulation.toolchain import find_compiler

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

STRICT = ["-pedantic", "-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter"]
CASES = {  # id -> (method, discretization, trajectory)
    "ACM": ("ACM", "euler", "embedded"),
    "CTM": ("CTM", "euler", "embedded"),
    "PID": ("PID", "euler", "embedded"),
    "SL": ("SL", "euler", "embedded"),
    "ACM-rk4-input": ("ACM", "rk4", "input"),
}
RATE = 1000.0
REFERENCE = ("q_d", "qdot_d", "qddot_d")
TIMES = ("step_us_mean", "step_us_max")  # differ from run to run


def _compiler() -> list[str]:
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler (set CC or install gcc): the exported C is not compiled")
    return shlex.split(cc)


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} not found: cannot run this check of the exported C")
    return path


@pytest.fixture(scope="module")
def sim():
    return Simulator(compile=False)


@pytest.fixture(scope="module")
def exports(sim, tmp_path_factory):
    """One export per case, written by :func:`export_c` (no compiler needed)."""
    root = tmp_path_factory.mktemp("export-c")
    out = {}
    for key, (method, disc, traj) in CASES.items():
        out[key] = export_c(
            root / key, method, rate_hz=RATE, discretization=disc, trajectory=traj, simulator=sim
        )
    return out


def _step_function(sim, method, disc, traj, name):
    """The step Function the export generated, built again in Python (baked constants)."""
    spec = sim.spec(f"{method}/L")
    values, p_nom = spec.parameters, spec.p_nom
    traj_fn = sim.trajectory.function()
    fn = discrete_step(spec.controller, traj_fn, 1.0 / RATE, disc, values, p_nom, traj, name)
    return spec.controller, fn


# ------------------------------------------------------------------ compiling
@pytest.mark.parametrize("std", ["c99", "c89"])
def test_every_exported_c_file_compiles_strictly(exports, std, tmp_path):
    cc = _compiler()
    for key in ("ACM", "CTM", "ACM-rk4-input"):  # stateful, stateless, reference as input
        folder = exports[key].out
        for source in sorted(folder.glob("*.c")):
            cmd = [*cc, f"-std={std}", *STRICT, "-fsyntax-only", str(source)]
            if std == "c99" and key == "ACM":  # and one real compile to an object
                cmd = [*cc, f"-std={std}", *STRICT, "-c", str(source), "-o", str(tmp_path / "x.o")]
            proc = subprocess.run(cmd, capture_output=True, text=True, cwd=folder)
            assert proc.returncode == 0, f"{key}/{source.name} -std={std}: {proc.stderr[:2000]}"


# ------------------------------------------------------- C step == CasADi step
def _shared_library(folder: Path, name: str, build: Path) -> ctypes.CDLL:
    """The exported library (wrapper + generated step) and a sizeof shim, as one .so."""
    shim = build / "shim.c"
    shim.write_text(
        f'#include <stddef.h>\n#include "{name}.h"\n'
        f"size_t shim_sizeof(int k) {{ return k == 0 ? sizeof({name}_input) : "
        f"k == 1 ? sizeof({name}_output) : sizeof({name}_state); }}\n"
    )
    lib = build / f"lib{name}.so"
    sources = [folder / f"{name}.c", folder / f"{name}_discrete.c", shim]
    cmd = [*_compiler(), "-O1", "-std=c99", "-fPIC", "-shared", f"-I{folder}"]
    subprocess.run([*cmd, *map(str, sources), "-o", str(lib), "-lm"], check=True)
    dll = ctypes.CDLL(str(lib))
    dll.shim_sizeof.restype = ctypes.c_size_t
    return dll


def _struct(name, fields, extra=()):
    """A ctypes mirror of a struct of doubles (scalars for size 1), then ``extra`` members."""
    members = [(f, ctypes.c_double * size if size > 1 else ctypes.c_double) for f, size in fields]
    return type(name, (ctypes.Structure,), {"_fields_": [*members, *extra]})


def _set(struct, name, values):
    if isinstance(getattr(struct, name), ctypes.Array):
        getattr(struct, name)[:] = [float(v) for v in values]
    else:
        setattr(struct, name, float(values[0]))


def _get(struct, name) -> list:
    value = getattr(struct, name)
    return list(value) if isinstance(value, ctypes.Array) else [value]


def _random_inputs(fn, rng, count):
    scale = {"t": (0.0, 2.2), "q": (-1.5, 1.5), "qdot": (-3.0, 3.0), "q_d": (-1.5, 1.5)}
    scale.update({"qdot_d": (-3.0, 3.0), "qddot_d": (-10.0, 10.0), "state": (-2.0, 2.0)})
    return {
        fn.name_in(i): rng.uniform(*scale[fn.name_in(i)], size=(fn.numel_in(i), count))
        for i in range(fn.n_in())
    }


def _call_generated(dll, fn, work, inputs, count) -> dict:
    """The CasADi-generated ``NAME_discrete(arg, res, iw, w, mem)`` at every input column."""
    raw = getattr(dll, fn.name())
    raw.restype = ctypes.c_int
    dp = ctypes.POINTER(ctypes.c_double)
    iw = (ctypes.c_int * max(work["sz_iw"], 1))()
    w = (ctypes.c_double * max(work["sz_w"], 1))()
    got = {fn.name_out(i): np.zeros((fn.numel_out(i), count)) for i in range(fn.n_out())}
    for j in range(count):
        ins = [np.ascontiguousarray(inputs[fn.name_in(i)][:, j]) for i in range(fn.n_in())]
        outs = [np.zeros(fn.numel_out(i)) for i in range(fn.n_out())]
        arg = (dp * work["sz_arg"])(*[a.ctypes.data_as(dp) for a in ins])
        res = (dp * work["sz_res"])(*[o.ctypes.data_as(dp) for o in outs])
        assert raw(arg, res, iw, w, 0) == 0
        for i, o in enumerate(outs):
            got[fn.name_out(i)][:, j] = o
    return got


def _mirrors(fn, controller, work):
    """The input, output and state fields of ``NAME_step`` and ctypes mirrors of its structs:
    ``(sizes_in, sizes_out, states, (c_in, c_out, c_state))``."""
    sizes_in = [(k, fn.numel_in(k)) for k in fn.name_in() if k != "state"]
    sizes_out = [(k, fn.numel_out(k)) for k in fn.name_out() if k != "state_next"]
    states = [(f.name, f.size) for f in controller.states.fields]
    work_members = [
        ("iw", ctypes.c_int * max(work["sz_iw"], 1)),
        ("w", ctypes.c_double * max(work["sz_w"], 1)),
    ]
    c_in, c_out = _struct("In", sizes_in), _struct("Out", sizes_out)
    return sizes_in, sizes_out, states, (c_in, c_out, _struct("State", states, work_members))


def _call_wrapper(dll, name, fn, controller, work, inputs, count) -> dict:
    """``NAME_step`` on ctypes mirrors of ``NAME_input``, ``NAME_output``, ``NAME_state``."""
    sizes_in, sizes_out, states, (c_in, c_out, c_state) = _mirrors(fn, controller, work)
    mirror = [ctypes.sizeof(c) for c in (c_in, c_out, c_state)]
    assert [dll.shim_sizeof(k) for k in range(3)] == mirror, "ctypes mirror != the header"
    step = getattr(dll, f"{name}_step")
    step.restype = ctypes.c_int
    got = {k: np.zeros((fn.numel_out(k), count)) for k in fn.name_out()}
    state = c_state()
    getattr(dll, f"{name}_initialize")(ctypes.byref(state))
    for j in range(count):
        for f in controller.states.fields:
            _set(state, f.name, inputs["state"][controller.states.slice(f.name), j])
        cin, cout = c_in(), c_out()
        for k, _ in sizes_in:
            _set(cin, k, inputs[k][:, j])
        assert step(ctypes.byref(state), ctypes.byref(cin), ctypes.byref(cout)) == 0
        for k, _ in sizes_out:
            got[k][:, j] = _get(cout, k)
        got["state_next"][:, j] = [v for k, _ in states for v in _get(state, k)]
    return got


@pytest.mark.parametrize("key", ["ACM", "ACM-rk4-input", "CTM"])
def test_step_in_c_equals_casadi_at_1000_random_inputs(sim, exports, key, rng, tmp_path):
    res = exports[key]
    controller, fn = _step_function(sim, *CASES[key], name=f"{res.name}_discrete")
    dll = _shared_library(res.out, res.name, tmp_path)
    count = 1000
    inputs = _random_inputs(fn, rng, count)
    expected = fn.map(count)(**inputs)
    expected = {k: np.asarray(v).reshape(fn.numel_out(k), count) for k, v in expected.items()}
    work = res.manifest["work"]
    results = {
        "generated function": _call_generated(dll, fn, work, inputs, count),
        "NAME_step": _call_wrapper(dll, res.name, fn, controller, work, inputs, count),
    }
    for label, got in results.items():
        for k, want in expected.items():
            scale = np.abs(want).max() if want.size else 1.0
            np.testing.assert_allclose(
                got[k], want, rtol=1e-12, atol=1e-12 * scale, err_msg=f"{label}: {k}"
            )


# ------------------------------------------------ closed loop in C == Python
def python_sampled_loop(sim, method, disc, traj_mode, rate=RATE, env="L"):
    """The sampled-data loop written independently of the exporter and the simulator.

    RK4 (h = 0.5 ms) of the true arm's forward dynamics (3.1) with the torque
    held; at every M-th grid point the discrete step (CasADi's VM, called from
    Python) from the sampled state.  P_e on every grid point, P_e(1), P_e(2)
    by linear interpolation, as the Python metrics do.  The forward dynamics
    are the symbolic model's Function (:func:`build_functions`) on CasADi's VM.
    ``_Bound`` calls CasADi's VM through its zero-copy buffer (1e2 times
    less overhead per call than ``Function.__call__``).
    """
    spec = sim.spec(f"{method}/{env}")
    ctrl = spec.controller
    h, horizon = sim.settings.step, sim.settings.horizon
    M = int(round(1.0 / (rate * h)))
    traj = sim.trajectory.function()
    step = _Bound(discrete_step(ctrl, traj, M * h, disc, spec.parameters, spec.p_nom, traj_mode))
    dyn = build_functions(ctrl.geometry_key, ctrl.n_params)
    fd, hand = _Bound(dyn["forward_dynamics"]), dyn["hand_position"]
    n, N, t0 = ctrl.n, int(round(horizon / h)), spec.t0
    ts = t0 + np.arange(N + 1) * h
    refs = [np.asarray(v) for v in traj.map(N + 1)(ts[None, :])]  # (n, N + 1) each

    def f(z, tau):
        return np.concatenate(
            [z[n:], fd(q=z[:n], qdot=z[n:], tau=tau, params=spec.p_true)["qddot"]]
        )

    z = np.concatenate([refs[0][:, 0], np.zeros(n)])
    x = ctrl.states.pack({s: spec.initial_state[s] for s in ctrl.states.names})
    qs, taus = np.zeros((n, N + 1)), np.zeros((n, N + 1))
    for j in range(N + 1):
        if j % M == 0:
            args = {"state": x, "t": ts[j], "q": z[:n], "qdot": z[n:]}
            if traj_mode == "input":
                args.update({k: r[:, j] for k, r in zip(REFERENCE, refs, strict=True)})
            out = step(**args)
            tau, x = out["tau"], out["state_next"]
        qs[:, j], taus[:, j] = z[:n], tau
        if j < N:
            k1 = f(z, tau)
            k2 = f(z + h / 2 * k1, tau)
            k3 = f(z + h / 2 * k2, tau)
            k4 = f(z + h * k3, tau)
            z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    hands = hand.map(N + 1)
    e = np.asarray(hands(refs[0])) - np.asarray(hands(qs))
    pe = 1000.0 * np.sqrt(np.sum(e * e, axis=0))
    return {
        "max_pe": float(pe.max()),
        "pe_1": float(np.interp(1.0, ts, pe)),
        "pe_2": float(np.interp(2.0, ts, pe)),
        "tau_max": np.abs(taus).max(axis=1).tolist(),
    }


class _Bound:
    """A Function called by name through ``Function.buffer`` (copies out)."""

    def __init__(self, fn):
        self.fn = fn
        self.buffer, self.trigger = fn.buffer()
        self.ins = {fn.name_in(i): np.zeros(fn.numel_in(i)) for i in range(fn.n_in())}
        self.outs = {fn.name_out(i): np.zeros(fn.numel_out(i)) for i in range(fn.n_out())}
        for name, arr in self.ins.items():
            self.buffer.set_arg(fn.index_in(name), memoryview(arr))
        for name, arr in self.outs.items():
            self.buffer.set_res(fn.index_out(name), memoryview(arr))

    def __call__(self, **args):
        for name, value in args.items():
            self.ins[name][:] = value
        self.trigger()
        return {name: arr.copy() for name, arr in self.outs.items()}


@pytest.fixture(scope="module")
def python_loops(sim):
    """The Python loop of each case, computed once."""
    cache = {}

    def get(key):
        if key not in cache:
            cache[key] = python_sampled_loop(sim, *CASES[key])
        return cache[key]

    return get


def _start_make(folder: Path) -> subprocess.Popen:
    _tool("make")
    env = dict(os.environ)
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler (set CC or install gcc): make run cannot build the example")
    env["CC"] = cc
    env.pop("CFLAGS", None)  # the Makefile's default -O2 -std=c99
    return subprocess.Popen(
        ["make", "-s", "run"],
        cwd=folder,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def sim_for_rate(export):
    """The toolkit's sampled-data run of the exported case (same method, environment, rate)."""
    from acm_design.simulation.simulate import Simulator

    m = export.manifest
    return Simulator().run(
        f"{m['method']}/{m['environment']}",
        sample_rate=1.0 / export.sample_time,
        discretization=m["discretization"],
    )


@pytest.mark.parametrize("key", [k for k in CASES if k != "PID"])  # PID: as ACM without u
def test_make_run_equals_the_python_sampled_data_loop(exports, python_loops, key, tmp_path):
    folder = tmp_path / "copy"
    shutil.copytree(exports[key].out, folder)  # a fresh temporary folder, as a user would
    proc = _start_make(folder)  # compiles while Python computes the reference
    want = python_loops(key)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    lines = stdout.strip().splitlines()
    assert len(lines) == 1, stdout
    got = json.loads(lines[0])
    assert got["stable"] is True and got["status"] == 0
    assert got["step_calls"] == 2001 and got["rate_hz"] == RATE
    assert 0 < got["step_us_mean"] <= got["step_us_max"]
    for k in ("max_pe", "pe_1", "pe_2"):
        assert got[k] == pytest.approx(want[k], rel=1e-9), k
    np.testing.assert_allclose(got["tau_max"], want["tau_max"], rtol=1e-9)
    if CASES[key][2] == "embedded":  # and `acm-design simulate --sample-rate` (embedded r(t))
        ours = sim_for_rate(exports[key]).metrics
        for k in ("max_pe", "pe_1", "pe_2"):
            assert got[k] == pytest.approx(getattr(ours, k), rel=1e-9), k
    if key == "ACM":
        _check_nm(folder, exports[key].name)
        again = run_example(folder)  # the API the benchmark uses; only the timings differ
        assert {k: v for k, v in again.items() if k not in TIMES} == {
            k: v for k, v in got.items() if k not in TIMES
        }


def test_an_unstable_rate_is_reported_as_the_simulator_does(sim, tmp_path):
    """ACM at 200 Hz diverges: stable false, figures null, near the simulator's instant.

    Not to the step: once the loop diverges (the torque grows 20-fold per sample)
    round-off differences of 1e-16 are amplified, and the first sample past
    |qdot| = 100 rad/s moves by a few steps (0.7165 s in C, 0.7225 s in Python here).
    """
    # unstable, or marginal where the chatter before the divergence is chaotic (verdict.py)
    edge = r"ACM/L at 200 Hz \(euler\) is (unstable at t = 0\.7|marginal \(the run diverges)"
    with pytest.raises(CheckFailed, match=edge):
        export_c(tmp_path / "slow", "ACM", rate_hz=200.0, simulator=sim)  # refused ...
    assert not (tmp_path / "slow").exists()
    res = export_c(tmp_path / "slow", "ACM", rate_hz=200.0, simulator=sim, allow_unstable=True)
    out = res.out  # ... unless asked for, and then it says so
    assert res.manifest["closed_loop"]["status"].startswith(("unstable at t = 0.7", "marginal"))
    assert (
        json.loads((out / "export.json").read_text())["closed_loop"] == res.manifest["closed_loop"]
    )
    _tool("make")
    _compiler()
    got = run_example(out)
    spec = replace(sim.spec("ACM/LD", delay_mode="sampled"), delay=1.0 / 200.0)
    want = sim.run(spec)
    assert got["stable"] is False and want.unstable_at is not None
    assert got["unstable_at"] == pytest.approx(want.unstable_at, abs=0.05)
    assert got["max_pe"] is None and got["pe_1"] is None and got["tau_max"] == [None] * 3
    example = subprocess.run([str(out / "example")], capture_output=True, cwd=out)
    assert example.returncode == 1  # the example's exit status says: unstable


def test_euler_export_is_the_simulators_sampled_delay_mode(sim, python_loops):
    """The `sampled` delay mode with T = 1/rate is the Euler discrete step (same numbers)."""
    spec = replace(sim.spec("ACM/LD", delay_mode="sampled"), delay=1.0 / RATE)
    got = sim.run(spec).metrics
    want = python_loops("ACM")
    for k in ("max_pe", "pe_1", "pe_2"):
        assert getattr(got, k) == pytest.approx(want[k], rel=1e-9), k


def _check_nm(folder: Path, name: str):
    """No allocation, no mutable globals, every exported symbol prefixed (objects of make)."""
    nm = _tool("nm")
    for obj in sorted(folder.glob("*.o")):
        rows = [
            ln.split()
            for ln in subprocess.run(
                [nm, str(obj)], capture_output=True, text=True, check=True
            ).stdout.splitlines()
        ]
        undefined = {r[-1] for r in rows if r[-2] == "U"}
        assert not undefined & {"malloc", "calloc", "realloc", "free"}, (obj.name, undefined)
        kinds = {r[-2] for r in rows if len(r) == 3}
        assert not kinds & set("DdBbCG"), f"{obj.name}: mutable global data {kinds}"
        exported = [r[-1] for r in rows if r[-2] == "T"]
        bad = [s for s in exported if not (s.startswith(f"{name}_") or s == "main")]
        assert not bad, f"{obj.name}: unprefixed exported symbols {bad}"
    for source in folder.glob("*.[ch]"):
        assert find_allocations(source.read_text()) == [], source.name


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"method": "XYZ"}, "unknown method 'XYZ'"),
        ({"rate_hz": 0.0}, "--rate = 0.0 Hz: must be finite and > 0"),
        ({"rate_hz": -10}, "must be finite and > 0"),
        ({"rate_hz": float("nan")}, "--rate = nan Hz: must be finite"),
        ({"rate_hz": float("inf")}, "must be finite"),
        (
            {"rate_hz": 3000.0},
            "period 0.000333333 s is not a whole multiple of the step h = 0.0005",
        ),
        ({"rate_hz": 300.0}, "period 0.00333333 s is not a whole multiple"),
        ({"discretization": "midpoint"}, "--discretization = 'midpoint': unknown"),
        ({"trajectory": "file"}, "--trajectory = 'file': unknown"),
        ({"prefix": "1abc"}, "--prefix = '1abc': expected a C identifier"),
        ({"prefix": "casadi_x"}, "must not start with 'casadi'"),
        ({"environment": "LD"}, "has a computational delay"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(sim, tmp_path, kwargs, message):
    out = tmp_path / "out"
    with pytest.raises(InputError) as info:
        export_c(out, **{"simulator": sim, **kwargs})
    text = str(info.value)
    assert message in text and "\n" not in text
    assert os.listdir(tmp_path) == []


def test_a_design_beside_another_simulator_s_is_refused(sim, tmp_path):
    """export_c(design=mine, simulator=sim) would export sim's design: refused, not ignored."""
    from conftest import CUSTOM_DESIGN

    from acm_design.analysis.design import load_design

    mine = load_design(**CUSTOM_DESIGN)
    with pytest.raises(InputError, match=r"design= differs from the design of simulator="):
        export_c(tmp_path / "out", design=mine, simulator=sim)
    with pytest.raises(InputError, match=r"design= differs"):
        export_sources(design=mine, simulator=sim)
    assert os.listdir(tmp_path) == []


def test_bad_out_folders(sim, tmp_path):
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "mine.txt").write_text("keep")
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    cases = [
        (busy, "the folder exists and is not empty (use --force)"),
        ("/proc/acm_c", "not writable"),
        (a_file, "exists and is not a folder"),
        (a_file / "sub", "is not a folder"),
        ("", "empty folder name"),
    ]
    for out, message in cases:
        with pytest.raises(InputError) as info:
            export_c(out, simulator=sim)
        assert message in str(info.value) and "\n" not in str(info.value), (out, info.value)
    assert sorted(os.listdir(tmp_path)) == ["busy", "file.txt"]
    assert os.listdir(busy) == ["mine.txt"]


def test_force_replaces_an_export_and_keeps_ones_own_files(sim, tmp_path):
    out = tmp_path / "acm_c"
    first = export_c(out, simulator=sim)
    (out / "example").write_text("a build product")  # as after make
    second = export_c(out, simulator=sim, rate_hz=500.0, prefix="ctl", force=True)
    assert sorted(os.listdir(out)) == sorted(second.files)  # the earlier export as a whole
    assert second.manifest["sample_time"] == 0.002 and first.name == "acm"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    export_c(mine, simulator=sim, force=True)
    assert (mine / "notes.txt").read_text() == "keep" and (mine / "acm.h").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["acm_c", "mine"]  # no temporary left


# ------------------------------------------------------- the step's semantics
def test_discrete_step_is_euler_or_rk4_of_the_controller_ode(sim, rng):
    """Against the controller's own Function: x + T f, and RK4 with the stage references."""
    spec = sim.spec("ACM/L")
    ctrl = spec.controller
    traj = sim.trajectory.function()
    T = 0.004
    params = ctrl.parameters.pack(spec.parameters)
    x0 = rng.normal(size=ctrl.states.size)
    t, q, qd = 0.3, rng.normal(size=3), rng.normal(size=3)

    def f(ts, x):
        r = traj(ts)
        out = ctrl.function.call(
            {
                "t": ts,
                "q": q,
                "qdot": qd,
                "q_model": q,
                "qdot_model": qd,
                "q_d": r[0],
                "qdot_d": r[1],
                "qddot_d": r[2],
                "p_nom": spec.p_nom,
                **ctrl.states.unpack(x),
                **ctrl.parameters.unpack(params),
            }
        )
        rate = np.concatenate([np.asarray(out[f"{s}_dot"]).ravel() for s in ctrl.states.names])
        return rate, out

    k1, out = f(t, x0)
    k2 = f(t + T / 2, x0 + T / 2 * k1)[0]
    k3 = f(t + T / 2, x0 + T / 2 * k2)[0]
    k4 = f(t + T, x0 + T * k3)[0]
    want = {"euler": x0 + T * k1, "rk4": x0 + T / 6 * (k1 + 2 * k2 + 2 * k3 + k4)}
    for disc, x_next in want.items():
        baked = discrete_step(ctrl, traj, T, disc, spec.parameters, spec.p_nom)
        free = discrete_step(ctrl, traj, T, disc)
        assert free.name_in() == ["state", "t", "q", "qdot", "params", "p_nom"]
        assert baked.name_out() == ["tau", "state_next", "u", "rho"]
        a = baked(state=x0, t=t, q=q, qdot=qd)
        b = free(state=x0, t=t, q=q, qdot=qd, params=params, p_nom=spec.p_nom)
        for res in (a, b):
            np.testing.assert_allclose(
                np.asarray(res["state_next"]).ravel(), x_next, rtol=1e-13, atol=1e-13
            )
            np.testing.assert_allclose(
                np.asarray(res["tau"]).ravel(), np.asarray(out["tau"]).ravel(), rtol=1e-13
            )
            np.testing.assert_allclose(
                np.asarray(res["u"]).ravel(), np.asarray(out["u"]).ravel(), rtol=1e-13
            )
    with pytest.raises(InputError, match="sample time"):
        discrete_step(ctrl, traj, float("nan"))
    with pytest.raises(InputError, match="give both"):
        discrete_step(ctrl, traj, T, values=spec.parameters)


def test_sources_have_no_allocation_and_the_documented_files(sim):
    files, manifest = export_sources("SL", simulator=sim, prefix="arm1")
    assert {
        "arm1.h",
        "arm1.c",
        "arm1_discrete.c",
        "arm1_discrete.h",
        "arm1_reference.c",
        "arm1_arm.c",
        "example.c",
        "Makefile",
        "README.md",
        "export.json",
    } <= set(files)
    for name, text in files.items():
        assert find_allocations(text) == [], name
    assert "#define ARM1_SAMPLE_TIME 0.001" in files["arm1.h"]
    assert "with_mem" not in files["arm1_discrete.c"]
    assert manifest["state"] == {"a_hat": [63, 1]}


def test_every_output_of_every_step_is_dense(sim):
    """C (and buffer) callers index every entry: no structurally sparse output."""
    traj = sim.trajectory.function()
    for method in ("ACM", "CTM", "PID", "SL"):
        ctrl = sim.controller(method)
        for disc in ("euler", "rk4"):
            for mode in ("embedded", "input"):
                fn = discrete_step(ctrl, traj, 0.002, disc, trajectory=mode)
                dense = [fn.sparsity_out(i).is_dense() for i in range(fn.n_out())]
                assert all(dense), (method, disc, mode, fn.name_out())


# ------------------------------------------------------------------ templates
def test_the_c_templates_are_package_data():
    """Every template is found through importlib.resources (as an installed toolkit finds
    it), is matched by pyproject's package data (so a wheel carries it), and is all there is."""
    root = Path(__file__).parents[1]
    pyproject = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))
    patterns = pyproject["tool"]["setuptools"]["package-data"][PACKAGE]
    folder = resources.files(PACKAGE).joinpath(FOLDER)
    for name in TEMPLATES:
        assert folder.joinpath(name).is_file(), name
        assert any(fnmatch(f"{FOLDER}/{name}", p) for p in patterns), (name, patterns)
    on_disk = {p.name for p in (root / "acm_design" / "outputs" / FOLDER).iterdir()}
    assert on_disk == set(TEMPLATES)


def test_a_template_with_a_missing_value_fails():
    """No silent gap: every placeholder must be given."""
    with pytest.raises(KeyError):
        render("NAME.h", name="x")


# ------------------------------------------------------------ a 7-joint URDF arm
def test_panda_export_compiles_strictly_and_equals_the_python_loop(tmp_path):
    """The 7-joint Panda (URDF): the exported ACM compiles with the strict flags, has no
    allocation, and its closed loop in C equals the Python sampled-data loop to 1e-9."""
    panda = Simulator(design=load_design_file("panda_design"), compile=False)
    assert panda.model.n == 7
    export = export_c(tmp_path / "panda", "ACM", rate_hz=RATE, simulator=panda)
    cc = _compiler()
    for source in sorted(export.out.glob("*.c")):
        cmd = [*cc, "-std=c99", *STRICT, "-c", str(source), "-o", str(tmp_path / "x.o")]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=export.out)
        assert proc.returncode == 0, f"{source.name}: {proc.stderr[:2000]}"
    _check_nm(export.out, export.name)
    proc = _start_make(export.out)
    want = python_sampled_loop(panda, "ACM", "euler", "embedded")
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    got = json.loads(stdout.strip().splitlines()[-1])
    assert got["stable"] is True and got["status"] == 0 and len(got["tau_max"]) == 7
    for k in ("max_pe", "pe_1", "pe_2"):
        assert got[k] == pytest.approx(want[k], rel=1e-9), k
    np.testing.assert_allclose(got["tau_max"], want["tau_max"], rtol=1e-9)


def test_step_returns_its_status_and_keeps_the_state(sim, exports, tmp_path):
    """The status enum of NAME.h: a NaN or infinite input is NAME_NONFINITE_INPUT, a torque
    that overflows is NAME_DIVERGED; either way the state is as before the call."""
    res = exports["ACM"]
    controller, fn = _step_function(sim, *CASES["ACM"], name=f"{res.name}_discrete")
    dll = _shared_library(res.out, res.name, tmp_path)
    header = (res.out / f"{res.name}.h").read_text()
    M = res.name.upper()
    codes = {name: int(v) for name, v in re.findall(rf"({M}_[A-Z_]+) = (\d+)", header)}
    assert codes == {
        f"{M}_OK": 0,
        f"{M}_NONFINITE_INPUT": 1,
        f"{M}_STEP_FAILED": 2,
        f"{M}_DIVERGED": 3,
    }
    assert "Conventions. The joints, in the order of q, qdot and tau" in header
    _in, _out, states, (c_in, c_out, c_state) = _mirrors(fn, controller, res.manifest["work"])
    step = getattr(dll, f"{res.name}_step")
    step.restype = ctypes.c_int
    state = c_state()
    getattr(dll, f"{res.name}_initialize")(ctypes.byref(state))
    before = [v for k, _ in states for v in _get(state, k)]
    cases = {
        "nan q": (("q", [np.nan, 0.0, 0.0]), codes[f"{M}_NONFINITE_INPUT"]),
        "inf t": (("t", [np.inf]), codes[f"{M}_NONFINITE_INPUT"]),
        "huge qdot": (("qdot", [1e200, 0.0, 0.0]), codes[f"{M}_DIVERGED"]),
    }
    for label, ((key, value), code) in cases.items():
        cin, cout = c_in(), c_out()
        _set(cin, "t", [0.5])
        _set(cin, "q", [0.1, 0.7, 0.9])
        _set(cin, "qdot", [0.0, 0.0, 0.0])
        _set(cin, key, value)
        assert step(ctypes.byref(state), ctypes.byref(cin), ctypes.byref(cout)) == code, label
        assert [v for k, _ in states for v in _get(state, k)] == before, label
    cin, cout = c_in(), c_out()  # a good sample afterwards works
    _set(cin, "t", [0.5])
    _set(cin, "q", [0.1, 0.7, 0.9])
    assert step(ctypes.byref(state), ctypes.byref(cin), ctypes.byref(cout)) == 0


def test_exported_hardware_equals_the_python_loop(sim, tmp_path):
    """Saturation, anti-windup and the velocity estimate inside the exported step: the C
    closed loop (make run) equals the Python sampled-data loop with the same hardware to
    1e-9, its strict-flags build and no-malloc check hold, and a limit binds."""
    from acm_design.controllers.hardware import Hardware
    from acm_design.simulation.realism import Realism

    hw = Hardware(torque_limit=(60.0, 100.0, 40.0), velocity_cutoff_hz=200.0)
    res = export_c(tmp_path / "hw", "ACM", rate_hz=RATE, simulator=sim, hardware=hw)
    assert res.manifest["hardware"]["torque_limit"] == [60.0, 100.0, 40.0]
    header = (res.out / f"{res.name}.h").read_text()
    assert "tau_command" in header and "v_estimate" in header
    strict = [*_compiler(), *STRICT, "-std=c99", "-c"]
    for source in (f"{res.name}.c", f"{res.name}_discrete.c", "example.c"):
        subprocess.run([*strict, source, "-o", str(tmp_path / "x.o")], cwd=res.out, check=True)
    for source in (f"{res.name}.c", f"{res.name}_discrete.c"):  # no allocation in the step
        assert find_allocations((res.out / source).read_text()) == [], source
    proc = subprocess.run(["make", "-s", "run"], cwd=res.out, capture_output=True, text=True)
    got = json.loads([line for line in proc.stdout.splitlines() if line.startswith("{")][-1])
    want = Simulator().run("ACM/L", sample_rate=RATE, realism=Realism(hardware=hw))
    assert got["max_pe"] == pytest.approx(want.metrics.max_pe, rel=1e-9)
    np.testing.assert_allclose(got["tau_max"], np.abs(want.signals["tau"]).max(axis=1), rtol=1e-9)
    assert max(got["tau_max"]) <= 100.0 and got["tau_max"][2] == pytest.approx(40.0)


def test_exported_step_with_every_realism_setting_equals_the_python_loop(sim, tmp_path):
    """Every realism setting on (saturation, rate limit, anti-windup, velocity estimate;
    encoder counts, noise, dropped samples and jitter on the sensors' side): the exported
    step, fed each sample's q the Python loop's controller saw at its nominal time and not
    called at a dropped sample (as a real loop would skip it), gives the torque the Python
    loop applied, to 1e-9."""
    from acm_design.outputs.export_c_ctypes import exported_controller
    from acm_design.simulation.realism import realism_for

    realism = realism_for(
        sim.model.arm,
        torque_limit=[60.0, 100.0, 40.0],
        torque_rate=[5e4],
        velocity_cutoff_hz=200.0,
        encoder_counts=4096,
        q_noise=1e-5,
        drop_probability=0.02,
        jitter=0.05,
        seed=11,
    )
    run = sim.run("ACM/L", sample_rate=RATE, realism=realism)
    record = run.sampling["realism"]
    assert record["samples_limited"] > 0 and record["samples_dropped"] > 0
    ctl = exported_controller(sim, "ACM", "L", RATE, tmp_path, hardware=realism.hardware)
    state = ctl.new_state()
    sig = run.signals
    t = sig["t"][0]
    first = np.flatnonzero(np.r_[True, np.diff(np.floor((t - t[0]) * RATE + 1e-9)) > 0])
    scale = np.abs(sig["tau"]).max()
    worst, called = 0.0, 0
    for k, j in enumerate(first):
        if sig["dropped"][0, j]:
            continue  # the loop missed this sample: the C is not called, its torque held
        t_k = t[0] + k / RATE  # the controller's nominal clock
        tau = ctl.step(state, t_k, sig["q_seen"][:, j], np.zeros(3))  # qdot: estimated
        worst = max(worst, float(np.max(np.abs(tau - sig["tau"][:, j]))))
        called += 1
    assert called == record["samples"] - record["samples_dropped"]
    assert worst <= 1e-9 * scale, worst
