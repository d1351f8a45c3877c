"""studies/bench.py: the roboticstoolbox baseline cross-checks the compiled loop; skip path; JSON.

Speed is measured by ``acm-design bench``, never asserted here: these tests run
the bench machinery in a reduced mode (a short horizon on CasADi's VM, a few
steps of the roboticstoolbox loop).
"""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from acm_design.cli import main
from acm_design.model.robot import load_model
from acm_design.outputs import bench_text
from acm_design.simulation.closed_loop import LoopLayout, chunk_function
from acm_design.simulation.simulate import Simulator
from acm_design.studies import bench, bench_pinocchio, bench_rtb, bench_scaling, bench_timing
from acm_design.studies.bench_startup import step_instructions
from acm_design.studies.bench_textbook import textbook_step

STEPS = 40  # 20 ms: P_e has grown to about 0.5 mm
REDUCED = {
    "repeats": 1,
    "rtb_steps": 5,
    "methods": ["ACM"],
    "horizon": 0.05,
    "compile": False,
    "explorer_moves": 1,
    "montecarlo_samples": 0,
    "scaling": None,  # its own tests below
}
#: the scaling study on the Panda with 1 and 2 driven joints only
SMALL = bench_scaling.ScalingPlan(joints=(1, 2), shipped=())


def _no_constants(name):
    raise AssertionError(f"JSON holds {name}")


def _parse(text: str) -> dict:
    return json.loads(text, parse_constant=_no_constants)


@pytest.fixture
def no_rtb(monkeypatch):
    """``import roboticstoolbox`` raises ImportError, as if it were not installed."""
    monkeypatch.setitem(sys.modules, "roboticstoolbox", None)


@pytest.fixture
def reduced_cli(monkeypatch):
    """``acm-design bench`` runs :data:`REDUCED` whatever its options."""
    original = bench.run_bench

    def quick(repeats=1, progress=None, probes=None, **_):  # the command's probes passed on
        return original(**{**REDUCED, "repeats": repeats}, probes=probes)

    monkeypatch.setattr(bench, "run_bench", quick)


def test_rtb_loop_agrees_with_the_compiled_simulator():
    """An independent implementation (NumPy law, rtb dynamics, hand-written RK4): same P_e."""
    pytest.importorskip("roboticstoolbox")
    sim = Simulator()
    exp = sim.suite.get(bench.EXPERIMENT)  # (bench_timing.EXPERIMENT, as bench uses it)
    payload = sim.models(exp)[0].payload_mass
    assert payload == 5.0
    ours = bench_rtb.rtb_closed_loop(sim.spec(exp), sim.trajectory, payload, STEPS)
    res = sim.run(exp)
    assert res.signals["t"][0][STEPS] == pytest.approx(STEPS * sim.settings.step)
    compiled = res.signals["hand_error"][0][: STEPS + 1]
    assert compiled[-1] > 0.1  # mm: a real comparison, not of zeros
    assert np.abs(ours - compiled).max() < 1e-6  # mm (measured ~1e-13)


def test_reduced_bench_json_has_no_nan(capsys, reduced_cli):
    pytest.importorskip("roboticstoolbox")
    assert main(["bench", "--repeats", "1", "--json"]) == 0
    r = _parse(capsys.readouterr().out)
    assert r["rtb"]["skipped"] is None
    assert r["rtb"]["steps_measured"] == 5 and r["rtb"]["steps_total"] == 100
    assert r["agreement"]["compiled_vs_rtb_max_abs_mm"] < 1e-6
    assert r["agreement"]["compiled_vs_vm_max_abs_mm"] == 0.0
    assert r["ratios"]["rtb_vs_compiled"] > 0
    assert r["compiled"] is False  # compile=False: on the VM, which the text says loudly
    assert [m["method"] for m in r["methods"]] == ["ACM"]
    e = r["explorer"]  # one slider move timed: analysis + runs, and the redraw
    assert e["moves"] == 1 and e["update_median_s"] > 0 and e["redraw_median_s"] > 0
    assert r["methods"][0]["c_kB"] > 10 and r["methods"][0]["compile_s"] is None
    text = bench_text.format_bench(r)
    assert "NOT COMPILED" in text and "measured on 5 of 100 steps" in text
    load = r["machine"]["load_before"]  # the machine's load is printed beside its figures
    assert load is None or (load >= 0 and f"load average {load:g} before" in text)


