"""The exported C controller loaded in Python through ctypes, for a loop closed elsewhere.

:func:`exported_controller` writes ``acm-design export-c``'s folder
(:func:`~acm_design.outputs.export_c.export_c`, trajectory embedded), compiles
its library (``NAME.c``, ``NAME_discrete.c``) with a small flat-array shim as
one shared library (``-O2 -std=c99 -fPIC -shared``) and returns a
:class:`CtypesController`: ``NAME_initialize`` and ``NAME_step`` called with
q, qdot as NumPy arrays.  It is what :func:`acm_design.studies.mujoco_check.mujoco_check`
closes around MuJoCo (a study never imports ``outputs/``: the command passes
this function in).
"""

from __future__ import annotations

import ctypes
import shlex
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from acm_design.outputs.export_c import export_c
from acm_design.simulation.toolchain import find_compiler

SHIM = """#include <string.h>
#include "{name}.h"
/* flat arrays for ctypes: the state is an opaque block of {name}_shim_state_size() bytes */
size_t {name}_shim_state_size(void) {{ return sizeof({name}_state); }}
int {name}_shim_step({name}_state* s, double t, const double* q, const double* qdot, double* tau)
{{
    {name}_input in;
    {name}_output out;
    int k, status;
    memset(&in, 0, sizeof in);
    in.t = t;
    for (k = 0; k < {macro}_N_JOINTS; ++k) {{
        ((double*)&in.q)[k] = q[k];
        ((double*)&in.qdot)[k] = qdot[k];
    }}
    status = {name}_step(s, &in, &out);
    for (k = 0; k < {macro}_N_JOINTS; ++k) tau[k] = ((const double*)&out.tau)[k];
    return status;
}}
"""


@dataclass(frozen=True)
class CtypesController:
    """The exported controller's library, loaded (:func:`exported_controller`).

    Attributes
    ----------
    name : str
        The symbol prefix NAME.
    n : int
        Joints.
    sample_time : float
        T [s].
    steps_per_sample : int
        M = T / h.
    library : Path
        The shared library.
    dll : ctypes.CDLL
    """

    name: str
    n: int
    sample_time: float
    steps_per_sample: int
    library: Path
    dll: object

    def new_state(self):
        """A state block set by ``NAME_initialize`` (the design's initial states)."""
        size = getattr(self.dll, f"{self.name}_shim_state_size")()
        state = ctypes.create_string_buffer(size)
        getattr(self.dll, f"{self.name}_initialize")(state)
        return state

    def step(self, state, t: float, q, qdot) -> np.ndarray:
        """``NAME_step`` at the sample (t, q, qdot): the torque to hold [N m].

        Raises
        ------
        RuntimeError
            The step returned a status other than 0.
        """
        q = np.ascontiguousarray(q, dtype=float)
        qdot = np.ascontiguousarray(qdot, dtype=float)
        tau = np.zeros(self.n)
        dp = ctypes.POINTER(ctypes.c_double)
        status = getattr(self.dll, f"{self.name}_shim_step")(
            state,
            ctypes.c_double(t),
            q.ctypes.data_as(dp),
            qdot.ctypes.data_as(dp),
            tau.ctypes.data_as(dp),
        )
        if status != 0:
            raise RuntimeError(f"{self.name}_step returned {status} at t = {t:g} s")
        return tau


def exported_controller(
    sim, method: str, environment: str, rate_hz: float, folder, hardware=None
) -> CtypesController:
    """Export ``method`` (``export-c``), build it as a shared library in ``folder`` and load it.

    Parameters
    ----------
    sim : Simulator
        Design, model, settings (h) of the export.
    method, environment : str
        As ``export-c --method --environment``.
    rate_hz : float
        Sampling rate [Hz].
    folder : path-like
        A folder to write into (the export in ``folder/c``, the library beside it).
    hardware : Hardware, optional
        The controller's side of the hardware in the exported step (``export-c
        --torque-limit ...``; :class:`~acm_design.controllers.hardware.Hardware`).

    Raises
    ------
    RuntimeError
        No C compiler, or it failed.
    """
    cc = find_compiler()
    if cc is None:
        raise RuntimeError("no C compiler (set CC or install gcc): the exported C cannot be built")
    folder = Path(folder)
    res = export_c(
        folder / "c",
        method,
        rate_hz=rate_hz,
        environment=environment,
        simulator=sim,
        hardware=hardware,
    )
    name, src = res.name, res.out
    shim = folder / f"{name}_shim.c"
    shim.write_text(SHIM.format(name=name, macro=name.upper()), encoding="utf-8")
    lib = folder / f"lib{name}_mujoco.so"
    sources = [src / f"{name}.c", src / f"{name}_discrete.c", shim]
    cmd = [*shlex.split(cc), "-O2", "-std=c99", "-fPIC", "-shared", f"-I{src}"]
    proc = subprocess.run(
        [*cmd, *map(str, sources), "-o", str(lib), "-lm"], capture_output=True, text=True
    )
    if proc.returncode != 0:
        raise RuntimeError(f"compiling the exported C failed: {proc.stderr.strip()[-300:]}")
    dll = ctypes.CDLL(str(lib))
    getattr(dll, f"{name}_shim_state_size").restype = ctypes.c_size_t
    getattr(dll, f"{name}_shim_step").restype = ctypes.c_int
    return CtypesController(
        name=name,
        n=sim.model.n,
        sample_time=res.sample_time,
        steps_per_sample=res.steps_per_sample,
        library=lib,
        dll=dll,
    )
