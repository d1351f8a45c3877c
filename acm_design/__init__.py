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
    "Explorer",
    "ExplorerWindow",
    "InputError",
    "RobotModel",
    "SimSettings",
    "Simulator",
    "Trajectory",
    "analyze",
    "design_file_text",
    "export_c",
    "load_design",
    "load_design_file",
    "load_model",
    "load_trajectory",
    "plot_sweep",
    "sweep",
    "write_report",
]
__version__ = "0.1.0"

_LAZY = {
    "RobotModel": "acm_design.model.robot",
    "load_model": "acm_design.model.robot",
    "Trajectory": "acm_design.model.trajectory",
    "load_trajectory": "acm_design.model.trajectory_files",
    "analyze": "acm_design.analysis.checks",
    "load_design": "acm_design.analysis.design",
    "load_design_file": "acm_design.analysis.design_files",
    "design_file_text": "acm_design.analysis.design_files",
    "SimSettings": "acm_design.simulation.runspec",
    "Simulator": "acm_design.simulation.simulate",
    "sweep": "acm_design.studies.sweep",
    "plot_sweep": "acm_design.outputs.sweep",  # the figure of a sweep (studies.sweep)
    "Explorer": "acm_design.outputs.explorer",
    "ExplorerWindow": "acm_design.outputs.explorer_window",
    "write_report": "acm_design.outputs.report",
    "export_c": "acm_design.outputs.export_c",
}


def __getattr__(name):
    if name in _LAZY:  # the pipeline: design -> analysis -> simulation -> outputs
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'acm_design' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
