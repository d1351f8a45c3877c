"""Rewrite the parts of README.md and docs/ that are generated from the code.

    python scripts/readme_tables.py          # rewrite every generated block in place
    python scripts/readme_tables.py --check  # exit 1 if a block is stale or missing

A generated block sits between ``<!-- generated: NAME -->`` and ``<!-- /generated -->``
in ``README.md`` or a page of ``docs/``; everything outside the markers is hand-written.
The blocks (:data:`BLOCKS`) are:

* ``commands``: every subcommand with its help line (the table of ``docs/commands.md``);
* ``command NAME``: one subcommand's options, group by group, from the argparse parser
  (:func:`acm_design.cli.build_parser`), with each option's kind and unit from its
  declaration in ``acm_design/options/``;
* ``design options``: the design fields (:func:`acm_design.options.options_table`);
* ``valid ranges``: every valid range (:func:`acm_design.limits.ranges_table`).

Each must be present exactly once.  After adding or changing an option or a command,
run this (``tests/test_readme.py`` fails until the pages hold the generated text).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from acm_design.cli import build_parser  # noqa: E402
from acm_design.limits import ranges_table  # noqa: E402
from acm_design.options import DESIGN_OPTIONS, DESIGN_SOURCES, all_options, options_table  # noqa: E402

BEGIN = re.compile(r"<!-- generated: (?P<name>[^>]+?) -->\n(?P<body>.*?)<!-- /generated -->", re.S)
#: what a declaration's kind reads as in the option tables
KIND_TEXT = {
    "matrix": "matrix",
    "vector": "numbers",
    "float": "number",
    "int": "whole number",
    "whole_or_none": "whole number or `none`",
    "text": "text",
    "flag": "flag",
    "append": "text, repeatable",
    "choice": "choice",
}


def pages(root: Path = ROOT) -> list[Path]:
    """README.md and every Markdown page of docs/."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def _subcommands() -> dict:
    parser = build_parser()
    return parser._subparsers._group_actions[0].choices


def _help_lines() -> dict[str, str]:
    parser = build_parser()
    return {a.dest: a.help for a in parser._subparsers._group_actions[0]._choices_actions}


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _declared() -> dict:
    """flag -> a declaration of it (kind, unit and choices agree across a flag's declarations)."""
    out = {}
    for o in all_options():
        if o.flag:
            out.setdefault(o.flag, o)
    return out


def _value(action, declared) -> str:
    if action.choices:
        return " \\| ".join(f"`{c}`" for c in action.choices)
    o = declared.get(action.option_strings[0]) if action.option_strings else None
    if o is None:
        return "text"
    unit = f" [{o.unit}]" if o.unit else ""
    return KIND_TEXT[o.kind] + unit


def _help(action) -> str:
    """The help as ``--help`` shows it (``%(default)s`` filled in)."""
    try:
        return action.help % {**vars(action), "default": action.default}
    except (KeyError, TypeError, ValueError):
        return action.help


def _default(action) -> str:
    if isinstance(action, argparse._StoreTrueAction):
        return "off"
    if action.default is None:
        return "-"
    if isinstance(action.default, float):
        return f"`{action.default:g}`"
    return f"`{action.default}`"


def _design_flags() -> list[str]:
    return [o.flag for o in (*DESIGN_SOURCES, *DESIGN_OPTIONS) if o.flag]


def _is_design_group(group) -> bool:
    flags = [a.option_strings[0] if a.option_strings else "" for a in group._group_actions]
    return flags == _design_flags()


def _group_table(group, declared) -> list[str]:
    lines = ["| option | value | default | meaning |", "|---|---|---|---|"]
    for a in group._group_actions:
        if isinstance(a, argparse._HelpAction):
            continue
        if a.option_strings:
            flag, *old = a.option_strings
            name = f"`{flag}`" + "".join(f" (`{o}`)" for o in old)
        else:
            name = f"`{a.dest.upper()}`"
        lines.append(f"| {name} | {_value(a, declared)} | {_default(a)} | {_cell(_help(a))} |")
    return lines


