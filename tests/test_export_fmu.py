"""The FMU of the controller (issue 21, item 4): FMI 2.0 Co-Simulation, checked with FMPy.

* ``export_fmu`` writes a ``.fmu`` that FMPy's ``validate_fmu`` finds no problem in:
  inputs ``q[i]`` [rad], ``qdot[i]`` [rad/s], outputs ``tau[i]`` [N m], the parameter
  ``sample_period`` [s], the gains as calculated parameters, units, the model structure;
  its ``sources/`` are export-c's C unchanged plus ``NAME_fmi2.c`` (strict flags);
* a co-simulation loop -- FMPy's ``FMU2Slave`` at every communication point (set q,
  qdot; read tau; ``doStep``), RK4 of the true arm between the points -- gives the
  Python sampled-data loop (the same loop, CasADi's step in place of the FMU) to 1e-9
  in every torque and P_e, and ``Simulator.run(..., sample_rate=1000)``'s metrics, for
  ACM/L on the paper's PUMA and on the UR5 (URDF);
* a communication step that is not T, a sample period or a gain set to another value,
  are fmi2Error with a logged message;
* bad input: one-line InputError, nothing written.

Skipped without FMPy (``pip install '.[fmu]'``) or without a C compiler.
"""

from __future__ import annotations

import ctypes
import os
import shlex
import subprocess
import zipfile

import numpy as np
import pytest

from acm_design.analysis.design_files import load_design_file
from acm_design.controllers.discrete import discrete_step
from acm_design.errors import InputError
from acm_design.model.dynamics import build_functions
from acm_design.outputs.export_c import export_sources
from acm_design.outputs.export_fmu import export_fmu
from acm_design.simulation.simulate import Simulator
from acm_design.simulation.toolchain import find_compiler

