"""The draws of a Monte Carlo study: sample i's true arm from the study's distributions.

Sample ``i`` draws from ``numpy.random.SeedSequence(seed, spawn_key=(i,))``
-- the i-th child of ``SeedSequence(seed).spawn(N)`` -- a fixed count of
uniform numbers in a fixed order (:func:`draw_layout`), whatever the
distributions: so sample i is the same for any N, batch size, engine or
worker count, a changed distribution of one group leaves the others'
draws alone, and :func:`sample_arm` rebuilds any sample alone.  The
payload is lumped into the hand link as
:meth:`~acm_design.model.robot.RobotModel.with_payload` does.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from acm_design.errors import InputError
from acm_design.model.robot import RobotModel
from acm_design.studies.montecarlo_study import Study


@dataclass(frozen=True)
class DrawLayout:
    """Where each uniform number of a sample goes (fixed by the arm's shape only)."""

    n_links: int
    n_active: int

    @property
    def size(self) -> int:
        """Uniform numbers per sample."""
        return 4 + 7 * self.n_links + 4 * self.n_active

    def split(self, u: np.ndarray) -> dict:
        """The uniform numbers of each group, in drawing order."""
        L, n = self.n_links, self.n_active
        links = u[4 : 4 + 7 * L].reshape(L, 7)
        rest = u[4 + 7 * L :]
        return {
            "payload_mass": u[0:1],
            "payload_position": u[1:4],
            "mass": links[:, 0],
            "com": links[:, 1:4],
            "inertia": links[:, 4:7],
            "armature": rest[:n],
            "friction": rest[n:].reshape(3, n),  # B, Tc+, Tc- per active joint
        }


def draw_layout(model: RobotModel) -> DrawLayout:
    """The :class:`DrawLayout` of an arm."""
    return DrawLayout(model.arm.n_links, model.arm.n_active)


def sample_uniforms(seed: int, index: int, size: int) -> np.ndarray:
    """The ``size`` uniform numbers of sample ``index`` (module doc)."""
    child = np.random.SeedSequence(seed, spawn_key=(index,))
    return np.random.default_rng(child).random(size)


@dataclass(frozen=True)
class SampleArm:
    """One sample's true arm and what was drawn for it.

    Attributes
    ----------
    index : int
        Sample index i.
    model : RobotModel
        The true arm (perturbed links, payload lumped).
    payload_mass : float
        [kg].
    payload_offset : tuple of float
        From the hand point, hand frame [m].
    factors : dict of str to ndarray
        ``mass`` (per link), ``com`` (link x 3), ``inertia`` (link x 3),
        ``armature`` (per active joint), ``friction`` (3 x active joints: B, Tc+, Tc-).
    """

    index: int
    model: RobotModel
    payload_mass: float
    payload_offset: tuple
    factors: dict

    def parameters(self) -> np.ndarray:
        """The true arm's runtime parameter vector."""
        return self.model.parameters()

    def drawn(self, study: Study) -> dict:
        """The drawn values by column name: payload, then the factors of active groups."""
        out = {"payload_kg": self.payload_mass}
        for axis, value in zip("xyz", self.payload_offset, strict=True):
            out[f"payload_{axis}_m"] = value
        arm = self.model.arm
        params = study.parameters
        for i in range(arm.n_links):
            if params["mass"].active:
                out[f"link{i + 1}.m"] = float(self.factors["mass"][i])
            for k, axis in enumerate("xyz"):
                if params["com"].active:
                    out[f"link{i + 1}.c{axis}"] = float(self.factors["com"][i, k])
            for k, axis in enumerate("xyz"):
                if params["inertia"].active:
                    out[f"link{i + 1}.I{axis}{axis}"] = float(self.factors["inertia"][i, k])
        for k, j in enumerate(arm.active):
            if params["armature"].active:
                out[f"joint{j + 1}.Jm"] = float(self.factors["armature"][k])
            if study.friction != "none" and study.friction_spread.active:
                for r, name in enumerate(("B", "Tc+", "Tc-")):
                    out[f"joint{j + 1}.{name}"] = float(self.factors["friction"][r, k])
        return out


def _perturb(link, f_mass, f_com, f_inertia, f_jm):
    S = np.diag(np.sqrt(f_inertia))
    inertia = S @ np.asarray(link.inertia) @ S
    return replace(
        link,
        mass=float(link.mass * f_mass),
        com=tuple(float(c * f) for c, f in zip(link.com, f_com, strict=True)),
        inertia=tuple(tuple(float(x) for x in row) for row in 0.5 * (inertia + inertia.T)),
        motor_inertia=float(link.motor_inertia * f_jm),
    )


def sample_arm(study: Study, base: RobotModel, index: int) -> SampleArm:
    """Sample ``index`` of ``study`` on the arm ``base`` (the model file's, no payload).

    Raises
    ------
    InputError
        ``index`` outside [0, samples).
    """
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
        raise InputError(f"sample index = {index!r}: expected a whole number")
    if not 0 <= index < study.samples:
        raise InputError(f"sample index = {index}: the study has samples 0..{study.samples - 1}")
    lay = draw_layout(base)
    u = lay.split(sample_uniforms(study.seed, int(index), lay.size))
    p = study.parameters
    factors = {
        "mass": p["mass"].draw(u["mass"]),
        "com": p["com"].draw(u["com"]),
        "inertia": p["inertia"].draw(u["inertia"]),
        "armature": p["armature"].draw(u["armature"]),
        "friction": study.friction_spread.draw(u["friction"]),
    }
    arm = base.arm
    jm = np.ones(arm.n_links)
    jm[list(arm.active)] = factors["armature"]
    links = tuple(
        _perturb(lk, factors["mass"][i], factors["com"][i], factors["inertia"][i], jm[i])
        for i, lk in enumerate(arm.links)
    )
    mass = float(study.payload_mass.draw(u["payload_mass"])[0])
    offset = tuple(float(x) for x in study.payload_position.draw(u["payload_position"]))
    model = RobotModel(arm=replace(arm, links=links), armature=base.armature)
    if mass > 0:
        model = model.with_payload(mass, offset)
    return SampleArm(int(index), model, mass, offset, factors)