def command_block(name: str) -> str:
    """One subcommand's synopsis and options (the ``command NAME`` block)."""
    sub = _subcommands()[name]
    declared = _declared()
    positional = [a for a in sub._actions if not a.option_strings]
    words = [f"acm-design {name}"]
    for a in positional:
        words.append(a.dest.upper() + (f" [{a.dest.upper()} ...]" if a.nargs == "+" else ""))
    words.append("[options]")
    lines = [f"*{_cell(_help_lines()[name])}*", "", "```text", " ".join(words), "```"]
    for group in sub._action_groups:
        actions = [a for a in group._group_actions if not isinstance(a, argparse._HelpAction)]
        if not actions:
            continue
        if _is_design_group(group):
            lines += [
                "",
                f"{group.title[0].upper()}{group.title[1:]}: `--experiments`, `--design`, "
                "`--design-set` and every [design option](#design-options).",
            ]
            continue
        title = "arguments" if group.title == "positional arguments" else group.title
        lines += ["", f"{title[0].upper()}{title[1:]}:", "", *_group_table(group, declared)]
    return "\n".join(lines)


def commands_block() -> str:
    """The table of every subcommand (the ``commands`` block)."""
    lines = ["| command | what it does |", "|---|---|"]
    for name, text in _help_lines().items():
        lines.append(f"| [`acm-design {name}`](#acm-design-{name}) | {_cell(text)} |")
    return "\n".join(lines)


def design_sources_table() -> str:
    """``--experiments``, ``--design``, ``--design-set``: where a design comes from."""
    sub = _subcommands()["analyze"]
    group = next(g for g in sub._action_groups if _is_design_group(g))
    rows = _group_table(group, _declared())
    keep = {o.flag for o in DESIGN_SOURCES}
    return "\n".join(rows[:2] + [r for r in rows[2:] if r.split("`")[1] in keep])


def blocks() -> dict[str, str]:
    """Every generated block: name -> its text."""
    out = {
        "commands": commands_block(),
        "design sources": design_sources_table(),
        "design options": options_table(),
        "valid ranges": ranges_table(),
    }
    for name in _subcommands():
        out[f"command {name}"] = command_block(name)
    return out


def regenerate(text: str, generated: dict[str, str], found: dict[str, int]) -> str:
    """``text`` with each generated block's body replaced; ``found`` counts the names seen."""

    def body(match):
        name = match.group("name")
        found[name] = found.get(name, 0) + 1
        if name not in generated:
            raise SystemExit(f"unknown generated block {name!r} (known: {', '.join(generated)})")
        return f"<!-- generated: {name} -->\n{generated[name]}\n<!-- /generated -->"

    return BEGIN.sub(body, text)


def problems(root: Path = ROOT) -> tuple[dict[Path, str], list[str]]:
    """(the new text of every page whose blocks are stale, what is missing or doubled)."""
    generated = blocks()
    found: dict[str, int] = {}
    stale = {}
    for path in pages(root):
        text = path.read_text(encoding="utf-8")
        new = regenerate(text, generated, found)
        if new != text:
            stale[path] = new
    wrong = [
        f"block {name!r} appears {found.get(name, 0)} times (add '<!-- generated: {name} -->' "
        "... '<!-- /generated -->' once, e.g. in docs/commands.md)"
        for name in generated
        if found.get(name, 0) != 1
    ]
    return stale, wrong


def main(argv=None) -> int:
    """Rewrite (or with ``--check`` compare) the generated blocks of README.md and docs/."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare only (exit 1 if stale)")
    args = parser.parse_args(argv)
    stale, wrong = problems()
    for line in wrong:
        print(line)
    if args.check:
        for path in stale:
            where = path.relative_to(ROOT)
            print(f"{where}: generated blocks are stale (python scripts/readme_tables.py)")
        return 1 if stale or wrong else 0
    for path, new in stale.items():
        path.write_text(new, encoding="utf-8")
        print(f"{path.relative_to(ROOT)}: generated blocks rewritten")
    return 1 if wrong else 0


if __name__ == "__main__":
    sys.exit(main())