def test_without_roboticstoolbox_the_baseline_is_skipped(capsys, no_rtb, reduced_cli):
    assert bench_rtb.import_rtb() == (None, bench_rtb.RTB_MISSING)
    with pytest.raises(ImportError, match="pip install roboticstoolbox-python"):
        bench_rtb.rtb_closed_loop(None, None, 0.0, 1)
    assert main(["bench", "--repeats", "1", "--json"]) == 0
    out = capsys.readouterr()
    assert "Traceback" not in out.out + out.err
    r = _parse(out.out)
    assert (
        "roboticstoolbox loop       skipped: " + bench_rtb.RTB_MISSING in bench_text.format_bench(r)
    )
    assert r["rtb"]["skipped"] == bench_rtb.RTB_MISSING
    assert r["rtb"]["scaled_s"] is None and r["rtb"]["per_step_s"] is None
    assert r["ratios"]["rtb_vs_compiled"] is None
    assert r["agreement"]["compiled_vs_rtb_max_abs_mm"] is None
    assert r["targets"]["rtb/compiled>=100"] is None
    assert r["vm_s"] > 0 and r["compiled_s"] > 0  # compiled and VM still measured


def test_the_textbook_step_computes_the_closed_loop_s_next_state():
    """The baseline bench counts is the same closed loop: equal next states from equal inputs.

    The closed loop's plain step (lumped parameters per chunk, one reference
    per distinct stage time) and the textbook step (everything at every stage)
    must agree to round-off, or the instruction ratio compares two different
    computations.
    """
    sim = Simulator(compile=False)
    spec = sim.spec("ACM/LP")
    ctrl, traj = spec.controller, sim.trajectory.function()
    lay = LoopLayout(ctrl)
    x0 = lay.state.pack(spec.initial_state) + 1e-3  # off the rest state: every term works
    loop = chunk_function(ctrl, sim.trajectory.key(), 1)
    common = {"h": 5e-4, "p_true": spec.p_true, "friction": spec.friction_input}
    common |= {"p_nom": spec.p_nom, "params": lay.parameters.pack(spec.parameters)}
    ours = loop(
        acc=np.r_[0.0, x0],
        delayed=np.zeros(lay.n_delayed),
        live=1.0,
        t0=0.3,
        delay=0.0,
        mode=0.0,
        **common,
    )["acc_next"]
    theirs = textbook_step(ctrl, traj)(x=x0, t=0.3, **common)["x_next"]
    np.testing.assert_allclose(np.ravel(ours)[1:], np.ravel(theirs), rtol=1e-12, atol=1e-12)


def test_one_rk4_step_is_below_the_textbook_step():
    """The closed loop's step against the textbook step built in the same run.

    A structural budget (a deterministic count of the expanded graph, not a
    timing): the ACM's state update at most 0.75x the textbook's, every
    method's below it.
    """
    sim = Simulator(compile=False)
    for method in sim.suite.methods:
        counts = step_instructions(sim, method)["state_update"]
        assert counts["closed_loop"] < counts["textbook"], (method, counts)
    assert step_instructions(sim)["state_update"]["ratio"] <= 0.75


def test_every_section_of_a_full_bench_is_formatted(capsys, reduced_cli):
    """The sections a reduced bench leaves out (compiled-only, Monte Carlo) format too.

    Their figures here are made up in the shape ``run_bench`` returns (a too
    short study has no rate: ``runs_per_second`` None); only the text is tested.
    """
    assert main(["bench", "--repeats", "1", "--json"]) == 0
    r = _parse(capsys.readouterr().out)
    study = {"seconds_per_run": 0.0044, "runs_per_second": None, "single_run_after_s": 0.008}
    r.update(
        exported_c={
            "method": "ACM",
            "rate_hz": 1000.0,
            "step_us_mean": 0.3,
            "step_us_max": 18.8,
            "budget_used": 0.0003,
        },
        native={"run_s": 0.0088, "relative": 1.12, "max_abs_dpe_mm": 3e-13, "max_rel_dpe": 3e-13},
        startup={
            "table": {"command": "table", "median_s": 0.58, "runs": 3},
            "help": {"command": "--help", "skipped": "exit status 1"},
        },
        report={
            "cold": {"wall_s": 28.1, "compute_s": 19.0, "figures_s": 4.1, "compiled_ahead": 17},
            "warm": {"skipped": "exit status 2"},
        },
        montecarlo={
            "batch": {
                "batch": 100,
                "sequential_s": 0.016,
                "batch_s": {"1": 0.0068, "2": 0.0034},
                "speedup": {"1": 2.4, "2": 4.8},
            },
            "samples": 1000,
            "single_run_s": 0.0079,
            "local": {**study, "relative_to_single_run": 0.55},
            "dask": {"skipped": "Dask missing"},
            "interleaved": {
                "ratio": 0.5,
                "seconds_per_run": 0.0068,
                "single_run_s": 0.0136,
                "fixed_s": 0.05,
                "rounds": 10,
                "samples": [100, 300],
                "spread": [0.36, 0.8],
            },
            "profile": {
                "seconds": 2.5,
                "samples": 1000,
                "top": [{"function": "batch.py:12(run)", "own_s": 1.2, "share": 0.48}],
            },
        },
    )
    text = bench_text.format_bench(r)
    for part in (
        "exported C step (ACM)",
        "-march=native build",
        "cold `acm-design table`",
        "skipped: exit status 1",
        "report (cold)",
        "17 libraries compiled beside the computations",
        "report (warm)              skipped: exit status 2",
        "where a 1000-sample local study's 2.50 s go",
        " 48.0%   1.200 s  batch.py:12(run)",
        "Monte Carlo (local)           4.40 ms per run (-- runs/s",
        "Monte Carlo (dask)        skipped: Dask missing",
        "interleaved: 10 rounds of a 100- and a 300-sample study",
        "the fixed start-up of 0.05 s left out) 0.50x a single run",
    ):
        assert part in text, part


