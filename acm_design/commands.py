"""The ``acm-design`` commands: one function per subcommand, on parsed arguments.

Each ``cmd_*`` checks every option before any computation (one-line
:class:`~acm_design.errors.InputError`) and returns the exit status; the
parser and the error handling are in :mod:`acm_design.cli`.
"""

from __future__ import annotations

import json
import sys

import numpy as np

from acm_design.errors import CheckFailed, InputError
from acm_design.files import (
    IMAGE_FORMATS,
    check_distinct,
    check_output_dir,
    check_output_file,
    dumps,
)
from acm_design.limits import check_entries, check_number


def parse_floats(text: str, name: str, count: int | None = None) -> np.ndarray:
    """Parse ``"1,2,3"`` into floats, with a one-line error naming the option."""
    try:
        values = np.array([float(x) for x in text.split(",")], dtype=float)
    except ValueError:
        raise InputError(f"{name} = {text!r}: expected comma-separated numbers") from None
    if count is not None and values.size != count:
        raise InputError(f"{name} = {text!r}: expected {count} numbers, got {values.size}")
    if not np.all(np.isfinite(values)):
        raise InputError(f"{name} = {text!r}: values must be finite (no NaN or inf)")
    return values


def _print_json(obj) -> None:
    """JSON on stdout: non-finite numbers are null, never NaN/Infinity."""
    print(dumps(obj, indent=2))


def format_matrix(mat, fmt: str = "{:12.6f}") -> str:
    """Rows of a matrix (or a vector as one row), aligned."""
    arr = np.atleast_2d(np.asarray(mat, dtype=float)) + 0.0  # no "-0.000000"
    return "\n".join("  " + " ".join(fmt.format(x) for x in row) for row in arr)


# ---------------------------------------------------------------------- commands


def cmd_model(args) -> int:
    """``acm-design model``: D, N, gravity and hand position at one state."""
    from acm_design.model.robot import load_model

    payload = check_number(args.payload, "payload", "--payload")
    digits = None if args.digits is None else check_number(args.digits, "digits", "--digits")
    model = load_model(args.model)
    q_deg = check_entries(parse_floats(args.q, "--q", model.n), "q_deg", "--q")
    qdot_deg = (
        check_entries(parse_floats(args.qdot, "--qdot", model.n), "qdot_deg_s", "--qdot")
        if args.qdot is not None
        else np.zeros(model.n)
    )
    if args.no_armature:
        model = model.with_armature(False)
    if payload:
        model = model.with_payload(payload)
    if digits is not None:
        model = model.rounded(digits)
    q, qdot = np.radians(q_deg), np.radians(qdot_deg)
    D = model.inertia(q)
    N = model.bias(q, qdot)
    G = model.gravity(q)
    hand = model.hand_position(q)
    if args.json:
        _print_json(
            {
                "model": model.describe(),
                "q_deg": q_deg,
                "qdot_deg_s": qdot_deg,
                "D": D,
                "N": N,
                "gravity": G,
                "hand_position_m": hand,
            }
        )
        return 0
    print(f"model: {model.describe()}")
    print(f"q    [deg]   = {np.round(q_deg, 6).tolist()}")
    print(f"qdot [deg/s] = {np.round(qdot_deg, 6).tolist()}")
    print("D(q) [kg m^2]                          (3.1)")
    print(format_matrix(D))
    print("N(q, qdot) [N m]  Coriolis+centrifugal+gravity (3.1)")
    print(format_matrix(N))
    print("gravity N(q, 0) [N m]")
    print(format_matrix(G))
    print("hand position [m] (base frame)")
    print(format_matrix(hand))
    return 0


