"""Commands that simulate: one run, Table 2, the rate sweep, the report."""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

from acm_design.commands.common import (
    DESIGN_OPTION_DESTS,
    design_from_args,
    files_of,
    friction_from_args,
    method_list,
    note_unused_options,
    print_footer,
    print_json,
    print_written,
    sampling_from_args,
    save_plot,
    simulator_from_args,
    stderr_progress,
)
from acm_design.errors import InputError
from acm_design.files import (
    IMAGE_FORMATS,
    check_distinct,
    check_output_dir,
    check_output_file,
)


def cmd_simulate(args) -> int:
    """``acm-design simulate ACM/L``: one experiment, its metrics and signals."""
    csv_path = None if args.csv is None else check_output_file(args.csv, "--csv")
    plot_path = None if args.plot is None else check_output_file(args.plot, "--plot", IMAGE_FORMATS)
    if args.from_sample is not None:
        return _simulate_sample(args, csv_path, plot_path)
    sim = simulator_from_args(args, progress=stderr_progress, experiment=args.experiment)
    check_distinct(
        {"--csv": csv_path, "--plot": plot_path},
        inputs=[sim.suite.path, sim.model.arm.path, sim.trajectory.source],
    )
    experiment = sim.suite.get(args.experiment)
    sampling = sampling_from_args(args, sim, experiment)
    note_unused_options(args, sim, [experiment])
    result = sim.run(experiment, **sampling)
    continuous = sim.run(experiment) if sampling else None  # reported beside the sampled run
    # the paper's figures are of its ideal controller: not beside a run with actuator limits
    paper = None if "realism" in sampling else sim.suite.paper_value(experiment)
    if csv_path:
        from acm_design.outputs.plots import write_csv

        write_csv(result, csv_path)
    if plot_path:
        from acm_design.outputs.plots import plot_run, save_figure

        save_figure(plot_run(result), plot_path)
    if args.json:
        print_json(
            {
                **_run_summary(sim, experiment, result, continuous, paper),
                "input_files": files_of(sim.design, args),
            }
        )
    else:
        _print_run(sim, result, continuous, paper)
    print_footer(sim.design, args, [p for p in (csv_path, plot_path) if p], in_json=True)
    return 0


def _run_summary(sim, experiment, result, continuous, paper) -> dict:
    """``simulate --json``: the run's document (:meth:`SimResult.to_json`) with the command's
    keys around it (delay, step, horizon, design set, the arms and the reference, the paper's
    values, the continuous run)."""
    run = result.to_json()
    cont = None if continuous is None else continuous.to_json()
    return {
        "experiment": run["experiment"],
        "status": run["status"],
        "delay_mode": run["delay_mode"],
        "delay_seconds": sim.suite.delay_seconds if result.delay_mode != "none" else None,
        "method": run["method"],
        "metrics": run["metrics"],
        "paper": paper,
        "step": sim.settings.step,
        "horizon": sim.settings.horizon,
        "design_set": sim.design.adaptive.name,
        "arms": _arms(sim, experiment),
        "reference": Path(str(sim.trajectory.source)).name,
        "friction": run["friction"],
        "sampling": run["sampling"],
        "continuous": None
        if cont is None
        else {"status": cont["status"], "metrics": cont["metrics"]},
    }


def realism_text(r: dict, counts: bool = True) -> str:
    """One line of a run's actuator and sensor settings and (``counts``) what they did."""
    parts = []
    if r["torque_limit"] is not None:
        parts.append(f"torque limit {', '.join(f'{x:g}' for x in r['torque_limit'])} N m")
    if r["torque_rate"] is not None:
        parts.append(f"rate limit {', '.join(f'{x:g}' for x in r['torque_rate'])} N m/s")
    if r["anti_windup"] is not None:
        parts.append(f"anti-windup {r['anti_windup']}")
    if r["encoder_resolution_rad"] is not None:
        parts.append(f"encoder count {max(r['encoder_resolution_rad']):.3g} rad at most")
    if r["q_noise"] or r["qdot_noise"]:
        parts.append(f"noise {r['q_noise']:g} rad, {r['qdot_noise']:g} rad/s (seed {r['seed']})")
    if r["velocity_cutoff_hz"] is not None:
        parts.append(f"qdot estimated ({r['velocity_cutoff_hz']:g} Hz)")
    if r["drop_probability"]:
        parts.append(f"drops p = {r['drop_probability']:g} (seed {r['seed']})")
    if r.get("jitter"):
        parts.append(f"jitter {r['jitter']:g} T, late only (seed {r['seed']})")
    if not counts:
        return "; ".join(parts)
    done = f"{r['samples_limited']} of {r['samples']} samples limited"
    if r["drop_probability"]:
        done += f", {r['samples_dropped']} dropped"
    if r.get("jitter"):
        done += f", latest {r['max_sample_delay_s'] * 1e6:.3g} us late"
    return "; ".join(parts) + f" -- {done}"


