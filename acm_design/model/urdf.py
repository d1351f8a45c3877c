"""Arms from URDF files: a serial chain of driven joints, everything else merged rigidly.

:func:`read_urdf` reads the elements the dynamics need with :mod:`xml.etree`
(no mesh, no ROS package): per ``<link>`` its ``<inertial>`` (``<origin xyz
rpy>``, ``<mass value>``, ``<inertia ixx .. izz>``), per ``<joint>`` its
``type``, ``<parent link>``, ``<child link>``, ``<origin xyz rpy>``, ``<axis
xyz>`` (default x), ``<limit lower upper velocity effort>``, ``<dynamics damping
friction>`` and ``<mimic>``.  :func:`urdf_arm` turns them into the
:class:`~acm_design.model.params.ArmData` every other module uses:

* joints of type ``revolute``, ``continuous`` and ``prismatic`` are driven,
  unless ``locked`` gives them a value (rad or m), which makes them fixed at
  that value; ``fixed`` joints are fixed; other types (``floating``,
  ``planar``) are refused;
* the driven joints must lie on one path from the root (a serial chain); a
  branch is allowed only when it is fully locked or fixed;
* each driven joint's child, with every link attached to it through fixed or
  locked joints, is one rigid body: their masses, centres of mass and
  inertia tensors are merged (parallel-axis theorem) into the child's frame;
  the links fixed to the root do not move and are dropped;
* gravity is (0, 0, -9.81) m/s^2 in the root link's frame; there is no
  armature (URDF has none) and the gear ratio is 1;
* the hand point is a link of the last body (``hand_link``; default: the
  deepest link reached from the last joint's child through fixed joints only,
  the first in the file on a tie);
* a driven joint's ``<dynamics damping friction>`` become the true arm's
  viscous and Coulomb friction (:mod:`acm_design.model.friction`, off by
  default like every arm's); its ``<limit>`` is kept
  (:class:`~acm_design.model.params.JointLimits`).

Every error is one line naming the file and the element (:class:`InputError`).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from acm_design.errors import InputError
from acm_design.model.friction import FrictionData
from acm_design.model.kinematics import JointChain, OriginJoint, clean_trig, rpy_matrix
from acm_design.model.params import BOUNDS, ArmData, JointLimits, Link, check_inertia

GRAVITY = (0.0, 0.0, -9.81)
"""m/s^2: gravity in the root link's frame (URDF gives none)."""
DRIVEN_TYPES = ("revolute", "continuous", "prismatic")
JOINT_TYPES = (*DRIVEN_TYPES, "fixed")


@dataclass(frozen=True)
class UrdfInertial:
    """A link's ``<inertial>``: mass [kg], frame (``xyz`` [m], ``rotation``), inertia [kg m^2]."""

    mass: float
    xyz: tuple[float, float, float]
    rotation: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class UrdfJoint:
    """A ``<joint>`` as read: names, type, origin, axis, limits and dynamics."""

    name: str
    kind: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rotation: np.ndarray
    axis: tuple[float, float, float]
    limits: JointLimits
    damping: float
    friction: float
    mimic: str | None


@dataclass(frozen=True)
class UrdfRobot:
    """A URDF file's links (name -> inertial or None) and joints, in file order."""

    name: str
    links: dict
    joints: tuple[UrdfJoint, ...]
    path: str


# ----------------------------------------------------------------------------- reading
class _Element:
    """One XML element with one-line errors naming it (``ur5.urdf: joint 'elbow' <limit>``)."""

    def __init__(self, node: ET.Element, where: str):
        self.node = node
        self.where = where

    def child(self, tag: str) -> _Element | None:
        found = self.node.find(tag)
        return None if found is None else _Element(found, f"{self.where} <{tag}>")

    def text(self, attr: str, default: str | None = None) -> str:
        value = self.node.get(attr, default)
        if value is None:
            raise InputError(f"{self.where}: missing attribute '{attr}'")
        return value

    def numbers(self, attr: str, count: int, default: str | None = None) -> tuple[float, ...]:
        raw = self.text(attr, default)
        try:
            values = tuple(float(x) for x in raw.split())
        except ValueError:
            values = ()
        if len(values) != count or not all(math.isfinite(v) for v in values):
            raise InputError(f"{self.where}: {attr} = {raw!r}: expected {count} finite number(s)")
        return values

    def number(self, attr: str, default: str | None = None) -> float:
        return self.numbers(attr, 1, default)[0]


