"""options.py: the design options declared once, and what is generated from them."""

from __future__ import annotations

import argparse

import pytest

from acm_design.analysis.design import OPTION, OVERRIDES, load_design
from acm_design.cli import add_design_options
from acm_design.commands.common import DESIGN_OPTION_DESTS, design_options
from acm_design.errors import InputError
from acm_design.limits import RANGES
from acm_design.model.data_files import models_dir
from acm_design.options import DESIGN_FIELDS, DESIGN_OPTIONS, Option, all_options, options_table

#: overrides of load_design that only a design file or the Python API sets
NOT_ON_THE_COMMAND_LINE = {"theta0", "refine_starts", "seed"}


def test_every_declaration_is_an_override_and_every_override_is_declared():
    names = [o.name for o in DESIGN_OPTIONS]
    assert len(names) == len(set(names))
    assert set(names) == set(OVERRIDES) - NOT_ON_THE_COMMAND_LINE
    assert {o.name for o in DESIGN_FIELDS if not o.flag} == NOT_ON_THE_COMMAND_LINE
    for o in DESIGN_OPTIONS:
        assert OPTION[o.name] == o.flag  # messages name the flag the parser has
        if o.kind in ("float", "int", "matrix"):
            assert o.name in RANGES, o.name  # its valid range, under the same name


def test_the_parser_has_exactly_the_declared_options():
    parser = argparse.ArgumentParser()
    add_design_options(parser)
    actions = {a.dest: a for a in parser._actions}
    assert set(DESIGN_OPTION_DESTS) == set(actions) - {
        "help",
        "experiments",
        "design",
        "design_set",
    }
    for o in DESIGN_OPTIONS:
        a = actions[o.dest]
        assert o.flag in a.option_strings and a.help == o.help_text and a.default is None
        assert a.type is {"float": float, "int": int}.get(o.kind)
        assert (a.choices or None) == (list(o.choices) or None)


@pytest.mark.parametrize(
    "argv,expected",
    [
        (["--gamma", "50", "--box-margin", "7"], {"gamma": 50.0, "box_margin_deg": 7.0}),
        (["--kp", "400", "--search-samples", "500"], {"kp": 400.0, "search_samples": 500}),
    ],
)
def test_the_command_line_gives_the_declared_overrides(argv, expected):
    parser = argparse.ArgumentParser()
    add_design_options(parser)
    got = design_options(parser.parse_args(argv))
    for name, value in expected.items():
        assert float(got[name].flat[0] if hasattr(got[name], "flat") else got[name]) == value
    design = load_design(**{k: v for k, v in got.items() if k != "design_set"})
    assert design.gains.gamma == got.get("gamma", design.gains.gamma)


def test_a_bad_declaration_is_refused():
    with pytest.raises(ValueError, match="kind"):
        Option("x", "--x", "complex", "no such kind")
    with pytest.raises(ValueError, match="flag"):
        Option("x", "x", "float", "no dashes")


def test_the_table_has_one_row_per_declaration():
    rows = [r.split(" | ") for r in options_table().splitlines()[2:]]
    assert [r[1].strip("`") for r in rows] == [o.name for o in DESIGN_FIELDS]
    assert [r[0].strip("| `") for r in rows if "`" in r[0]] == [o.flag for o in DESIGN_OPTIONS]


def test_the_simulation_settings_default_to_the_declarations():
    """One place for each default: SimSettings' step, horizon and friction are the
    declared ones, and so are the command line's."""
    from acm_design.cli import build_parser
    from acm_design.options import FRICTION_OPTIONS, RUN_OPTIONS, default
    from acm_design.simulation.runspec import SimSettings

    s = SimSettings()
    assert (s.step, s.horizon, s.friction) == (0.0005, 2.0, "none")  # Section 4's, (3.1)'s
    assert (s.step, s.horizon, s.friction) == (
        default(RUN_OPTIONS, "step"),
        default(RUN_OPTIONS, "horizon"),
        default(FRICTION_OPTIONS, "friction"),
    )
    simulate = build_parser().commands["simulate"]
    for o in (*RUN_OPTIONS, *FRICTION_OPTIONS):
        assert simulate.get_default(o.dest) == o.default, o.flag


