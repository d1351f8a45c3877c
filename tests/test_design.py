"""analysis/design.py: design files (--design FILE) read, validated, written and reused."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from acm_design.analysis.design import load_design
from acm_design.analysis.design_files import design_file_text, read_design_file
from acm_design.cli import main


def test_a_written_design_file_reproduces_the_design(tmp_path):
    design = load_design(Lambda=[25.0, 20.0, 20.0], gamma=50.0, eps=0.05, payload=3.0, digits=1)
    path = tmp_path / "d.toml"
    path.write_text(design_file_text(design))
    again = load_design(**read_design_file(path))
    for a, b in ((design.gains.kp, again.gains.kp), (design.adaptive.Q, again.adaptive.Q)):
        np.testing.assert_array_equal(a, b)
    assert again.gains.gamma == 50.0 and again.adaptive.eps == 0.05
    assert again.settings.payload == 3.0 and again.settings.digits == 1


def test_the_file_reaches_every_command_and_options_override_it(capsys, tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text("gamma = 50.0\neps = 0.05\n")
    assert main(["simulate", "ACM/L", "--design", str(path), "--json"]) == 0
    from_file = json.loads(capsys.readouterr().out)["metrics"]["max_pe"]
    assert main(["simulate", "ACM/L", "--gamma", "50", "--eps", "0.05", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["metrics"]["max_pe"] == from_file
    assert main(["table", "--design", str(path), "--json"]) == 0
    rows = {r["experiment"]: r for r in json.loads(capsys.readouterr().out)["rows"]}
    assert rows["ACM/L"]["max_pe"] == pytest.approx(from_file, rel=1e-12)
    assert (
        main(
            ["analyze", "--design", str(path), "--search-samples", "500", "--gamma", "60", "--json"]
        )
        == 0
    )
    gains = json.loads(capsys.readouterr().out)["design"]["gains"]
    assert gains["gamma"] == 60.0  # the option overrides the file


@pytest.mark.parametrize(
    "text,message",
    [
        ("colour = 1\n", "unknown design field(s) colour"),
        ("Lambda = 10.0\nkp = 100.0\n", "give Lambda or kp/kv, not both"),
        ("gamma = 'fast'\n", "bad.toml: gamma = 'fast': expected a number"),
        ("eps = 1e308\n", "bad.toml: eps = 1e+308: must be in"),
        ("gamma = = 1\n", "not valid TOML"),
    ],
)
def test_bad_design_files(capsys, tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["analyze", "--design", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


def test_the_paper_s_design_is_recognised_and_a_design_file_loads_through_the_api(tmp_path):
    from acm_design.analysis.design_files import (
        design_file_text,
        is_papers_design,
        load_design_file,
    )

    assert is_papers_design(load_design())
    assert not is_papers_design(load_design(gamma=50.0))
    assert not is_papers_design(load_design(payload=3.0))  # other experiments
    assert is_papers_design(
        load_design(search_samples=20000, box="joint_limits")
    )  # only the search
    path = tmp_path / "same.toml"
    path.write_text(design_file_text(load_design()))
    assert is_papers_design(load_design_file(path))  # the same values written out
    assert load_design_file(path, gamma=50.0).gains.gamma == 50.0  # options win over the file
    # the command line's merge rule: a Lambda replaces the file's kp/kv (not an error)
    assert np.allclose(load_design_file(path, Lambda=25.0).gains.kp, 625.0 * np.eye(3))
    assert np.array_equal(load_design(Q=2 * np.eye(9)).adaptive.Q, 2 * np.eye(9))  # NumPy input


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"gamma": 77.0},
        {"Lambda": [12.0, 10.0, 10.0], "eps": 0.2, "Q": [2.0] * 3 + [1.0] * 6},
        {"design_set": "+"},
        {"design_set": "#", "eps": 0.3, "theta0": [1.0, 2.0, 3.0]},
        {
            "digits": "none",
            "payload": 3.0,
            "kp": [[400.0, 1.0, 0.0], [1.0, 400.0, 0.0], [0, 0, 9.0]],
        },
    ],
)
def test_a_design_s_overrides_give_it_back_and_no_more(options):
    """design_overrides: the options that reproduce a design from its experiments file."""
    from acm_design.analysis.design import load_design_options
    from acm_design.analysis.design_files import design_overrides

    design = load_design_options("paper_experiments", options)
    own = design_overrides(design)
    again = load_design_options(design.source, own)
    assert design_file_text(again) == design_file_text(design)
    assert again.adaptive.name == design.adaptive.name
    paper = load_design(design_set=own.get("design_set"))
    for key in own:  # each one differs from the file's design
        if key != "design_set":
            ours = getattr(getattr(design, STORED_IN[key]), key)
            theirs = getattr(getattr(paper, STORED_IN[key]), key)
            assert not np.array_equal(np.asarray(ours), np.asarray(theirs)), key
    assert set(own) <= set(options) | {"kp", "kv"}  # Lambda is stored as kp and kv


#: where a field lives on a Design (its dataclass), for the test above
STORED_IN = {
    **dict.fromkeys(("kp", "kv", "gamma"), "gains"),
    **dict.fromkeys(("eps", "leakage", "L", "Q", "theta0"), "adaptive"),
    **dict.fromkeys(("digits", "payload"), "settings"),
}


def test_options_over_a_design_apply_or_are_refused():
    from acm_design.analysis.design_files import options_over
    from acm_design.errors import InputError

    design = load_design(gamma=77.0, design_set="+")
    assert options_over(design, {"eps": 0.5}, "X") == {
        "design_set": "+",
        "gamma": 77.0,
        "eps": 0.5,
    }
    assert options_over(design, {"gamma": 77.0, "design_set": "+"}, "X")["gamma"] == 77.0
    for options, message in (
        ({"gamma": 50.0}, "X: gamma = 50.0 given beside a design whose gamma is 77.0"),
        ({"design_set": "*"}, "X: design_set = '*' given beside a design of design set '+'"),
    ):
        with pytest.raises(InputError, match=re.escape(message)):
            options_over(design, options, "X")