def _arms(sim, experiment) -> dict:
    """The run's true arm and the designer's model, described (``RobotModel.describe``)."""
    true, nominal = sim.models(experiment)
    return {"true": true.describe(), "nominal": nominal.describe()}


def _print_run(sim, result, continuous, paper) -> None:
    """``simulate``'s text: the run's line, its metrics beside the paper's, the continuous
    design's max P_e for a sampled-data run."""
    delay = f", T = {sim.suite.delay_seconds:g} s" if result.delay_mode != "none" else ""
    if result.sampling:
        sp = result.sampling
        delay = f", sampled-data at {sp['rate_hz']:g} Hz ({sp['discretization']})"
    fr = "" if result.friction["mode"] == "none" else f", friction {result.friction['mode']}"
    print(
        f"{result.name}: {result.status} (delay mode: {result.delay_mode}{delay}, "
        f"h = {sim.settings.step:g} s, design set {sim.design.adaptive.name}{fr})"
    )
    realism = (result.sampling or {}).get("realism")
    if realism is not None:
        print(f"  actuators and sensors: {realism_text(realism)}")
    m = result.metrics
    if m is not None:
        for key, label, pkey in (
            ("max_pe", f"max P_e [mm] over [0, {m.horizon:g}] s", "max"),
            ("pe_1", "P_e(1) [mm]", "at1"),
            ("pe_2", "P_e(2) [mm]", "at2"),
        ):
            value = getattr(m, key)
            ref = f"   (paper {paper[pkey]:.4g})" if paper else ""
            text = "not reached" if value is None else f"{value:.6g}"
            print(f"  {label:28s} {text:>12s}{ref}")
        print("  peak |tau| [N m] " + ", ".join(f"{x:.3f}" for x in m.tau_max))
        print("  RMS tau [N m]    " + ", ".join(f"{x:.3f}" for x in m.tau_rms))
        for state, values in m.final_states.items():
            if len(values) <= 6:
                print(f"  final {state:10s} " + ", ".join(f"{x:.5g}" for x in values))
        for note in m.notes:
            print(f"  note: {note}")
    if continuous is not None:
        c = continuous.metrics
        ratio = "" if c is None or m is None else f" (sampled/continuous {m.max_pe / c.max_pe:.4g})"
        cont = continuous.status if c is None else f"max P_e {c.max_pe:.6g} mm"
        print(f"  continuous design: {cont}{ratio}")


#: options ``simulate --from-sample`` refuses: the study folder fixes them
_SAMPLE_FIXED = (
    *DESIGN_OPTION_DESTS,
    "design",
    "design_set",
    "delay",
    "delay_mode",
    "sample_rate",
    "friction_vs",
)


#: options with a default that ``--from-sample`` refuses when changed (``args.defaults``: the
#: parser's, set by the command line)
_SAMPLE_DEFAULTED = ("friction", "step", "horizon", "experiments", "discretization")