def cmd_trajectory(args) -> int:
    """``acm-design trajectory``: q_d, qdot_d, qddot_d at given times."""
    from acm_design.model.trajectory import load_trajectory

    traj = load_trajectory(args.file)
    if args.t is not None:
        times = check_entries(parse_floats(args.t, "--t"), "t", "--t")
    else:
        times = np.array(sorted(set(traj.times) | {traj.hold_until}))
    rows = []
    for t in times:
        q, v, a = traj(float(t))
        rows.append(
            {
                "t": float(t),
                "q_d_deg": np.degrees(q).tolist(),
                "qdot_d_deg_s": np.degrees(v).tolist(),
                "qddot_d_deg_s2": np.degrees(a).tolist(),
            }
        )
    if args.json:
        _print_json({"source": traj.source, "samples": rows})
        return 0
    n = traj.n
    head = ["t [s]"] + [f"q{j + 1} [deg]" for j in range(n)]
    head += [f"qd{j + 1} [deg/s]" for j in range(n)] + [f"qdd{j + 1} [deg/s2]" for j in range(n)]
    print("4-3-4 reference trajectory (Section 4) from", traj.source)
    print(" ".join(f"{h:>14}" for h in head))
    for r in rows:
        vals = [r["t"], *r["q_d_deg"], *r["qdot_d_deg_s"], *r["qddot_d_deg_s2"]]
        print(" ".join(f"{x + 0.0:14.6f}" for x in np.round(vals, 9)))
    return 0


def parse_matrix(text: str | None, name: str):
    """A scalar, comma-separated diagonal, or a JSON list of rows; None stays None."""
    if text is None:
        return None
    text = text.strip()
    if text.startswith("["):
        try:
            return json.loads(text)
        except (json.JSONDecodeError, RecursionError):
            raise InputError(f"{name} = {text!r}: not a valid matrix (JSON list of rows)") from None
    values = parse_floats(text, name)
    return float(values[0]) if values.size == 1 else values.tolist()


def design_options(args) -> dict:
    """The design options given (``--design FILE`` merged under the command line's).

    Returns the overrides of :func:`acm_design.analysis.design.load_design`,
    with ``design_set`` when one is chosen.
    """
    from acm_design.analysis.design_files import read_design_file

    if args.box == "joint_limits" and args.box_margin is not None:
        raise InputError(
            f"--box-margin = {args.box_margin!r} with --box joint_limits: the margin widens the "
            "trajectory's box only"
        )
    options = {
        "kp": parse_matrix(args.kp, "--kp"),
        "kv": parse_matrix(args.kv, "--kv"),
        "Lambda": parse_matrix(args.Lambda, "--Lambda"),
        "filter_pole": args.filter_pole,
        "beta": args.beta,
        "gamma": args.gamma,
        "eps": args.eps,
        "leakage": args.leakage,
        "L": parse_matrix(args.L, "--L"),
        "Q": parse_matrix(args.Q, "--Q"),
        "payload": args.payload,
        "digits": args.digits,
        "box": args.box,
        "box_margin_deg": args.box_margin,
        "samples": args.samples,
        "design_set": args.design_set,
    }
    given = {k: v for k, v in options.items() if v is not None}
    from_file = {} if args.design is None else read_design_file(args.design)
    if "Lambda" in given:  # the command line's Lambda replaces the file's kp/kv
        from_file = {k: v for k, v in from_file.items() if k not in ("kp", "kv")}
    if "kp" in given or "kv" in given:
        from_file.pop("Lambda", None)
    return {**from_file, **given}


def design_from_args(args):
    """The Design of the shared design options (defaults from the experiments file)."""
    from acm_design.analysis.design import load_design_options

    return load_design_options(args.experiments, design_options(args))


def cmd_analyze(args) -> int:
    """``acm-design analyze``: every design check and the Theorem 2.1 bounds."""
    from acm_design.analysis import analyze, format_text

    design = design_from_args(args)
    result = analyze(design)
    if args.json:
        _print_json(result.as_dict())
    else:
        print(format_text(result))
    if not result.passed:  # the whole table is out; then one line and exit 1
        sys.stdout.flush()
        raise CheckFailed(result.failure())
    return 0


