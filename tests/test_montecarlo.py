"""Monte Carlo robustness: the batch runner, the study, its engines, statistics and errors.

Short horizons (0.3 s) and few samples keep it fast; the compiled batch
artifacts are shared across the tests (the same controller, batch size,
thread count and horizon give the same artifact).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import binomtest

from acm_design.analysis.bounds import TheoremBounds
from acm_design.errors import InputError
from acm_design.model.robot import load_model
from acm_design.outputs.montecarlo_folder import (
    load_study_folder,
    rerun_from,
    samples_csv,
    write_study,
)
from acm_design.outputs.montecarlo_plots import draw_ecdf, draw_histogram
from acm_design.simulation.batch import BatchRunner, envelope_input, run_structure
from acm_design.simulation.simulate import SimSettings, Simulator
from acm_design.studies import montecarlo_dask
from acm_design.studies.montecarlo import (
    SampleResult,
    StudyResult,
    make_context,
    rerun_sample,
    run_study,
)
from acm_design.studies.montecarlo_checks import check_function, reduced_outputs
from acm_design.studies.montecarlo_draws import sample_arm, sample_uniforms
from acm_design.studies.montecarlo_stats import clopper_pearson, method_summary, summary_document
from acm_design.studies.montecarlo_study import load_study, parse_study, study_with

HORIZON = 0.3
BATCH, THREADS = 3, 2  # one artifact for the batch test, the local engine and the CLI
ROUND_OFF = 1e-12  # relative: two builds of one graph over a 2 s run (an FMA build: 5e-15 measured)


@pytest.fixture(scope="module")
def sim():
    return Simulator(settings=SimSettings(horizon=HORIZON))


@pytest.fixture(scope="module")
def runner(sim):
    return BatchRunner(sim.trajectory, sim.toolchain, batch=BATCH, threads=THREADS)


@pytest.fixture(scope="module")
def study():
    return study_with(load_study(), samples=8, horizon=HORIZON, methods=("ACM",))


@pytest.fixture(scope="module")
def ctx(study):
    return make_context(study)


@pytest.fixture(scope="module")
def local(ctx):
    return run_study(ctx, engine="local", workers=THREADS, batch=BATCH)


# --------------------------------------------------------------------------- batch


def test_batch_metrics_equal_sequential_runs(sim, runner):
    compiled = [sim.spec("ACM/L"), sim.spec("ACM/P", friction="full"), sim.spec("ACM/LP")]
    delayed = [  # the delay history inside the graph (M = 100), on the VM (no extra compile)
        sim.spec("ACM/LPD"),
        sim.spec("ACM/LD", delay_mode="loop"),  # diverges at 0.135 s
    ]
    vm = BatchRunner(sim.trajectory, None, batch=BATCH, threads=THREADS)
    batch = runner.run(compiled) + vm.run(delayed)  # the VM's call padded
    # Two builds of one graph (the batch's and the runner's, or the VM): bit for bit with
    # the default flags; an FMA build (ACM_DESIGN_MARCH=native) contracts them differently,
    # 5e-15 relative measured -- so to ROUND_OFF, and a divergence to one step.
    for spec, got in zip(compiled + delayed, batch, strict=True):
        ref = sim.run(spec)
        if ref.unstable_at is None:
            assert got.unstable_at is None, spec.name
        else:
            assert got.unstable_at == pytest.approx(ref.unstable_at, abs=spec.settings.step)
        if ref.metrics is None:
            assert got.metrics is None
            continue
        a, b = ref.metrics, got.metrics
        assert (a.horizon, a.notes) == (b.horizon, b.notes)
        close = {"rel": ROUND_OFF, "abs": 0}
        for x, y in ((a.max_pe, b.max_pe), (a.pe_1, b.pe_1), (a.pe_2, b.pe_2)):
            assert (x is None and y is None) or y == pytest.approx(x, **close), spec.name
        assert b.tau_max == pytest.approx(a.tau_max, **close)
        for name, value in a.final_states.items():
            assert b.final_states[name] == pytest.approx(value, **close), name
        np.testing.assert_allclose(b.tau_rms, a.tau_rms, rtol=ROUND_OFF, atol=0)
    assert batch[-1].status.startswith("unstable at t = 0.135")


def test_a_batch_call_too_large_for_memory_is_refused_before_it_runs(sim, monkeypatch):
    """The work vectors of one call (the delay history of each run) count against the limit."""
    from acm_design import limits

    vm = BatchRunner(sim.trajectory, None, batch=BATCH, threads=THREADS)
    spec = sim.spec("ACM/LD")  # M = 100 steps of delay history per run
    need = vm.artifact(*run_structure(spec)).function.sz_w() * 8
    monkeypatch.setattr(limits, "MAX_BYTES", need // 2)
    calls = []
    monkeypatch.setattr(BatchRunner, "execute", staticmethod(lambda c: calls.append(c)))
    with pytest.raises(InputError, match=r"one batch call of 3 runs \(a delay of 100 steps\)"):
        vm.run([spec])
    assert calls == []


def test_batch_table_times_and_envelope_match_numpy(sim):
    """P_e(1), P_e(2) by numpy.interp's rule and the envelope count against the signals."""
    # h = 0.3 ms puts t = 1 s between grid points; 2 s is past the end
    spec = replace(sim.spec("ACM/L"), settings=SimSettings(step=0.0003, horizon=0.0003 * 3340))
    ref = sim.run(spec)
    bounds = TheoremBounds(0, 0, 0.8, 0, 0.05, 1.2, 2.0, False, None, None)
    theta = np.array([1.0, 0.5, 20.0])
    env = envelope_input(spec.controller, bounds, 0.3, theta, spec.t0)
    got = BatchRunner(sim.trajectory, None, batch=1, threads=1).run([spec], [env])[0]  # the VM
    assert got.metrics.pe_1 == pytest.approx(ref.metrics.pe_1, rel=ROUND_OFF, abs=0)
    assert got.metrics.pe_2 is None is ref.metrics.pe_2
    assert got.metrics.notes == ref.metrics.notes
    sig = ref.signals
    t = sig["t"][0]
    x = np.linalg.norm(np.vstack([sig["e"], sig["edot"], sig["xf"]]), axis=0)
    th = np.linalg.norm(sig["theta_hat"] - theta[:, None], axis=0)
    grow = np.sqrt(1 + (0.3**2 / 0.05**2 - 1) * np.exp(-2 * 0.8 * (t - t[0])))
    outside = int(np.sum((x > 1.2 * grow) | (th > 2.0 * grow)))
    assert got.envelope["violations"] == outside > 0
    assert got.envelope["theta_ratio"] == pytest.approx(np.max(th / (2.0 * grow)), rel=1e-12)


