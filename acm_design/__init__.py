"""acm-design: adaptive robust control of an uncertain robot arm.

Reference implementation of "Adaptive Control of Uncertain Systems with
Application to a Robotic Manipulator" (Sections 2-4): symbolic PUMA 560 models
in CasADi, the 4-3-4 reference trajectory, design analysis and simulation.
"""

from acm_design.errors import InputError
from acm_design.model.robot import RobotModel, load_model
from acm_design.model.trajectory import Trajectory, load_trajectory

__all__ = ["InputError", "RobotModel", "Trajectory", "load_model", "load_trajectory"]
__version__ = "0.1.0"