def _simulate_sample(args, csv_path, plot_path) -> int:
    """``simulate METHOD --from-sample DIR:INDEX``: one Monte Carlo sample alone, with signals."""
    import csv

    from acm_design.outputs.montecarlo_folder import parse_sample_ref, rerun_from

    given = [k for k in _SAMPLE_FIXED if getattr(args, k, None) is not None]
    default = args.defaults.get  # the command line's defaults (cli.main)
    given += [k for k in _SAMPLE_DEFAULTED if getattr(args, k, default(k)) != default(k)]
    if given:
        raise InputError(
            f"--{given[0].replace('_', '-')} with --from-sample: the study folder fixes the arm, "
            "the design and the settings"
        )
    method, _, env = args.experiment.partition("/")
    if env:
        raise InputError(
            f"{args.experiment!r} with --from-sample: give the METHOD only (the sample is the arm)"
        )
    folder, index = parse_sample_ref(args.from_sample)
    study_files = [folder / name for name in ("samples.csv", "montecarlo.json", "study.toml")]
    check_distinct({"--csv": csv_path, "--plot": plot_path}, inputs=study_files)
    method = method.strip().upper()
    result = rerun_from(args.from_sample, method or None)
    recorded = None
    try:
        with open(folder / "samples.csv", newline="", encoding="utf-8") as f:
            for row in csv.DictReader(f):
                if int(row["sample"]) == index and row["method"] == result.method:
                    recorded = row
    except (OSError, KeyError, ValueError) as exc:
        print(f"acm-design: warning: {folder / 'samples.csv'} unreadable ({exc})", file=sys.stderr)
        recorded = None
    if csv_path:
        from acm_design.outputs.plots import write_csv

        write_csv(result, csv_path)
    if plot_path:
        from acm_design.outputs.plots import plot_run, save_figure

        save_figure(plot_run(result), plot_path)
    m = result.metrics
    summary = {
        "sample": index,
        "folder": str(folder),
        "method": result.method,
        "status": result.status,
        "metrics": None if m is None else m.to_json(),
        "recorded_max_pe_mm": None
        if recorded is None or not recorded.get("max_pe_mm")
        else float(recorded["max_pe_mm"]),
        "recorded_envelope": _recorded_envelope(recorded),
    }
    written = [p for p in (csv_path, plot_path) if p]
    if args.json:
        print_json(summary)
        print_written(written, to_stderr=True)
        return 0
    print(f"sample {index} of {folder} with {result.method}: {result.status}")
    if m is not None:
        rec = summary["recorded_max_pe_mm"]
        print(
            f"  max P_e {m.max_pe:.6g} mm"
            + ("" if rec is None else f" (samples.csv: {rec:.6g} mm)")
            + "".join(
                f", {label} " + ("not reached" if v is None else f"{v:.6g} mm")
                for label, v in (("P_e(1)", m.pe_1), ("P_e(2)", m.pe_2))
            )
        )
        print("  peak |tau| [N m] " + ", ".join(f"{x:.3f}" for x in m.tau_max))
    env = summary["recorded_envelope"]
    if env and env["held"] is not None:
        confirmed = {True: "confirmed", False: "not confirmed", None: "not re-checked"}
        print(
            "  Theorem 2.1 envelope (samples.csv): "
            + (
                "held"
                if env["held"]
                else f"left ({confirmed[env['confirmed']]} with analyze's constants)"
            )
        )
    print(f"files: the study folder {folder}/ (its design.toml, study.toml, samples.csv)")
    print_written(written)
    return 0


def _recorded_envelope(row) -> dict | None:
    """The study's envelope check of the sample (its CSV row): held, confirmed, ratio."""
    if row is None:
        return None

    def flag(text):
        return {"true": True, "false": False}.get((text or "").strip())

    try:
        ratio = float(row.get("envelope_ratio") or "")
    except ValueError:  # empty (not checked) or edited by hand
        ratio = None
    return {
        "held": flag(row.get("envelope_held")),
        "confirmed": flag(row.get("envelope_confirmed")),
        "ratio": ratio if ratio is not None and math.isfinite(ratio) else None,
    }


def cmd_table(args) -> int:
    """``acm-design table``: all twelve experiments beside the paper's Table 2."""
    from acm_design.analysis.design_files import is_papers_design, papers_design_beside
    from acm_design.outputs.table import design_text, format_table
    from acm_design.studies.report_sections import design_section, figures_of
    from acm_design.studies.table import method_ratios, table_rows

    sim = simulator_from_args(args, progress=stderr_progress)
    suite = sim.suite
    methods = (
        suite.compared if args.methods is None else suite.check_methods(method_list(args.methods))
    )
    sampling = sampling_from_args(args, sim)
    experiments = suite.experiments(methods)
    if sampling:  # a sampled-data run has no computational delay: those environments are left out
        experiments = [e for e in experiments if not e.environment.delay]
    note_unused_options(args, sim, experiments)
    results = [sim.run(exp, **sampling) for exp in experiments]
    if "realism" in sampling:  # the paper's Table 2 is of its ideal controller
        suite = replace(suite, table2={})
    rows = table_rows(suite, results)
    ratios = method_ratios(rows, suite.proposed, suite.baseline)
    papers = is_papers_design(sim.design)  # else: your design, beside the paper's design
    reference = None if papers else papers_design_beside(sim.design)
    beside = None
    if reference is not None:
        ref = sim.variant(design=reference)
        beside = {exp.name: figures_of(ref.run(exp, **sampling)) for exp in experiments}
    if args.json:
        print_json(
            {
                "methods": list(methods),
                "rows": rows,
                "ratio": {"of": suite.proposed, "to": suite.baseline, "max_pe": ratios},
                "delay_mode": sim.settings.delay_mode,
                "delay_seconds": sim.suite.delay_seconds,
                "step": sim.settings.step,
                "horizon": sim.settings.horizon,
                "design_set": sim.design.adaptive.name,
                "design": design_section(sim.design, papers),
                "papers_design": beside,
                "friction": results[0].friction
                if results
                else {"mode": sim.settings.friction, "v_s": sim.settings.friction_vs},
                "input_files": files_of(sim.design, args),
            }
        )
    else:
        s = sim.settings
        how = (
            f"sampled-data at {sampling['sample_rate']:g} Hz ({sampling['discretization']}), "
            "the environments without a computational delay"
            + (
                "; actuators and sensors: "
                + realism_text(results[0].sampling["realism"], counts=False)
                if "realism" in sampling and results
                else ""
            )
            if sampling
            else f"delay mode {s.delay_mode} (T = {suite.delay_seconds:g} s, delay environments)"
        )
        print(
            f"methods {', '.join(methods)}; {how}; h = {s.step:g} s, horizon {s.horizon:g} s; "
            f"design set {sim.design.adaptive.name}"
            + ("" if s.friction == "none" else f"; friction {s.friction} in the true arm")
        )
        if not papers:
            whose = "your design" if beside is not None else "the paper's gains and parameters"
            print(f"{whose}: {design_text(sim.design)}")
        print(format_table(rows, ratios, suite.proposed, suite.baseline, beside, papers))
    print_footer(sim.design, args, in_json=True)
    return 0


