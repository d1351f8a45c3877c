"""A true arm declared as the designer's arm plus perturbations (the uncertainty of (3.3)).

A perturbation file names the nominal arm's file and says how the true arm
differs from it::

    name = "ur5_heavier"
    description = "..."
    arm = "ur5"                         # the nominal arm: a name, a TOML or a URDF path
    [perturbation]
    mass_scale = 1.1                    # one factor, or one per body (base to tip)
    inertia_scale = [1, 1, 1.2, 1, 1, 1]  # the inertia about the centre of mass
    [[perturbation.payload]]            # point masses rigidly on a body
    body = 3                            # counted from 1, base to tip
    mass = 0.5                          # kg
    offset = [0.0, 0.0, 0.1]            # in the body's frame [m]
    [friction]                          # the true arm's joint friction, replacing the nominal's
    [source]

``mass_scale`` scales a body's mass and, with it, its inertia (the same body,
denser); ``inertia_scale`` the inertia tensor about the centre of mass alone.
Positive factors and point masses keep every body as physical as the nominal's
(a positive multiple of a tensor meets the triangle inequality as it does).  The result is an
:class:`~acm_design.model.params.ArmData` with the nominal arm's geometry:
``--true-arm FILE`` simulates it against the designer's ``--arm``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from acm_design.errors import InputError
from acm_design.limits import check_entries, check_number
from acm_design.model.friction import parse_friction
from acm_design.model.params import ArmData, Fields, section
from acm_design.model.variants import lump_point_mass

#: the top-level keys and tables of a perturbation file
PERTURBATION_FILE_FIELDS = {
    "name": None,
    "description": None,
    "arm": None,
    "perturbation": ("mass_scale", "inertia_scale", "payload"),
    "friction": ("B", "Tc_plus", "Tc_minus", "v_s", "source"),
    "source": None,
}
#: the fields of one ``[[perturbation.payload]]``
PAYLOAD_FIELDS = ("body", "mass", "offset")


@dataclass(frozen=True)
class Perturbation:
    """How the true arm differs from the nominal (module doc).

    Attributes
    ----------
    mass_scale, inertia_scale : tuple of float
        One factor per body (base to tip), > 0.
    payloads : tuple of (int, float, tuple)
        ``(body index from 0, mass [kg], offset in the body's frame [m])``.
    """

    mass_scale: tuple[float, ...]
    inertia_scale: tuple[float, ...]
    payloads: tuple[tuple[int, float, tuple[float, float, float]], ...] = ()


def _factors(table: dict, key: str, bodies: int, where: str) -> tuple[float, ...]:
    value = table.get(key, 1.0)
    items = value if isinstance(value, list) else [value]
    if len(items) not in (1, bodies):
        raise InputError(
            f"{where}.{key} = {value!r}: expected one factor or {bodies} (one per body)"
        )
    f = Fields({str(i): v for i, v in enumerate(items)}, f"{where}.{key}")
    out = [f.number(str(i)) for i in range(len(items))]
    check_entries(out, "perturbation_scale", f"{where}.{key}")
    return tuple(out * bodies if len(out) == 1 else out)


def parse_perturbation(table: dict, bodies: int, where: str) -> Perturbation:
    """A ``[perturbation]`` table for an arm of ``bodies`` bodies (one-line errors)."""
    payloads = []
    raw = table.get("payload", [])
    if not isinstance(raw, list):
        raise InputError(f"{where}.payload: expected [[perturbation.payload]] tables")
    for i, entry in enumerate(raw):
        label = f"{where}.payload[{i + 1}]"
        if not isinstance(entry, dict):
            raise InputError(f"{label}: expected a table with body, mass, offset")
        unknown = sorted(set(entry) - set(PAYLOAD_FIELDS))
        if unknown:
            raise InputError(
                f"{label}: unknown field(s) {', '.join(unknown)} "
                f"(known: {', '.join(PAYLOAD_FIELDS)})"
            )
        body = entry.get("body")
        if isinstance(body, bool) or not isinstance(body, int) or not 1 <= body <= bodies:
            raise InputError(f"{label}.body = {body!r}: expected a body from 1 to {bodies}")
        f = Fields(entry, label)
        mass = check_number(f.number("mass"), "body_mass", f"{label}.mass")
        offset = f.vector("offset", 3, default=[0.0, 0.0, 0.0])
        check_entries(offset, "body_offset", f"{label}.offset")
        payloads.append((body - 1, mass, offset))
    return Perturbation(
        mass_scale=_factors(table, "mass_scale", bodies, where),
        inertia_scale=_factors(table, "inertia_scale", bodies, where),
        payloads=tuple(payloads),
    )


def perturbed_links(arm: ArmData, p: Perturbation) -> tuple:
    """The nominal arm's links with the perturbation applied (module doc)."""
    links = []
    for k, link in enumerate(arm.links):
        scaled = replace(
            link,
            mass=link.mass * p.mass_scale[k],
            inertia=tuple(
                tuple(float(x) for x in row)
                for row in np.asarray(link.inertia) * p.mass_scale[k] * p.inertia_scale[k]
            ),
        )
        for body, mass, offset in p.payloads:
            if body == k:
                scaled = lump_point_mass(scaled, mass, offset)
        links.append(scaled)
    return tuple(links)


def perturbed_arm(data: dict, where: str, nominal: ArmData) -> ArmData:
    """The true arm of a perturbation file's ``data`` over its ``nominal`` arm."""
    unknown = sorted(set(data) - set(PERTURBATION_FILE_FIELDS))
    if unknown:
        raise InputError(
            f"{where}: unknown key(s) {', '.join(unknown)} beside arm "
            f"(known: {', '.join(PERTURBATION_FILE_FIELDS)})"
        )
    table = section(data, "perturbation", where, False, PERTURBATION_FILE_FIELDS)
    p = parse_perturbation(table, len(nominal.links), f"{where}: perturbation")
    friction = section(data, "friction", where, False, PERTURBATION_FILE_FIELDS)
    source = {**nominal.source, **section(data, "source", where, False, PERTURBATION_FILE_FIELDS)}
    return replace(
        nominal,
        name=str(data.get("name", Path(where).stem)),
        description=str(data.get("description", nominal.description)),
        links=perturbed_links(nominal, p),
        friction=(
            parse_friction(friction, f"{where}: friction", nominal.n_active)
            if friction
            else nominal.friction
        ),
        source={k: str(v) for k, v in source.items()},
    )
