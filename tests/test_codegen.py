"""codegen.py: compile once, reuse across processes, survive corruption, no-compiler fallback."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

from acm_design import codegen, load_model
from acm_design.simulate import Simulator

CHILD = """
import json, os
from acm_design.simulate import Simulator
sim = Simulator()
art = sim.artifact()
res = sim.run("ACM/L")
print(json.dumps({"built": art.built, "compiled": art.compiled, "lib": str(art.library),
                  "max_pe": res.metrics["max_pe"]}))
"""


def run_child(cache):
    env = dict(os.environ, ACM_DESIGN_CACHE=str(cache))
    proc = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    import json

    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_second_process_reuses_the_library(tmp_path):
    first = run_child(tmp_path)
    second = run_child(tmp_path)
    assert first["compiled"] and first["built"]
    assert second["compiled"] and not second["built"]  # no compile in the second process
    assert first["lib"] == second["lib"]
    assert first["max_pe"] == second["max_pe"]


def test_concurrent_builds(tmp_path):
    env = dict(os.environ, ACM_DESIGN_CACHE=str(tmp_path))
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", CHILD],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for _ in range(2)
    ]
    outs = [p.communicate() for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1] for o in outs]
    libs = list(tmp_path.glob("*.so"))
    assert len(libs) == 1
    assert not [p for p in tmp_path.iterdir() if p.is_dir()]  # no temporary folders left


def small_function():
    return load_model().functions["inertia"]


def test_corrupt_cache_file_is_rebuilt(tmp_path):
    first = run_child(tmp_path)
    lib = tmp_path / os.path.basename(first["lib"])
    garbage = tmp_path / "garbage"
    garbage.write_bytes(b"not a shared library")
    os.replace(garbage, lib)  # corrupt on disk (a new file, as a crash or bad copy leaves)
    second = run_child(tmp_path)
    assert second["built"] and second["compiled"]
    assert second["max_pe"] == first["max_pe"]
    assert not run_child(tmp_path)["built"]


def test_key_changes_with_the_code(tmp_path, monkeypatch):
    monkeypatch.setenv("ACM_DESIGN_CACHE", str(tmp_path))
    a = codegen.compiled(load_model().functions["inertia"])
    b = codegen.compiled(load_model().functions["gravity"])
    assert a.key != b.key and a.library != b.library


def test_no_compiler_falls_back_to_vm_with_one_warning(monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-xyz")
    monkeypatch.setattr(codegen, "_WARNED", False)
    assert codegen.find_compiler() is None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        vm_sim = Simulator()
        art = vm_sim.artifact()
        codegen.compiled(small_function())
    assert not art.compiled
    assert sum("no C compiler" in str(w.message) for w in caught) == 1
    res_vm = vm_sim.run("CTM/L")
    monkeypatch.delenv("CC")
    res = Simulator().run("CTM/L")
    for key in res.signals:
        np.testing.assert_allclose(res.signals[key], res_vm.signals[key], rtol=0, atol=1e-12)


def test_generated_code_is_deterministic():
    fn = small_function()
    assert codegen.generate_c(fn) == codegen.generate_c(fn)


def test_cache_dir_override(monkeypatch, tmp_path):
    monkeypatch.setenv("ACM_DESIGN_CACHE", str(tmp_path / "x"))
    assert codegen.cache_dir() == tmp_path / "x"
    monkeypatch.delenv("ACM_DESIGN_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert codegen.cache_dir() == tmp_path / "acm-design"


@pytest.mark.parametrize("name", ["acm_controller", "ctm_controller"])
def test_controller_functions_are_named_and_codegen_ready(name):
    from acm_design.controllers import controller_functions

    m = load_model()
    fns = controller_functions(m.arm.geometry_key(), m.arm.n_params)
    fn = fns["acm" if name.startswith("acm") else "ctm"]
    assert fn.name() == name
    assert "tau" in fn.name_out()
    source = codegen.generate_c(fn)
    assert f"int {name}(" in source  # the entry point ca.external loads