def simulator_from_args(args, progress=None, experiment: str | None = None):
    """A Simulator for the simulation options (design set, step, horizon, delay).

    With ``experiment``, ``--delay`` and ``--delay-mode`` are refused for an
    experiment whose environment has no delay (they would be ignored).
    """
    from dataclasses import replace

    from acm_design.simulation.experiments import load_experiments
    from acm_design.simulation.simulate import SimSettings, Simulator

    delay, delay_mode = getattr(args, "delay", None), getattr(args, "delay_mode", None)
    if delay_mode == "":
        raise InputError("--delay-mode: empty (known: none, model, loop, sampled)")
    design = design_from_args(args)
    suite = load_experiments(args.experiments)
    if delay is not None:
        if delay_mode == "none":
            raise InputError(f"--delay = {delay!r} with --delay-mode none: it would be ignored")
        suite = replace(suite, delay_seconds=check_number(delay, "delay", "--delay"))
    settings = SimSettings(
        step=check_number(args.step, "step", "--step"),
        horizon=check_number(args.horizon, "horizon", "--horizon"),
        delay_mode=delay_mode or "model",
    )
    if experiment is not None:
        exp = suite.get(experiment)
        if not exp.environment.delay:
            for option, value in (("--delay", delay), ("--delay-mode", delay_mode)):
                if value is not None:
                    with_delay = ", ".join(e for e, env in suite.environments.items() if env.delay)
                    raise InputError(
                        f"{option} = {value!r}: {exp.name} has no computational delay "
                        f"(environment {exp.environment.name}); the delay environments are "
                        f"{with_delay}"
                    )
    if delay is not None:
        settings.delay_steps(suite.delay_seconds)  # a whole number of steps, checked now
    return Simulator(design=design, suite=suite, settings=settings, progress=progress)


def sampling_from_args(args, sim) -> dict:
    """``sample_rate``/``discretization`` keywords of ``Simulator.run`` (checked now)."""
    if args.sample_rate is None:
        if args.discretization != "euler":
            raise InputError("--discretization: only with --sample-rate")
        return {}
    from acm_design.simulation.sampled import sample_steps

    if args.delay_mode is not None:
        raise InputError(
            "--delay-mode with --sample-rate: the sampled-data loop is its own delay model "
            "(the 'sampled' mode is --sample-rate 1/T)"
        )
    sample_steps(args.sample_rate, sim.settings.step)  # a whole number of steps, or one line
    return {"sample_rate": args.sample_rate, "discretization": args.discretization}


def _stderr_progress(message: str) -> None:
    if sys.stderr.isatty():
        print(f"... {message}", file=sys.stderr, flush=True)


def cmd_simulate(args) -> int:
    """``acm-design simulate ACM/L``: one experiment, its metrics and signals."""
    csv_path = None if args.csv is None else check_output_file(args.csv, "--csv")
    plot_path = None if args.plot is None else check_output_file(args.plot, "--plot", IMAGE_FORMATS)
    sim = simulator_from_args(args, progress=_stderr_progress, experiment=args.experiment)
    check_distinct(
        {"--csv": csv_path, "--plot": plot_path},
        inputs=[sim.suite.path, sim.model.arm.path, sim.trajectory.source],
    )
    experiment = sim.suite.get(args.experiment)
    sampling = sampling_from_args(args, sim)
    result = sim.run(experiment, **sampling)
    continuous = sim.run(experiment) if sampling else None  # reported beside the sampled run
    paper = sim.suite.paper_value(experiment)
    if csv_path:
        from acm_design.outputs.plots import write_csv

        write_csv(result, csv_path)
    if plot_path:
        from acm_design.outputs.plots import plot_run, save_figure

        save_figure(plot_run(result), plot_path)
    summary = {
        "experiment": result.name,
        "status": result.status,
        "delay_mode": result.delay_mode,
        "delay_seconds": sim.suite.delay_seconds if result.delay_mode != "none" else None,
        "method": result.method,
        "metrics": None if result.metrics is None else result.metrics.as_dict(),
        "paper": paper,
        "step": sim.settings.step,
        "horizon": sim.settings.horizon,
        "design_set": sim.design.adaptive.name,
        "sampling": result.sampling,
        "continuous": None
        if continuous is None
        else {
            "status": continuous.status,
            "metrics": None if continuous.metrics is None else continuous.metrics.as_dict(),
        },
    }
    if args.json:
        _print_json(summary)
        return 0
    delay = f", T = {sim.suite.delay_seconds:g} s" if result.delay_mode != "none" else ""
    if result.sampling:
        sp = result.sampling
        delay = f", sampled-data at {sp['rate_hz']:g} Hz ({sp['discretization']})"
    print(
        f"{result.name}: {result.status} (delay mode: {result.delay_mode}{delay}, "
        f"h = {sim.settings.step:g} s, design set {sim.design.adaptive.name})"
    )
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
    return 0