def test_commands_built_from_declarations_have_them_as_declared():
    """export-c and analyze: every declared option with its kind, default and choices."""
    from acm_design.cli import build_parser
    from acm_design.options import ANALYZE_OPTIONS, EXPORT_C_OPTIONS

    commands = build_parser().commands
    for name, options in (("export-c", EXPORT_C_OPTIONS), ("analyze", ANALYZE_OPTIONS)):
        actions = {a.dest: a for a in commands[name]._actions}
        for o in options:
            a = actions[o.dest]
            assert o.flag in a.option_strings and a.help == o.help_text, (name, o.flag)
            assert a.required == o.required
            if o.kind == "flag":
                assert a.default is False and a.nargs == 0
            else:
                assert a.default == o.default and (a.choices or None) == (list(o.choices) or None)
    assert commands["analyze"].parse_args(["--optimize-Q", "full"]).optimize_q == "full"
    # the values these commands had before they were declared
    export = commands["export-c"].parse_args(["--out", "x"])
    assert (export.method, export.rate, export.discretization) == ("ACM", 1000.0, "euler")
    assert (export.trajectory, export.environment, export.force) == ("embedded", "L", False)
    assert export.allow_unstable is False and export.prefix is None
    with pytest.raises(InputError, match="--out"):
        commands["export-c"].parse_args([])
    table = commands["table"].parse_args([])
    assert (table.step, table.horizon, table.friction, table.discretization) == (
        0.0005,
        2.0,
        "none",
        "euler",
    )
    assert table.delay_mode is table.delay is table.sample_rate is table.friction_vs is None


def _declared():
    """{flag or old spelling: [declarations]}."""
    found = {}
    for o in all_options():
        for flag in (o.flag, *o.aliases):
            found.setdefault(flag, []).append(o)
    return found


def test_every_option_of_every_command_is_a_declaration():
    """The parser has no option of its own: each comes from acm_design.options."""
    from acm_design.cli import build_parser

    declared = _declared()
    for name, sub in build_parser().commands.items():
        for a in sub._actions:
            flags = [f for f in a.option_strings if f.startswith("--") and f != "--help"]
            for flag in flags:
                matches = [
                    o for o in declared.get(flag, []) if o.dest == a.dest and o.help_text == a.help
                ]
                assert matches, (name, flag)


def test_the_command_line_adds_options_in_one_loop():
    """``add_argument(`` in cli.py: the loop over declarations and the two positionals."""
    import ast
    from pathlib import Path

    import acm_design.cli

    tree = ast.parse(Path(acm_design.cli.__file__).read_text(encoding="utf-8"))
    calls = [
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and getattr(n.func, "attr", "") == "add_argument"
    ]
    literal = [c for c in calls if isinstance(c.args[0], ast.Constant)]
    assert literal == [] and len(calls) == 2  # the options' loop, the positionals' loop
    positionals = {sub[2][0] for sub in acm_design.cli.SUBCOMMANDS if sub[2] is not None}
    assert positionals == {"experiment", "ranges"}  # the only arguments that are no option


def test_a_flag_means_one_thing_everywhere():
    """Every declaration sharing a flag has the same name, kind, unit, choices and range:
    commands differ only in their help and default (issue 19's clashes renamed)."""
    by_flag = {}
    for o in all_options():
        if o.flag:
            by_flag.setdefault(o.flag, set()).add((o.name, o.kind, o.unit, o.choices, o.valid))
    clashes = {flag: meanings for flag, meanings in by_flag.items() if len(meanings) > 1}
    assert clashes == {}


def test_every_number_option_has_its_range():
    for o in all_options():
        if o.kind in ("float", "int", "matrix", "vector") and o.valid is not None:
            assert RANGES[o.range_key] == o.valid, o.flag
    for o in DESIGN_FIELDS:
        if o.kind in ("float", "int", "matrix", "vector"):
            assert o.valid is not None, o.name


