"""Command-line interface: ``acm-design <command>``.

Exit status (README, "Errors and exit codes"):

* 0 -- done;
* 1 -- a check of the paper's assumptions failed (``analyze`` prints the whole
  PASS/FAIL table first; ``report`` stops before simulating);
* 2 -- bad input: an option, a data file or an environment variable; one line
  ``acm-design: error: ...`` on stderr naming the field and the value, never
  a traceback (argparse's usage errors too; the usage is shown by ``--help``);
* 130 -- interrupted (SIGINT), 143 -- terminated (SIGTERM): one line, no
  partial output files;
* 141 -- the output pipe was closed (``| head``): quietly.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import warnings

import numpy as np

from acm_design.errors import CheckFailed, InputError
from acm_design.files import IMAGE_FORMATS, check_output_dir, check_output_file, dumps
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
        if args.qdot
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


def design_from_args(args):
    """The Design of the shared design options (defaults from the experiments file)."""
    from acm_design.analysis.design import load_design

    return load_design(
        args.experiments,
        design_set=args.design_set,
        kp=parse_matrix(args.kp, "--kp"),
        kv=parse_matrix(args.kv, "--kv"),
        Lambda=parse_matrix(args.Lambda, "--Lambda"),
        filter_pole=args.filter_pole,
        beta=args.beta,
        gamma=args.gamma,
        eps=args.eps,
        leakage=args.leakage,
        L=parse_matrix(args.L, "--L"),
        Q=parse_matrix(args.Q, "--Q"),
        payload=args.payload,
        digits=args.digits,
        box=args.box,
        box_margin_deg=args.box_margin,
        samples=args.samples,
    )


def add_design_options(p: argparse.ArgumentParser) -> None:
    """The paper's design options (defaults: models/paper_experiments.toml)."""
    g = p.add_argument_group("design (defaults: the paper's, from the experiments file)")
    g.add_argument("--experiments", default="paper_experiments", help="experiments file")
    g.add_argument("--design-set", help="footnote design set of Table 1: '*', '+' or '#'")
    g.add_argument("--kp", help="Kp: scalar (x I), diagonal a,b,c or JSON rows")
    g.add_argument("--kv", help="Kv: scalar (x I), diagonal or JSON rows")
    g.add_argument("--Lambda", help="Theorem 3.1: Kv = 2 Lambda, Kp = Lambda^2 (diagonal)")
    g.add_argument("--filter-pole", type=float, help="alpha of the filter (3.11)")
    g.add_argument("--beta", type=float, help="beta of (3.9)")
    g.add_argument("--gamma", type=float, help="gamma of (3.9)")
    g.add_argument("--eps", type=float, help="epsilon of (2.9)")
    g.add_argument("--leakage", type=float, help="lambda of the adaptive law (2.7)")
    g.add_argument("--L", help="adaptation gain L of (2.7): scalar, diagonal or JSON rows")
    g.add_argument("--Q", help="Q of the Lyapunov equation (2.5) (paper: unstated; default I)")
    g.add_argument("--payload", type=float, help="payload of the true arm [kg]")
    g.add_argument("--digits", help="nominal model's significant digits, or 'none'")
    g.add_argument("--box", choices=["trajectory", "joint_limits"], help="worst-case search box")
    g.add_argument("--box-margin", type=float, help="margin around the trajectory box [deg]")
    g.add_argument("--samples", type=int, help="dense samples per worst-case search")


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

    from acm_design.analysis.design import load_design
    from acm_design.simulation.experiments import load_experiments
    from acm_design.simulation.simulate import SimSettings, Simulator

    design = load_design(args.experiments, design_set=args.design_set)
    suite = load_experiments(args.experiments)
    if args.delay is not None:
        suite = replace(suite, delay_seconds=check_number(args.delay, "delay", "--delay"))
    settings = SimSettings(
        step=check_number(args.step, "step", "--step"),
        horizon=check_number(args.horizon, "horizon", "--horizon"),
        delay_mode=args.delay_mode or "model",
    )
    if experiment is not None:
        exp = suite.get(experiment)
        if not exp.environment.delay:
            for option, value in (("--delay", args.delay), ("--delay-mode", args.delay_mode)):
                if value is not None:
                    with_delay = ", ".join(e for e, env in suite.environments.items() if env.delay)
                    raise InputError(
                        f"{option} = {value!r}: {exp.name} has no computational delay "
                        f"(environment {exp.environment.name}); the delay environments are "
                        f"{with_delay}"
                    )
    if args.delay is not None:
        settings.delay_steps(suite.delay_seconds)  # a whole number of steps, checked now
    return Simulator(design=design, suite=suite, settings=settings, progress=progress)


