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
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acm-design`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        print(f"acm-design: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