def _changed(option):
    """A value inside a number field's declared range, away from its fallback (for a field
    added after this test was written)."""
    low, high = option.valid.low, min(option.valid.high, option.valid.low + 10.0)
    value = low + 0.37 * (high - low)
    return round(value) if option.kind == "int" else value


def _every_field_changed(folder):
    """A design in which every stored field differs from the paper's (a number field declared
    later gets a value of its declared range; the arm: a URDF of four joints, one locked; the
    true arm: a perturbation of it; the reference: a file in ``folder`` copied from the
    paper's)."""
    arm, reference = folder / "arm.urdf", folder / "reference.toml"
    links = "".join(
        f'<link name="l{i}"><inertial><mass value="{1 + i}"/><origin xyz="0.1 0 0.05"/>'
        f'<inertia ixx="0.02" iyy="0.03" izz="0.04" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        for i in range(5)
    )
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
        f'<origin xyz="0.3 0 0.1" rpy="{0.5 * i} 0 0"/><axis xyz="0 {i % 2} {1 - i % 2}"/>'
        f'<limit lower="-3" upper="3" effort="100" velocity="3"/></joint>'
        for i in range(1, 5)
    )
    arm.write_text(f'<robot name="arm">{links}{joints}</robot>')
    reference.write_text((models_dir() / "paper_trajectory.toml").read_text())
    true = folder / "true.toml"  # the simulated arm: the designer's, 10 % heavier
    true.write_text('arm = "arm.urdf"\n[perturbation]\nmass_scale = 1.1\n')
    explicit = dict(
        arm=str(arm),
        locked="j4=0.25",
        true_arm=str(true),
        reference=str(reference),
        kp=[300.0, 350.0, 400.0],
        kv=[[30.0, 1.0, 0.0], [1.0, 35.0, 0.0], [0.0, 0.0, 40.0]],
        filter_pole=0.02,
        beta=0.5,
        gamma=60.0,
        eps=0.03,
        leakage=0.7,
        L=[900.0, 800.0, 700.0],
        Q=2.0,
        theta0=[0.1, -0.2, 0.3],
        payload=3.25,
        digits="none",
        box="joint_limits",
        box_margin_deg=4.0,
        search_samples=1234,
        refine_starts=3,
        seed=9,
    )
    later = {
        o.name: _changed(o)
        for o in DESIGN_FIELDS
        if o.name not in explicit and o.name != "Lambda" and o.kind in ("float", "int")
    }
    return load_design(**explicit, **later)


def test_a_written_design_file_reads_back_equal_in_every_field(tmp_path):
    import dataclasses

    import numpy as np

    from acm_design.analysis.design_files import (
        FILES,
        STORED,
        design_file_text,
        load_design_file,
    )

    design = _every_field_changed(tmp_path)
    every = {o.name for o in DESIGN_FIELDS} - {"Lambda"}  # Lambda sets kp, kv
    assert set(STORED) | set(FILES) == every and not set(STORED) & set(FILES)
    path = tmp_path / "d.toml"
    path.write_text(design_file_text(design))
    back = load_design_file(path)
    paper = load_design()
    for name, part in STORED.items():
        mine, read, papers = (getattr(getattr(d, part), name) for d in (design, back, paper))
        assert np.array_equal(np.asarray(read, dtype=object), np.asarray(mine, dtype=object)), name
        assert not np.array_equal(np.asarray(mine, object), np.asarray(papers, object)), name
    for name, attribute in FILES.items():
        mine, read, papers = (getattr(d, attribute) for d in (design, back, paper))
        assert read == mine != papers, name
    assert dataclasses.replace(back, source=design.source).settings == design.settings