def add_sim_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``simulate`` and ``table``."""
    g = p.add_argument_group("simulation")
    g.add_argument("--experiments", default="paper_experiments", help="experiments file")
    g.add_argument("--design-set", help="footnote design set of Table 1: '*', '+' or '#'")
    g.add_argument(
        "--delay-mode",
        help="how the delay acts (delay environments only): model (N_o, D_o late; default), "
        "loop (torque late), sampled (controller every T, zero-order hold), none",
    )
    g.add_argument("--delay", type=float, help="computational delay T [s] (default: the file's)")
    g.add_argument("--step", type=float, default=0.0005, help="RK4 step h [s] (default 0.0005)")
    g.add_argument("--horizon", type=float, default=2.0, help="final time [s] (default 2)")
    g.add_argument(
        "--sample-rate",
        type=float,
        help="run the controller sampled-data at this rate [Hz] (zero-order hold; what the "
        "exported C does); its period must be a whole number of steps",
    )
    g.add_argument(
        "--discretization",
        choices=["euler", "rk4"],
        default="euler",
        help="how a sampled-data controller's states advance over a period (default euler)",
    )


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
    experiment = sim.suite.get(args.experiment)
    sampling = sampling_from_args(args, sim)
    result = sim.run(experiment, **sampling)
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
    return 0


def cmd_table(args) -> int:
    """``acm-design table``: all twelve experiments beside the paper's Table 2."""
    from acm_design.outputs.table import format_table, method_ratios, table_rows

    sim = simulator_from_args(args, progress=_stderr_progress)
    suite = sim.suite
    methods = (
        suite.compared
        if args.methods is None
        else suite.check_methods([m for m in args.methods.split(",") if m.strip()] or [""])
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
        print(format_table(rows, ratios, suite.proposed, suite.baseline))
    return 0


def cmd_rate_sweep(args) -> int:
    """``acm-design rate-sweep``: max P_e and stability against the controller's sampling rate."""
    from acm_design.outputs.rate_sweep import format_rate_sweep, parse_rates, rate_sweep

    plot_path = None if args.plot is None else check_output_file(args.plot, "--plot", IMAGE_FORMATS)
    args.delay, args.delay_mode, args.sample_rate = None, None, None
    sim = simulator_from_args(args, progress=_stderr_progress)
    suite = sim.suite
    method, sep, env = args.experiment.strip().partition("/")
    methods = (
        suite.check_methods([m for m in args.methods.split(",") if m.strip()] or [""])
        if args.methods
        else suite.check_methods([method])
    )
    experiment = suite.get(args.experiment if sep else f"{methods[0]}/{args.experiment}")
    rates = parse_rates(args.rates, sim.settings.step)
    data = rate_sweep(sim, experiment.environment.name, methods, rates, args.discretization)
    if plot_path:
        from acm_design.outputs.plots import _pyplot, save_figure
        from acm_design.outputs.rate_sweep import plot_rate_sweep

        fig, ax = _pyplot().subplots(figsize=(7, 4))
        plot_rate_sweep(data, ax)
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


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors turned into the one-line InputError (exit 2)."""

    def error(self, message):
        raise InputError(f"{message} (see '{self.prog} --help')")


def build_parser() -> argparse.ArgumentParser:
    """The ``acm-design`` argument parser with all subcommands."""
    parser = _Parser(prog="acm-design", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("model", help="inertia matrix, bias torques, gravity and hand position")
    p.add_argument("--model", default="puma560", help="model name in models/ or a TOML path")
    p.add_argument("--q", required=True, help="joint angles [deg], comma-separated")
    p.add_argument("--qdot", help="joint velocities [deg/s], comma-separated (default 0)")
    p.add_argument("--payload", type=float, default=0.0, help="point-mass payload at the hand [kg]")
    p.add_argument(
        "--digits", type=int, help="nominal model: round inertial parameters to N digits"
    )
    p.add_argument("--no-armature", action="store_true", help="leave out the motor inertia Jm*G^2")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_model)

    p = sub.add_parser("trajectory", help="the 4-3-4 reference trajectory q_d(t)")
    p.add_argument("--file", default="paper_trajectory", help="trajectory name or TOML path")
    p.add_argument("--t", help="times [s], comma-separated (default: the via-point times)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_trajectory)

    p = sub.add_parser(
        "analyze", help="poles, Lyapunov P, uncertainty constants, Theorem 2.1 bounds"
    )
    add_design_options(p)
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser("simulate", help="simulate one experiment of Table 1 (e.g. ACM/L)")
    p.add_argument(
        "experiment", help="METHOD/ENV: ACM, CTM, PID, SL (the experiments file's) / P, PD, ..."
    )
    add_sim_options(p)
    p.add_argument("--json", action="store_true", help="machine-readable summary")
    p.add_argument("--csv", help="write every step's signals to this CSV file")
    p.add_argument("--plot", help="write a figure (hand error, joint errors, estimates) to a PNG")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("table", help="Table 2 reproduced beside the paper (any methods)")
    add_sim_options(p)
    p.add_argument(
        "--methods",
        help="comma-separated methods of the experiments file (default: the paper's ACM,CTM)",
    )
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_table)

    p = sub.add_parser(
        "rate-sweep", help="max P_e and stability against the controller's sampling rate"
    )
    p.add_argument("--experiment", default="ACM/L", help="METHOD/ENV (default ACM/L)")
    p.add_argument("--methods", help="comma-separated methods (default: the experiment's)")
    p.add_argument(
        "--rates", help="comma-separated rates [Hz] (default 20,50,100,200,500,1000,2000)"
    )
    p.add_argument(
        "--discretization", choices=["euler", "rk4"], default="euler", help="controller states"
    )
    p.add_argument("--experiments", default="paper_experiments", help="experiments file")
    p.add_argument("--design-set", help="footnote design set of Table 1: '*', '+' or '#'")
    p.add_argument("--step", type=float, default=0.0005, help="RK4 step h [s] (default 0.0005)")
    p.add_argument("--horizon", type=float, default=2.0, help="final time [s] (default 2)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--plot", help="write the figure (png, pdf or svg)")
    p.set_defaults(func=cmd_rate_sweep)

    p = sub.add_parser("report", help="the complete design report (Markdown, HTML, PNG, JSON)")
    p.add_argument("--out", default="reports", help="output folder (default reports/)")
    p.add_argument("--format", default="md,html", help="md, html or md,html (default)")
    add_design_options(p)
    p.set_defaults(func=cmd_report)

    p = sub.add_parser(
        "bench", help="benchmark: compiled closed loop vs CasADi VM vs a roboticstoolbox RK4 loop"
    )
    p.add_argument("--repeats", type=int, default=5, help="timed runs per variant (median)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_bench)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is so that ``finally`` blocks clean up."""


class _Signals:
    """SIGINT/SIGTERM handlers for one :func:`main` call.

    Each raises at once (KeyboardInterrupt / :class:`Terminated`) so that
    ``finally`` blocks remove temporary files; it also records the signal,
    because an exception raised inside a call into CasADi's C++ may come back
    as another exception type (SWIG reports it as a failed argument
    conversion).
    """

    EXIT = {signal.SIGINT: (130, "interrupted"), signal.SIGTERM: (143, "terminated")}

    def __init__(self):
        self.received = None
        self.previous = {}

    def __enter__(self):
        for sig in self.EXIT:
            try:
                self.previous[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread: leave signals alone
                pass
        return self

    def _handle(self, signum, _frame):
        self.received = signum
        raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt

    def __exit__(self, *_exc):
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        return False


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _warning_line(message, category, filename, lineno, line=None):
    text = _one_line(message).removeprefix("acm-design: ")
    return f"acm-design: warning: {text}\n"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acm-design`` console script (exit status: module doc)."""
    old_format = warnings.formatwarning
    warnings.formatwarning = _warning_line
    with _Signals() as signals:
        try:
            args = build_parser().parse_args(argv)
            args.argv = list(sys.argv[1:] if argv is None else argv)
            return args.func(args)
        except InputError as exc:
            print(f"acm-design: error: {_one_line(exc)}", file=sys.stderr)
            return 2
        except CheckFailed as exc:
            print(f"acm-design: check failed: {_one_line(exc)}", file=sys.stderr)
            return 1
        except BrokenPipeError:
            _silence_stdout()
            return 141
        except (KeyboardInterrupt, Exception):
            if isinstance(sys.exc_info()[1], Terminated):
                signals.received = signal.SIGTERM
            elif isinstance(sys.exc_info()[1], KeyboardInterrupt):
                signals.received = signals.received or signal.SIGINT
            if signals.received is None:
                raise  # a bug: keep its traceback
            status, word = _Signals.EXIT[signals.received]
            print(f"acm-design: {word}", file=sys.stderr)
            return status
        finally:
            warnings.formatwarning = old_format


def _silence_stdout() -> None:
    """After a closed pipe: point stdout at /dev/null so the exit flush stays quiet."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
