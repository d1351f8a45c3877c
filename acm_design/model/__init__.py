"""Stage 1, the arm: data files, the symbolic dynamics and the reference trajectory.

``data_files`` (where data files are, TOML reading), ``params`` (model files
read and validated: ``Link``, ``ArmData``), ``variants`` (rounding, payload
lumping, the parameter vector: (3.2)-(3.3)), ``kinematics`` (DH frames),
``dynamics`` (symbolic RNE, D, N, G, regressor), ``friction`` (the true arm's
joint friction, not part of (3.1)), ``robot`` (``RobotModel`` and its
variants), ``trajectory`` (the 4-3-4 reference).
"""

from acm_design.model.robot import RobotModel, load_model
from acm_design.model.trajectory import Trajectory
from acm_design.model.trajectory_files import load_trajectory

__all__ = ["RobotModel", "Trajectory", "load_model", "load_trajectory"]