def test_renamed_options_keep_their_old_spelling_for_one_release(tmp_path, capsys):
    """``--samples`` (now ``--search-samples``), the design files' and the API's ``samples``,
    ``montecarlo --payload`` (now ``--payload-range``) and ``--delay T:MODE`` (now
    ``--delay T --delay-mode MODE``): each still works, with a warning naming the new one."""
    from acm_design.analysis.design_files import read_design_file
    from acm_design.analysis.experiments_file import DeprecatedName
    from acm_design.cli import DeprecatedOption, _old_delay_spelling, build_parser

    analyze = build_parser().commands["analyze"]
    with pytest.warns(DeprecatedOption, match="--samples is now --search-samples"):
        assert analyze.parse_args(["--samples", "500"]).search_samples == 500
    with pytest.warns(DeprecatedName, match="'samples' is now 'search_samples'"):
        assert load_design(samples=500).settings.search_samples == 500
    path = tmp_path / "old.toml"
    path.write_text("samples = 700\n")
    with pytest.warns(DeprecatedName, match="old.toml: 'samples' is now 'search_samples'"):
        assert read_design_file(path) == {"search_samples": 700}
    with pytest.raises(InputError, match="samples and search_samples both given"):
        load_design(samples=500, search_samples=600)
    montecarlo = build_parser().commands["montecarlo"]
    with pytest.warns(DeprecatedOption, match="--payload is now --payload-range"):
        assert montecarlo.parse_args(["--payload", "0:5"]).payload_range == "0:5"
    with pytest.warns(DeprecatedOption, match="--delay-mode loop"):
        argv = _old_delay_spelling(["montecarlo", "--delay", "0.05:loop"])
    assert argv == ["montecarlo", "--delay", "0.05", "--delay-mode", "loop"]
    args = montecarlo.parse_args(argv[1:])
    assert (args.delay, args.delay_mode) == (0.05, "loop")
    assert _old_delay_spelling(["simulate", "--delay", "0.05"]) == ["simulate", "--delay", "0.05"]


def test_an_old_spelling_is_one_option_with_its_new_one(tmp_path, capsys):
    """Both spellings at once, an old ``--delay T:MODE`` beside ``--delay-mode``: refused in
    one line; an old field name in a sweep range, ``explore --set`` and a design file's
    keyword; a warning made an error (``-W error``) is one line too, exit 2."""
    import subprocess
    import sys

    from acm_design.analysis.design_files import load_design_file
    from acm_design.analysis.experiments_file import DeprecatedName
    from acm_design.cli import DeprecatedOption, main
    from acm_design.outputs.explorer import parse_set
    from acm_design.studies.sweep import parse_range

    with pytest.warns(DeprecatedOption):
        assert main(["analyze", "--samples", "500", "--search-samples", "600"]) == 2
    assert "--samples and --search-samples are the same option" in capsys.readouterr().err
    assert main(["montecarlo", "--delay", "0.05:loop", "--delay-mode", "model"]) == 2
    assert "gives a mode already" in capsys.readouterr().err
    with pytest.warns(DeprecatedName, match="'samples' is now 'search_samples'"):
        assert parse_range("samples=100:200:2")[0] == "search_samples"
    with pytest.warns(DeprecatedName):
        assert parse_set(["samples=500"]) == {"search_samples": 500}
    path = tmp_path / "d.toml"
    path.write_text("gamma = 60.0\n")
    with pytest.warns(DeprecatedName):
        assert load_design_file(path, samples=700).settings.search_samples == 700
    path.write_text("theta0 = [1.0]\n")
    with pytest.raises(InputError, match=r"^d.toml: theta0 = \[1.0\]: expected 3 numbers"):
        load_design_file(path)
    done = subprocess.run(
        [sys.executable, "-W", "error", "-m", "acm_design.cli", "analyze", "--samples", "500"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert done.stderr.startswith("acm-design: error: --samples is now --search-samples")


def test_an_old_field_in_an_experiments_file_warns_once(tmp_path):
    import warnings

    from acm_design.analysis.experiments_file import read_experiments
    from acm_design.model.data_files import models_dir

    text = (models_dir() / "paper_experiments.toml").read_text()
    path = tmp_path / "old.toml"
    path.write_text(text.replace("search_samples = 10000", "samples = 10000"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        for _ in range(3):  # read by load_design and load_experiments, say
            assert read_experiments(path)[0]["analysis"]["search_samples"] == 10000
    assert len(caught) == 1 and "old.toml: 'samples' is now 'search_samples'" in str(
        caught[0].message
    )
