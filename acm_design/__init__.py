"""acm-design: adaptive robust control of an uncertain robot arm.

Reference implementation of "Adaptive Control of Uncertain Systems with
Application to a Robotic Manipulator" (Sections 2-4): symbolic PUMA 560 models
in CasADi, the 4-3-4 reference trajectory, design analysis, controllers,
simulation, C export and the design report.

The names below are loaded on first use (importing the package stays cheap,
so that the command line installs its signal handlers before CasADi loads).
"""

from acm_design.errors import CheckFailed, InputError

__all__ = [
    "CheckFailed",
    "InputError",
    "RobotModel",
    "Simulator",
    "Trajectory",
    "analyze",
    "load_design",
    "load_model",
    "load_trajectory",
]
__version__ = "0.1.0"

_LAZY = {
    "RobotModel": "acm_design.model.robot",
    "load_model": "acm_design.model.robot",
    "Trajectory": "acm_design.model.trajectory",
    "load_trajectory": "acm_design.model.trajectory",
    "analyze": "acm_design.analysis.checks",
    "load_design": "acm_design.analysis.design",
    "Simulator": "acm_design.simulation.simulate",
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'acm_design' has no attribute {name!r}")
