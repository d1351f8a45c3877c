"""The one source of truth for an environment's arms and its uncertainty constants.

An environment of Table 1 says whether the true arm carries the unknown
payload and whether the designer's model has rounded parameters (3.2)-(3.3).
:func:`environment_models` turns that into the pair (true arm, nominal model)
that the analysis, the simulations and the Theorem 2.1 checks all use, and
:class:`UncertaintyStore` computes the constants c, b1-b4, theta of a pair
over the design's search box once and hands the same object to everyone who
asks (keyed by everything they depend on: both parameter vectors, the box,
the sampling settings).
"""

from __future__ import annotations

import numpy as np

from acm_design.analysis.uncertainty import (
    UncertaintyConstants,
    joint_limit_box,
    trajectory_box,
    uncertainty_constants,
)
from acm_design.model.trajectory_limits import prismatic_joints


def environment_models(base, payload: bool, rounded: bool, settings):
    """(true arm, nominal model) of an environment (3.2)-(3.3).

    Parameters
    ----------
    base : RobotModel
        The true arm of the model file (no payload, exact parameters), its
        designer's model attached when it is another file's
        (:meth:`~acm_design.model.robot.RobotModel.nominal`).
    payload, rounded : bool
        The environment's flags: unknown payload on the true arm; nominal
        parameters rounded.
    settings : AnalysisSettings
        ``payload`` [kg] and ``digits`` of the design.
    """
    true = base.with_payload(settings.payload) if payload and settings.payload > 0 else base
    nominal = base.nominal(settings.digits if rounded else None)
    return true, nominal


def search_box(settings, trajectory, true_model) -> np.ndarray:
    """The joint box [rad, m for a prismatic joint] of the worst-case searches the settings
    ask for.

    The trajectory's box is widened by ``box_margin_deg`` (a prismatic joint's by the same
    number of mm) and kept inside the joint limits a URDF gives (a model file's
    ``qlim_deg`` bound only the ``joint_limits`` box).
    """
    if settings.box != "trajectory":
        return joint_limit_box(true_model)
    box = trajectory_box(trajectory, settings.box_margin_deg)
    arm = true_model.arm
    links = (arm.links[j] for j in arm.active)
    for k, (prismatic, link) in enumerate(zip(prismatic_joints(arm), links, strict=True)):
        if prismatic:  # the margin in mm, not in rad
            wide = np.radians(settings.box_margin_deg) - settings.box_margin_deg * 1e-3
            box[k] += (wide, -wide)
        lim = link.limits
        if lim is not None:
            box[k, 0] = max(box[k, 0], lim.lower) if lim.lower is not None else box[k, 0]
            box[k, 1] = min(box[k, 1], lim.upper) if lim.upper is not None else box[k, 1]
    return box


class UncertaintyStore:
    """Uncertainty constants computed once per (true, nominal, box, sampling).

    Create one per task (a report, an explorer session) and pass it to
    whatever needs the constants; nothing is kept between tasks.
    """

    def __init__(self):
        self._done: dict[tuple, UncertaintyConstants] = {}
        self._boxes: dict[tuple, np.ndarray] = {}

    def box(self, settings, trajectory, true) -> np.ndarray:
        """:func:`search_box`; the trajectory's box computed once per (trajectory, margin)."""
        if settings.box != "trajectory":
            return search_box(settings, trajectory, true)  # the joint limits: nothing to compute
        key = (settings.box_margin_deg, trajectory.key())
        if key not in self._boxes:
            self._boxes[key] = search_box(settings, trajectory, true)
        return self._boxes[key]

    def _key(self, true, nominal, settings, box) -> tuple:
        """Everything the constants depend on: both parameter vectors, the box, the sampling."""
        return (
            true.parameters().tobytes(),
            nominal.parameters().tobytes(),
            true.arm.geometry_key(),
            np.asarray(box).tobytes(),
            settings.search_samples,
            settings.refine_starts,
            settings.seed,
        )

    def holds(self, true, nominal, settings, trajectory) -> bool:
        """Whether :meth:`constants` of these arguments are computed already (kept)."""
        box = self.box(settings, trajectory, true)
        return self._key(true, nominal, settings, box) in self._done

    def constants(self, true, nominal, settings, trajectory) -> UncertaintyConstants:
        """c, b1-b4, theta of (true, nominal) over the settings' box (not strict on c)."""
        box = self.box(settings, trajectory, true)
        key = self._key(true, nominal, settings, box)
        if key not in self._done:
            self._done[key] = uncertainty_constants(
                true,
                nominal,
                box,
                samples=settings.search_samples,
                refine_starts=settings.refine_starts,
                seed=settings.seed,
                strict=False,
            )
        return self._done[key]