def cmd_table(args) -> int:
    """``acm-design table``: all twelve experiments beside the paper's Table 2."""
    from acm_design.outputs.table import format_table, method_ratios, table_rows

    sim = simulator_from_args(args, progress=_stderr_progress)
    suite = sim.suite
    methods = (
        suite.compared if args.methods is None else suite.check_methods(_method_list(args.methods))
    )
    sampling = sampling_from_args(args, sim)
    results = [sim.run(exp, **sampling) for exp in suite.experiments(methods)]
    rows = table_rows(suite, results)
    ratios = method_ratios(rows, suite.proposed, suite.baseline)
    if args.json:
        _print_json(
            {
                "methods": list(methods),
                "rows": rows,
                "ratio": {"of": suite.proposed, "to": suite.baseline, "max_pe": ratios},
                "delay_mode": sim.settings.delay_mode,
                "delay_seconds": sim.suite.delay_seconds,
                "step": sim.settings.step,
                "horizon": sim.settings.horizon,
                "design_set": sim.design.adaptive.name,
            }
        )
    else:
        s = sim.settings
        how = (
            f"sampled-data at {sampling['sample_rate']:g} Hz ({sampling['discretization']})"
            if sampling
            else f"delay mode {s.delay_mode} (T = {suite.delay_seconds:g} s, delay environments)"
        )
        print(
            f"methods {', '.join(methods)}; {how}; h = {s.step:g} s, horizon {s.horizon:g} s; "
            f"design set {sim.design.adaptive.name}"
        )
        print(format_table(rows, ratios, suite.proposed, suite.baseline))
    return 0


def cmd_rate_sweep(args) -> int:
    """``acm-design rate-sweep``: max P_e and stability against the controller's sampling rate."""
    from acm_design.outputs.rate_sweep import format_rate_sweep, parse_rates, rate_sweep

    plot_path = None if args.plot is None else check_output_file(args.plot, "--plot", IMAGE_FORMATS)
    sim = simulator_from_args(args, progress=_stderr_progress)
    suite = sim.suite
    method, sep, env = args.experiment.strip().partition("/")
    methods = (
        suite.check_methods(_method_list(args.methods))
        if args.methods
        else suite.check_methods([method])
    )
    experiment = suite.get(args.experiment if sep else f"{methods[0]}/{args.experiment}")
    rates = parse_rates(args.rates, sim.settings.step)
    data = rate_sweep(sim, experiment.environment.name, methods, rates, args.discretization)
    if plot_path:
        from acm_design.outputs.plots import SIZES, new_figure, save_figure, styled
        from acm_design.outputs.rate_sweep import plot_rate_sweep

        fig = new_figure(SIZES["rate_sweep"])
        styled(plot_rate_sweep)(data, fig.subplots())
        save_figure(fig, plot_path)
    if args.json:
        _print_json(data)
    else:
        print(format_rate_sweep(data))
    return 0


def cmd_bench(args) -> int:
    """``acm-design bench``: compiled vs VM vs a Python RK4 loop over roboticstoolbox-python."""
    from acm_design.outputs.bench import format_bench, run_bench

    repeats = check_number(args.repeats, "repeats", "--repeats")
    result = run_bench(repeats=repeats, progress=_stderr_progress)
    if args.json:
        _print_json(result)
    else:
        print(format_bench(result))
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
    command = "acm-design " + " ".join(shlex.quote(a) for a in (args.argv or []))
    results = write_report(design, out, formats, progress=_stderr_progress, command=command)
    total = time.perf_counter() - start
    t = results["run"]["timings"]
    compile_s = t.get("compile_s", 0.0)
    written = [f"design-report.{f}" for f in formats] + ["results.json", "run.json"]
    written += results["figures"]
    print(f"report written to {out}/: {', '.join(written)}")
    verdicts = [c for c in results["analysis"]["checks"] if not c["passed"]]
    print(
        f"checks: {len(results['analysis']['checks']) - len(verdicts)} of "
        f"{len(results['analysis']['checks'])} pass; claims confirmed: "
        f"{sum(c['confirmed'] for c in results['claims'])} of {len(results['claims'])}"
    )
    cache = "compiled now" if results["run"]["cache"]["built_now"] else "cached artifact reused"
    print(
        f"time: {total:.1f} s cold ({cache}, compile {compile_s:.1f} s); "
        f"warm (without compiling) {total - compile_s:.1f} s"
    )
    return 0


