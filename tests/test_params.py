"""params.py: model-file validation, the rounding rule, payload lumping."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from acm_design import InputError, load_model
from acm_design.model.variants import lump_point_mass, round_significant

PUMA = Path(__file__).parents[1] / "models" / "puma560.toml"


def edited(tmp_path, old: str, new: str, count: int = 1) -> Path:
    text = PUMA.read_text()
    assert old in text, old
    path = tmp_path / "edited.toml"
    path.write_text(text.replace(old, new, count))
    return path


@pytest.mark.parametrize(
    "old,new,message",
    [
        ("mass = 17.4\n", "", r"link\[2\]: missing field 'mass'"),
        ("mass = 17.4", "mass = -17.4", r"link\[2\]\.mass = -17\.4: a mass must be >= 0"),
        (
            "inertia = [[0.13, 0.0, 0.0]",
            "inertia = [[0.13, 0.01, 0.0]",
            r"link\[2\]\.inertia = .*: the inertia tensor must be symmetric",
        ),
        (
            "inertia = [[0.13, 0.0, 0.0], [0.0, 0.524, 0.0]",
            "inertia = [[0.13, 0.0, 0.0], [0.0, -0.524, 0.0]",
            r"link\[2\]\.inertia = .*: the inertia tensor must be positive semi-definite",
        ),
        ("vector = [0.0, 0.0, -9.81]", "", r"gravity: missing field 'vector'"),
        ("frame = 6", "frame = 9", r"hand\.frame = 9: expected a link number in 1\.\.6"),
        ("a = 0.4318", 'a = "long"', r"link\[2\]\.a = 'long': expected a number"),
        ("active = [1, 2, 3]", "active = [3, 1]", r"joints\.active = \[3, 1\]"),
        ('name = "puma560"', "name = ", r"not valid TOML"),
    ],
)
def test_bad_model_file(tmp_path, old, new, message):
    path = edited(tmp_path, old, new)
    with pytest.raises(InputError, match=message) as info:
        load_model(path)
    assert "\n" not in str(info.value)


def test_unknown_model_name():
    shipped = r"\(shipped: panda, puma560, puma560_6dof, ur5;"
    with pytest.raises(InputError, match=r"unknown model file 'puma999' " + shipped):
        load_model("puma999")


def test_missing_file():
    with pytest.raises(InputError, match="file not found: /nonexistent/arm.toml"):
        load_model("/nonexistent/arm.toml")


@pytest.mark.parametrize(
    "value,digits,expected",
    [
        (17.4, 2, 17.0),
        (0.3638, 2, 0.36),
        (0.0125, 2, 0.013),
        (0.2275, 2, 0.23),
        (0.00015, 1, 0.0002),
        (-0.0141, 2, -0.014),
        (-0.0141, 1, -0.01),
        (107.815, 2, 110.0),
        (200e-6, 2, 200e-6),
        (0.0, 3, 0.0),
        (-62.6111, 3, -62.6),
    ],
)
def test_round_significant(value, digits, expected):
    assert round_significant(value, digits) == expected


@pytest.mark.parametrize("digits", [0, -1, 1.5, True, 16, 29])
def test_round_significant_rejects_bad_digits(digits):
    with pytest.raises(InputError, match=r"digits = \S+: (must be in \[1, 15\]|expected a whole)"):
        round_significant(1.0, digits)


def test_lump_point_mass_preserves_total_inertia_about_origin():
    link = load_model().arm.links[5]
    p = np.array([0.01, -0.02, 0.1])
    lumped = lump_point_mass(link, 2.0, p)
    assert lumped.mass == pytest.approx(2.09)

    def about_origin(m, c, inertia):
        c = np.asarray(c)
        return np.asarray(inertia) + m * (c @ c * np.eye(3) - np.outer(c, c))

    expected = about_origin(link.mass, link.com, link.inertia) + about_origin(
        2.0, p, np.zeros((3, 3))
    )
    np.testing.assert_allclose(
        about_origin(lumped.mass, lumped.com, lumped.inertia), expected, atol=1e-15
    )
    np.testing.assert_allclose(
        lumped.mass * np.asarray(lumped.com), 0.09 * np.asarray(link.com) + 2.0 * p
    )


def test_parameter_names_match_vector():
    model = load_model()
    names = model.arm.parameter_names()
    assert len(names) == model.parameters().size
    assert names[10] == "link2.m" and model.parameters()[10] == 17.4
    assert names[-3] == "joint1.JmG2"
    assert model.parameters()[-3] == pytest.approx(200e-6 * 62.6111**2)
    assert np.all(model.with_armature(False).parameters()[-3:] == 0)
    assert re.fullmatch(r"link6\.Ixz", names[59])


# ------------------------------------------------------------ derived model files


@pytest.mark.parametrize(
    "base,match",
    [
        ('base = 3\nname = "x"', r"x.toml: base = 3: expected a model file's name or path"),
        ('base = "nowhere"', r"unknown model file 'nowhere'"),
        ('base = "x.toml"', r"x.toml: base = 'x.toml': the model files derive from each other"),
    ],
)
def test_a_bad_base_of_a_derived_model_file_is_one_line(tmp_path, base, match):
    path = tmp_path / "x.toml"
    path.write_text(base + "\n")
    with pytest.raises(InputError, match=match):
        load_model(path)


def test_a_derived_model_file_replaces_tables_and_adds_source_notes(tmp_path):
    (tmp_path / "x.toml").write_text(
        'base = "puma560"\nname = "x"\n[source]\nnote = "mine"\n'
        "[joints]\nactive = [1, 2]\nfrozen_rad = [0.1, 0.0, 0.0, 0.0]\n"
        "[friction]\nB = [0.0, 0.0]\nTc_plus = [0.0, 0.0]\nTc_minus = [0.0, 0.0]\nv_s = 0.01\n"
    )
    arm = load_model(tmp_path / "x.toml").arm
    assert (arm.name, arm.active, arm.frozen_rad) == ("x", (0, 1), (0.1, 0.0, 0.0, 0.0))
    assert arm.source["note"] == "mine" and "inertial" in arm.source  # the base's notes kept
