"""Reading README.md and docs/ as a test does: code blocks, what they claim to print, links.

Conventions of the pages (docs/tests.md, "Writing these pages"):

* a fenced block preceded by ``<!-- doctest: skip (why) -->`` is not run (its Python is only
  compiled, and the ``acm.NAME`` it calls must exist); every other ```` ```python ```` block runs,
  the blocks of one page in order in one namespace, in an empty folder;
* a ```` ```python ```` or ```` ```sh ```` block followed by one line of prose that says
  "prints" and ends with ``:``, then a ```` ```text ```` block, claims that output: each of its
  lines must appear in what the block printed, in order (other lines may come between:
  "trimmed"); ``...`` in a line stands for any text; numbers agree to 1e-3 relative;
* headings get GitHub's anchors (:func:`slug`).
"""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).parents[1]
FENCE = re.compile(
    r"^(?P<indent> *)```(?P<lang>[\w-]*)\n(?P<code>.*?)^(?P=indent)```[ \t]*$", re.S | re.M
)
SKIP = re.compile(r"<!-- doctest: skip \((?P<why>.*)\) -->\s*$")
PRINTS = re.compile(r"^[^\n`]*\bprints\b[^\n]*:[ \t]*$")
NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def pages(root: Path = ROOT) -> list[Path]:
    """README.md and every page of docs/."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


@dataclass
class Block:
    """One fenced code block of a page."""

    page: Path
    line: int
    lang: str
    code: str
    skip: str | None  # why it is not run
    prints: str | None  # the output it claims, if any

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    """The fenced blocks of ``page`` in order, with their skip marks and claimed outputs."""
    text = page.read_text(encoding="utf-8")
    found = list(FENCE.finditer(text))
    out = []
    for i, m in enumerate(found):
        before = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        skip = SKIP.search(before)
        indent = len(m.group("indent"))
        code = "\n".join(ln[indent:] for ln in m.group("code").split("\n"))
        prints = None
        if i + 1 < len(found) and found[i + 1].group("lang") == "text":
            between = text[m.end() : found[i + 1].start()].strip("\n")
            if between and "\n" not in between.strip() and PRINTS.match(between.strip()):
                nxt = found[i + 1]
                prints = "\n".join(
                    ln[len(nxt.group("indent")) :] for ln in nxt.group("code").split("\n")
                )
        out.append(
            Block(
                page=page,
                line=text.count("\n", 0, m.start()) + 1,
                lang=m.group("lang"),
                code=code,
                skip=skip.group("why") if skip else None,
                prints=prints,
            )
        )
    return out


def prose(text: str) -> str:
    """``text`` without its fenced blocks and inline code."""
    text = FENCE.sub("", text)
    return re.sub(r"`[^`\n]*`", "", text)


# ---------------------------------------------------------------- anchors and links


def _plain(heading: str) -> str:
    """A heading as GitHub renders it to text: links to their text, no code marks."""
    heading = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)
    return heading.replace("`", "")


def slug(heading: str) -> str:
    """GitHub's anchor of a heading (github-slugger): lower case; letters, marks, digits,
    ``_``, ``-`` and spaces kept, the rest dropped; each space a ``-``."""
    keep = []
    for ch in _plain(heading).strip().lower():
        cat = unicodedata.category(ch)
        if ch in " -_" or cat[0] in "LMN" or cat == "Pc":
            keep.append(ch)
    return "".join(keep).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    """Every anchor of a page: its headings' (GitHub numbers repeats -1, -2, ...) and ids."""
    text = FENCE.sub("", page.read_text(encoding="utf-8"))
    seen: dict[str, int] = {}
    out = set()
    for m in re.finditer(r"^#{1,6}\s+(.+?)\s*#*\s*$", text, re.M):
        base = slug(m.group(1))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    out.update(re.findall(r"<a (?:id|name)=\"([^\"]+)\"", text))
    return out


def links(page: Path) -> list[tuple[int, str]]:
    """(line, target) of every Markdown link and image of a page's prose."""
    text = page.read_text(encoding="utf-8")
    spans = [(m.start(), m.end()) for m in FENCE.finditer(text)]
    out = []
    for m in re.finditer(r"!?\[(?:[^\[\]]|`[^`]*`)*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)", text):
        if any(a <= m.start() < b for a, b in spans):
            continue
        out.append((text.count("\n", 0, m.start()) + 1, m.group(1)))
    return out


def broken_links(page: Path) -> list[str]:
    """The links of ``page`` that do not resolve: a missing file, or an anchor it lacks."""
    bad = []
    for line, target in links(page):
        if re.match(r"^[a-z]+:", target):  # http:, https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        where = f"{page.relative_to(ROOT)}:{line}: {target}"
        if not dest.exists():
            bad.append(f"{where}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"{where}: no heading with anchor #{anchor}")
    return bad


# ---------------------------------------------------------------- claimed output


def _line_pattern(claimed: str) -> re.Pattern:
    parts = []
    for piece in re.split(r"(\.\.\.|…|" + NUMBER.pattern + r"|\s+)", claimed.strip()):
        if not piece:
            continue
        if piece in ("...", "…"):
            parts.append(".*?")
        elif piece.isspace():
            parts.append(r"\s+")
        elif NUMBER.fullmatch(piece):
            parts.append(f"({NUMBER.pattern})")
        else:
            parts.append(re.escape(piece))
    return re.compile("".join(parts))


def _numbers_agree(claimed: str, actual: tuple) -> bool:
    wanted = [float(x) for x in NUMBER.findall(claimed.strip())]
    return all(
        abs(float(a) - w) <= 1e-3 * max(abs(w), abs(float(a))) + 1e-12
        for w, a in zip(wanted, actual, strict=True)
    )


def missing_lines(claimed: str, printed: str) -> list[str]:
    """The lines of ``claimed`` not found in ``printed`` in order ([] when it matches)."""
    actual = [ln.strip() for ln in printed.splitlines()]
    i = 0
    missing = []
    for line in claimed.splitlines():
        if not line.strip() or line.strip() in ("...", "…"):
            continue
        pattern = _line_pattern(line)
        for j in range(i, len(actual)):
            m = pattern.fullmatch(actual[j])
            if m and _numbers_agree(line.replace("...", " ").replace("…", " "), m.groups()):
                i = j + 1
                break
        else:
            missing.append(line)
    return missing
