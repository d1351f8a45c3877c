"""README's quick start and CI agree, its five steps do what they say, and the pages'
generated parts and measured figures come from where they should."""

from __future__ import annotations

import contextlib
import importlib.util
import io
import os
import re
import shlex
import subprocess
from pathlib import Path

import numpy as np
import pytest
from markdown_blocks import blocks, missing_lines, pages, prose

from acm_design.cli import build_parser

ROOT = Path(__file__).parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def quick_start_commands() -> list[str]:
    text = README.read_text()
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


def test_readme_is_short():
    """README teaches; the reference is in docs/ (issue 22: about 250 lines at most)."""
    assert len(README.read_text(encoding="utf-8").splitlines()) <= 250


# ---------------------------------------------------------------- generated parts


def test_generated_blocks_are_current():
    """Every generated block of README and docs/ (scripts/readme_tables.py) is present once
    and equal to what the code generates now."""
    stale, wrong = _script("readme_tables").problems()
    assert wrong == []
    assert [str(p.relative_to(ROOT)) for p in stale] == [], "run python scripts/readme_tables.py"


def test_a_stale_block_is_found(tmp_path):
    """The check above can fail: a page whose generated table lost a row is stale."""
    tables = _script("readme_tables")
    (tmp_path / "docs").mkdir()
    for page in pages():
        (tmp_path / page.relative_to(ROOT)).write_text(page.read_text(encoding="utf-8"))
    errors = tmp_path / "docs" / "errors.md"
    text = errors.read_text(encoding="utf-8")
    row = next(ln for ln in text.splitlines() if ln.startswith("| `--gamma`"))
    errors.write_text(text.replace(row + "\n", ""), encoding="utf-8")
    stale, wrong = tables.problems(tmp_path)
    assert list(stale) == [errors] and wrong == []
    (tmp_path / "docs" / "commands.md").unlink()
    assert any("'command analyze' appears 0 times" in w for w in tables.problems(tmp_path)[1])


def _section(path: Path, heading: str) -> str:
    text = path.read_text(encoding="utf-8")
    return text.split(heading, 1)[1].split("\n## ", 1)[0]


def test_valid_ranges_table_is_the_code_s():
    from acm_design.limits import ranges_table

    assert ranges_table() in _section(DOCS / "errors.md", "## Valid ranges")


def test_design_options_table_is_the_declarations():
    from acm_design.options import options_table

    assert options_table() in _section(DOCS / "commands.md", "## Design options")


def test_commands_page_lists_every_command_and_option():
    """docs/commands.md has a section per subcommand naming each of its options ("design
    options" stands for the design group, listed once under *Design options*)."""
    names = build_parser()._subparsers._group_actions[0].choices  # every subcommand
    text = (DOCS / "commands.md").read_text(encoding="utf-8")
    headings = re.findall(r"^## `acm-design ([\w-]+)`$", text, re.M)
    assert headings == list(names)
    design = {a.dest for a in names["analyze"]._actions if a.container.title.startswith("design")}
    design_section = _section(DOCS / "commands.md", "## Design options")
    for name, sub in names.items():
        section = _section(DOCS / "commands.md", f"## `acm-design {name}`")
        for action in sub._actions:
            flag = next((o for o in action.option_strings if o.startswith("--")), None)
            if flag in (None, "--help"):
                continue
            where = (
                design_section if action.dest in design and "design option" in section else section
            )
            assert f"`{flag}`" in where, (name, flag)


# ---------------------------------------------------------------- measured figures


def _measure():
    return _script("measure")


def _outside_measured_block(text: str) -> str:
    measure = _measure()
    start, end = text.find(measure.BEGIN), text.find(measure.END)
    assert 0 <= start < end, "docs/measured.md has no measured block (scripts/measure.py)"
    block = text[start:end]
    measuring = "measurement under way" in block  # the suite as scripts/measure.py runs it
    assert measuring or measure.MEASURED_BY in block, "run python scripts/measure.py"
    return text[:start] + text[end:]


def test_the_measured_block_is_where_measure_writes_it():
    measure = _measure()
    assert measure.PAGE == DOCS / "measured.md"
    _outside_measured_block(measure.PAGE.read_text(encoding="utf-8"))
    others = [p for p in pages() if p != measure.PAGE]
    assert not any(measure.BEGIN in p.read_text(encoding="utf-8") for p in others)


TIMING = re.compile(
    r"\d+(?:\.\d+)?\s?(?:µs|us)\b|\d+\s?runs/s|\b\d+ tests\b"
    r"|\d+(?:\.\d+)?\s?s (?:warm|cold|on \d|to compile|per run)"
    r"|\d+(?:\.\d+)?\s?ms (?:per|median|warm)|\d+(?:\.\d+)?[–-]\d+(?:\.\d+)? s on"
)


@pytest.mark.parametrize("page", pages(), ids=lambda p: p.name)
def test_readme_times_come_from_the_measured_block(page):
    """Wall times, throughputs and test counts are written by scripts/measure.py (with the
    machine they were measured on), never by hand in the prose of README or docs/ (the
    generated blocks are the code's own text, ``--help``)."""
    text = page.read_text(encoding="utf-8")
    if page == _measure().PAGE:
        text = _outside_measured_block(text)
    text = re.sub(r"<!-- generated: .*?<!-- /generated -->", "", text, flags=re.S)
    assert TIMING.findall(prose(text)) == []


def test_the_timing_check_can_fail():
    assert TIMING.findall(prose("a run takes 12 ms per step, 300 runs/s; `9 us` in code")) == [
        "12 ms per",
        "300 runs/s",
    ]


