"""Rewrite README's tables that are generated from the option declarations.

    python scripts/readme_tables.py          # rewrite README.md's two tables in place
    python scripts/readme_tables.py --check  # exit 1 if README's tables are not the generated ones

The *Design options* table (:func:`acm_design.options.options_table`) and the
*Valid ranges* table (:func:`acm_design.limits.ranges_table`) come from the
declarations in ``acm_design/options/``; after adding or changing an option,
run this (``tests/test_readme.py`` fails until README holds them).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from acm_design.limits import ranges_table
from acm_design.options import options_table

ROOT = Path(__file__).resolve().parents[1]
TABLES = (("### Design options", options_table), ("### Valid ranges", ranges_table))


def with_table(text: str, heading: str, table: str) -> str:
    """``text`` with the first Markdown table under ``heading`` replaced by ``table``."""
    start = text.index(heading)
    end = text.find("\n#", start + len(heading))
    end = len(text) if end < 0 else end
    lines = text[start:end].split("\n")
    first = next(i for i, line in enumerate(lines) if line.startswith("|"))
    last = first
    while last < len(lines) and lines[last].startswith("|"):
        last += 1
    lines[first:last] = table.split("\n")
    return text[:start] + "\n".join(lines) + text[end:]


def main(argv=None) -> int:
    """Rewrite (or with ``--check`` compare) README's generated tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare only (exit 1 if stale)")
    args = parser.parse_args(argv)
    path = ROOT / "README.md"
    text = path.read_text(encoding="utf-8")
    new = text
    for heading, table in TABLES:
        new = with_table(new, heading, table())
    if args.check:
        if new != text:
            print("README.md: the generated tables are stale (python scripts/readme_tables.py)")
            return 1
        return 0
    if new != text:
        path.write_text(new, encoding="utf-8")
        print("README.md: tables rewritten")
    return 0


if __name__ == "__main__":
    sys.exit(main())
