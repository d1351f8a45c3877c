"""The arm's file, whatever its kind: a model file (TOML), a URDF, or a TOML naming a URDF.

:func:`load_arm` is the one place a name or path becomes
:class:`~acm_design.model.params.ArmData`:

* a ``.urdf`` path: :func:`acm_design.model.urdf.urdf_arm` (joints given in
  ``locked`` held fixed);
* a model file with ``[[link]]`` tables (or ``base = ...``, a derived one):
  :func:`acm_design.model.params.parse_arm`, standard DH;
* a perturbation file, ``arm = "..."`` and ``[perturbation]``: that arm with
  its masses, inertias, point masses and friction changed
  (:mod:`acm_design.model.perturbation`; a true arm against the designer's);
* a model file with ``urdf = "file.urdf"`` (a path beside the TOML file): that
  URDF, with what URDF cannot say given in TOML::

      name = "ur5"
      urdf = "urdf/ur5_robot.urdf"
      [joints]
      locked = { finger_joint = 0.0 }     # rad or m (added to --locked's)
      [hand]
      link = "tool0"                      # the hand point's link
      tool_offset = [0.0, 0.0, 0.0]       # from its origin, its axes [m]
      [payload]
      mass = 1.0                          # default payload [kg]
      offset = [0.0, 0.0, 0.0]            # from the hand point, hand axes [m]
      [friction]                          # replaces the URDF's <dynamics>
      [source]                            # provenance notes
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from acm_design.errors import InputError
from acm_design.model.data_files import model_path
from acm_design.model.friction import parse_friction
from acm_design.model.params import ArmData, Fields, model_data, parse_arm, section
from acm_design.model.perturbation import perturbed_arm
from acm_design.model.urdf import urdf_arm

#: the top-level keys and tables of a model file that names a URDF
URDF_FILE_FIELDS = {
    "name": None,
    "description": None,
    "urdf": None,
    "joints": ("locked",),
    "hand": ("link", "tool_offset"),
    "payload": ("mass", "offset"),
    "friction": ("B", "Tc_plus", "Tc_minus", "v_s", "source"),
    "source": None,
}


def load_arm(name_or_path: str | Path, locked: dict | None = None) -> ArmData:
    """The arm of a shipped name, a model file (TOML) or a URDF file (module doc).

    Parameters
    ----------
    name_or_path : str or Path
        ``"puma560"``, ``"ur5"``, a ``.toml`` or a ``.urdf`` path.
    locked : dict, optional
        URDF joints held fixed: name -> value [rad or m].

    Raises
    ------
    InputError
        One line naming the file, the element or field, and the value.
    """
    path = model_path(name_or_path, "model")
    if path.suffix.lower() == ".urdf":
        return urdf_arm(path, locked)
    data = model_data(path)
    if "arm" in data or "perturbation" in data:
        return _perturbation_file(data, path, locked)
    if "urdf" not in data:
        if locked:
            raise InputError(
                f"--locked = {', '.join(locked)}: {path.name} is a DH model file; locking "
                "applies to URDF joints (a DH model freezes joints in [joints] frozen_rad)"
            )
        return parse_arm(data, path)
    return _urdf_model_file(data, path, locked or {})


def _perturbation_file(data: dict, path: Path, locked: dict | None) -> ArmData:
    """A perturbation file: its ``arm`` (a path beside it, or a shipped name), perturbed."""
    where = path.name
    if "arm" not in data:
        raise InputError(f"{where}: missing field 'arm' (the designer's arm it perturbs)")
    base = data["arm"]
    if not isinstance(base, str) or not base.strip():
        raise InputError(f"{where}: arm = {base!r}: expected the nominal arm's file (name or path)")
    beside = path.parent / base
    nominal_path = model_path(beside if beside.is_file() else base, "model")
    if nominal_path.resolve() in (*_PERTURBING, path.resolve()):
        raise InputError(f"{where}: arm = {base!r}: the perturbation files perturb each other")
    _PERTURBING.append(path.resolve())
    try:
        nominal = load_arm(nominal_path, locked)
    finally:
        _PERTURBING.pop()
    return replace(perturbed_arm(data, where, nominal), path=str(path))


#: the perturbation files being loaded (a chain of them must not loop)
_PERTURBING: list[Path] = []


def _section(data: dict, key: str, where: str) -> dict:
    """A table of a model file that names a URDF (:data:`URDF_FILE_FIELDS`), key-checked."""
    return section(data, key, where, False, URDF_FILE_FIELDS)


def _urdf_model_file(data: dict, path: Path, locked: dict) -> ArmData:
    """A TOML model file naming a URDF: the URDF's arm with the file's hand, payload, notes."""
    where = path.name
    unknown = sorted(set(data) - set(URDF_FILE_FIELDS))
    if unknown:
        raise InputError(
            f"{where}: unknown key(s) {', '.join(unknown)} beside urdf "
            f"(known: {', '.join(URDF_FILE_FIELDS)})"
        )
    urdf = data["urdf"]
    if not isinstance(urdf, str) or not urdf.strip():
        raise InputError(f"{where}: urdf = {urdf!r}: expected a URDF file's path")
    urdf_path = path.parent / urdf
    if not urdf_path.is_file():
        raise InputError(f"{where}: urdf = {urdf!r}: no such file ({urdf_path})")
    joints = _section(data, "joints", where)
    file_locked = joints.get("locked", {})
    if not isinstance(file_locked, dict):
        raise InputError(f"{where}: joints.locked = {file_locked!r}: expected {{name = value}}")
    for name in file_locked:
        Fields(file_locked, f"{where}: joints.locked").number(name)
    hand = Fields(_section(data, "hand", where), f"{where}: hand")
    link = hand.table.get("link")
    if link is not None and not isinstance(link, str):
        raise InputError(f"{where}: hand.link = {link!r}: expected a link's name")
    offset = hand.vector("tool_offset", 3, default=[0.0, 0.0, 0.0])
    arm = urdf_arm(
        urdf_path,
        {**file_locked, **locked},
        hand_link=link,
        label="--locked" if locked else f"{where}: joints.locked",
        tool_offset=offset,
    )
    payload = Fields(_section(data, "payload", where), f"{where}: payload")
    friction = _section(data, "friction", where)
    source = {**arm.source, **_section(data, "source", where)}
    return replace(
        arm,
        name=str(data.get("name", arm.name)),
        description=str(data.get("description", arm.description)),
        payload_mass=payload.number("mass", default=0.0, minimum=0.0),
        payload_offset=payload.vector("offset", 3, default=[0.0, 0.0, 0.0]),
        friction=(
            parse_friction(friction, f"{where}: friction", arm.n_active)
            if friction
            else arm.friction
        ),
        source={k: str(v) for k, v in source.items()},
        path=str(path),
    )