# ---------------------------------------------------------------- the five steps


def _steps() -> list[tuple[str, list]]:
    """README's five steps: (heading, its sh blocks) in order."""
    text = README.read_text(encoding="utf-8")
    start = text.index("## Design your own controller in five steps")
    end = text.index("\n## ", start + 3)
    first, last = text.count("\n", 0, start) + 1, text.count("\n", 0, end) + 1
    heads = [
        (text.count("\n", 0, m.start()) + 1, m.group(1))
        for m in re.finditer(r"^### (.+)$", text[:end], re.M)
        if m.start() > start
    ]
    steps = []
    for i, (line, title) in enumerate(heads):
        stop = heads[i + 1][0] if i + 1 < len(heads) else last
        found = [b for b in blocks(README) if b.lang == "sh" and line < b.line < stop]
        steps.append((title, found))
    assert first < heads[0][0]
    return steps


def _run_sh(code: str, cwd: Path) -> str:
    """A README sh block as a reader runs it, in ``cwd``: ``acm-design`` through the CLI's
    ``main`` (in this process), ``make``, ``cat <<EOF`` and ``echo ... >>`` (nothing else)."""
    from acm_design.cli import main

    out = io.StringIO()
    lines = code.splitlines()
    i = 0
    old = Path.cwd()
    os.chdir(cwd)
    try:
        while i < len(lines):
            line = lines[i]
            i += 1
            here = re.fullmatch(r"cat > (\S+) <<'(\w+)'", line.strip())
            if here:
                end = lines.index(here.group(2), i)
                Path(here.group(1)).write_text("\n".join(lines[i:end]) + "\n", encoding="utf-8")
                i = end + 1
                continue
            for part in line.split("&&"):
                words = shlex.split(part)
                if words[0] == "echo" and words[-2] == ">>":
                    with open(words[-1], "a", encoding="utf-8") as f:
                        f.write(" ".join(words[1:-2]) + "\n")
                elif words[0] == "acm-design":
                    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
                        status = main(words[1:])
                    assert status == 0, (part, out.getvalue()[-2000:])
                elif words[0] == "make":
                    done = subprocess.run(words, capture_output=True, text=True, check=False)
                    assert done.returncode == 0, (part, done.stdout[-2000:], done.stderr[-2000:])
                    out.write(done.stdout)
                else:
                    raise AssertionError(f"README step: {part!r} is not a command this test runs")
    finally:
        os.chdir(old)
    return out.getvalue()


def _step_blocks() -> list[tuple[int, object]]:
    """(step number, sh block) of README's five steps, in order."""
    return [(k + 1, b) for k, (_, found) in enumerate(_steps()) for b in found]


@pytest.fixture(scope="module")
def five_steps(tmp_path_factory):
    """The folder the steps run in and what each block printed (filled as the tests go)."""
    return {"cwd": tmp_path_factory.mktemp("five-steps"), "done": {}, "blocks": _step_blocks()}


def _through(state, n: int) -> tuple:
    """Run README's sh blocks 0..n that have not run yet; (block n, its output)."""
    for k in range(n + 1):
        if k not in state["done"]:
            state["done"][k] = _run_sh(state["blocks"][k][1].code, state["cwd"])
    return state["blocks"][n][1], state["done"][n]


def test_readme_has_five_steps():
    titles = [title for title, _ in _steps()]
    assert [t.split(".")[0] for t in titles] == ["1", "2", "3", "4", "5"], titles
    assert all(found for _, found in _steps())


@pytest.mark.parametrize(
    "index", range(len(_step_blocks())), ids=[f"step{k}-{b.line}" for k, b in _step_blocks()]
)
def test_readme_step_prints_what_it_says(five_steps, index):
    """Each sh block of README's five steps, run as written (after the ones before it),
    prints every line README shows for it."""
    block, printed = _through(five_steps, index)
    if block.prints is not None:
        assert missing_lines(block.prints, printed) == [], (block.where, printed[-3000:])


def test_readme_steps_end_with_the_reader_s_design_everywhere(five_steps):
    """After the five steps: the design file holds the reader's choices, the exported
    controller is theirs, and the report is of their design."""
    import json

    _through(five_steps, len(five_steps["blocks"]) - 1)
    cwd = five_steps["cwd"]
    mine = (cwd / "mine.toml").read_text(encoding="utf-8")
    assert "Lambda = 25.0" in mine and "Q = [5, 5, 5, 5, 5, 5, 1, 1, 1]" in mine
    par = json.loads((cwd / "my_acm" / "export.json").read_text(encoding="utf-8"))["parameters"]
    assert (par["gamma"], par["eps"], par["kp"][0][0], par["kv"][0][0]) == (50.0, 0.5, 625.0, 50.0)
    # the exported P solves (2.5) for the reader's Q: A of (3.17) written here from the paper
    n, eye = 3, np.eye(3)
    kp, kv, g, b, a = 625.0 * eye, 50.0 * eye, 50.0, 0.9999, 0.01
    A = np.block(
        [[0 * eye, eye, 0 * eye], [-kp, -(kv + g * eye), -b * g * eye], [kp, kv, -a * eye]]
    )
    P, Q = np.array(par["P"]), np.diag([5.0] * 2 * n + [1.0] * n)
    assert np.allclose(A.T @ P + P @ A, -Q, atol=1e-9)
    report = (cwd / "my-report" / "design-report.md").read_text(encoding="utf-8")
    assert "your design" in report and "Kp = 625 I" in report and "gamma = 50" in report
    assert "`acm-design report --design mine.toml --out my-report`" in report
