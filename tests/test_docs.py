"""README.md and docs/: every link resolves, every code block runs or parses, and what a
block claims to print is what it prints (conventions: tests/markdown_blocks.py)."""

from __future__ import annotations

import contextlib
import io
import re
import shlex
import sys

import pytest
from markdown_blocks import (
    ROOT,
    anchors,
    blocks,
    broken_links,
    missing_lines,
    pages,
    slug,
)

from acm_design.cli import _join_negative_values, build_parser

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

PAGES = pages()
IDS = [str(p.relative_to(ROOT)) for p in PAGES]


# ---------------------------------------------------------------- the reading machinery


def test_slugs_follow_github():
    """GitHub's anchors (github-slugger) of headings like these pages' own."""
    assert slug("Quick start") == "quick-start"
    assert slug("Paper → code") == "paper--code"
    assert slug("`acm-design export-c`") == "acm-design-export-c"
    assert slug("gamma = 0 and the saturation boundary layer") == (
        "gamma--0-and-the-saturation-boundary-layer"
    )
    assert slug("Theorem 2.1 and its envelope") == "theorem-21-and-its-envelope"
    assert slug("The paper's results") == "the-papers-results"
    assert slug("results.json") == "resultsjson"
    assert slug("What `bench` measures") == "what-bench-measures"


def test_repeated_headings_are_numbered(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("# A\n## Notes\n```sh\n# not a heading\n```\n## Notes\n", encoding="utf-8")
    assert anchors(page) == {"a", "notes", "notes-1"}


def test_a_broken_link_is_found(tmp_path):
    (tmp_path / "docs").mkdir()
    page = tmp_path / "docs" / "p.md"
    page.write_text(
        "# Top\n[ok](#top) [self](p.md#top) [gone](q.md) [bad](#nowhere)\n"
        "```text\n[not a link](#x)\n```\n",
        encoding="utf-8",
    )
    import markdown_blocks

    old = markdown_blocks.ROOT
    markdown_blocks.ROOT = tmp_path
    try:
        bad = broken_links(page)
    finally:
        markdown_blocks.ROOT = old
    assert [b.split(": ", 1)[1] for b in bad] == [
        "q.md: no such file",
        "#nowhere: no heading with anchor #nowhere",
    ]


def test_claimed_output_is_matched_line_by_line():
    printed = (
        "ACM/L: stable (h = 0.0005 s)\n  max P_e [mm]   1.56173   (paper 1.085)\nverdict: ok\n"
    )
    assert missing_lines("ACM/L: stable (h = 0.0005 s)\nverdict: ok", printed) == []
    assert missing_lines("  max P_e [mm] 1.5617...", printed) == []  # trimmed, to 1e-3
    assert missing_lines("  max P_e [mm] 1.58...", printed) == ["  max P_e [mm] 1.58..."]
    assert missing_lines("verdict: ok\nACM/L: stable (h = 0.0005 s)", printed) == [
        "ACM/L: stable (h = 0.0005 s)"  # out of order
    ]
    assert missing_lines("verdict: fails", printed) == ["verdict: fails"]


# ---------------------------------------------------------------- the pages


@pytest.mark.parametrize("page", PAGES, ids=IDS)
def test_every_link_resolves(page):
    assert broken_links(page) == []


def test_every_docs_page_is_linked_from_readme():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for page in PAGES[1:]:
        assert f"(docs/{page.name}" in readme, page.name


def _sh_commands(code: str) -> list[list[str]]:
    """The ``acm-design`` command lines of a sh block, as argv lists (heredocs skipped)."""
    out, heredoc = [], None
    for line in code.replace("\\\n", " ").splitlines():
        if heredoc is not None:
            heredoc = None if line.strip() == heredoc else heredoc
            continue
        here = re.search(r"<<-?\s*'?(\w+)'?", line)
        if here:
            heredoc = here.group(1)
        for part in re.split(r"&&|\|\||;|\|", line):
            words = shlex.split(part, comments=True)
            if words and words[0].endswith("acm-design"):
                out.append(words[1:])
    return out


@pytest.mark.parametrize("page", PAGES, ids=IDS)
def test_every_sh_command_parses(page):
    """Each ``acm-design`` line of a ```sh block is a command the parser accepts."""
    from acm_design import commands

    for block in blocks(page):
        if block.lang != "sh":
            continue
        for argv in _sh_commands(block.code):
            args = build_parser().parse_args(_join_negative_values(argv))
            assert callable(getattr(commands, args.func)), (block.where, argv)


@pytest.mark.parametrize("page", PAGES, ids=IDS)
def test_every_toml_block_parses(page):
    for block in blocks(page):
        if block.lang == "toml":
            tomllib.loads(block.code)


def _python_pages():
    return [p for p in PAGES if any(b.lang == "python" for b in blocks(p))]


@pytest.mark.parametrize("page", _python_pages(), ids=lambda p: p.name)
def test_every_python_block_runs_and_prints_what_it_claims(page, tmp_path, monkeypatch):
    """The blocks of a page run in order in one namespace, in an empty folder; a block marked
    ``doctest: skip`` is only compiled (and the ``acm.NAME`` it calls must exist)."""
    import acm_design

    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for block in blocks(page):
        if block.lang != "python":
            continue
        if block.skip is not None:
            code = "\n".join(ln for ln in block.code.splitlines() if not ln.startswith("%"))
            compile(code, block.where, "exec")
            for name in re.findall(r"\bacm\.(\w+)\(", code):
                assert hasattr(acm_design, name), (block.where, name)
            continue
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile(block.code, block.where, "exec"), namespace)
        if block.prints is not None:
            assert missing_lines(block.prints, out.getvalue()) == [], (block.where, out.getvalue())