def _origin(element: _Element) -> tuple[tuple[float, float, float], np.ndarray]:
    """``<origin xyz rpy>`` (both default 0) -> (xyz, rotation)."""
    origin = element.child("origin")
    if origin is None:
        return (0.0, 0.0, 0.0), np.eye(3)
    xyz = origin.numbers("xyz", 3, "0 0 0")
    for value in xyz:
        if abs(value) > BOUNDS["length"]:
            raise InputError(
                f"{origin.where}: xyz = {list(xyz)}: |entries| must be <= {BOUNDS['length']:g} m"
            )
    return xyz, rpy_matrix(origin.numbers("rpy", 3, "0 0 0"))


def _inertial(link: _Element) -> UrdfInertial | None:
    inertial = link.child("inertial")
    if inertial is None:
        return None
    mass_el = inertial.child("mass")
    if mass_el is None:
        raise InputError(f"{inertial.where}: missing <mass value=...>")
    mass = mass_el.number("value")
    if mass < 0 or mass > BOUNDS["mass"]:
        raise InputError(f"{mass_el.where}: value = {mass!r}: expected 0 <= mass <= 1e4 kg")
    tensor = inertial.child("inertia")
    if tensor is None:
        raise InputError(f"{inertial.where}: missing <inertia ixx=... izz=...>")
    ixx, ixy, ixz, iyy, iyz, izz = (
        tensor.number(k) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    )
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if np.abs(inertia).max() > BOUNDS["inertia"]:
        raise InputError(f"{tensor.where}: |entries| must be <= {BOUNDS['inertia']:g} kg m^2")
    check_inertia(inertia, tensor.where)
    xyz, rotation = _origin(inertial)
    return UrdfInertial(mass=mass, xyz=xyz, rotation=rotation, inertia=inertia)


def _joint(node: ET.Element, where: str) -> UrdfJoint:
    el = _Element(node, where)
    name = el.text("name")
    el.where = f"{where}: joint {name!r}"
    kind = el.text("type")
    if kind not in JOINT_TYPES:
        raise InputError(
            f"{el.where}: type = {kind!r}: not supported (supported: {', '.join(JOINT_TYPES)})"
        )
    parent, child = el.child("parent"), el.child("child")
    if parent is None or child is None:
        raise InputError(f"{el.where}: needs <parent link=...> and <child link=...>")
    xyz, rotation = _origin(el)
    axis_el = el.child("axis")
    axis = np.array(axis_el.numbers("xyz", 3) if axis_el is not None else (1.0, 0.0, 0.0))
    if kind != "fixed":
        norm = float(np.linalg.norm(axis))
        if norm < 1e-9:
            raise InputError(f"{el.where} <axis>: xyz = {axis.tolist()}: a zero axis")
        axis = axis / norm
    limit = el.child("limit")
    lower = upper = velocity = effort = None
    if limit is not None:
        if kind in ("revolute", "prismatic"):
            lower, upper = limit.number("lower", "0"), limit.number("upper", "0")
            if lower > upper:
                raise InputError(f"{limit.where}: lower = {lower} > upper = {upper}")
        velocity = limit.number("velocity") if limit.node.get("velocity") else None
        effort = limit.number("effort") if limit.node.get("effort") else None
    dynamics = el.child("dynamics")
    damping = dynamics.number("damping", "0") if dynamics is not None else 0.0
    friction = dynamics.number("friction", "0") if dynamics is not None else 0.0
    if damping < 0 or friction < 0:
        raise InputError(f"{dynamics.where}: damping and friction must be >= 0")
    mimic = el.child("mimic")
    return UrdfJoint(
        name=name,
        kind=kind,
        parent=parent.text("link"),
        child=child.text("link"),
        xyz=xyz,
        rotation=rotation,
        axis=tuple(float(clean_trig(a)) for a in axis),
        limits=JointLimits(lower=lower, upper=upper, velocity=velocity, effort=effort),
        damping=damping,
        friction=friction,
        mimic=None if mimic is None else mimic.text("joint"),
    )


