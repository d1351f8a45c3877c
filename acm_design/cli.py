"""Command-line interface: ``acm-design <command>``.

Every user error (bad option, bad data file, violated assumption) ends with one
line ``acm-design: error: ...`` on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from acm_design.errors import InputError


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


def format_matrix(mat, fmt: str = "{:12.6f}") -> str:
    """Rows of a matrix (or a vector as one row), aligned."""
    arr = np.atleast_2d(np.asarray(mat, dtype=float)) + 0.0  # no "-0.000000"
    return "\n".join("  " + " ".join(fmt.format(x) for x in row) for row in arr)


# ---------------------------------------------------------------------- commands


def cmd_model(args) -> int:
    """``acm-design model``: D, N, gravity and hand position at one state."""
    from acm_design.robot import load_model

    model = load_model(args.model)
    if args.no_armature:
        model = model.with_armature(False)
    if args.payload:
        model = model.with_payload(args.payload)
    if args.digits is not None:
        model = model.rounded(args.digits)
    q = np.radians(parse_floats(args.q, "--q", model.n))
    qdot = (
        np.radians(parse_floats(args.qdot, "--qdot", model.n)) if args.qdot else np.zeros(model.n)
    )
    D = model.inertia(q)
    N = model.bias(q, qdot)
    G = model.gravity(q)
    hand = model.hand_position(q)
    if args.json:
        print(
            json.dumps(
                {
                    "model": model.describe(),
                    "q_deg": np.degrees(q).tolist(),
                    "qdot_deg_s": np.degrees(qdot).tolist(),
                    "D": D.tolist(),
                    "N": N.tolist(),
                    "gravity": G.tolist(),
                    "hand_position_m": hand.tolist(),
                },
                indent=2,
            )
        )
        return 0
    print(f"model: {model.describe()}")
    print(f"q    [deg]   = {np.degrees(q).round(6).tolist()}")
    print(f"qdot [deg/s] = {np.degrees(qdot).round(6).tolist()}")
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
    from acm_design.trajectory import load_trajectory

    traj = load_trajectory(args.file)
    if args.t is not None:
        times = parse_floats(args.t, "--t")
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
        print(json.dumps({"source": traj.source, "samples": rows}, indent=2))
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
        except json.JSONDecodeError:
            raise InputError(f"{name} = {text!r}: not a valid matrix (JSON list of rows)") from None
    values = parse_floats(text, name)
    return float(values[0]) if values.size == 1 else values.tolist()


def design_from_args(args):
    """The Design of the shared design options (defaults from the experiments file)."""
    from acm_design.design import load_design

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
        print(json.dumps(result.as_dict(), indent=2))
    else:
        print(format_text(result))
    return 0


def simulator_from_args(args, progress=None):
    """A Simulator for the simulation options (design set, step, horizon, delay)."""
    from dataclasses import replace

    from acm_design.design import load_design
    from acm_design.experiments import load_experiments
    from acm_design.simulate import SimSettings, Simulator

    design = load_design(args.experiments, design_set=args.design_set)
    suite = load_experiments(args.experiments)
    if args.delay is not None:
        if not args.delay > 0:
            raise InputError(f"--delay = {args.delay!r} s: must be > 0")
        suite = replace(suite, delay_seconds=args.delay)
    settings = SimSettings(step=args.step, horizon=args.horizon, delay_mode=args.delay_mode)
    return Simulator(design=design, suite=suite, settings=settings, progress=progress)


def add_sim_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``simulate`` and ``table``."""
    g = p.add_argument_group("simulation")
    g.add_argument("--experiments", default="paper_experiments", help="experiments file")
    g.add_argument("--design-set", help="footnote design set of Table 1: '*', '+' or '#'")
    g.add_argument(
        "--delay-mode",
        default="model",
        help="how the delay acts: model (N_o, D_o late; default), loop (torque late), "
        "sampled (controller every T, zero-order hold), none",
    )
    g.add_argument("--delay", type=float, help="computational delay T [s] (default: the file's)")
    g.add_argument("--step", type=float, default=0.0005, help="RK4 step h [s] (default 0.0005)")
    g.add_argument("--horizon", type=float, default=2.0, help="final time [s] (default 2)")


def _stderr_progress(message: str) -> None:
    if sys.stderr.isatty():
        print(f"... {message}", file=sys.stderr, flush=True)