def test_the_api_example_runs():
    """docs/api.md's blocks run (above) and claim their output: none of them is skipped
    silently, and the one that writes a design file says what it prints."""
    api = [b for b in blocks(ROOT / "docs" / "api.md") if b.lang == "python"]
    assert sum(b.skip is None for b in api) >= 3
    assert all(b.prints is not None for b in api if b.skip is None)


def test_the_module_map_names_every_module():
    """docs/modules.md has a row for every module and template folder of the package."""
    text = (ROOT / "docs" / "modules.md").read_text(encoding="utf-8")
    package = ROOT / "acm_design"
    files = [p for p in package.rglob("*.py") if "__pycache__" not in p.parts]
    folders = [p for p in package.rglob("*_templates") if p.is_dir()]
    missing = [
        str(p.relative_to(package)) + ("/" if p.is_dir() else "")
        for p in (*files, *folders)
        if f"`{p.relative_to(package).as_posix()}{'/' if p.is_dir() else ''}`" not in text
    ]
    assert missing == []


def _code_names(page: str) -> list[str]:
    """The dotted names of acm_design a page's tables cite in their second column."""
    names = []
    for row in (ROOT / "docs" / page).read_text(encoding="utf-8").splitlines():
        cells = row.split(" | ")
        if row.startswith("| ") and len(cells) >= 2:
            names += re.findall(
                r"`((?:model|analysis|controllers|simulation|studies|outputs)"
                r"(?:\.\w+)+)`",
                cells[1],
            )
    return names


def test_paper_to_code_names_exist():
    """Every ``stage.module.name`` docs/paper-to-code.md cites is in the package."""
    import importlib

    names = _code_names("paper-to-code.md")
    assert len(names) > 20
    for name in names:
        parts = name.split(".")
        for i in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module("acm_design." + ".".join(parts[:i]))
            except ModuleNotFoundError:
                continue
            for attr in parts[i:]:
                assert hasattr(obj, attr), name
                obj = getattr(obj, attr)
            break
        else:
            raise AssertionError(f"{name}: no such module")


def test_every_docs_pointer_in_the_code_resolves():
    """The one-sentence explanations point at a docs page and heading that exist."""
    pointers = set()
    for path in (ROOT / "acm_design").rglob("*.py"):
        pointers |= set(re.findall(r"docs/([\w-]+\.md)#([\w-]+)", path.read_text(encoding="utf-8")))
    assert len(pointers) >= 3
    for page, anchor in sorted(pointers):
        assert (ROOT / "docs" / page).is_file(), page
        assert anchor in anchors(ROOT / "docs" / page), (page, anchor)