# ------------------------------------------------------------------------ parser


def cmd_export_c(args) -> int:
    """``acm-design export-c``: a designed controller as a standalone sampled-data C99 library."""
    from acm_design.outputs.export_c import export_c
    from acm_design.simulation.simulate import Simulator

    design = design_from_args(args)  # every option is checked before anything is written
    sim = Simulator(design=design, progress=_stderr_progress)
    res = export_c(
        args.out,
        method=args.method,
        rate_hz=check_number(args.rate, "sample_rate", "--rate"),
        discretization=args.discretization,
        trajectory=args.trajectory,
        prefix=args.prefix,
        environment=args.environment,
        force=args.force,
        simulator=sim,
    )
    if args.json:
        _print_json(
            {
                "out": str(res.out),
                "name": res.name,
                "files": res.files,
                "sample_time": res.sample_time,
                "steps_per_sample": res.steps_per_sample,
                "work": res.work,
            }
        )
        return 0
    total = sum(res.files.values()) / 1024
    print(
        f"exported {args.method.upper()} as {res.name}_step() at {1 / res.sample_time:g} Hz "
        f"({args.discretization}) into {res.out}/: {len(res.files)} files, {total:.0f} kB"
    )
    print(f"  build and run the closed-loop example: make -C {res.out} run")
    return 0


def _method_list(text: str) -> list[str]:
    """``"ACM,SL"`` -> names; an empty entry (``"ACM,,SL"``) is an error."""
    names = [m.strip() for m in text.split(",")]
    if not all(names):
        raise InputError(f"--methods = {text!r}: an empty method name")
    return names


def cmd_sweep(args) -> int:
    """``acm-design sweep NAME=START:STOP:N ...``: the design analysed and simulated on a grid."""
    from acm_design.outputs.sweep import format_sweep, parse_range, plot_sweep, sweep

    plot_path = None if args.plot is None else check_output_file(args.plot, "--plot", IMAGE_FORMATS)
    ranges = dict(parse_range(text, args.log) for text in args.ranges)
    if len(ranges) != len(args.ranges):
        raise InputError("sweep: a parameter is named twice")
    base = design_options(args)
    for name in ranges:
        if name in base:
            raise InputError(f"sweep {name}: also given as an option or in the design file")
    sim = simulator_from_args(args, progress=_stderr_progress)
    data = sweep(sim, ranges, args.experiment, base)
    if plot_path:
        from acm_design.outputs.plots import new_figure, save_figure, styled

        fig = new_figure((11, 4))
        styled(plot_sweep)(data, fig)
        save_figure(fig, plot_path)
    if args.json:
        _print_json(data)
    else:
        print(format_sweep(data))
    return 0


def cmd_explore(args) -> int:
    """``acm-design explore --snapshot FILE [--set NAME=VALUE ...] [--save-design FILE]``."""
    from acm_design.outputs.explorer import Explorer, parse_set

    snapshot = (
        None
        if args.snapshot is None
        else check_output_file(args.snapshot, "--snapshot", IMAGE_FORMATS)
    )
    save = (
        None if args.save_design is None else check_output_file(args.save_design, "--save-design")
    )
    if snapshot is None and save is None:
        raise InputError(
            "explore: the interactive window is not built yet; give --snapshot FILE.png "
            "and/or --save-design FILE.toml"
        )
    changes = parse_set(args.set)
    sim = simulator_from_args(args, progress=_stderr_progress)
    explorer = Explorer(sim, args.environment, base=design_options(args))
    state = explorer.set(**changes) if changes else explorer.state
    if snapshot is not None:
        from acm_design.outputs.plots import new_figure, save_figure, styled

        fig = new_figure((14, 7.5))
        styled(explorer.draw)(fig)
        save_figure(fig, snapshot)
    if save is not None:
        from acm_design.files import write_text

        write_text(save, explorer.design_file())
    m = state["metrics"]
    summary = ", ".join(
        f"{k} max P_e {v.max_pe:.4g} mm" if v is not None else f"{k} unstable" for k, v in m.items()
    )
    print(
        f"explore: checks {'pass' if state['passed'] else 'FAIL'}; slowest pole "
        f"{state['slowest_pole']:.4g}; {summary or 'not simulated (A is not Hurwitz)'}"
    )
    return 0