def cmd_simulate(args) -> int:
    """``acm-design simulate ACM/L``: one experiment, its metrics and signals."""
    sim = simulator_from_args(args, progress=_stderr_progress)
    experiment = sim.suite.get(args.experiment)
    for path, what in ((args.csv, "--csv"), (args.plot, "--plot")):
        if path is not None and not path.strip():
            raise InputError(f"{what}: empty file name")
    result = sim.run(experiment)
    paper = sim.suite.paper_value(experiment)
    if args.csv:
        from acm_design.plots import write_csv

        write_csv(result, args.csv)
    if args.plot:
        from acm_design.plots import plot_run

        plot_run(result, args.plot)
    summary = {
        "experiment": result.name,
        "status": result.status,
        "delay_mode": result.delay_mode,
        "metrics": result.metrics,
        "paper": paper,
        "step": sim.settings.step,
        "horizon": sim.settings.horizon,
        "design_set": sim.design.adaptive.name,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(
        f"{result.name}: {result.status} (delay mode: {result.delay_mode}, "
        f"h = {sim.settings.step:g} s, design set {sim.design.adaptive.name})"
    )
    if result.metrics:
        m = result.metrics
        for key, label, pkey in (
            ("max_pe", "max P_e [mm]", "max"),
            ("pe_1", "P_e(1) [mm]", "at1"),
            ("pe_2", "P_e(2) [mm]", "at2"),
        ):
            ref = f"   (paper {paper[pkey]:.4g})" if paper else ""
            print(f"  {label:14s} {m[key]:12.6g}{ref}")
        print("  peak |tau| [N m] " + ", ".join(f"{x:.3f}" for x in m["tau_max"]))
        print("  RMS tau [N m]    " + ", ".join(f"{x:.3f}" for x in m["tau_rms"]))
        print("  final theta_hat  " + ", ".join(f"{x:.5g}" for x in m["theta_hat_final"]))
    return 0


def cmd_table(args) -> int:
    """``acm-design table``: all twelve experiments beside the paper's Table 2."""
    from acm_design.table import format_table, method_ratios, table_rows

    sim = simulator_from_args(args, progress=_stderr_progress)
    results = sim.run_all()
    rows = table_rows(sim, results)
    ratios = method_ratios(rows)
    if args.json:
        print(
            json.dumps(
                {
                    "rows": rows,
                    "acm_ctm_ratio": ratios,
                    "delay_mode": sim.settings.delay_mode,
                    "design_set": sim.design.adaptive.name,
                },
                indent=2,
            )
        )
    else:
        print(format_table(rows, ratios))
    return 0


def cmd_bench(args) -> int:
    """``acm-design bench``: compiled vs VM vs a plain NumPy loop."""
    from acm_design.bench import format_bench, run_bench

    result = run_bench(repeats=args.repeats, progress=_stderr_progress)
    print(json.dumps(result, indent=2) if args.json else format_bench(result))
    return 0


def cmd_report(args) -> int:
    """``acm-design report``: the complete design report."""
    import shlex
    import time

    from acm_design.report import parse_formats, prepare_out, write_report

    start = time.perf_counter()
    formats = parse_formats(args.format)
    design = design_from_args(args)  # every option is checked before any computation
    out = prepare_out(args.out)
    command = "acm-design " + " ".join(shlex.quote(a) for a in (args.argv or []))
    results = write_report(design, out, formats, progress=_stderr_progress, command=command)
    total = time.perf_counter() - start
    t = results["run"]["timings"]
    compile_s = t.get("compile_s", 0.0)
    written = [f"design-report.{f}" for f in formats] + ["results.json"] + results["figures"]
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


def build_parser() -> argparse.ArgumentParser:
    """The ``acm-design`` argument parser with all subcommands."""
    parser = argparse.ArgumentParser(prog="acm-design", description=__doc__.splitlines()[0])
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
    p.add_argument("experiment", help="METHOD/ENV: ACM or CTM / P, PD, L, LD, LP, LPD")
    add_sim_options(p)
    p.add_argument("--json", action="store_true", help="machine-readable summary")
    p.add_argument("--csv", help="write every step's signals to this CSV file")
    p.add_argument("--plot", help="write a figure (hand error, joint errors, estimates) to a PNG")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("table", help="all 12 experiments: Table 2 reproduced beside the paper")
    add_sim_options(p)
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_table)

    p = sub.add_parser("report", help="the complete design report (Markdown, HTML, PNG, JSON)")
    p.add_argument("--out", default="reports", help="output folder (default reports/)")
    p.add_argument("--format", default="md,html", help="md, html or md,html (default)")
    add_design_options(p)
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("bench", help="benchmark: compiled integrator vs VM vs NumPy loop")
    p.add_argument("--repeats", type=int, default=5, help="timed runs per variant (median)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acm-design`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return args.func(args)
    except InputError as exc:
        print(f"acm-design: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