def read_urdf(path: str | Path) -> UrdfRobot:
    """Read a URDF file's links and joints (one-line InputError naming the element)."""
    path = Path(path)
    where = path.name
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InputError(f"{where}: not valid XML: {exc}") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror}") from None
    if root.tag != "robot":
        raise InputError(f"{where}: the root element is <{root.tag}>, expected <robot>")
    links: dict = {}
    for node in root.findall("link"):
        name = _Element(node, f"{where}: <link>").text("name")
        if name in links:
            raise InputError(f"{where}: link {name!r} is defined twice")
        links[name] = _inertial(_Element(node, f"{where}: link {name!r}"))
    joints = tuple(_joint(node, where) for node in root.findall("joint"))
    seen: set = set()
    for j in joints:
        if j.name in seen:
            raise InputError(f"{where}: joint {j.name!r} is defined twice")
        seen.add(j.name)
        for role, link in (("parent", j.parent), ("child", j.child)):
            if link not in links:
                raise InputError(f"{where}: joint {j.name!r} <{role} link={link!r}>: no such link")
    if not links:
        raise InputError(f"{where}: no <link> elements")
    return UrdfRobot(name=root.get("name", path.stem), links=links, joints=joints, path=str(path))


# ----------------------------------------------------------------------------- the tree
def parse_locked(text, label: str = "--locked") -> dict[str, float]:
    """``"name=value,name=value"`` (or a mapping) -> {joint name: value [rad or m]}."""
    if isinstance(text, dict):
        items = list(text.items())
    elif isinstance(text, str):
        items = []
        for part in (p.strip() for p in text.split(",")):
            if not part:
                continue
            name, sep, value = part.partition("=")
            if not sep:
                raise InputError(f"{label} = {text!r}: expected name=value[,name=value...]")
            items.append((name.strip(), value.strip()))
    else:
        raise InputError(f"{label} = {text!r}: expected name=value[,name=value...]")
    out = {}
    for name, value in items:
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = math.nan
        if isinstance(value, bool) or not math.isfinite(number):
            raise InputError(f"{label}: {name} = {value!r}: expected a finite number (rad or m)")
        if str(name) in out:
            raise InputError(f"{label}: {name} is given twice (once per joint)")
        out[str(name)] = number
    return out


def locked_text(locked: dict) -> str:
    """The canonical text of :func:`parse_locked`'s result: ``"a=0,b=0.04"`` (exact floats)."""
    return ",".join(f"{name}={value!r}" for name, value in locked.items())


def _tree(robot: UrdfRobot) -> tuple[str, dict, dict]:
    """(root link, parent joint of each link, child joints of each link); loops refused."""
    where = Path(robot.path).name
    parent_of: dict = {}
    children: dict = {name: [] for name in robot.links}
    for j in robot.joints:
        if j.child in parent_of:
            raise InputError(
                f"{where}: link {j.child!r} is the child of joints {parent_of[j.child].name!r} "
                f"and {j.name!r}: a closed loop (only trees are supported)"
            )
        parent_of[j.child] = j
        children[j.parent].append(j)
    roots = [name for name in robot.links if name not in parent_of]
    if len(roots) != 1:
        if not roots:
            raise InputError(f"{where}: every link has a parent joint: the joints form a loop")
        raise InputError(f"{where}: several root links ({', '.join(roots)}): expected one tree")
    reached, stack = set(), [roots[0]]
    while stack:
        link = stack.pop()
        reached.add(link)
        stack += [j.child for j in children[link]]
    if len(reached) != len(robot.links):
        loop = sorted(set(robot.links) - reached)
        raise InputError(f"{where}: links {', '.join(loop)} form a loop of joints")
    return roots[0], parent_of, children