fmpy = pytest.importorskip("fmpy", reason="FMPy is not installed (pip install '.[fmu]')")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (  # noqa: E402
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

RATE = 1000.0
STRICT = ["-pedantic", "-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter"]


def _compiler() -> list[str]:
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler (set CC or install gcc): the FMU's binary cannot be built")
    return shlex.split(cc)


@pytest.fixture(scope="module")
def sim():
    return Simulator(compile=False)


@pytest.fixture(scope="module")
def acm(sim, tmp_path_factory):
    _compiler()
    return export_fmu(tmp_path_factory.mktemp("fmu") / "acm.fmu", "ACM", simulator=sim)


class _Slave:
    """An FMU2Slave of an exported FMU, instantiated with a logger that keeps the messages."""

    def __init__(self, path, tmp):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(self._calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(self._free)
        addLoggerProxy(ctypes.byref(self.callbacks))
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=extract(str(path), unzipdir=str(tmp)),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="controller",
        )
        self.fmu.instantiate(callbacks=self.callbacks)

    _libc = ctypes.CDLL(None)
    _libc.calloc.restype = ctypes.c_void_p
    _libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
    _libc.free.argtypes = [ctypes.c_void_p]

    def _calloc(self, nobj, size):
        return self._libc.calloc(nobj, size)

    def _free(self, obj):
        self._libc.free(obj)

    def _log(self, env, instance, status, category, message):
        self.messages.append(message.decode())

    def names(self, prefix, n):
        return [self.vr[f"{prefix}[{i + 1}]"] for i in range(n)]

    def start(self, t0):
        self.fmu.setupExperiment(startTime=t0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def sampled_loop(sim, controller, method="ACM", rate=RATE):
    """The sampled-data loop: RK4 (step h) of the true arm, the torque held, ``controller(
    t_k, q_k, qdot_k) -> tau`` at every M-th grid point; P_e and tau on every grid point."""
    spec = sim.spec(f"{method}/L")
    ctrl = spec.controller
    h, horizon = sim.settings.step, sim.settings.horizon
    M = int(round(1.0 / (rate * h)))
    traj = sim.trajectory.function()
    dyn = build_functions(ctrl.geometry_key, ctrl.n_params)
    fd, hand = dyn["forward_dynamics"], dyn["hand_position"]
    n, N, t0 = ctrl.n, int(round(horizon / h)), spec.t0
    ts = t0 + np.arange(N + 1) * h
    q_d = np.asarray(traj.map(N + 1)(ts[None, :])[0])
    p_true = np.asarray(spec.p_true, float)

    def f(z, tau):
        return np.concatenate([z[n:], fd(z[:n], z[n:], tau, p_true).full().ravel()])

    z = np.concatenate([q_d[:, 0], np.zeros(n)])
    qs, taus = np.zeros((n, N + 1)), np.zeros((n, N + 1))
    for j in range(N + 1):
        if j % M == 0:
            tau = np.asarray(controller(j // M, ts[j], z[:n].copy(), z[n:].copy()), float)
        qs[:, j], taus[:, j] = z[:n], tau
        if j < N:
            k1 = f(z, tau)
            k2 = f(z + h / 2 * k1, tau)
            k3 = f(z + h / 2 * k2, tau)
            k4 = f(z + h * k3, tau)
            z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    hands = hand.map(N + 1)
    e = np.asarray(hands(q_d)) - np.asarray(hands(qs))
    pe = 1000.0 * np.sqrt(np.sum(e * e, axis=0))
    return {"t": ts, "tau": taus, "pe": pe}


def casadi_controller(sim, method="ACM"):
    """The step Function on CasADi's VM, its state kept here (what the FMU wraps)."""
    spec = sim.spec(f"{method}/L")
    ctrl = spec.controller
    traj = sim.trajectory.function()
    step = discrete_step(ctrl, traj, 1.0 / RATE, "euler", spec.parameters, spec.p_nom)
    memory = {"x": ctrl.states.pack({s: spec.initial_state[s] for s in ctrl.states.names})}

    def control(k, t, q, qdot):
        out = step(state=memory["x"], t=t, q=q, qdot=qdot)
        memory["x"] = out["state_next"]
        return out["tau"].full().ravel()

    return control


def fmu_controller(slave, n, T):
    """The FMU at each communication point: set q, qdot, read tau, then doStep(t_k, T)."""
    inputs = slave.names("q", n) + slave.names("qdot", n)
    outputs = slave.names("tau", n)
    previous = {"t": None}

    def control(k, t, q, qdot):
        if previous["t"] is not None:  # the step from the previous point to this one
            slave.fmu.doStep(currentCommunicationPoint=previous["t"], communicationStepSize=T)
        slave.fmu.setReal(inputs, [*q, *qdot])
        previous["t"] = t
        return slave.fmu.getReal(outputs)

    return control


def _cosimulate(sim, fmu_path, tmp_path):
    """The co-simulation with the FMU and the same loop with CasADi's step."""
    slave = _Slave(fmu_path, tmp_path / "unzipped")
    spec = sim.spec("ACM/L")
    slave.start(spec.t0)
    try:
        got = sampled_loop(sim, fmu_controller(slave, spec.controller.n, 1.0 / RATE))
    finally:
        slave.close()
    want = sampled_loop(sim, casadi_controller(sim))
    return got, want


def _agree(got, want):
    """Max abs difference of tau [N m] and of P_e [mm]; both within 1e-9 relative."""
    d_tau = float(np.abs(got["tau"] - want["tau"]).max())
    d_pe = float(np.abs(got["pe"] - want["pe"]).max())
    assert d_tau <= 1e-9 * np.abs(want["tau"]).max(), d_tau
    assert d_pe <= 1e-9 * want["pe"].max(), d_pe
    return d_tau, d_pe


# ------------------------------------------------------------------ the FMU itself
def test_the_fmu_validates_and_holds_the_documented_files(acm):
    assert validate_fmu(str(acm.out)) == []
    with zipfile.ZipFile(acm.out) as zf:
        names = set(zf.namelist())
    sources = {f"sources/acm{s}" for s in (".c", ".h", "_discrete.c", "_discrete.h", "_fmi2.c")}
    assert sources | {"modelDescription.xml", "resources/export.json"} <= names
    assert f"binaries/{acm.platform}/acm.so" in names or acm.platform != "linux64"
    md = read_model_description(str(acm.out))
    assert md.fmiVersion == "2.0" and md.coSimulation.modelIdentifier == "acm"
    assert md.coSimulation.canHandleVariableCommunicationStepSize is False
    units = {v.name: (v.causality, v.unit) for v in md.modelVariables}
    assert units["q[1]"] == ("input", "rad") and units["qdot[3]"] == ("input", "rad/s")
    assert units["tau[2]"] == ("output", "N.m") and units["sample_period"] == ("parameter", "s")
    assert units["P[9,9]"][0] == units["gamma"][0] == "calculatedParameter"
    assert md.defaultExperiment.stepSize == "0.001" or float(md.defaultExperiment.stepSize) == 1e-3


def test_the_sources_are_export_c_s_and_compile_strictly(sim, acm, tmp_path):
    files, _ = export_sources("ACM", simulator=sim)
    with zipfile.ZipFile(acm.out) as zf:
        zf.extractall(tmp_path)
    for fname in ("acm.c", "acm.h", "acm_discrete.c", "acm_discrete.h"):
        assert (tmp_path / "sources" / fname).read_text() == files[fname], fname
    cc = _compiler()
    for std in ("c99", "c89"):
        cmd = [*cc, f"-std={std}", *STRICT, "-fsyntax-only", "acm_fmi2.c"]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path / "sources")
        assert proc.returncode == 0, f"-std={std}: {proc.stderr[:2000]}"
    lib = tmp_path / "binaries" / acm.platform / "acm.so"
    nm = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True)
    if nm.returncode == 0:  # only the fmi2 functions are exported
        exported = {ln.split()[-1] for ln in nm.stdout.splitlines() if " T " in ln}
        assert exported and all(s.startswith("fmi2") for s in exported), exported


# ------------------------------------------------------- co-simulation == Python
def test_cosimulation_equals_the_python_sampled_data_loop(sim, acm, tmp_path):
    got, want = _cosimulate(sim, acm.out, tmp_path)
    d_tau, d_pe = _agree(got, want)
    print(f"PUMA ACM/L: max |d tau| = {d_tau:.3g} N m, max |d P_e| = {d_pe:.3g} mm")
    ours = Simulator().run("ACM/L", sample_rate=RATE).metrics  # the toolkit's own loop
    assert got["pe"].max() == pytest.approx(ours.max_pe, rel=1e-9)
    for k, t in (("pe_1", 1.0), ("pe_2", 2.0)):
        assert np.interp(t, got["t"], got["pe"]) == pytest.approx(getattr(ours, k), rel=1e-9)


def test_a_urdf_arm_cosimulates_as_the_python_loop(tmp_path):
    ur5 = Simulator(design=load_design_file("ur5_design"), compile=False)
    res = export_fmu(tmp_path / "ur5.fmu", "ACM", simulator=ur5)
    assert validate_fmu(str(res.out)) == []
    got, want = _cosimulate(ur5, res.out, tmp_path)
    d_tau, d_pe = _agree(got, want)
    print(f"UR5 ACM/L: max |d tau| = {d_tau:.3g} N m, max |d P_e| = {d_pe:.3g} mm")


# ------------------------------------------------------------------ refusals
def test_a_step_that_is_not_the_sample_period_is_refused(sim, acm, tmp_path):
    slave = _Slave(acm.out, tmp_path / "u")
    try:
        T = slave.fmu.getReal([slave.vr["sample_period"]])[0]
        assert T == 1.0 / RATE
        with pytest.raises(FMICallException):  # another T: built into the step
            slave.fmu.setReal([slave.vr["sample_period"]], [0.002])
        slave.fmu.setReal([slave.vr["sample_period"]], [T])  # its own value: accepted
        slave.start(0.0)
        gains = slave.fmu.getReal([slave.vr["gamma"], slave.vr["kp[1,1]"]])
        params = sim.spec("ACM/L").parameters
        assert gains == [float(params["gamma"]), float(np.asarray(params["kp"])[0, 0])]
        with pytest.raises(FMICallException):
            slave.fmu.setReal([slave.vr["gamma"]], [1.0])
        with pytest.raises(FMICallException):
            slave.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=2 * T)
        with pytest.raises(FMICallException):  # not the FMU's time
            slave.fmu.doStep(currentCommunicationPoint=0.5, communicationStepSize=T)
        slave.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=T)  # still usable
        assert slave.fmu.getRealStatus(2) == pytest.approx(T)  # fmi2LastSuccessfulTime
    finally:
        slave.close()
    text = "\n".join(slave.messages)
    assert "sample_period = 0.002 s: built into the generated step" in text
    assert "communication step 0.002 s is not the sample period 0.001 s" in text
    assert "calculated parameters" in text and "is not the FMU's time" in text


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"method": "XYZ"}, "unknown method 'XYZ'"),
        ({"rate_hz": 300.0}, "is not a whole multiple of the step"),
        ({"discretization": "midpoint"}, "--discretization = 'midpoint': unknown"),
        ({"environment": "LD"}, "has a computational delay"),
        ({"prefix": "1abc"}, "expected a C identifier"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(sim, tmp_path, kwargs, message):
    with pytest.raises(InputError) as info:
        export_fmu(tmp_path / "x.fmu", **{"simulator": sim, **kwargs})
    assert message in str(info.value) and "\n" not in str(info.value)
    assert os.listdir(tmp_path) == []


def test_bad_out_files(sim, acm, tmp_path):
    existing = tmp_path / "old.fmu"
    existing.write_text("keep")
    for out, message in (
        (existing, "the file exists (use --force)"),
        (tmp_path / "acm.zip", "unknown format 'zip'"),
        (tmp_path, "is a folder"),
    ):
        with pytest.raises(InputError) as info:
            export_fmu(out, simulator=sim)
        assert message in str(info.value) and "\n" not in str(info.value), out
    assert existing.read_text() == "keep" and sorted(os.listdir(tmp_path)) == ["old.fmu"]
    res = export_fmu(existing, simulator=sim, force=True)
    assert zipfile.is_zipfile(res.out) and sorted(os.listdir(tmp_path)) == ["old.fmu"]


def test_a_stateless_controller_and_the_command_line(sim, tmp_path, capsys):
    """CTM (no controller states) from ``acm-design export-fmu``: it validates and its
    co-simulation equals the Python loop; an existing file without --force is exit 2."""
    from acm_design.cli import main

    out = tmp_path / "ctm.fmu"
    assert main(["export-fmu", "--out", str(out), "--method", "CTM", "--json"]) == 0
    assert '"name": "ctm"' in capsys.readouterr().out
    assert validate_fmu(str(out)) == []
    slave = _Slave(out, tmp_path / "u")
    slave.start(0.0)
    try:
        got = sampled_loop(sim, fmu_controller(slave, sim.model.n, 1.0 / RATE), "CTM")
    finally:
        slave.close()
    _agree(got, sampled_loop(sim, casadi_controller(sim, "CTM"), "CTM"))
    assert main(["export-fmu", "--out", str(out), "--method", "CTM"]) == 2
    assert "the file exists (use --force)" in capsys.readouterr().err


def test_an_fmu_with_hardware_cosimulates_as_the_toolkit(sim, tmp_path):
    """Saturation, anti-windup and the velocity estimate inside the FMU: its co-simulation
    gives the toolkit's sampled-data run with the same hardware (max P_e, peak torque,
    1e-9), and the limit binds."""
    from acm_design.controllers.hardware import Hardware
    from acm_design.simulation.realism import Realism

    hw = Hardware(torque_limit=(60.0, 100.0, 40.0), velocity_cutoff_hz=200.0)
    res = export_fmu(tmp_path / "hw.fmu", "ACM", simulator=sim, hardware=hw)
    assert validate_fmu(str(res.out)) == []
    slave = _Slave(res.out, tmp_path / "unzipped")
    spec = sim.spec("ACM/L")
    slave.start(spec.t0)
    try:
        got = sampled_loop(sim, fmu_controller(slave, spec.controller.n, 1.0 / RATE))
    finally:
        slave.close()
    want = Simulator().run("ACM/L", sample_rate=RATE, realism=Realism(hardware=hw))
    assert got["pe"].max() == pytest.approx(want.metrics.max_pe, rel=1e-9)
    peak = np.abs(got["tau"]).max(axis=1)
    np.testing.assert_allclose(peak, np.abs(want.signals["tau"]).max(axis=1), rtol=1e-9)
    assert peak[2] == pytest.approx(40.0)