def cmd_rate_sweep(args) -> int:
    """``acm-design rate-sweep``: max P_e and stability against the controller's sampling rate."""
    from acm_design.outputs.rate_sweep import format_rate_sweep
    from acm_design.studies.rate_sweep import parse_rates, rate_sweep

    plot_path = None if args.plot is None else check_output_file(args.plot, "--plot", IMAGE_FORMATS)
    sim = simulator_from_args(args, progress=stderr_progress)
    suite = sim.suite
    method, sep, env = args.experiment.strip().partition("/")
    methods = (
        suite.check_methods(method_list(args.methods))
        if args.methods
        else suite.check_methods([method])
    )
    experiment = suite.get(args.experiment if sep else f"{methods[0]}/{args.experiment}")
    rates = parse_rates(args.rates, sim.settings.step)
    sweep = rate_sweep(sim, experiment.environment.name, methods, rates, args.discretization)
    if plot_path:
        from acm_design.outputs.plots import SIZES
        from acm_design.outputs.rate_sweep import plot_rate_sweep

        def draw(d, fig):  # plot_rate_sweep draws on one Axes
            return plot_rate_sweep(d, fig.subplots())

        save_plot(plot_path, SIZES["rate_sweep"], draw, sweep)
    if args.json:
        print_json(sweep.to_json())
    else:
        print(format_rate_sweep(sweep))
    print_footer(sim.design, args, [plot_path] if plot_path else [])
    return 0


def cmd_report(args) -> int:
    """``acm-design report``: the complete design report."""
    import shlex
    import time

    from acm_design.outputs.report import parse_formats, write_report

    start = time.perf_counter()
    formats = parse_formats(args.format)
    out = check_output_dir(args.out, "--out")
    design = design_from_args(args)  # every option is checked before any computation
    from acm_design.simulation.runspec import SimSettings

    settings = SimSettings(**friction_from_args(args))
    command = "acm-design " + " ".join(shlex.quote(a) for a in (args.argv or []))
    results = write_report(
        design,
        out,
        formats,
        progress=stderr_progress,
        command=command,
        settings=settings,
        scaling=args.joint_scaling,
        realism_urdf=args.realism_urdf,
    )
    total = time.perf_counter() - start
    t = results["run"]["timings"]
    compile_s = t.get("compile_s", 0.0)
    written = [f"design-report.{f}" for f in formats] + ["results.json", "run.json"]
    written += results["figures"]
    verdicts = [c for c in results["analysis"]["checks"] if not c["passed"]]
    claims = (
        f"claims confirmed: {sum(c['confirmed'] for c in results['claims'])} of "
        f"{len(results['claims'])}"
        if results["design"]["is_papers_design"]
        else "the paper's claims: not checked (your design)"
    )
    print(
        f"checks: {len(results['analysis']['checks']) - len(verdicts)} of "
        f"{len(results['analysis']['checks'])} pass; {claims}"
    )
    built_now = results["run"]["cache"].get("compiled", 0)
    built = (
        f"{built_now} libraries compiled, {compile_s:.1f} s of compiler time beside the "
        "computations"
        if built_now
        else "every library from the compile cache"
    )
    print(f"time: {total:.1f} s ({built}; figures {t.get('figures_s', 0.0):.1f} s)")
    print_footer(design, args, [f"{out}/ ({', '.join(written)})"])
    return 0


# ------------------------------------------------------------------------ parser