def _motion(joint: UrdfJoint, value: float) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of a joint at ``value``: origin, then the rotation or translation."""
    axis = np.asarray(joint.axis)
    if joint.kind == "fixed" or value == 0.0:
        return joint.rotation, np.asarray(joint.xyz)
    if joint.kind == "prismatic":
        return joint.rotation, np.asarray(joint.xyz) + joint.rotation @ axis * value
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + math.sin(value) * K + (1 - math.cos(value)) * K @ K
    return joint.rotation @ rot, np.asarray(joint.xyz)


def _check_locked(robot: UrdfRobot, locked: dict, label: str) -> None:
    by_name = {j.name: j for j in robot.joints}
    where = Path(robot.path).name
    for name, value in locked.items():
        if name not in by_name:
            movable = [j.name for j in robot.joints if j.kind != "fixed"]
            raise InputError(
                f"{label}: {name} = {value:g}: {where} has no joint {name!r} "
                f"(its movable joints: {', '.join(movable) or 'none'})"
            )
        j = by_name[name]
        if j.kind == "fixed":
            raise InputError(
                f"{label}: {name}: joint {name!r} of {where} is fixed (nothing to lock)"
            )
        lo, hi = j.limits.lower, j.limits.upper
        if j.kind != "continuous" and lo is not None and not lo - 1e-12 <= value <= hi + 1e-12:
            raise InputError(
                f"{label}: {name} = {value:g}: outside the joint's <limit> [{lo:g}, {hi:g}]"
            )
    for j in robot.joints:
        if j.mimic is not None and j.kind != "fixed" and j.name not in locked:
            raise InputError(
                f"{where}: joint {j.name!r} mimics {j.mimic!r}: mimic joints are not supported "
                f"as driven joints (lock it: {label} {j.name}=VALUE)"
            )


def _driven_chain(robot: UrdfRobot, locked: dict, root: str, children: dict) -> list:
    """The driven joints base to tip; refused unless they lie on one path from the root."""
    where = Path(robot.path).name
    order, ancestors = [], {}
    stack = [(root, ())]
    while stack:  # depth first, in file order
        link, above = stack.pop()
        for j in reversed(children[link]):
            driven = j.kind in DRIVEN_TYPES and j.name not in locked
            path = (*above, j.name) if driven else above
            if driven:
                order.append(j)
                ancestors[j.name] = above
            stack.append((j.child, path))
    order.sort(key=lambda j: len(ancestors[j.name]))
    for k in range(1, len(order)):
        if ancestors[order[k].name] != tuple(j.name for j in order[:k]):
            other = next(j for j in order[:k] if j.name not in ancestors[order[k].name])
            raise InputError(
                f"{where}: joints {other.name!r} and {order[k].name!r} are on different branches: "
                f"only a serial chain can be driven (lock one of the branches: --locked "
                f"{order[k].name}=0)"
            )
    if not order:
        raise InputError(f"{where}: no driven joint (every joint is fixed or locked)")
    return order


# ----------------------------------------------------------------------------- the arm
def _merge(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Rigid bodies (mass, centre of mass, inertia about it; one frame) -> one body."""
    mass = sum(m for m, _, _ in parts)
    if mass == 0.0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, inert in parts:
        r = c - com
        inertia = inertia + inert + m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
    return mass, com, 0.5 * (inertia + inertia.T)


def _hand(robot, body_root, members, parent_of, hand_link, where):
    """The hand link of the last body: given, or the deepest reached through fixed joints."""
    if hand_link is not None:
        if hand_link not in robot.links:
            raise InputError(f"hand link {hand_link!r}: {where} has no such link")
        if hand_link not in members:
            raise InputError(
                f"hand link {hand_link!r}: not on the last driven joint's body "
                f"(its links: {', '.join(members)})"
            )
        return hand_link
    best, depth = body_root, 0
    for link in members:  # file order
        d, cur = 0, link
        while cur != body_root and parent_of[cur].kind == "fixed":
            cur, d = parent_of[cur].parent, d + 1
        if cur == body_root and d > depth:
            best, depth = link, d
    return best