# --------------------------------------------------------------------------- samples


def test_samples_independent_of_count_and_rerunnable(study, sim):
    child = np.random.SeedSequence(study.seed).spawn(50)[7]
    u = np.random.default_rng(child).random(10)
    assert np.array_equal(sample_uniforms(study.seed, 7, 10), u)
    big = replace(study, samples=50)
    a, b = sample_arm(study, sim.model, 7), sample_arm(big, sim.model, 7)
    assert np.array_equal(a.parameters(), b.parameters()) and a.drawn(study) == b.drawn(big)
    assert not np.array_equal(a.parameters(), sample_arm(study, sim.model, 6).parameters())
    with pytest.raises(InputError, match="sample index = 8"):
        sample_arm(study, sim.model, 8)


def test_local_study_reproduces_single_runs(local, ctx):
    res = local.of("ACM")
    doc = json.loads(json.dumps(local.to_json(), allow_nan=False))  # the Python API's form
    assert [s["index"] for s in doc["samples"]] == list(range(8))
    assert doc["samples"][5]["max_pe"] == res[5].max_pe and doc["run"]["engine"] == "local"
    assert [s.index for s in res] == list(range(8))
    assert all(s.stable and s.assumptions_hold and s.envelope_held for s in res)
    alone = rerun_sample(ctx, 5, "ACM")  # the sample alone, with every step's signals
    s5 = res[5]
    assert (alone.metrics.max_pe, alone.metrics.tau_max) == (s5.max_pe, s5.tau_max)
    assert alone.metrics.pe_1 is None and s5.pe_1 is None  # past the 0.3 s horizon


#: a study result's document as StudyResult.as_dict wrote it before to_json (the same keys)
SAMPLE_KEYS = ["index", "method", "status", "unstable_at", "max_pe", "pe_1", "pe_2", "tau_max"]
SAMPLE_KEYS += ["tau_rms", "failed", "c", "assumption_3_1", "assumption_2_2", "envelope_held"]
SAMPLE_KEYS += ["envelope_ratio", "envelope_confirmed", "limited_share", "drawn"]
RUN_KEYS = ["engine", "workers", "batch", "scheduler", "seconds", "runs", "runs_per_second"]
RUN_KEYS += ["seconds_per_run", "compiler", "cflags"]


def test_a_study_result_is_its_json_document_and_reads_back_equal(local):
    """StudyResult and SampleResult at the edge: to_json() has the keys of the former
    to_json(), each sample's fields as they are (status derived); from_json() of it through
    real JSON text is the same result (the context, not in the document, given beside it)."""
    document = json.loads(json.dumps(local.to_json(), allow_nan=False))
    assert list(document) == ["samples", "run"] and list(document["run"]) == RUN_KEYS
    assert document["run"] == local.run
    for s, doc in zip(local.samples, document["samples"], strict=True):
        assert list(doc) == SAMPLE_KEYS and doc["status"] == "stable"
        assert {k: v for k, v in doc.items() if k != "status"} == {
            k: list(v) if isinstance(v, tuple) else v for k, v in vars(s).items()
        }
        assert SampleResult.from_json(doc) == s
    again = StudyResult.from_json(document, context=local.context)
    assert again == local and type(again.samples) is tuple
    assert summary_document(again) == summary_document(local)
    assert samples_csv(again) == samples_csv(local)  # the folder's files: the same
    diverged = replace(local.samples[0], unstable_at=0.105, max_pe=None, tau_max=None)
    doc = json.loads(json.dumps(diverged.to_json()))
    assert doc["status"] == "unstable at t = 0.1050 s" and doc["tau_max"] is None
    assert SampleResult.from_json(doc) == diverged


@pytest.mark.parametrize(
    "change,message",
    [
        ({"status": "stable"}, r"samples\[0\]: status 'stable' disagrees with unstable_at = 0.1"),
        ({"tau_max": None, "extra": 1}, r"samples\[0\]: not a SampleResult document \(unknown"),
        ({"unstable_at": "soon"}, r"samples\[0\]: not a SampleResult document \(Unknown format"),
    ],
)
def test_a_wrong_study_document_is_refused_in_one_line(local, change, message):
    sample = {
        **local.samples[0].to_json(),
        "unstable_at": 0.1,
        "status": "unstable at t = 0.1000 s",
    }
    document = {"samples": [{**sample, **change}], "run": {}}
    with pytest.raises(InputError, match=message):
        StudyResult.from_json(document, "mc.json")
    with pytest.raises(InputError, match=r"mc.json: not a StudyResult document \(missing key"):
        StudyResult.from_json({"samples": []}, "mc.json")


def test_dask_engine_equals_local(study):
    """50 samples: a 2-worker LocalCluster gives every sample's results of the local engine."""
    distributed = pytest.importorskip("dask.distributed")
    ctx = make_context(study_with(study, samples=50))
    local = run_study(ctx, engine="local", workers=THREADS, batch=BATCH)
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=40,
    ) as cluster:
        dask = run_study(ctx, engine="dask", batch=4, scheduler=cluster.scheduler_address)
    assert len(dask.samples) == 50
    assert dask.samples == local.samples  # another batch size, engine and thread count
    assert summary_document(dask) == summary_document(local)