@pytest.mark.parametrize(
    "name,locked",
    [
        ("puma560", None),  # standard DH, joints 4-6 frozen, armature on
        ("puma560_6dof", None),
        ("ur5", None),
        ("panda", None),
        ("panda", {"panda_joint7": 0.5, "panda_joint6": 1.2}),  # locked beyond the file's
    ],
)
def test_pinocchio_model_is_the_same_arm(name, locked):
    """Pinocchio's aba and rnea equal D^-1 (tau - N) and D qdd + N to 1e-9 (what is timed)."""
    pin = pytest.importorskip("pinocchio")
    ours = load_model(name, locked=locked)
    theirs = bench_pinocchio.pinocchio_arm(pin, ours, locked)
    assert theirs.nv == ours.n
    agree = bench_pinocchio.agreement(pin, theirs, ours)
    assert agree["agrees"] and agree["forward"] < 1e-9 and agree["inverse"] < 1e-9, agree


def test_scaling_study_rows():
    """The study's structure on 1 and 2 joints (VM, 50 ms): rows, agreement, counts, text."""
    pytest.importorskip("pinocchio")
    r = bench_scaling.scaling_figures(SMALL, repeats=1, horizon=0.05, compile=False)
    assert [row["n"] for row in r["rows"]] == [1, 2]
    assert [row["arm"] for row in r["rows"]] == ["panda 1", "panda 1-2"]
    for row in r["rows"]:
        pin = row["pinocchio"]
        assert pin["skipped"] is None and pin["agreement"]["agrees"], pin
        assert max(pin["agreement"]["forward"], pin["agreement"]["inverse"]) < 1e-9
        assert pin["rhs_s"] > 0 and row["ratio"] > 0 and row["rhs_us"] > 0
        assert row["compiled"] is False and row["c_kB"] > 10 and not row["target"]
    one, two = r["rows"]
    for key in ("forward_dynamics_instructions", "inverse_dynamics_instructions"):
        assert 0 < one[key] < two[key], key
    assert one["step_instructions"]["plain"] < two["step_instructions"]["plain"]
    assert r["steps"] == 100 and r["targets_not_slower"] is None  # no shipped arm measured
    text = bench_text.format_scaling({"scaling": r, "machine": bench_timing.machine(None, None)})
    assert "panda 1-2" in text and "symbolic solve" in text and "not measured" in text
    json.dumps(r, allow_nan=False)


def test_family_arm_locks_the_rest_at_the_reference_start(tmp_path):
    arm = bench_scaling.family_arm(2, tmp_path)
    model = arm.design.true_arm()
    assert model.n == 2 and arm.locked["panda_joint4"] == pytest.approx(np.radians(-135))
    assert set(arm.locked) == {f"panda_joint{j}" for j in range(3, 8)}
    full = bench_scaling.family_arm(load_model("panda").n, tmp_path)
    assert full.target and full.locked == {} and full.label == "panda"


def test_without_pinocchio_its_figures_are_skipped(monkeypatch):
    monkeypatch.setitem(sys.modules, "pinocchio", None)
    plan = bench_scaling.ScalingPlan(joints=(1,), shipped=())
    r = bench_scaling.scaling_figures(plan, repeats=1, horizon=0.01, compile=False)
    assert r["pinocchio"] == {"version": None, "skipped": bench_pinocchio.PINOCCHIO_MISSING}
    row = r["rows"][0]
    assert (
        row["pinocchio"] == {"skipped": bench_pinocchio.PINOCCHIO_MISSING} and row["ratio"] is None
    )
    text = bench_text.format_scaling({"scaling": r, "machine": bench_timing.machine(None, None)})
    assert "Pinocchio skipped: " + bench_pinocchio.PINOCCHIO_MISSING in text


def test_scaling_only_command(capsys, monkeypatch):
    """``bench --scaling-only --json``: the study's document alone (here one joint)."""
    small = bench_scaling.ScalingPlan(joints=(1,), shipped=())
    original = bench_scaling.scaling_document
    monkeypatch.setattr(bench_scaling, "scaling_document", lambda **kw: original(**kw, plan=small))
    assert main(["bench", "--scaling-only", "--repeats", "1", "--json"]) == 0
    r = _parse(capsys.readouterr().out)
    assert set(r) == {"scaling", "machine"} and r["scaling"]["rows"][0]["n"] == 1
    assert r["machine"]["cpus"] >= 1