def urdf_arm(
    path: str | Path,
    locked: dict | None = None,
    hand_link: str | None = None,
    label: str = "--locked",
    tool_offset=(0.0, 0.0, 0.0),
) -> ArmData:
    """The arm of a URDF file: driven joints, merged bodies, hand point (module doc).

    Parameters
    ----------
    path : str or Path
        The URDF file.
    locked : dict, optional
        Joint name -> value [rad or m]: joints held fixed there.
    hand_link : str, optional
        The link whose origin is the hand point (default: module doc).
    tool_offset : sequence of float
        The hand point from that link's origin, in its axes [m].
    label : str
        How messages name ``locked`` (``--locked``, ``ur5.toml: joints.locked``).

    Returns
    -------
    ArmData
        ``links`` one per driven joint (mass properties in the child's frame),
        ``chain`` the :class:`~acm_design.model.kinematics.JointChain`, every
        joint active, no payload by default, no armature.
    """
    robot = read_urdf(path)
    where = Path(robot.path).name
    locked = dict(locked or {})
    _check_locked(robot, locked, label)
    root, parent_of, children = _tree(robot)
    driven = _driven_chain(robot, locked, root, children)
    body_of_joint = {j.name: k for k, j in enumerate(driven)}
    # every link's body (-1: fixed to the root) and pose in that body's frame
    body, pose = {root: -1}, {root: (np.eye(3), np.zeros(3))}
    stack = [root]
    while stack:
        link = stack.pop()
        for j in children[link]:
            if j.name in body_of_joint:
                body[j.child], pose[j.child] = body_of_joint[j.name], (np.eye(3), np.zeros(3))
            else:
                R, p = pose[link]
                Rj, pj = _motion(j, locked.get(j.name, 0.0))
                body[j.child], pose[j.child] = body[link], (R @ Rj, p + R @ pj)
            stack.append(j.child)
    members = {k: [name for name in robot.links if body[name] == k] for k in range(len(driven))}
    joints, links = [], []
    for k, j in enumerate(driven):
        R, p = pose[j.parent]
        joints.append(
            OriginJoint(
                name=j.name,
                rotation=tuple(tuple(float(clean_trig(x)) for x in row) for row in R @ j.rotation),
                translation=tuple(float(x) for x in p + R @ np.asarray(j.xyz)),
                axis=j.axis,
                prismatic=j.kind == "prismatic",
            )
        )
        parts = []
        for name in members[k]:
            inertial = robot.links[name]
            if inertial is None:
                raise InputError(
                    f"{where}: link {name!r} moves with joint {j.name!r} but has no <inertial> "
                    '(give one; <mass value="0"/> for a massless frame)'
                )
            Rl, pl = pose[name]
            Ri = Rl @ inertial.rotation
            parts.append(
                (inertial.mass, pl + Rl @ np.asarray(inertial.xyz), Ri @ inertial.inertia @ Ri.T)
            )
        mass, com, inertia = _merge(parts)
        links.append(_link(j, mass, com, inertia))
    last = len(driven) - 1
    hand = _hand(robot, driven[last].child, members[last], parent_of, hand_link, where)
    return ArmData(
        name=robot.name,
        description=f"{robot.name} from {where} ({len(driven)} driven joints)",
        links=tuple(links),
        gravity=GRAVITY,
        active=tuple(range(len(driven))),
        frozen_rad=(),
        hand_frame=last,
        tool_offset=tuple(
            float(x) for x in pose[hand][1] + pose[hand][0] @ np.asarray(tool_offset, dtype=float)
        ),
        payload_mass=0.0,
        payload_offset=(0.0, 0.0, 0.0),
        armature=False,
        source={
            "urdf": str(path),
            "joints": ", ".join(j.name for j in driven),
            "locked": ", ".join(f"{k}={v:g}" for k, v in locked.items()) or "-",
            "hand_link": hand,
        },
        path=str(path),
        friction=_friction(driven),
        chain=JointChain(tuple(joints)),
    )


def _link(joint: UrdfJoint, mass, com, inertia) -> Link:
    """A driven joint's body as a :class:`Link` (no DH geometry: the arm's ``chain`` has it)."""
    lim = joint.limits
    if joint.kind == "continuous" or lim.lower is None:
        qlim = (-180.0, 180.0)  # D(q) is 2 pi periodic in a revolute joint: one turn covers all
    else:
        qlim = (math.degrees(lim.lower), math.degrees(lim.upper))
    return Link(
        a=0.0,
        d=0.0,
        alpha=0.0,
        mass=float(mass),
        com=tuple(float(x) for x in com),
        inertia=tuple(tuple(float(x) for x in row) for row in inertia),
        motor_inertia=0.0,
        gear_ratio=1.0,
        qlim_deg=qlim,
        limits=lim,
    )


def _friction(driven) -> FrictionData | None:
    """``<dynamics damping friction>`` of the driven joints (None if all zero)."""
    if not any(j.damping or j.friction for j in driven):
        return None
    return FrictionData(
        B=tuple(j.damping for j in driven),
        Tc_plus=tuple(j.friction for j in driven),
        Tc_minus=tuple(-j.friction for j in driven),
        source="URDF <dynamics damping friction> of the driven joints",
    )