def test_later_dask_studies_reuse_the_process_s_local_cluster(ctx):
    """Without a scheduler, the first Dask study starts a local cluster and the next reuses it
    (its workers keep the libraries they loaded); closing leaves none behind."""
    pytest.importorskip("dask.distributed")
    from acm_design.studies import montecarlo_dask

    try:
        first = run_study(ctx, engine="dask", workers=1, batch=4)
        client, cluster = montecarlo_dask._LOCAL_CLUSTERS[1]
        second = run_study(ctx, engine="dask", workers=1, batch=4)
        assert montecarlo_dask._LOCAL_CLUSTERS[1][0] is client and client.status == "running"
        assert second.samples == first.samples
    finally:
        montecarlo_dask.close_local_clusters()
    assert montecarlo_dask._LOCAL_CLUSTERS == {} and client.status == "closed"


def test_a_scheduler_without_workers_gives_up_in_one_line(ctx, monkeypatch):
    """No task can finish: the study stops after NO_PROGRESS_TIMEOUT, naming the cause."""
    distributed = pytest.importorskip("dask.distributed")
    from acm_design.studies import montecarlo_dask

    monkeypatch.setattr(montecarlo_dask, "NO_PROGRESS_TIMEOUT", 1.0)
    monkeypatch.setattr(montecarlo_dask, "TIMEOUT_PER_RUN", 0.25)  # x 4 samples x 1 method
    with distributed.LocalCluster(
        n_workers=0, processes=False, dashboard_address=None, silence_logs=40
    ) as cluster:
        start = time.perf_counter()
        with pytest.raises(InputError, match=r"no task finished in 2 s \(0 workers connected"):
            run_study(ctx, engine="dask", batch=4, scheduler=cluster.scheduler_address)
        assert time.perf_counter() - start < 30  # not a hang


def test_a_swallowed_interrupt_stops_the_study_and_writes_nothing(ctx, local, tmp_path):
    """Ctrl-C whose KeyboardInterrupt a library call swallowed (the signal recorded in
    errors.SIGNALLED): the study stops at its next task, and no study folder is written."""
    from acm_design import errors

    seen = []

    def progress(p):
        seen.append(p.done)
        errors.SIGNALLED.append(2)  # as the command line's SIGINT handler does

    try:
        with pytest.raises(KeyboardInterrupt):
            run_study(ctx, engine="local", workers=THREADS, batch=BATCH, progress=progress)
        assert seen == [3]  # not all 8 samples
        with pytest.raises(KeyboardInterrupt):
            write_study(local, tmp_path / "mc", figures=False)
    finally:
        errors.SIGNALLED.clear()
    assert list(tmp_path.iterdir()) == []


def test_progress_after_every_task_with_rate_and_eta(ctx):
    seen = []
    run_study(ctx, engine="local", workers=THREADS, batch=BATCH, progress=seen.append)
    assert [p.done for p in seen] == [3, 6, 8]  # 8 samples in tasks of 3
    assert all(p.total == 8 and p.rate > 0 for p in seen) and seen[-1].eta == 0
    assert seen[0].text().startswith("3/8 samples (38%), ") and " samples/s, ETA " in seen[0].text()


