"""The robot model: variants of the arm and their dynamics (3.1)-(3.3).

:class:`RobotModel` is a thin, immutable wrapper around the arm data of a model
file and the named CasADi Functions of :mod:`acm_design.model.dynamics`.  A variant
is just another parameter vector for the same Functions:

* ``load_model("puma560")`` -- the true arm (no payload);
* ``model.with_payload(5.0)`` -- true arm + point-mass payload at the hand
  point (D_p, N_p of (3.2));
* ``model.rounded(2)`` -- the nominal model D_o, N_o known to the designer:
  every inertial parameter rounded to 2 significant digits;
* ``true.with_nominal(nominal.arm)`` -- a true arm whose designer's model
  comes from another file (a CAD URDF as nominal, identified values as true):
  :meth:`nominal` and :meth:`rounded` are then that file's parameters.

The paper's "rounding off each value ... in its second significant digit" is
ambiguous: it may keep two significant digits (``rounded(2)``, the default) or
round at the second digit and keep one (``rounded(1)``); both are available.

Numeric inputs (array-likes) give numpy arrays; CasADi symbols give CasADi
expressions.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from acm_design.errors import InputError
from acm_design.model import params as _params
from acm_design.model import variants
from acm_design.model.arm_files import load_arm
from acm_design.model.dynamics import build_functions
from acm_design.model.friction import friction_function, friction_vector


def as_joint_vector(value, n: int, name: str):
    """Validate a joint-space vector; CasADi symbols pass through unchanged."""
    if isinstance(value, (ca.SX, ca.MX)):
        if value.numel() != n:
            raise InputError(f"{name} has {value.numel()} entries: expected {n}")
        return value
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"{name} = {value!r}: expected {n} numbers") from None
    if arr.size != n:
        raise InputError(f"{name} = {arr.tolist()}: expected {n} entries, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} = {arr.tolist()}: entries must be finite (no NaN or inf)")
    return arr


@dataclass(frozen=True)
class RobotModel:
    """One variant of the arm: data + payload + rounding + armature choice.

    Use :func:`load_model` to create one; derive variants with
    :meth:`with_payload`, :meth:`rounded` and :meth:`with_armature`.

    Attributes
    ----------
    arm : ArmData
        The validated model file (the true parameters).
    payload_mass : float
        Point mass at the hand point [kg] (0: none).
    payload_offset : tuple of float
        Its offset from the hand point, in the hand frame [m].
    digits : int or None
        Significant digits of the nominal rounding (None: true values).
    armature : bool
        Whether the reflected motor inertia ``Jm G^2`` is on D's diagonal.
    nominal_arm : ArmData or None
        The designer's arm when it is not :attr:`arm` (same joints and geometry,
        other inertial parameters or friction); None: the designer's model is
        this arm's data (the paper's case).
    """

    arm: _params.ArmData
    payload_mass: float = 0.0
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    digits: int | None = None
    armature: bool = True
    nominal_arm: _params.ArmData | None = None

    # ------------------------------------------------------------------ variants
    def with_payload(self, mass: float | None = None, offset=None) -> RobotModel:
        """This arm carrying a point mass at the hand point (plus ``offset``).

        Parameters
        ----------
        mass : float, optional
            Payload [kg], >= 0; default: the model file's ``[payload] mass`` (5 kg).
        offset : array_like, optional
            Offset from the hand point in the hand frame [m]; default: the model
            file's ``[payload] offset``.
        """
        mass = self.arm.payload_mass if mass is None else mass
        offset = self.arm.payload_offset if offset is None else offset
        if isinstance(mass, bool) or not isinstance(mass, (int, float)) or not np.isfinite(mass):
            raise InputError(f"payload mass = {mass!r}: expected a number")
        if mass < 0:
            raise InputError(f"payload mass = {mass!r} kg: must be >= 0")
        off = tuple(float(x) for x in as_joint_vector(offset, 3, "payload offset"))
        return replace(self, payload_mass=float(mass), payload_offset=off)

    def rounded(self, digits: int = 2) -> RobotModel:
        """The nominal model: inertial parameters rounded to ``digits`` significant digits.

        Masses, centre-of-mass coordinates, inertia-tensor entries and motor
        inertias are rounded (half away from zero, on the decimal value);
        geometry and gear ratios are not.  A payload, if any, is kept as is.
        With a :attr:`nominal_arm`, its parameters are the ones rounded.
        """
        variants.round_significant(1.0, digits)  # validates digits
        return self.nominal(digits)

    def nominal(self, digits: int | None = None) -> RobotModel:
        """The designer's model D_o, N_o of (3.3): the nominal arm's data (this arm's when
        there is no :attr:`nominal_arm`), rounded to ``digits`` if given."""
        if self.nominal_arm is None:
            return replace(self, digits=digits)
        return replace(self, arm=self.nominal_arm, nominal_arm=None, digits=digits)

    def with_nominal(self, nominal: _params.ArmData, label: str = "--true-arm") -> RobotModel:
        """This arm as the true one, ``nominal`` the designer's (module doc).

        Raises
        ------
        InputError
            The two arms differ in more than inertial parameters and friction:
            joint count, joint geometry, gravity or hand point (``label`` names
            the option in the message).
        """
        check_same_joints(self.arm, nominal, label)
        return replace(self, nominal_arm=nominal)

    def with_armature(self, on: bool) -> RobotModel:
        """This variant with the reflected motor inertia on (True) or off."""
        return replace(self, armature=bool(on))

    def without_payload(self) -> RobotModel:
        """This variant with the payload removed."""
        return replace(self, payload_mass=0.0, payload_offset=(0.0, 0.0, 0.0))

    # ---------------------------------------------------------------- parameters
    @property
    def n(self) -> int:
        """Number of active joints."""
        return self.arm.n_active

    def links(self) -> tuple[_params.Link, ...]:
        """Links of this variant (rounded, payload lumped into the last link)."""
        links = list(self.arm.links)
        if self.digits is not None:
            links = [variants.round_link(lk, self.digits) for lk in links]
        if self.payload_mass > 0:
            hf = self.arm.hand_frame
            point = np.asarray(self.arm.tool_offset) + np.asarray(self.payload_offset)
            links[hf] = variants.lump_point_mass(links[hf], self.payload_mass, point)
        return tuple(links)

    def parameters(self) -> np.ndarray:
        """The runtime parameter vector of this variant (see :mod:`acm_design.model.params`)."""
        return self._parameters.copy()

    @cached_property
    def _parameters(self) -> np.ndarray:
        # computed once per variant: every dynamics call needs it
        return variants.parameter_vector(self.links(), self.arm.active, self.armature)

    @property
    def functions(self) -> dict[str, ca.Function]:
        """The named CasADi Functions (shared by all variants of the geometry)."""
        return build_functions(self.arm.geometry_key(), self.arm.n_params)

    def describe(self) -> str:
        """One-line description of the variant."""
        parts = [self.arm.name]
        if self.nominal_arm is not None:
            mine, theirs = self.arm.name, self.nominal_arm.name
            if mine == theirs:  # two files of one arm: name the files
                mine, theirs = Path(self.arm.path).name, Path(self.nominal_arm.path).name
            parts[0] = f"{mine} (the designer's model: {theirs})"
        parts.append(
            "true parameters" if self.digits is None else f"rounded to {self.digits} sig. digits"
        )
        if self.payload_mass:
            parts.append(f"payload {self.payload_mass:g} kg")
        parts.append("armature on" if self.armature else "armature off")
        return ", ".join(parts)

    # ------------------------------------------------------------------ dynamics
    def _call(self, name, *args):
        fn = self.functions[name]
        p = self._parameters
        symbolic = any(isinstance(a, (ca.SX, ca.MX)) for a in args)
        out = fn(*args, p) if name != "hand_position" else fn(*args)
        return out if symbolic else _to_numpy(out)

    def _scalar(self, name, *args):
        out = self._call(name, *args)
        return out if isinstance(out, (ca.SX, ca.MX)) else float(np.asarray(out).reshape(()))

    def inertia(self, q):
        """Inertia matrix D(q) of (3.1), n x n [kg m^2] (a 1 x 1 matrix for one joint)."""
        out = self._call("inertia", as_joint_vector(q, self.n, "q"))
        return out if isinstance(out, (ca.SX, ca.MX)) else out.reshape(self.n, self.n)

    def inertias(self, qs) -> list[np.ndarray]:
        """D(q) of (3.1) at each column of ``qs`` (n x k) [kg m^2]: one mapped call."""
        qs = np.asarray(qs, dtype=float).reshape(self.n, -1)
        D = np.asarray(self.functions["inertia"].map(qs.shape[1])(qs, self._parameters))
        return [D[:, j * self.n : (j + 1) * self.n] for j in range(qs.shape[1])]

    def bias(self, q, qdot):
        """N(q, qdot) of (3.1): Coriolis, centrifugal and gravity torques [N m]."""
        return self._call(
            "bias", as_joint_vector(q, self.n, "q"), as_joint_vector(qdot, self.n, "qdot")
        )

    def gravity(self, q):
        """Gravity torques N(q, 0) [N m]."""
        return self._call("gravity", as_joint_vector(q, self.n, "q"))

    def inverse_dynamics(self, q, qdot, qddot):
        """tau = D(q) qddot + N(q, qdot) of (3.1) [N m]."""
        return self._call(
            "inverse_dynamics",
            as_joint_vector(q, self.n, "q"),
            as_joint_vector(qdot, self.n, "qdot"),
            as_joint_vector(qddot, self.n, "qddot"),
        )

    def forward_dynamics(self, q, qdot, tau):
        """qddot = D(q)^-1 (tau - N(q, qdot)) from (3.1) [rad/s^2]."""
        return self._call(
            "forward_dynamics",
            as_joint_vector(q, self.n, "q"),
            as_joint_vector(qdot, self.n, "qdot"),
            as_joint_vector(tau, self.n, "tau"),
        )

    def gear_ratios(self) -> tuple[float, ...]:
        """Gear ratios G of the active joints."""
        return tuple(self.arm.links[j].gear_ratio for j in self.arm.active)

    def friction_input(self, mode: str = "full", v_s: float | None = None) -> np.ndarray:
        """The runtime friction input of a mode (``friction_vector`` of ``model.friction``).

        Friction belongs to the arm, not to a variant: payload, rounding and
        armature do not change it.  ``v_s`` [rad/s] defaults to the model file's.
        """
        return friction_vector(self.arm.friction, self.gear_ratios(), mode, v_s)

    def friction_torque(self, qdot, mode: str = "full", v_s: float | None = None):
        """Joint friction tau_f(qdot) of the true arm, link side [N m] (not part of (3.1)).

        ``D qddot + N + tau_f = tau``; roboticstoolbox's ``Link.friction`` is ``-tau_f``
        (module doc of :mod:`acm_design.model.friction`).
        """
        qdot = as_joint_vector(qdot, self.n, "qdot")
        out = friction_function(self.n)(qdot=qdot, friction=self.friction_input(mode, v_s))
        return out["tau_f"] if isinstance(qdot, (ca.SX, ca.MX)) else _to_numpy(out["tau_f"])

    def hand_position(self, q):
        """Hand point in the base frame [m] (origin of the hand frame + tool offset)."""
        return self._call("hand_position", as_joint_vector(q, self.n, "q"))

    def potential_energy(self, q):
        """Gravitational potential energy [J]."""
        return self._scalar("potential_energy", as_joint_vector(q, self.n, "q"))

    def kinetic_energy(self, q, qdot):
        """Kinetic energy 0.5 qdot^T D(q) qdot [J]."""
        return self._scalar(
            "kinetic_energy", as_joint_vector(q, self.n, "q"), as_joint_vector(qdot, self.n, "qdot")
        )

    def delta(self, other: RobotModel):
        """Uncertainty of (3.3) with ``self`` the true and ``other`` the nominal model.

        Returns
        -------
        (callable, callable)
            ``dD(q) = D(q) - D_o(q)`` and ``dN(q, qdot) = N(q, qdot) - N_o(q, qdot)``.
        """
        if self.arm.geometry_key() != other.arm.geometry_key():
            raise InputError("delta: the two models have different geometry")
        return (
            lambda q: self.inertia(q) - other.inertia(q),
            lambda q, qdot: self.bias(q, qdot) - other.bias(q, qdot),
        )


def check_same_joints(true: _params.ArmData, nominal: _params.ArmData, label: str) -> None:
    """A true arm may differ from the designer's in inertial parameters and friction only.

    Raises
    ------
    InputError
        One line naming ``label`` (the option or file field of the true arm),
        both files, and what differs: the driven joints' count, the bodies'
        count, the joints' geometry, gravity, the frozen joints or the hand point.
    """
    mine, theirs = Path(true.path).name, Path(nominal.path).name
    if true.n_active != nominal.n_active or len(true.links) != len(nominal.links):
        raise InputError(
            f"{label} = {mine}: {true.n_active} driven joints and {len(true.links)} bodies, the "
            f"arm {theirs} has {nominal.n_active} and {len(nominal.links)} (a true arm may differ "
            "from the designer's in inertial parameters and friction only)"
        )
    parts = (
        "the joints' geometry",
        "gravity",
        "the driven joints",
        "the frozen joints",
        "the hand link",
        "the tool offset",
    )
    for what, a, b in zip(parts, true.geometry_key(), nominal.geometry_key(), strict=True):
        if a != b:
            raise InputError(
                f"{label} = {mine}: {what} of the arm {theirs} and of this one differ (a true "
                "arm may differ from the designer's in inertial parameters and friction only)"
            )


def _to_numpy(out):
    arr = np.asarray(ca.DM(out))
    return arr.reshape(-1) if 1 in arr.shape else arr


def load_model(name_or_path: str | Path = "puma560", locked: dict | None = None) -> RobotModel:
    """Load the true arm from a shipped model name, a model file (TOML) or a URDF file.

    Parameters
    ----------
    name_or_path : str or Path
        ``"puma560"`` (a file in ``models/``), the path of a model file, or of a
        URDF file (:mod:`acm_design.model.arm_files`).
    locked : dict, optional
        URDF joints held fixed: joint name -> value [rad, or m for a prismatic
        joint] (:mod:`acm_design.model.urdf`).

    Returns
    -------
    RobotModel
        The true model (no payload, true parameters, armature as the file says).

    Raises
    ------
    InputError
        Unknown name, unreadable file, or a field that is missing or invalid.
    """
    arm = load_arm(name_or_path, locked)
    model = RobotModel(arm=arm, armature=arm.armature)
    D = model.inertia(np.zeros(model.n))
    if not np.linalg.eigvalsh(0.5 * (D + D.T)).min() > 0:
        raise InputError(
            f"{Path(arm.path).name}: D(q) of (3.1) is singular at q = 0 -- the driven joints "
            "carry no inertia (check the masses, inertias and Jm)"
        )
    return model
