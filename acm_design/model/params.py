"""Arm data: model files read and validated into frozen dataclasses.

A model file (``models/puma560.toml``) holds the standard-DH geometry and the
inertial parameters of every link.  This module turns it into frozen
dataclasses, checks each field (one-line :class:`~acm_design.errors.InputError`
naming the field and the value).  The paper's variants (3.2)-(3.3) are made
from these data by :mod:`acm_design.model.variants` (the nominal model's
rounding rule, a point-mass payload merged into the last link).

The runtime parameter vector of the CasADi Functions
(:func:`~acm_design.model.variants.parameter_vector`) is laid out as, for each
link ``i`` (base to tip)::

    [m, cx, cy, cz, Ixx, Iyy, Izz, Ixy, Iyz, Ixz]     (10 per link)

with the centre of mass ``c`` in the link frame and the inertia tensor about
the centre of mass, followed by one reflected armature inertia ``Jm G^2`` per
active joint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from acm_design.errors import InputError
from acm_design.model.data_files import model_path, read_toml
from acm_design.model.friction import FRICTION_FIELDS, FrictionData, parse_friction
from acm_design.model.kinematics import JointChain

PARAMS_PER_LINK = 10
LINK_PARAM_NAMES = ("m", "cx", "cy", "cz", "Ixx", "Iyy", "Izz", "Ixy", "Iyz", "Ixz")


@dataclass(frozen=True)
class JointLimits:
    """A joint's limits as a URDF ``<limit>`` gives them (None: not given).

    Attributes
    ----------
    lower, upper : float or None
        Position limits [rad, or m for a prismatic joint].
    velocity : float or None
        Speed limit [rad/s or m/s].
    effort : float or None
        Torque limit [N m, or N].
    """

    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None


@dataclass(frozen=True)
class Link:
    """One link of the arm: its inertial data, and its DH geometry for a model file's chain.

    Attributes
    ----------
    a, d : float
        DH link length and offset [m] (0 for an arm read from URDF, whose
        geometry is :attr:`ArmData.chain`).
    alpha : float
        DH link twist [rad] (0 for an arm read from URDF).
    mass : float
        Link mass [kg].
    com : tuple of float
        Centre of mass in the link frame [m].
    inertia : tuple of tuple of float
        3x3 inertia tensor about the centre of mass, link-frame axes [kg m^2].
    motor_inertia : float
        Motor rotor inertia ``Jm`` [kg m^2].
    gear_ratio : float
        Gear ratio ``G`` (its sign is a direction convention).
    qlim_deg : tuple of float
        Joint limits [deg] (a prismatic joint's: its limits in m, times 180/pi,
        so that ``np.radians`` gives them in m).
    limits : JointLimits or None
        The URDF's ``<limit>`` of the joint (None for a model file's link).
    """

    a: float
    d: float
    alpha: float
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]
    motor_inertia: float
    gear_ratio: float
    qlim_deg: tuple[float, float]
    limits: JointLimits | None = None

    def vector(self) -> np.ndarray:
        """The link's 10 entries of the runtime parameter vector."""
        inertia = np.asarray(self.inertia)
        return np.array(
            [
                self.mass,
                *self.com,
                inertia[0, 0],
                inertia[1, 1],
                inertia[2, 2],
                inertia[0, 1],
                inertia[1, 2],
                inertia[0, 2],
            ]
        )


@dataclass(frozen=True)
class ArmData:
    """Everything a model file says about the arm (geometry and inertia).

    Attributes
    ----------
    name, description : str
        Identification of the arm.
    links : tuple of Link
        Links base to tip.
    gravity : tuple of float
        Gravitational acceleration in the base frame [m/s^2].
    active : tuple of int
        Driven joints, 0-based indices into ``links``.
    frozen_rad : tuple of float
        Angles of the remaining (frozen) joints, in joint order [rad].
    hand_frame : int
        0-based index of the link whose frame carries the hand point.
    tool_offset : tuple of float
        Hand point in that frame [m].
    payload_mass, payload_offset
        Default payload of :meth:`~acm_design.model.robot.RobotModel.with_payload`.
    armature : bool
        Whether ``Jm G^2`` is added to D's diagonal by default.
    source : dict
        Provenance notes copied from the file.
    path : str
        File the data came from.
    friction : FrictionData or None
        The true arm's joint friction, ``[friction]`` (:mod:`acm_design.model.friction`).
    chain : JointChain or None
        The geometry of an arm read from URDF (:mod:`acm_design.model.urdf`); None
        for a standard-DH model file (the links' ``a, d, alpha``).
    """

    name: str
    description: str
    links: tuple[Link, ...]
    gravity: tuple[float, float, float]
    active: tuple[int, ...]
    frozen_rad: tuple[float, ...]
    hand_frame: int
    tool_offset: tuple[float, float, float]
    payload_mass: float
    payload_offset: tuple[float, float, float]
    armature: bool
    source: dict
    path: str
    friction: FrictionData | None = None
    chain: JointChain | None = None

    @property
    def n_links(self) -> int:
        """Number of links in the chain."""
        return len(self.links)

    @property
    def n_active(self) -> int:
        """Number of driven joints (the size of q)."""
        return len(self.active)

    @property
    def n_params(self) -> int:
        """Length of the runtime parameter vector."""
        return PARAMS_PER_LINK * self.n_links + self.n_active

    def parameter_names(self) -> list[str]:
        """Names of the entries of the runtime parameter vector, in order."""
        names = [f"link{i + 1}.{p}" for i in range(self.n_links) for p in LINK_PARAM_NAMES]
        return names + [f"joint{j + 1}.JmG2" for j in self.active]

    def geometry_key(self) -> tuple:
        """Everything the symbolic Functions depend on besides the parameters."""
        dh = tuple((lk.a, lk.d, lk.alpha) for lk in self.links)
        return (
            dh if self.chain is None else self.chain,
            self.gravity,
            self.active,
            self.frozen_rad,
            self.hand_frame,
            self.tool_offset,
        )