def test_written_folder_reruns_a_sample(local, tmp_path, capsys):
    paths = write_study(local, tmp_path / "mc", figures=False)
    doc = json.loads(paths["summary"].read_text())
    assert doc["schema"] == "acm-design-montecarlo/1"
    assert doc["methods"]["ACM"]["envelope"]["violated_with_assumptions"] == 0
    rows = paths["samples"].read_text().splitlines()
    assert len(rows) == 9 and rows[0].startswith("sample,method,status")
    again = load_study_folder(tmp_path / "mc")
    assert again.study.to_json() == local.context.study.to_json()
    result = rerun_from(f"{tmp_path / 'mc'}:3")
    assert result.metrics.max_pe == local.of("ACM")[3].max_pe
    # the same through the command line, beside the folder's record
    from acm_design.cli import main

    capsys.readouterr()
    assert main(["simulate", "ACM", "--from-sample", f"{tmp_path / 'mc'}:3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["metrics"]["max_pe"] == local.of("ACM")[3].max_pe
    assert out["recorded_max_pe_mm"] == pytest.approx(out["metrics"]["max_pe"], rel=1e-12)
    s3 = local.of("ACM")[3]
    assert out["recorded_envelope"] == {
        "held": True,
        "confirmed": None,
        "ratio": pytest.approx(s3.envelope_ratio, rel=1e-15),
    }
    assert main(["simulate", "ACM", "--from-sample", f"{tmp_path / 'mc'}:3", "--gamma", "5"]) == 2
    assert "--gamma with --from-sample" in capsys.readouterr().err
    ref = f"{tmp_path / 'mc'}:3"
    assert main(["simulate", "ACM", "--from-sample", ref]) == 0  # text, horizon < 1 s
    text = capsys.readouterr().out
    assert "P_e(1) not reached" in text and "Theorem 2.1 envelope (samples.csv): held" in text
    for argv, message in (
        (["--horizon", "0.5"], "--horizon with --from-sample"),
        (["--csv", str(paths["samples"])], "is an input file"),
    ):
        assert main(["simulate", "ACM", "--from-sample", ref, *argv]) == 2
        assert message in capsys.readouterr().err
    assert main(["simulate", "ACM/L", "--from-sample", ref]) == 2
    assert "give the METHOD only" in capsys.readouterr().err
    assert str(tmp_path) not in paths["summary"].read_text()  # no path of this machine
    assert doc["design"]["experiments"] == "paper_experiments"


def test_study_folder_is_written_as_a_whole(local, tmp_path, monkeypatch):
    """A failure while writing leaves the folder as it was; a rewrite drops stale files."""
    from acm_design.outputs import montecarlo_folder

    out = tmp_path / "mc"
    first = write_study(local, out, figures=False)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    (out / "hist-max-pe.png").write_bytes(b"an earlier study's figure")
    (out / "notes.txt").write_text("mine")

    def broken(*_a, **_k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(montecarlo_folder, "samples_csv", broken)
    with pytest.raises(InputError, match="No space left on device") as exc:
        write_study(local, out, figures=False)
    _one_line(exc)
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.suffix != ".png"} == {
        **before,
        "notes.txt": b"mine",
    }
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mc"]  # no temporary folder left
    monkeypatch.undo()
    again = write_study(local, out, figures=False)
    assert set(again) == set(first)
    assert not (out / "hist-max-pe.png").exists()  # not written by this study: removed
    assert (out / "notes.txt").read_text() == "mine"  # the user's own file stays


def test_study_folder_through_links_and_in_the_way(local, tmp_path):
    """A link to a folder is written through; a folder named like a study file: one line."""
    from acm_design.files import check_output_dir

    target = tmp_path / "real"
    target.mkdir()
    (tmp_path / "link").symlink_to(target)
    write_study(local, tmp_path / "link", figures=False)
    assert (target / "montecarlo.json").is_file() and (tmp_path / "link").is_symlink()
    (target / "samples.csv").unlink()
    (target / "samples.csv").mkdir()
    summary = (target / "montecarlo.json").read_bytes()
    with pytest.raises(InputError, match="'samples.csv' in it is a folder") as exc:
        write_study(local, tmp_path / "link", figures=False)
    _one_line(exc)
    assert (target / "montecarlo.json").read_bytes() == summary  # nothing replaced
    (tmp_path / "nowhere").symlink_to(tmp_path / "missing")
    with pytest.raises(InputError, match="a link to nothing"):
        check_output_dir(tmp_path / "nowhere", "--out")


def test_figures_draw_into_given_axes(local):
    from acm_design.outputs.plots import new_figure

    fig = new_figure((4, 3))
    ax1, ax2 = fig.subplots(1, 2)
    res = local.of("ACM")
    by = {"ACM": res}
    step, tol = draw_ecdf(by, "max_pe", ax1, tolerance=5.0)
    # the ECDF's steps are the samples' max P_e, sorted, rising by 1/N to 1
    np.testing.assert_array_equal(step.get_xdata()[1:], sorted(s.max_pe for s in res))
    np.testing.assert_allclose(step.get_ydata(), np.arange(len(res) + 1) / len(res))
    assert tol.get_xdata()[0] == 5.0
    bars = draw_histogram(by, "peak_tau", ax2)
    assert sum(b.get_height() for b in bars) == len(res)  # every sample in one bin
    from acm_design.outputs.montecarlo_plots import draw_study

    ax3 = new_figure((4, 3)).subplots()
    draw_study(local, "max_pe", ax3)
    assert ax3.get_title().endswith("8 samples, seed 2024, horizon 0.3 s")


def test_a_histogram_counts_whole_samples_and_its_legend_covers_no_bar(local, tmp_path):
    """Its y axis is a count: whole-number ticks only (no 0.25 of a sample); the axis leaves
    room above the highest bar, and the legend, where matplotlib puts it ("best"), covers
    none of the bars; no texts overlap."""
    from conftest import text_overlaps

    from acm_design.outputs.plots import new_figure, save_figure

    by = {m: local.of(m) for m in ("ACM", "CTM")}
    for metric in ("max_pe", "peak_tau"):
        fig = new_figure((6.5, 3.8))
        ax = fig.subplots()
        bars = draw_histogram(by, metric, ax)
        save_figure(fig, tmp_path / f"{metric}.png")
        ticks = [v for v in ax.get_yticks() if ax.get_ylim()[0] <= v <= ax.get_ylim()[1]]
        assert ticks and all(float(v).is_integer() for v in ticks), ticks
        assert text_overlaps(fig) == []
        renderer = fig.canvas.get_renderer()
        legend = ax.get_legend().get_window_extent(renderer)
        tallest = max(b.get_height() for b in bars)
        assert ax.get_ylim()[1] >= 1.4 * tallest
        for bar in bars:
            if bar.get_height() > 0:
                assert not legend.overlaps(bar.get_window_extent(renderer)), metric


# --------------------------------------------------------------------------- statistics


@pytest.mark.parametrize("k,n", [(0, 10), (1, 10), (5, 20), (19, 20), (20, 20), (3, 1000)])
def test_clopper_pearson_matches_scipy(k, n):
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    # scipy finds the ends by root-finding on the binomial CDF (to ~1e-11); ours: beta quantiles
    assert clopper_pearson(k, n) == pytest.approx((ci.low, ci.high), rel=1e-9, abs=1e-15)


def test_summary_counts_envelope_findings(local):
    res = local.of("ACM")
    broken = [
        replace(res[0], envelope_held=False),
        replace(res[1], unstable_at=0.1, max_pe=None, tau_max=None, failed=True),
    ]
    s = method_summary(broken + res[2:], tolerance_mm=5.0)
    assert s["envelope"]["violated_with_assumptions"] == 1
    assert (s["failures"], s["unstable"], s["worst"]["index"]) == (1, 1, 1)
    assert s["failure_ci95"] == pytest.approx(list(clopper_pearson(1, 8)))


def test_a_failure_inside_round_off_is_counted_as_marginal(local):
    """A sample within 1e-6 of the tolerance fails or not by round-off: marginal."""
    res = local.of("ACM")
    tol = res[0].max_pe * (1 + 1e-7)  # sample 0 passes, 1e-7 below the tolerance
    s = method_summary(res, tolerance_mm=tol)
    assert s["marginal"] == 1 + sum(abs(r.max_pe - tol) <= 1e-6 * tol for r in res[1:])
    assert method_summary(res, tolerance_mm=res[0].max_pe * 1.01)["marginal"] == sum(
        abs(r.max_pe - res[0].max_pe * 1.01) <= 1.01e-6 * res[0].max_pe for r in res
    )


def test_envelope_is_a_count_where_checked_and_null_where_not(local, ctx):
    """Where the study checks the envelope it is a count, 0 included; elsewhere null."""
    from acm_design.studies.montecarlo_checks import envelope_applies
    from acm_design.studies.montecarlo_study import study_with

    res = local.of("ACM")
    no_assumption = [replace(s, envelope_held=None, envelope_ratio=None) for s in res]
    s = method_summary(no_assumption, tolerance_mm=5.0, envelope_checked=True)
    assert s["envelope"] == {
        "checked": 0,
        "held": 0,
        "violated_with_assumptions": 0,
        "confirmed_violations": 0,
    }
    assert method_summary(no_assumption, tolerance_mm=5.0)["envelope"] is None
    from acm_design.controllers import make_controller

    arm = (ctx.model.arm.geometry_key(), ctx.model.arm.n_params)
    acm, ctm = (make_controller(m, ctx.suite.methods[m], arm) for m in ("ACM", "CTM"))
    assert envelope_applies(ctx.study, acm) and not envelope_applies(ctx.study, ctm)
    assert not envelope_applies(study_with(ctx.study, friction="viscous"), acm)
    assert not envelope_applies(study_with(ctx.study, delay=0.01, delay_mode="model"), acm)


def test_a_sampled_violation_is_rechecked_with_the_guaranteed_constants(study, monkeypatch):
    """Envelopes of the sampled constants made 100x too tight fail; analyze's constants hold."""
    from acm_design.simulation.batch_graph import envelope_layout
    from acm_design.studies.montecarlo_checks import SampledConstants
    from acm_design.studies.montecarlo_evaluate import StudyEvaluator

    original = StudyEvaluator.envelope

    def too_tight(self, spec, const):
        env = original(self, spec, const)
        if env is None or type(const) is not SampledConstants:
            return env  # the re-check's envelope (GuaranteedConstants) is left alone
        lay = envelope_layout(spec.controller)
        values = lay.unpack(np.asarray(env, float))
        return lay.pack({**values, "d1": values["d1"] / 100, "d2": values["d2"] / 100})

    monkeypatch.setattr(StudyEvaluator, "envelope", too_tight)
    from acm_design.analysis import environments
    from acm_design.analysis.design import load_design

    asked = []  # analyze's own search, with the design's [analysis] settings
    search = environments.uncertainty_constants
    monkeypatch.setattr(
        environments,
        "uncertainty_constants",
        lambda *a, **k: asked.append(k) or search(*a, **k),
    )
    design = load_design()
    design = replace(design, settings=replace(design.settings, search_samples=3000, seed=7))
    small = study_with(study, samples=2)
    seen = []
    result = run_study(
        make_context(small, design), engine="local", workers=1, batch=2, progress=seen.append
    )
    assert seen[-1].note.startswith("re-checking 2 sampled envelope violation(s)")
    assert [(k["samples"], k["seed"]) for k in asked] == [(3000, 7), (3000, 7)]
    samples = result.of("ACM")
    assert all(s.envelope_held is False and s.assumptions_hold for s in samples)
    assert [s.envelope_confirmed for s in samples] == [False, False]  # not counterexamples
    env = summary_document(result)["methods"]["ACM"]["envelope"]
    assert (env["violated_with_assumptions"], env["confirmed_violations"]) == (2, 0)
    assert "envelope_confirmed" in samples_csv(result).splitlines()[0]

    def both_too_tight(self, spec, const):  # the re-check's envelope as well: confirmed
        env = original(self, spec, const)
        lay = envelope_layout(spec.controller)
        values = lay.unpack(np.asarray(env, float))
        return lay.pack({**values, "d1": values["d1"] / 100, "d2": values["d2"] / 100})

    monkeypatch.setattr(StudyEvaluator, "envelope", both_too_tight)
    result = run_study(make_context(small, design), engine="local", workers=1, batch=2)
    assert [s.envelope_confirmed for s in result.of("ACM")] == [True, True]
    assert summary_document(result)["methods"]["ACM"]["envelope"]["confirmed_violations"] == 2


def test_the_studys_friction_vs_reaches_every_run(study, tmp_path):
    """[montecarlo.friction] v_s (and --friction-vs) shape the true arms' Coulomb term."""
    from acm_design.outputs.montecarlo_folder import study_toml
    from acm_design.studies.montecarlo_evaluate import StudyEvaluator

    smooth = study_with(study, friction="coulomb", friction_vs=0.37, samples=2)
    ev = StudyEvaluator(make_context(smooth, toolchain=None), 1, 2)
    spec = ev.spec("ACM", sample_arm(smooth, ev.base, 0))
    assert spec.friction_info == {"mode": "coulomb", "v_s": 0.37}
    assert spec.friction_input[-1] == pytest.approx(1 / 0.37)  # the input holds 1 / v_s
    (tmp_path / "s.toml").write_text(study_toml(smooth))
    assert load_study(tmp_path / "s.toml").friction_vs == 0.37  # the written study keeps it
    assert "v_s" not in study.to_json()["friction"]  # unset: the model file's, not written


def test_a_drawn_friction_too_stiff_for_the_step_is_refused_naming_the_sample(study):
    """The base arm's friction suits h, a drawn 3x stiffer one would not: no false "unstable"."""
    from acm_design.studies.montecarlo_study import FactorDistribution

    stiff = study_with(
        study,
        friction="coulomb",
        friction_vs=0.0018,
        friction_spread=FactorDistribution("log-uniform", 3.0),
    )
    ctx = make_context(stiff, toolchain=None)  # the base arm passes build_run_spec's check
    with pytest.raises(InputError, match=r"^sample \d+ \(its drawn friction\): .* too stiff"):
        run_study(ctx, engine="local", workers=1, batch=BATCH)


def test_a_method_with_every_sample_unstable_keeps_its_legend_entry(local):
    from acm_design.outputs.plots import new_figure

    res = local.of("ACM")
    diverged = [replace(s, unstable_at=0.5, max_pe=None, tau_max=None, failed=True) for s in res]
    by = {"ACM": res, "CTM": [replace(s, method="CTM") for s in diverged]}
    for draw, metric in ((draw_ecdf, "max_pe"), (draw_histogram, "peak_tau")):
        ax = new_figure((4, 3)).subplots()
        draw(by, metric, ax)
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert f"CTM ({len(res)} samples, all unstable)" in labels, labels


# --------------------------------------------------------------------------- bad input


def _one_line(exc) -> str:
    text = str(exc.value)
    assert "\n" not in text
    return text


def test_a_study_file_that_leaves_everything_out_is_the_shipped_study():
    """The code's defaults are the shipped file's: an omitted table means the same thing."""
    from dataclasses import asdict

    empty, shipped = parse_study({"montecarlo": {}}, "empty.toml"), load_study()
    assert {**asdict(empty), "source": ""} == {**asdict(shipped), "source": ""}
    assert shipped.parameters["inertia"].kind == "log-uniform"  # not a silent "fixed"


@pytest.mark.parametrize(
    "text,match",
    [
        ("[montecarlo]\nsamples = 0\n", "samples = 0"),
        ("[montecarlo]\nsamples = -5\n", "samples = -5"),
        ('[montecarlo.parameters]\nmass = { distribution = "gauss", spread = 0.1 }\n', "gauss"),
        ('[montecarlo.parameters]\nmass = { distribution = "normal", spread = 0.5 }\n', "< 0.3333"),
        ('[montecarlo.payload]\nmass = { distribution = "uniform", low = 3.0 }\n', "'high'"),
        ('[montecarlo.payload]\nmass = { distribution = "normal", mean = 1, std = 1 }\n', "< 0"),
        ("[montecarlo]\nsampels = 10\n", "unknown field"),
        ('[montecarlo.friction]\nmode = "full"\nv_s = 0\n', "friction.v_s"),
        ('[montecarlo.friction]\nmode = "viscous"\nv_s = 0.1\n', "friction.v_s = 0.1 with"),
    ],
)
def test_bad_study_files(tmp_path, text, match):
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib

    with pytest.raises(InputError, match=match) as exc:
        parse_study(tomllib.loads(text), "bad.toml")
    _one_line(exc)


def _args(**kw):
    base = dict(
        samples=None,
        seed=None,
        methods="ACM",
        payload_range=None,
        payload_position=None,
        spread=None,
        friction=None,
        friction_vs=None,
        delay=None,
        delay_mode=None,
        engine="local",
        dask_scheduler=None,
        workers=THREADS,
        batch=BATCH,
        tolerance=None,
        study=None,
        json=True,
        out=None,
        experiments="paper_experiments",
        design=None,
        design_set=None,
        step=None,
        horizon=HORIZON,
    )
    base.update(kw)
    return argparse.Namespace(**base)


@pytest.mark.parametrize(
    "options,match",
    [
        ({"samples": 0}, r"--samples = 0"),
        ({"samples": -3}, r"--samples = -3"),
        ({"payload_range": "5:2"}, "--payload-range = .5:2.: LO = 5 above HI"),
        ({"spread": "0.1:gauss"}, "'gauss' unknown"),
        ({"engine": "spark"}, "--engine"),
        ({"dask_scheduler": "tcp://127.0.0.1:1"}, "only with --engine dask"),
        (
            {"engine": "dask", "dask_scheduler": "tcp://127.0.0.1:1", "workers": 4},
            "--workers = 4: the cluster at --dask-scheduler has its own workers",
        ),
        ({"batch": 0}, "--batch"),
        ({"friction_vs": 0.5}, "--friction-vs = 0.5 with friction none: it would be ignored"),
        ({"friction": "viscous", "friction_vs": 0.5}, "with friction viscous"),
        ({"friction": "full", "friction_vs": -1.0}, "--friction-vs"),
    ],
)
def test_bad_options(options, match):
    from acm_design.commands.montecarlo import cmd_montecarlo

    with pytest.raises(InputError, match=match) as exc:
        cmd_montecarlo(_args(**options))
    _one_line(exc)


def test_unreachable_scheduler(monkeypatch):
    pytest.importorskip("dask.distributed")
    monkeypatch.setattr(montecarlo_dask, "CONNECT_TIMEOUT", "0.3s")
    with pytest.raises(InputError, match="no scheduler reachable") as exc:
        montecarlo_dask.connect("tcp://127.0.0.1:1", 1)
    _one_line(exc)


def test_command_json_and_folder(tmp_path, capsys, local):
    from acm_design.commands.montecarlo import cmd_montecarlo

    assert cmd_montecarlo(_args(samples=3, out=str(tmp_path / "out"))) == 0
    doc = json.loads(capsys.readouterr().out)
    first = local.of("ACM")[:3]  # the same samples as the first three of the 8-sample study
    assert doc["methods"]["ACM"]["worst"]["max_pe"] == max(s.max_pe for s in first)
    assert (tmp_path / "out" / "ecdf-max-pe.png").stat().st_size > 0


def test_the_sampled_check_equals_numpy_over_its_points(ctx):
    """The compiled check (closed-form eigenvalues, reduced in the graph) against NumPy's
    norms and eigenvalues of the arm's D, N, g at the same points, one point at a time."""
    from acm_design.studies.montecarlo_evaluate import StudyEvaluator

    ev = StudyEvaluator(ctx, 1, 1)
    arm = sample_arm(ctx.study, ev.base, 3)
    true, nom = arm.model, ev.nominal
    out = ev.check(q=ev.q, u=ev.u, p_true=arm.parameters(), p_nom=nom.parameters())
    got = {k: float(out[k]) for k in out}
    Q, U = np.asarray(ev.q), np.asarray(ev.u)
    rows = []
    for q, u in zip(Q.T, U.T, strict=True):
        D = true.inertia(q)
        M = np.linalg.solve(D, D - nom.inertia(q))  # D^-1 dD
        dg = true.gravity(q) - nom.gravity(q)
        dNc = true.bias(q, u) - nom.bias(q, u) - dg
        rows.append(
            (
                np.linalg.norm(M, 2),
                np.linalg.norm(np.linalg.inv(D), 2),
                np.linalg.norm(dNc),
                np.linalg.norm(dg),
                1 + np.linalg.eigvalsh(-0.5 * (M + M.T)).min(),  # (3.18)
            )
        )
    ref = np.array(rows)
    want = dict(zip(("DinvdD", "Dinv", "dNc", "dg"), ref[:, :4].max(axis=0), strict=True))
    want["lemma_3_1"] = ref[:, 4].min()
    for key, value in want.items():
        assert got[key] == pytest.approx(value, rel=1e-12), key
    assert 0 < want["DinvdD"] < 1 and want["dg"] > 0  # a real uncertainty, not zeros


def test_closed_form_eigenvalues_match_numpy():
    import casadi as ca

    from acm_design.studies.montecarlo_checks import symmetric_eigen_range

    rng = np.random.default_rng(3)
    for n in (1, 2, 3):
        A = ca.SX.sym("A", n, n)
        f = ca.Function("eig", [A], list(symmetric_eigen_range(0.5 * (A + A.T))))
        for scale in (1e-6, 1.0, 1e3):
            B = rng.standard_normal((n, n)) * scale
            B = B + B.T
            lo, hi = (float(x) for x in f(B))
            eig = np.linalg.eigvalsh(B)
            assert (lo, hi) == pytest.approx((eig[0], eig[-1]), rel=1e-10, abs=1e-12 * scale)
        assert [float(x) for x in f(2.5 * np.eye(n))] == [2.5, 2.5]  # a multiple of I


def test_a_study_too_large_for_memory_is_refused_before_running(ctx):
    from dataclasses import replace

    from acm_design.studies.montecarlo import run_study

    huge = replace(ctx, study=replace(ctx.study, samples=9_000_000))
    with pytest.raises(InputError, match="would not fit"):
        run_study(huge)


def test_an_interrupted_dask_study_shuts_down_quietly(ctx, capfd):
    """Ctrl-C during a Dask study: the cluster closes with its tasks cancelled and nothing
    from Dask or asyncio on stderr (the command's one line is what the user reads)."""
    pytest.importorskip("dask.distributed")
    import logging

    def interrupt(_progress):
        raise KeyboardInterrupt

    levels = {n: logging.getLogger(n).level for n in ("distributed", "asyncio", "tornado")}
    try:
        with pytest.raises(KeyboardInterrupt):
            run_study(ctx, engine="dask", workers=1, batch=3, progress=interrupt)
        assert logging.getLogger("distributed").level > logging.CRITICAL
        err = capfd.readouterr().err
        assert "Traceback" not in err and "distributed." not in err, err
    finally:
        for name, level in levels.items():
            logging.getLogger(name).setLevel(level)


# ------------------------------------------------------------ the sampled check, any n


@pytest.mark.parametrize("name", ["puma560", "puma560_6dof"])
def test_the_sampled_check_equals_a_numpy_reduction_for_three_and_six_joints(name):
    """The sampled constants of (3.4)-(3.6) and Lemma 3.1 (3.18) -- closed-form eigenvalues
    for 3 joints, NumPy's for 6 -- against the same maxima taken here from the model's
    D, N and G at each point with numpy.linalg."""
    true, nominal = load_model(name).with_payload(5.0), load_model(name).rounded(2)
    n, points = true.n, 12
    rng = np.random.default_rng(3)
    q, u = rng.uniform(-1.5, 1.5, (n, points)), rng.normal(size=(n, points))
    check = check_function(true.arm.geometry_key(), true.arm.n_params, points)
    out = check(q=q, u=u, p_true=true.parameters(), p_nom=nominal.parameters())
    got = {k: float(v[0]) for k, v in reduced_outputs(out, n, 1).items()}
    ref = {"DinvdD": 0.0, "Dinv": 0.0, "dNc": 0.0, "dg": 0.0, "lemma_3_1": np.inf}
    for j in range(points):
        D, dD = true.inertia(q[:, j]), true.inertia(q[:, j]) - nominal.inertia(q[:, j])
        M, inv = np.linalg.solve(D, dD), np.linalg.inv(D)
        dg = true.gravity(q[:, j]) - nominal.gravity(q[:, j])
        dN = true.bias(q[:, j], u[:, j]) - nominal.bias(q[:, j], u[:, j]) - dg
        ref["DinvdD"] = max(ref["DinvdD"], np.linalg.norm(M, 2))
        ref["Dinv"] = max(ref["Dinv"], np.linalg.eigvalsh(0.5 * (inv + inv.T))[-1])
        ref["dNc"], ref["dg"] = (
            max(ref["dNc"], np.linalg.norm(dN)),
            max(ref["dg"], np.linalg.norm(dg)),
        )
        ref["lemma_3_1"] = min(ref["lemma_3_1"], 1 + np.linalg.eigvalsh(-0.5 * (M + M.T))[0])
    for key, value in ref.items():
        assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key


# --------------------------------------------------------------------- sampled-data study
SAMPLED_REALISM = {
    "q_noise": 1e-4,
    "encoder_counts": 4096,
    "jitter": 0.05,
    "torque_limit": "effort",
}


@pytest.fixture(scope="module")
def sampled_ctx():
    study = study_with(
        load_study(),
        samples=3,
        horizon=HORIZON,
        methods=("ACM",),
        sample_rate=1000.0,
        realism=tuple(sorted(SAMPLED_REALISM.items())),
    )
    return make_context(study)


def test_a_sampled_study_runs_each_sample_as_the_simulator_would(sampled_ctx):
    """Each sample is the sampled-data loop with the study's actuators and sensors and a seed
    of its own: its figures equal the simulator's run of the same drawn arm with that seed,
    and its envelope ratio is (2.17)-(2.18) recomputed here from that run's signals."""
    from acm_design.simulation.realism import realism_for
    from acm_design.studies.montecarlo import sample_spec
    from acm_design.studies.montecarlo_evaluate import StudyEvaluator
    from acm_design.studies.montecarlo_sampled import sample_seed

    result = run_study(sampled_ctx, engine="local", workers=1, batch=3)
    res = result.of("ACM")
    assert [s.index for s in res] == [0, 1, 2]
    seeds = {sample_seed(sampled_ctx.study.seed, i) for i in range(3)}
    assert len(seeds) == 3  # every sample its own noise
    for i in (0, 2):
        spec, sim = sample_spec(sampled_ctx, i, "ACM")
        realism = realism_for(
            sim.model.arm, seed=sample_seed(sampled_ctx.study.seed, i), **SAMPLED_REALISM
        )
        alone = sim.run(spec, sample_rate=1000.0, realism=realism)
        assert res[i].max_pe == pytest.approx(alone.metrics.max_pe, rel=ROUND_OFF)
        assert res[i].tau_max == pytest.approx(alone.metrics.tau_max, rel=ROUND_OFF)
        assert alone.sampling["realism"]["jitter"] == 0.05
        assert np.max(np.abs(alone.signals["tau"][1])) <= 186.4 + 1e-9  # the effort limit
        again = rerun_sample(sampled_ctx, i, "ACM")
        assert np.array_equal(again.signals["hand_error"], alone.signals["hand_error"])
        ev = StudyEvaluator(sampled_ctx, 1, 1)
        arm = sample_arm(sampled_ctx.study, ev.base, i)
        env = ev.envelope(spec, ev.constants([arm])[0])
        e = dict(zip(["active", "d1", "d2", "a", "mu", "t0"], np.asarray(env)[:6], strict=True))
        theta = np.asarray(env)[6:]
        sig = alone.signals
        t = sig["t"][0]
        grow = np.sqrt(1 + e["a"] * np.exp(-2 * e["mu"] * (t - e["t0"])))
        x = np.linalg.norm(np.vstack([sig["e"], sig["edot"], sig["xf"]]), axis=0)
        th = np.linalg.norm(sig["theta_hat"] - theta[:, None], axis=0)
        ratio = max(np.max(x / (e["d1"] * grow)), np.max(th / (e["d2"] * grow)))
        assert res[i].envelope_ratio == pytest.approx(ratio, rel=1e-12)
        assert res[i].envelope_held == bool(ratio <= 1)
        first = np.r_[True, np.diff(np.floor((t - t[0]) * 1000 + 1e-9)) > 0]  # each sample's
        share = np.mean(sig["limited"][0][first] > 0)  # limited samples, from the signals
        assert res[i].limited_share == pytest.approx(share, abs=1e-12)
        tol = sampled_ctx.study.tolerance_mm
        assert res[i].failed == bool(res[i].max_pe > tol or share > 0.1)
    doc = summary_document(result)  # montecarlo.json
    assert doc["study"]["sampling"] == {"rate_hz": 1000.0, "discretization": "euler"}
    assert doc["study"]["realism"]["jitter"] == 0.05


def test_a_sampled_study_folder_reads_back(tmp_path, capsys):
    from acm_design.cli import main

    out = tmp_path / "mc"
    argv = ["montecarlo", "--samples", "2", "--horizon", "0.1", "--methods", "ACM"]
    argv += ["--sample-rate", "1000", "--torque-limit", "60,100,40", "--q-noise", "1e-4"]
    assert main([*argv, "--out", str(out)]) == 0
    assert "sampled-data at 1000 Hz (euler): anti_windup = hold, q_noise" in capsys.readouterr().out
    back = load_study(out / "study.toml")  # the folder's study file is valid TOML
    assert back.sample_rate == 1000.0
    assert dict(back.realism) == {
        "anti_windup": "hold",
        "q_noise": 1e-4,
        "torque_limit": (60.0, 100.0, 40.0),
    }
    assert main(["simulate", "ACM", "--from-sample", f"{out}:1", "--json"]) == 0
    rerun = json.loads(capsys.readouterr().out)  # the sample alone: sampled, its own noise
    assert rerun["metrics"]["max_pe"] == pytest.approx(rerun["recorded_max_pe_mm"], rel=1e-9)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--q-noise", "1e-4"], "give its rate, --sample-rate HZ"),
        (["--sample-rate", "1000", "--delay", "0.05"], "a sampled-data study has no delay"),
        (["--sample-rate", "333"], "sampling.rate_hz = 333"),
        (["--discretization", "rk4"], "--discretization: only with --sample-rate"),
        (["--sample-rate", "1000", "--jitter", "0.7"], "--jitter"),
    ],
)
def test_sampled_study_options_are_checked_in_one_line(argv, message, capsys):
    from acm_design.cli import main

    assert main(["montecarlo", "--samples", "2", "--horizon", "0.1", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
