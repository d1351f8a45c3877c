"""README quick start and CI agree, and the advertised commands exist."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

from acm_design.cli import build_parser

ROOT = Path(__file__).parents[1]


def quick_start_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```sh\n(.+?)\n```", section)


def test_two_quick_start_commands():
    assert len(quick_start_commands()) == 2


def test_ci_runs_the_readme_test_command():
    ci_lines = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert quick_start_commands()[1] in ci_lines
    assert "pytest" in quick_start_commands()[1]


def test_main_job_is_a_real_subcommand():
    words = shlex.split(quick_start_commands()[0].split("&&")[-1])
    assert words[0].endswith("acm-design")
    args = build_parser().parse_args(words[1:])
    from acm_design import commands

    assert callable(getattr(commands, args.func))


def test_valid_ranges_table_is_the_code_s():
    from acm_design.limits import ranges_table

    text = (ROOT / "README.md").read_text()
    section = text.split("### Valid ranges", 1)[1].split("\n#", 1)[0]
    assert ranges_table() in section


def test_commands_table_is_one_table():
    text = (ROOT / "README.md").read_text()
    section = text.split("## Commands", 1)[1].split("\n## ", 1)[0]
    rows = [ln for ln in section.split("\n\n")[1].splitlines() if ln.startswith("| `acm-design")]
    names = build_parser()._subparsers._group_actions[0].choices  # every subcommand
    assert {r.split()[2].strip("`") for r in rows} == set(names)
    # every option of a command is in its row; "design options" stands for the design group
    design = {a.dest for a in names["analyze"]._actions if a.container.title.startswith("design")}
    for name, sub in names.items():
        usage = next(r for r in rows if r.split()[2].strip("`") == name).split("` |")[0]
        for action in sub._actions:
            flag = next((o for o in action.option_strings if o.startswith("--")), None)
            if flag in (None, "--help") or (action.dest in design and "design options" in usage):
                continue
            assert f"[{flag}" in usage or f" {flag} " in usage, (name, flag)


def _python_blocks(after: str) -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    tail = text[text.index(after) :]
    return re.findall(r"```python\n(.*?)```", tail, flags=re.S)


def test_the_api_example_runs(tmp_path, monkeypatch, capsys):
    """The README's pipeline example, as written (the report/export block is only imported)."""
    first, second = _python_blocks("The whole pipeline")[:2]
    monkeypatch.chdir(tmp_path)
    exec(compile(first, "README-api", "exec"), {})
    out = capsys.readouterr().out.split("\n")
    assert out[0].startswith("True ") and (tmp_path / "mine.toml").is_file()
    import acm_design

    for name in re.findall(r"acm\.(\w+)\(", second):
        assert name in acm_design.__all__ and callable(getattr(acm_design, name))


def _outside_measured_block(text: str) -> str:
    from importlib import util

    spec = util.spec_from_file_location("measure", ROOT / "scripts" / "measure.py")
    measure = util.module_from_spec(spec)
    spec.loader.exec_module(measure)
    start, end = text.find(measure.BEGIN), text.find(measure.END)
    assert 0 <= start < end, "README has no measured block (scripts/measure.py)"
    block = text[start:end]
    measuring = "measurement under way" in block  # the suite as scripts/measure.py runs it
    assert measuring or measure.MEASURED_BY in block, "run python scripts/measure.py"
    return text[:start] + text[end:]


def test_readme_times_come_from_the_measured_block():
    """Wall times, throughputs and test counts are written by scripts/measure.py (with the
    machine they were measured on), never by hand in the prose."""
    prose = _outside_measured_block((ROOT / "README.md").read_text())
    prose = re.sub(r"```.*?```", "", prose, flags=re.S)  # code: example output, commands
    timing = re.compile(
        r"\d+(?:\.\d+)?\s?(?:µs|us)\b|\d+\s?runs/s|\b\d+ tests\b"
        r"|\d+(?:\.\d+)?\s?s (?:warm|cold|on \d|to compile|per run)"
        r"|\d+(?:\.\d+)?\s?ms (?:per|median|warm)|\d+(?:\.\d+)?[–-]\d+(?:\.\d+)? s on"
    )
    assert timing.findall(prose) == []


def test_design_options_table_is_the_declarations():
    from acm_design.options import options_table

    text = (ROOT / "README.md").read_text()
    section = text.split("### Design options", 1)[1].split("\n#", 1)[0]
    assert options_table() in section
