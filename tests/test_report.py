"""report.py: the end-to-end report, its consistency with results.json, and the committed copy."""

from __future__ import annotations

import json
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from acm_design.cli import main

ROOT = Path(__file__).parents[1]
SECTIONS = [
    "Summary",
    "Model",
    "Design",
    "Guarantees",
    "Simulations",
    "Sensitivity",
    "Assumptions and deviations",
    "Reproducibility",
]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert main(["report", "--out", str(out)]) == 0
    return out


def flatten(obj, numbers, strings):
    if isinstance(obj, dict):
        for v in obj.values():
            flatten(v, numbers, strings)
    elif isinstance(obj, list):
        for v in obj:
            flatten(v, numbers, strings)
    elif isinstance(obj, bool):
        pass
    elif isinstance(obj, (int, float)):
        numbers.add(f"{obj:.4g}")
    elif isinstance(obj, str):
        strings.append(obj)


def markdown_tables(text):
    """Cells of every Markdown table: list of (header, rows)."""
    tables, current = [], None
    for line in text.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
            if current is None:
                current = [cells, []]
                tables.append(current)
            elif not all(set(c) <= {"-"} for c in cells):
                current[1].append(cells)
        else:
            current = None
    return tables


NUMBER = re.compile(r"(?<![\w.^])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def test_every_section_is_present(report):
    md = (report / "design-report.md").read_text(encoding="utf-8")
    headings = re.findall(r"^## (.+)$", md, flags=re.M)
    assert headings == SECTIONS


def test_every_table_number_is_in_results_json(report):
    results = json.loads((report / "results.json").read_text(encoding="utf-8"))
    numbers, strings = set(), []
    flatten(results, numbers, strings)
    text_tokens = {tok for s in strings for tok in NUMBER.findall(s)}
    md = (report / "design-report.md").read_text(encoding="utf-8")
    tables = markdown_tables(md)
    assert len(tables) >= 15
    checked = 0
    for header, rows in tables:
        for row in rows:
            assert len(row) == len(header), row
            for cell in row[1:]:  # the first column holds labels
                for token in NUMBER.findall(cell):
                    assert token in numbers or token in text_tokens, (token, cell, header)
                    checked += 1
    assert checked > 300


def test_headline_numbers_are_the_simulated_ones(report):
    results = json.loads((report / "results.json").read_text(encoding="utf-8"))
    rows = {r["experiment"]: r for r in results["simulation"]["rows"]}
    md = (report / "design-report.md").read_text(encoding="utf-8")
    assert f"| {rows['ACM/L']['max_pe']:.4g} |" in md
    assert f"{rows['CTM/LPD']['pe_2']:.4g}" in md


def test_pngs_are_valid_and_not_blank(report):
    import matplotlib.image as mpimg

    results = json.loads((report / "results.json").read_text(encoding="utf-8"))
    pngs = sorted(report.glob("*.png"))
    assert len(pngs) >= 9 and sorted(p.name for p in pngs) == sorted(results["figures"])
    for png in pngs:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = mpimg.imread(png)
        assert img.shape[0] > 200 and img.shape[1] > 300
        assert np.std(img[..., :3]) > 0.02, png.name  # not a blank canvas


class _Collector(HTMLParser):
    def __init__(self):
        super().__init__()
        self.imgs, self.refs, self.ids, self.tags = [], [], [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append(tag)
        if tag == "img":
            self.imgs.append(a.get("src", ""))
        for key in ("href", "src"):
            if key in a and tag != "img":
                self.refs.append(a[key])
        if "id" in a:
            self.ids.append(a["id"])


def test_html_is_self_contained(report):
    html = (report / "design-report.html").read_text(encoding="utf-8")
    parser = _Collector()
    parser.feed(html)
    parser.close()
    assert {"html", "head", "body", "table", "nav", "style"} <= set(parser.tags)
    assert "link" not in parser.tags and "script" not in parser.tags
    assert len(parser.imgs) == len(list(report.glob("*.png")))
    assert all(src.startswith("data:image/png;base64,") for src in parser.imgs)
    assert all(ref.startswith("#") for ref in parser.refs)  # only in-page links (the TOC)
    assert all(ref[1:] in parser.ids for ref in parser.refs)
    assert "url(" not in html


def test_committed_report_matches(report):
    committed = json.loads((ROOT / "reports" / "results.json").read_text(encoding="utf-8"))
    fresh = json.loads((report / "results.json").read_text(encoding="utf-8"))
    committed.pop("run")
    fresh.pop("run")
    assert committed == fresh
    for name in fresh["figures"] + ["design-report.md", "design-report.html"]:
        assert (ROOT / "reports" / name).is_file(), name


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--eps", "-1"], "eps = -1.0: must be > 0"),
        (["--kp", "-400"], "Assumption 2.1 fails"),
        (["--format", "pdf"], "--format = 'pdf'"),
        (["--payload", "50", "--box", "joint_limits"], "Assumption 3.1 fails"),
    ],
)
def test_bad_options_fail_before_simulating(capsys, tmp_path, argv, message, monkeypatch):
    import acm_design.simulate as simulate

    def no_simulation(*_a, **_k):
        raise AssertionError("a simulation ran")

    monkeypatch.setattr(simulate.Simulator, "run", no_simulation)
    code = main(["report", "--out", str(tmp_path / "r"), *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and message in err, err
