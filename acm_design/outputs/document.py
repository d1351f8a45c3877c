"""A small document model rendered to Markdown and to one self-contained HTML file.

The report is built once as a list of blocks (headings, paragraphs, bullet
lists, tables, figures) and rendered twice, so the Markdown and the HTML say
the same thing.  The HTML embeds every figure as a ``data:`` URI, carries its
styles inline and has a table of contents: it reads offline and refers to no
other file.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field
from pathlib import Path

CSS = """
body { font-family: -apple-system, "Segoe UI", Roboto, Helvetica, Arial, sans-serif;
       max-width: 1000px; margin: 2em auto; padding: 0 1.2em; color: #1d2733; line-height: 1.5; }
h1 { border-bottom: 3px solid #2f6690; padding-bottom: .3em; }
h2 { border-bottom: 1px solid #c9d6e3; padding-bottom: .2em; margin-top: 2em; color: #2f6690; }
h3 { color: #3a7ca5; }
table { border-collapse: collapse; margin: 1em 0; font-size: .9em; }
th, td { border: 1px solid #c9d6e3; padding: .3em .6em; text-align: right; }
th { background: #e8f0f7; }
td:first-child, th:first-child { text-align: left; }
tr:nth-child(even) td { background: #f6f9fc; }
figure { margin: 1.5em 0; text-align: center; }
figure img { max-width: 100%; border: 1px solid #e0e6ed; }
figcaption { font-size: .9em; color: #52606d; margin-top: .4em; }
nav.toc { background: #f6f9fc; border: 1px solid #c9d6e3; padding: .6em 1.2em; }
nav.toc ul { margin: .2em 0; }
code { background: #eef2f6; padding: 0 .25em; border-radius: 3px; }
.pass { color: #1b7f3b; font-weight: bold; } .fail { color: #b42318; font-weight: bold; }
"""


@dataclass
class Document:
    """Blocks of a report, in order."""

    title: str
    blocks: list = field(default_factory=list)

    def heading(self, text: str, level: int = 2) -> None:
        """A section heading (level 2) or subsection (level 3)."""
        self.blocks.append(("heading", level, text))

    def paragraph(self, text: str) -> None:
        """A paragraph; `code` in backticks and **bold** are kept."""
        self.blocks.append(("paragraph", text))

    def bullets(self, items: list[str]) -> None:
        """A bullet list."""
        self.blocks.append(("bullets", list(items)))

    def table(self, header: list[str], rows: list[list[str]], caption: str | None = None) -> None:
        """A table of already-formatted cells."""
        self.blocks.append(("table", list(header), [list(r) for r in rows], caption))

    def figure(self, path: Path, caption: str) -> None:
        """A PNG figure (referenced by file name in Markdown, embedded in HTML)."""
        self.blocks.append(("figure", Path(path), caption))

    # --------------------------------------------------------------- Markdown
    def to_markdown(self) -> str:
        """The document as GitHub-flavoured Markdown."""
        out = [f"# {self.title}", ""]
        for block in self.blocks:
            kind = block[0]
            if kind == "heading":
                out += [f"{'#' * block[1]} {block[2]}", ""]
            elif kind == "paragraph":
                out += [block[1], ""]
            elif kind == "bullets":
                out += [f"- {item}" for item in block[1]] + [""]
            elif kind == "table":
                _, header, rows, caption = block
                if caption:
                    out += [f"*{caption}*", ""]
                out.append("| " + " | ".join(_md_cell(h) for h in header) + " |")
                out.append("|" + "|".join("---" for _ in header) + "|")
                out += ["| " + " | ".join(_md_cell(c) for c in r) + " |" for r in rows]
                out.append("")
            elif kind == "figure":
                _, path, caption = block
                out += [f"![{caption}]({path.name})", "", f"*{caption}*", ""]
        return "\n".join(out).rstrip() + "\n"

    # ------------------------------------------------------------------- HTML
    def to_html(self) -> str:
        """One self-contained HTML page (figures embedded, styles inline, TOC)."""
        body, toc = [], []
        for block in self.blocks:
            kind = block[0]
            if kind == "heading":
                level, text = block[1], block[2]
                anchor = _slug(text)
                if level == 2:
                    toc.append(f'<li><a href="#{anchor}">{html.escape(text)}</a></li>')
                body.append(f'<h{level} id="{anchor}">{html.escape(text)}</h{level}>')
            elif kind == "paragraph":
                body.append(f"<p>{_inline(block[1])}</p>")
            elif kind == "bullets":
                items = "".join(f"<li>{_inline(i)}</li>" for i in block[1])
                body.append(f"<ul>{items}</ul>")
            elif kind == "table":
                _, header, rows, caption = block
                cap = f"<caption>{_inline(caption)}</caption>" if caption else ""
                head = "".join(f"<th>{_inline(h)}</th>" for h in header)
                trs = "".join(
                    "<tr>" + "".join(f"<td>{_cell(c)}</td>" for c in r) + "</tr>" for r in rows
                )
                body.append(
                    f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{trs}</tbody></table>"
                )
            elif kind == "figure":
                _, path, caption = block
                data = base64.b64encode(path.read_bytes()).decode("ascii")
                body.append(
                    f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
                    f"<figcaption>{_inline(caption)}</figcaption></figure>"
                )
        nav = f'<nav class="toc"><strong>Contents</strong><ul>{"".join(toc)}</ul></nav>'
        return (
            '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f"<title>{html.escape(self.title)}</title><style>{CSS}</style></head>"
            f"<body><h1>{html.escape(self.title)}</h1>{nav}{''.join(body)}</body></html>\n"
        )


def _md_cell(text: str) -> str:
    """A Markdown table cell: a literal | would end the cell."""
    return text.replace("|", "\\|")


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def _inline(text: str) -> str:
    """Escape HTML, then render `code` and **bold**."""
    out = html.escape(text)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)


def _cell(text: str) -> str:
    if text == "PASS":
        return '<span class="pass">PASS</span>'
    if text == "FAIL":
        return '<span class="fail">FAIL</span>'
    return _inline(text)
