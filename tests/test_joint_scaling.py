"""joint_scaling: the counts against the paper and the arm files, the verdict following its
numbers, a diverged run, a short run on the VM, the command and the report's section."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import tomllib

from acm_design.cli import main
from acm_design.model.dynamics import regressor_functions
from acm_design.outputs.document import Document
from acm_design.outputs.joint_scaling import (
    FULL_TABLE,
    format_joint_scaling,
    joint_scaling_section,
    verdict,
)
from acm_design.simulation.runspec import SimSettings
from acm_design.simulation.simulate import Simulator
from acm_design.studies.joint_scaling import (
    PAPERS,
    JointScaling,
    default_designs,
    findings,
    grows,
    joint_scaling,
    load_named,
    parse_designs,
    regressor_size,
)

#: Lemma 3.2 and (3.21): "Letting p = 3" -- theta and phi have three entries, whatever the arm
PAPERS_P = 3
#: Slotine and Li: per rigid body its mass, first moment (3) and inertia about its frame (6)
PER_BODY = 1 + 3 + 6


@pytest.fixture(scope="module")
def counts():
    """The counts of every reference arm (nothing simulated)."""
    return joint_scaling(counts_only=True)


def bodies_in_file(model_file) -> int:
    """The rigid bodies of an arm, counted from its files: the ``[[link]]`` tables of a DH
    file (or of the file it is ``base``d on); in a URDF the joints that move (revolute,
    continuous, prismatic) and are not locked (a locked or fixed joint merges its child
    into the parent body)."""
    data = tomllib.loads(model_file.read_text(encoding="utf-8"))
    if "urdf" not in data:
        if "link" not in data:
            return bodies_in_file(model_file.parent / f"{data['base']}.toml")
        return len(data["link"])
    root = ET.parse(model_file.parent / data["urdf"]).getroot()
    moving = [j for j in root.findall("joint") if j.get("type") != "fixed"]
    return len(moving) - len(data.get("joints", {}).get("locked", {}))


def test_the_reference_arms_are_the_paper_s_and_every_shipped_design(counts):
    designs = [a["design"] for a in counts.arms]
    assert sorted(designs) == sorted(default_designs())
    assert PAPERS in designs and len(designs) == 4
    ns = [a["n"] for a in counts.arms]
    assert ns == sorted(ns) and len(set(ns)) > 1  # ordered by n, several joint counts


def test_the_acm_estimates_the_paper_s_p_on_every_arm(counts):
    for a in counts.arms:
        acm = a["methods"][counts.proposed]
        theta0 = load_named(a["design"]).adaptive.theta0  # the experiments file's theta_hat(0)
        assert acm["estimated"] == PAPERS_P == len(theta0), a["design"]
        assert acm["states"] == a["n"] + PAPERS_P  # the filter x_f of (3.11): one per joint
    assert counts.findings["independent"][counts.proposed] is True


def test_slotine_li_estimates_ten_per_body_and_one_per_joint_as_its_regressor(counts):
    for a in counts.arms:
        model = load_named(a["design"]).true_arm()
        bodies = bodies_in_file(Path(model.arm.path))
        Y = regressor_functions(model.arm.geometry_key(), model.arm.n_params)["regressor"]
        sl = a["methods"]["SL"]
        assert a["bodies"] == bodies, a["design"]
        assert sl["estimated"] == Y.size2_out(0) == PER_BODY * bodies + a["n"], a["design"]
        assert a["ten_per_link"] == PER_BODY * a["n"]
    assert counts.findings["grows"]["SL"] is True
    assert counts.findings["independent"]["SL"] is False


def test_methods_without_estimates_estimate_nothing(counts):
    for a in counts.arms:
        assert a["methods"]["CTM"]["estimated"] == a["methods"]["CTM"]["states"] == 0
        assert a["methods"]["PID"]["estimated"] == 0
        assert a["methods"]["PID"]["states"] == a["n"]  # the ACM's filter, no theta_hat


def test_the_regressor_rank_is_a_numerical_rank():
    model = load_named(PAPERS).true_arm()
    columns, rank = regressor_size(model)
    Y = regressor_functions(model.arm.geometry_key(), model.arm.n_params)["regressor"]
    rng = np.random.default_rng(7)  # other states, three times as many, numpy's own tolerance
    stacked = np.vstack([np.asarray(Y(*rng.uniform(-3, 3, (4, model.n)))) for _ in range(200)])
    assert rank == np.linalg.matrix_rank(stacked)
    assert 0 < rank < columns  # the locked wrist's parameters are not all identifiable


@pytest.mark.parametrize(
    ("ns", "values", "expected"),
    [
        ([3, 6, 6, 7], [1, 2, 1.5, 3], True),
        ([3, 6, 6, 7], [1, 2, 0.5, 3], False),  # smaller at n = 6 than at n = 3
        ([3, 6, 6, 7], [3, 3, 3, 3], False),  # constant
        ([3, 6, 6, 7], [1, 2, 3, 0.5], False),
        ([6, 6], [1, 2], False),  # one joint count: nothing to compare
    ],
)
def test_grows_compares_arms_of_different_joint_counts_only(ns, values, expected):
    assert grows(ns, values) is expected


def _with(data: JointScaling, change) -> dict:
    """``data``'s document with ``change(arm_row)`` applied to every arm and its findings
    recomputed."""
    doc = data.to_json()
    for a in doc["arms"]:
        change(a)
    doc["findings"] = findings(doc["arms"], doc["proposed"], doc["methods"])
    return doc


def test_the_verdict_follows_the_counts(counts):
    text = " ".join(verdict(counts.to_json()))
    assert "confirmed. ACM estimates 3 parameters" in text
    assert "SL estimates 63" in text and "it grows with n" in text
    assert FULL_TABLE in text  # counts only: where the hand errors come from

    def acm_grows(a):
        a["methods"]["ACM"]["estimated"] = a["n"]

    changed = " ".join(verdict(_with(counts, acm_grows)))
    assert "Parameters estimated: not confirmed" in changed
    assert "independent of n" not in changed


def _measured(counts: JointScaling, errors: dict) -> dict:
    """The counts with made-up runs: ``errors`` method -> per arm max P_e (None: diverged)."""

    def add(a):
        i = [r["design"] for r in counts.arms].index(a["design"])
        for m, values in errors.items():
            run = a["methods"][m]
            run["max_pe"] = values[i]
            run["status"] = "stable" if values[i] is not None else "unstable at t = 0.4 s"

    doc = _with(counts, add)
    doc["errors_measured"] = True
    return doc


def test_the_verdict_says_when_the_acm_s_error_grows_with_n(counts):
    growing = {"ACM": [1, 2, 2, 3], "CTM": [10, 20, 20, 30], "PID": [2, 3, 3, 4], "SL": [3] * 4}
    text = " ".join(verdict(_measured(counts, growing)))
    assert "ACM's maximum error grows with n" in text
    assert "smallest of the 4 methods on 4 of 4 arms" in text
    falling = {"ACM": [3, 2, 2, 0.5], "CTM": [1, 20, 20, 30], "PID": [4, 3, 3, 4], "SL": [5] * 4}
    text = " ".join(verdict(_measured(counts, falling)))
    assert "does not grow with n" in text
    assert "on 3 of 4 arms (CTM smaller elsewhere)" in text


def test_a_diverged_run_is_reported_as_diverged(counts):
    errors = {"ACM": [1, 1, 1, 1], "CTM": [10, None, 10, 10], "PID": [2] * 4, "SL": [3] * 4}
    doc = _measured(counts, errors)
    assert doc["findings"]["diverged"] == [f"{doc['arms'][1]['design']}/CTM"]
    assert doc["findings"]["relative"]["CTM"][1] is None
    text = format_joint_scaling(doc)
    assert "unstable at t = 0.4 s" in text and "Diverged:" in text
    json.dumps(doc, allow_nan=False)
    no_acm = _measured(counts, {**errors, "ACM": [1, None, 1, 1]})
    assert no_acm["findings"]["proposed_error_grows"] is None


def test_a_diverged_simulation_keeps_its_status(monkeypatch):
    def diverged(self, experiment, **_options):
        return SimpleNamespace(status="unstable at t = 0.25 s", metrics=None)

    monkeypatch.setattr(Simulator, "run", diverged)
    result = joint_scaling([PAPERS], compile=False)
    for run in result.arms[0]["methods"].values():
        assert run == {**run, "status": "unstable at t = 0.25 s", "max_pe": None}
    assert len(result.findings["diverged"]) == len(result.methods)


def test_a_short_run_measures_the_hand_error_on_payload_and_rounded_parameters():
    settings = SimSettings(horizon=0.2)
    result = joint_scaling([PAPERS], settings=settings, compile=False)
    assert result.errors_measured and result.environment == "LP"
    sim = Simulator(design=load_named(PAPERS), settings=settings, compile=False)
    env = sim.suite.get(f"ACM/{result.environment}").environment
    assert env.payload and env.rounded and not env.delay
    for method, run in result.arms[0]["methods"].items():
        direct = sim.run(f"{method}/{result.environment}")
        assert run["status"] == "stable"
        assert run["max_pe"] == pytest.approx(np.max(direct.signals["hand_error"]), rel=1e-12)
    data = result.to_json()
    assert JointScaling.from_json(json.loads(json.dumps(data, allow_nan=False))) == result
    assert "Maximum hand error on LP" in format_joint_scaling(data)


def test_the_command_prints_the_table_and_the_verdict(capsys):
    assert main(["joint-scaling", "--counts-only", "--designs", "paper,ur5_design"]) == 0
    out = capsys.readouterr().out
    assert "ACM estimated" in out and "Verdict:" in out and "ur5" in out
    assert main(["joint-scaling", "--counts-only", "--designs", "ur5_design", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [a["arm"] for a in doc["arms"]] == ["ur5"] and not doc["errors_measured"]


@pytest.mark.parametrize(
    ("designs", "message"),
    [
        ("paper,nope", "'nope' is not paper"),
        ("paper,,ur5_design", "an empty entry"),
        ("paper,paper", "a design named twice"),
    ],
)
def test_bad_designs_are_one_line(capsys, designs, message):
    assert main(["joint-scaling", "--counts-only", "--designs", designs]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    with pytest.raises(Exception, match="--designs"):
        parse_designs(designs)


def test_the_report_section_without_the_runs_says_how_to_get_them(counts):
    doc = Document("report")
    joint_scaling_section(doc, counts.to_json())
    md = doc.to_markdown()
    assert "## Independent of the number of joints?" in md
    assert "| ACM estimated | SL estimated | 10 n |" in md
    assert "Y rank" not in md and "max P_e [mm]" not in md  # counts only: no runs shown
    assert "not measured here" in md and "acm-design joint-scaling" in md
