"""analysis.py and `acm-design analyze`: the assembled checks and their errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from acm_design.analysis import analyze, format_text
from acm_design.analysis.checks import AnalysisDocument
from acm_design.analysis.checks_text import format_stages
from acm_design.analysis.design import load_design
from acm_design.analysis.environments import UncertaintyStore
from acm_design.cli import main
from acm_design.errors import InputError


@pytest.fixture(scope="module")
def paper():
    return analyze(load_design(search_samples=3000))


def test_paper_design_passes_every_check(paper):
    checks = paper.checks()
    assert all(ok for _, _, ok, _ in checks), [c for c in checks if not c[2]]
    refs = {c[0] for c in checks}
    assert {
        "Assumption 2.1",
        "Theorem 3.1",
        "(2.5)",
        "Assumption 3.1",
        "Remark 3.4",
        "Remark 3.5",
    } <= refs


def test_paper_design_numbers(paper):
    assert paper.lyapunov.residual < 1e-9
    assert paper.theorem_3_1 is True
    u, b = paper.uncertainty, paper.bounds
    assert 0.4 < u.c < 0.5  # 5 kg payload + rounding: ||D^-1 dD|| about 0.54
    assert not b.simplified  # lambda_m(P^-1 Q) ~ 0.099 < lambda = 1
    assert b.mu == pytest.approx(0.5 * paper.lyapunov.lambda_min_PinvQ)
    assert b.d2 >= np.linalg.norm(u.theta)


def test_json_keys_stable(capsys):
    assert main(["analyze", "--search-samples", "500", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == {
        "design",
        "poles",
        "theorem_3_1",
        "lyapunov",
        "uncertainty",
        "theorem_2_1",
        "remark_3_4",
        "remark_3_5",
        "checks",
        "passed",
        "status",
        "stages",  # the command's: the wall time of each stage (not the document's)
    }
    assert data["passed"] is True and data["status"] == "all checks pass"
    assert len(data["poles"]["values"]) == 9
    assert set(data["theorem_2_1"]) >= {"mu", "eps_bar", "d0", "d1", "d2"}
    assert set(data["uncertainty"]["worst"]) == {
        "DinvdD",
        "Dinv_min",
        "Dinv_max",
        "b3",
        "b4",
        "lemma_3_1",
    }
    assert all(c["passed"] for c in data["checks"])


def test_text_output(paper):
    text = format_text(paper)
    for needle in (
        "Poles of A (3.17)",
        "Lyapunov equation (2.5)",
        "Theorem 2.1",
        "Remark 3.4",
        "[PASS] Assumption 2.1",
        "does not state Q",
        "search is 2-D",
    ):
        assert needle in text


def test_design_options_reach_the_analysis(capsys):
    assert (
        main(
            [
                "analyze",
                "--search-samples",
                "500",
                "--Lambda",
                "10",
                "--gamma",
                "50",
                "--L",
                "100",
                "--eps",
                "1",
                "--leakage",
                "2.5",
                "--json",
            ]
        )
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert data["design"]["gains"]["Kp"] == "100 I" and data["design"]["gains"]["Kv"] == "20 I"
    assert data["theorem_2_1"]["l_min"] == 100.0


def test_the_document_comes_back_from_json_text(paper):
    """AnalysisDocument at the edge: to_json() is the documented dict, from_json() reads it
    back through real JSON text, and a wrong document is a one-line InputError."""
    doc = paper.to_document()
    assert list(doc.to_json()) == [
        "design",
        "poles",
        "theorem_3_1",
        "lyapunov",
        "uncertainty",
        "theorem_2_1",
        "passed",
        "status",
        "remark_3_4",
        "remark_3_5",
        "checks",
    ]
    text = json.dumps(paper.to_json(), allow_nan=False)
    again = AnalysisDocument.from_json(json.loads(text), "analysis.json")
    assert again == doc and again.to_json() == paper.to_json()
    assert json.dumps(again.to_json(), allow_nan=False) == text
    with pytest.raises(InputError, match=r"^analysis\.json: not a AnalysisDocument document "):
        AnalysisDocument.from_json({**json.loads(text), "extra": 1}, "analysis.json")
    missing = {k: v for k, v in json.loads(text).items() if k != "checks"}
    with pytest.raises(InputError, match="missing key.s. checks"):
        AnalysisDocument.from_json(missing)
    with pytest.raises(InputError, match="expected a JSON object, not list"):
        AnalysisDocument.from_json([])


def test_analyze_json_is_the_document(capsys, paper):
    """``analyze --json`` prints exactly the analysis's document."""
    assert main(["analyze", "--search-samples", "3000", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert [s["key"] for s in printed.pop("stages")] == [s.key for s in paper.stages]
    assert printed == paper.to_json()
    assert AnalysisDocument.from_json(printed) == paper.to_document()


def test_a_failing_analysis_document_comes_back(capsys):
    """A design that fails (sections not computed: null) round-trips as well."""
    assert main(["analyze", "--search-samples", "500", "--kv", "-1", "--json"]) == 1
    printed = json.loads(capsys.readouterr().out)
    assert printed.pop("stages")[0]["key"] == "error_system"
    doc = AnalysisDocument.from_json(printed)
    assert doc.passed is False and doc.lyapunov is None and doc.theorem_2_1 is None
    assert doc.to_json() == printed


#: the analysis' stages in order (those of the uncertainty constants one level down)
STAGE_KEYS = [
    ("error_system", 0),
    ("lyapunov", 0),
    ("models", 0),
    ("box", 0),
    ("uncertainty", 0),
    ("uncertainty_expressions", 1),
    ("uncertainty_joints", 1),
    ("uncertainty_sampling", 1),
    ("uncertainty_refinement", 1),
    *((f"refine_{k}", 2) for k in ("DinvdD", "Dinv_max", "Dinv_min", "b3", "b4", "lemma_3_1")),
    ("bounds", 0),
    ("remarks", 0),
]


def test_every_stage_is_timed_with_what_it_did(paper):
    """The stages' times (issue 20.6), their sample counts and what the refinement improved."""
    assert [(s.key, s.depth) for s in paper.stages] == STAGE_KEYS
    by_key = {s.key: s for s in paper.stages}
    assert all(s.seconds >= 0 for s in paper.stages)
    assert by_key["uncertainty_sampling"].detail == "3000 samples of the 2-D box, 6 worst cases"
    assert by_key["uncertainty_joints"].detail == "2 of 3 searched (q1 held)"
    assert by_key["box"].detail == "trajectory, margin 5 deg"
    parts = sum(s.seconds for s in paper.stages if s.depth == 1)
    assert parts <= by_key["uncertainty"].seconds
    refined = [s for s in paper.stages if s.depth == 2]
    worst = paper.uncertainty.worst
    for s in refined:  # each says what IPOPT made of its best sample
        w = worst[s.key.removeprefix("refine_")]
        assert ("refined to" in s.detail) == w.refined, (s, w)
    better = sum(w.refined for w in worst.values())
    assert by_key["uncertainty_refinement"].detail.endswith(f"{better} of 6")
    assert "stages" not in paper.to_json() and "stages" not in json.dumps(paper.to_json())
    text = format_stages(paper)
    assert (
        "global sampling" in text
        and "3000 samples" in text
        and text.splitlines()[-1].split()[0] == "total"
    )


def test_kept_constants_are_not_timed_again():
    """A second analysis from the same store reuses the constants and says so."""
    store = UncertaintyStore()
    design = load_design(search_samples=300, refine_starts=1)
    first = analyze(design, store=store)
    again = analyze(design, store=store)
    assert again.uncertainty is first.uncertainty
    stage = next(s for s in again.stages if s.key == "uncertainty")
    assert stage.detail == "kept from an earlier computation"
    assert not any(s.key.startswith("refine_") for s in again.stages)
    assert first.to_json() == again.to_json()  # the stages never enter the document


def test_search_box_of_a_prismatic_joint_in_mm_and_inside_its_limits(tmp_path):
    """The trajectory box: a prismatic joint widened by box_margin_deg millimetres, and no
    joint beyond the limits its URDF gives."""
    import textwrap

    from acm_design import load_model
    from acm_design.analysis.environments import search_box
    from acm_design.model.piecewise import via_points

    path = tmp_path / "two.urdf"
    path.write_text(
        textwrap.dedent("""\
        <robot name="two">
          <link name="base"/>
          <joint name="turn" type="revolute">
            <parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
            <limit lower="-1" upper="0.5" effort="100" velocity="5"/>
          </joint>
          <link name="l1"><inertial><mass value="1"/>
            <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
          <joint name="slide" type="prismatic">
            <parent link="l1"/><child link="l2"/><axis xyz="1 0 0"/>
            <limit lower="0" upper="0.3" effort="100" velocity="2"/>
          </joint>
          <link name="l2"><inertial><mass value="1"/>
            <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
        </robot>
        """)
    )
    model = load_model(path)
    reference = via_points([0.0, 1.0], [[0.0, 0.1], [0.48, 0.2]], "quintic")
    settings = load_design().settings  # box "trajectory", 5 deg
    box = search_box(settings, reference, model)
    margin = np.radians(settings.box_margin_deg)
    np.testing.assert_allclose(box[0], [-margin, 0.5])  # clipped at the upper limit
    np.testing.assert_allclose(box[1], [0.1 - 0.005, 0.2 + 0.005])  # 5 mm
