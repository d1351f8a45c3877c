"""Stage 1, the arm: data files, the symbolic dynamics and the reference trajectory.

``params`` (model files, rounding, payload lumping, the parameter vector),
``dynamics`` (symbolic RNE, D, N, G, regressor), ``friction`` (the true arm's
joint friction, not part of (3.1)), ``robot`` (``RobotModel`` and its
variants), ``trajectory`` (the 4-3-4 reference).
"""

from acm_design.model.robot import RobotModel, load_model
from acm_design.model.trajectory import Trajectory, load_trajectory

__all__ = ["RobotModel", "Trajectory", "load_model", "load_trajectory"]