class Fields:
    """Typed field access into a TOML table with one-line errors."""

    def __init__(self, table: dict, where: str):
        self.table = table
        self.where = where

    def get(self, key: str, default=None):
        if key not in self.table:
            if default is None:
                raise InputError(f"{self.where}: missing field '{key}'")
            return default
        return self.table[key]

    def number(self, key: str, default=None, minimum=None) -> float:
        value = self.get(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{self.where}.{key} = {value!r}: expected a number")
        if not math.isfinite(value):
            raise InputError(f"{self.where}.{key} = {value!r}: must be finite")
        if minimum is not None and value < minimum:
            raise InputError(f"{self.where}.{key} = {value!r}: must be >= {minimum}")
        return float(value)

    def vector(self, key: str, length: int, default=None) -> tuple[float, ...]:
        value = self.get(key, default)
        if not isinstance(value, list) or len(value) != length:
            raise InputError(f"{self.where}.{key} = {value!r}: expected a list of {length} numbers")
        sub = Fields({str(i): v for i, v in enumerate(value)}, f"{self.where}.{key}")
        return tuple(sub.number(str(i)) for i in range(length))

    def matrix3(self, key: str) -> tuple[tuple[float, float, float], ...]:
        value = self.get(key)
        if not isinstance(value, list) or len(value) != 3:
            raise InputError(f"{self.where}.{key} = {value!r}: expected a 3x3 matrix")
        sub = Fields({str(i): v for i, v in enumerate(value)}, f"{self.where}.{key}")
        return tuple(sub.vector(str(i), 3) for i in range(3))


def check_inertia(inertia, where: str, waiver: str | None = None) -> None:
    """Symmetric, positive semi-definite and -- unless waived -- physically realisable.

    The principal moments of a rigid body about its centre of mass satisfy the
    triangle inequality I_a + I_b >= I_c.  Some published parameter sets break
    it (a link reduced to its rotor inertia; measured values); a link may
    waive the check with ``inertia_waiver = "reason"``, which is kept with
    the model's provenance notes.
    """
    mat = np.asarray(inertia)
    if not np.allclose(mat, mat.T, rtol=0.0, atol=1e-12):
        raise InputError(f"{where}.inertia = {mat.tolist()}: the inertia tensor must be symmetric")
    eig = np.linalg.eigvalsh(mat)
    if eig.min() < -1e-12:
        raise InputError(
            f"{where}.inertia = {mat.tolist()}: the inertia tensor must be positive "
            f"semi-definite (eigenvalue {eig.min():.3g})"
        )
    if waiver is None and eig[0] + eig[1] < eig[2] - 1e-9 * max(eig[2], 1e-300):
        raise InputError(
            f"{where}.inertia = {mat.tolist()}: physically impossible -- the principal moments "
            f"{', '.join(f'{x:.4g}' for x in eig)} violate the triangle inequality "
            f'I1 + I2 >= I3 (set inertia_waiver = "reason" to keep such published data)'
        )


# physical bounds of the model file's numbers (far beyond any industrial arm; they stop
# 1e308 and the like before the dynamics overflow)
BOUNDS = {
    "length": 100.0,  # |a|, |d|, |com|, tool and payload offsets [m]
    "mass": 1e4,  # [kg]
    "inertia": 1e4,  # |entries| [kg m^2]
    "Jm": 1.0,  # motor inertia [kg m^2]
    "G": 1e5,  # |gear ratio|
    "gravity": 1e3,  # |entries| [m/s^2]
    "angle_deg": 3600.0,  # |joint limits| [deg]
    "effort": 1e6,  # a joint's torque limit [N m]
}
SECTIONS = {  # top-level table -> its known fields
    "source": None,  # free-form provenance notes
    "gravity": ("vector",),
    "joints": ("active", "frozen_rad"),
    "hand": ("frame", "tool_offset"),
    "payload": ("mass", "offset"),
    "options": ("armature",),
    "friction": FRICTION_FIELDS,
}
TOP_FIELDS = ("name", "description", "link", *SECTIONS)


def _bounded(values, bound: float, label: str, unit: str):
    """Every |value| <= bound, else a one-line InputError naming the field."""
    arr = np.atleast_1d(np.asarray(values, dtype=float))
    if np.abs(arr).max() > bound:
        raise InputError(
            f"{label} = {np.asarray(values).tolist()}: |entries| must be <= {bound:g} {unit}"
        )
    return values


def section(data: dict, key: str, where: str, required: bool, sections: dict = SECTIONS) -> dict:
    """A top-level table of a model file, type- and key-checked (``sections``: table ->
    its known fields, None for free-form)."""
    if key not in data:
        if required:
            raise InputError(f"{where}: missing table [{key}]")
        return {}
    table = data[key]
    if not isinstance(table, dict):
        raise InputError(f"{where}: {key} = {table!r}: expected a table [{key}]")
    known = sections[key]
    unknown = sorted(set(table) - set(known)) if known is not None else []
    if unknown:
        raise InputError(
            f"{where}: [{key}] has unknown field(s) {', '.join(unknown)} "
            f"(known: {', '.join(known)})"
        )
    return table


LINK_FIELDS = (
    "a",
    "d",
    "alpha",
    "mass",
    "com",
    "inertia",
    "Jm",
    "G",
    "qlim_deg",
    "effort",
    "inertia_waiver",
)


def parse_link(table: dict, where: str) -> Link:
    """Validate one ``[[link]]`` table."""
    if not isinstance(table, dict):
        raise InputError(f"{where} = {table!r}: expected a [[link]] table")
    unknown = sorted(set(table) - set(LINK_FIELDS))
    if unknown:
        raise InputError(
            f"{where}: unknown field(s) {', '.join(unknown)} (known: {', '.join(LINK_FIELDS)})"
        )
    f = Fields(table, where)
    mass = f.number("mass")
    if mass < 0:
        raise InputError(f"{where}.mass = {mass!r}: a mass must be >= 0")
    _bounded(mass, BOUNDS["mass"], f"{where}.mass", "kg")
    inertia = f.matrix3("inertia")
    _bounded(inertia, BOUNDS["inertia"], f"{where}.inertia", "kg m^2")
    waiver = table.get("inertia_waiver")
    if waiver is not None and (not isinstance(waiver, str) or not waiver.strip()):
        raise InputError(f"{where}.inertia_waiver = {waiver!r}: expected a reason (text)")
    check_inertia(inertia, where, waiver)
    qlim = _bounded(f.vector("qlim_deg", 2), BOUNDS["angle_deg"], f"{where}.qlim_deg", "deg")
    if qlim[0] >= qlim[1]:
        raise InputError(f"{where}.qlim_deg = {list(qlim)}: lower limit must be below upper")
    effort = table.get("effort")
    if effort is not None:
        effort = _bounded(f.number("effort"), BOUNDS["effort"], f"{where}.effort", "N m")
        if not effort > 0:
            raise InputError(f"{where}.effort = {effort!r}: a torque limit must be > 0 N m")
    length = BOUNDS["length"]
    return Link(
        a=_bounded(f.number("a"), length, f"{where}.a", "m"),
        d=_bounded(f.number("d"), length, f"{where}.d", "m"),
        alpha=_bounded(f.number("alpha"), 100.0, f"{where}.alpha", "rad"),
        mass=mass,
        com=_bounded(f.vector("com", 3), length, f"{where}.com", "m"),
        inertia=inertia,
        motor_inertia=_bounded(f.number("Jm", minimum=0.0), BOUNDS["Jm"], f"{where}.Jm", "kg m^2"),
        gear_ratio=_bounded(f.number("G"), BOUNDS["G"], f"{where}.G", ""),
        qlim_deg=qlim,
        limits=None if effort is None else JointLimits(effort=effort),
    )


def parse_arm(data: dict, path: Path) -> ArmData:
    """Validate a whole model file's content."""
    where = path.name
    unknown = sorted(set(data) - set(TOP_FIELDS))
    if unknown:
        raise InputError(
            f"{where}: unknown top-level key(s) {', '.join(unknown)} "
            f"(known: {', '.join(TOP_FIELDS)})"
        )
    sections = {k: section(data, k, where, k in ("gravity", "joints", "hand")) for k in SECTIONS}
    top = Fields(data, where)
    tables = top.get("link")
    if not isinstance(tables, list) or not tables:
        raise InputError(f"{where}: 'link' must be a list of [[link]] tables")
    links = tuple(parse_link(t, f"{where}: link[{i + 1}]") for i, t in enumerate(tables))
    n = len(links)

    joints = Fields(sections["joints"], f"{where}: joints")
    active_1 = joints.get("active")
    if (
        not isinstance(active_1, list)
        or not active_1
        or any(isinstance(j, bool) or not isinstance(j, int) or not 1 <= j <= n for j in active_1)
        or sorted(set(active_1)) != active_1
    ):
        raise InputError(
            f"{where}: joints.active = {active_1!r}: expected increasing joint numbers in 1..{n}"
        )
    active = tuple(j - 1 for j in active_1)
    frozen = joints.vector("frozen_rad", n - len(active))

    hand = Fields(sections["hand"], f"{where}: hand")
    frame = hand.get("frame")
    if isinstance(frame, bool) or not isinstance(frame, int) or not 1 <= frame <= n:
        raise InputError(f"{where}: hand.frame = {frame!r}: expected a link number in 1..{n}")
    payload = Fields(sections["payload"], f"{where}: payload")
    options = Fields(sections["options"], f"{where}: options")
    armature = options.get("armature", True)
    if not isinstance(armature, bool):
        raise InputError(f"{where}: options.armature = {armature!r}: expected true or false")
    return ArmData(
        name=str(top.get("name")),
        description=str(top.get("description", "-")),
        links=links,
        gravity=_bounded(
            Fields(sections["gravity"], f"{where}: gravity").vector("vector", 3),
            BOUNDS["gravity"],
            f"{where}: gravity.vector",
            "m/s^2",
        ),
        active=active,
        frozen_rad=frozen,
        hand_frame=frame - 1,
        tool_offset=_bounded(
            hand.vector("tool_offset", 3, default=[0.0, 0.0, 0.0]),
            BOUNDS["length"],
            f"{where}: hand.tool_offset",
            "m",
        ),
        payload_mass=_bounded(
            payload.number("mass", default=5.0, minimum=0.0),
            BOUNDS["mass"],
            f"{where}: payload.mass",
            "kg",
        ),
        payload_offset=_bounded(
            payload.vector("offset", 3, default=[0.0, 0.0, 0.0]),
            BOUNDS["length"],
            f"{where}: payload.offset",
            "m",
        ),
        armature=armature,
        source=_source_notes(sections["source"] or {"note": "-"}, tables),
        path=str(path),
        friction=parse_friction(sections["friction"], f"{where}: friction", len(active)),
    )


def _source_notes(source: dict, tables) -> dict:
    """The file's provenance notes plus every link's inertia waiver."""
    notes = dict(source)
    for i, t in enumerate(tables):
        if "inertia_waiver" in t:
            notes[f"link{i + 1}.inertia_waiver"] = t["inertia_waiver"]
    return notes


#: sections a derived model file merges into its base's entry by entry (the others replace)
MERGED_SECTIONS = ("source",)


def model_data(path: Path, seen: tuple = ()) -> dict:
    """A model file's content, a derived file's (``base = "puma560"``) resolved into its base's.

    A derived model file names the file it varies (``base``: a ``.toml`` file
    beside the derived file, else a shipped name or a path from the working
    folder) and gives only what it
    changes: each top-level table or key it has replaces the base's (its
    ``[joints]``, ``[friction]``, ``name``...), its ``[source]`` notes are added
    to the base's; the ``[[link]]`` data stay in the base file, their one
    source.  A base may itself be derived; a cycle is refused in one line.
    """
    data = read_toml(path)
    base = data.get("base")
    if base is None:
        return data
    where = path.name
    if not isinstance(base, str) or not base.strip():
        raise InputError(f"{where}: base = {base!r}: expected a model file's name or path")
    beside = path.parent / base
    base_path = model_path(beside if beside.suffix == ".toml" and beside.is_file() else base)
    if base_path.resolve() in (*seen, path.resolve()):
        raise InputError(f"{where}: base = {base!r}: the model files derive from each other")
    parent = model_data(base_path, (*seen, path.resolve()))
    merged = dict(parent)
    for key, value in data.items():
        if key == "base":
            continue
        if key in MERGED_SECTIONS and isinstance(value, dict):
            merged[key] = {**parent.get(key, {}), **value}
        else:
            merged[key] = value
    return merged
