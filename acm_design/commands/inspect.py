"""Commands that inspect the model, the trajectory and a design, and export its controller."""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np

from acm_design.analysis.design import digits_value
from acm_design.commands.common import (
    design_from_args,
    files_of,
    format_matrix,
    parse_floats,
    print_footer,
    print_json,
    save_design_target,
    stderr_progress,
    write_design,
)
from acm_design.errors import CheckFailed, InputError
from acm_design.limits import check_entries, check_number
from acm_design.model.data_files import shown_path


def cmd_model(args) -> int:
    """``acm-design model``: D, N, gravity and hand position at one state."""
    from acm_design.model.robot import load_model
    from acm_design.model.trajectory_limits import prismatic_joints
    from acm_design.model.urdf import parse_locked

    payload = check_number(args.payload, "payload", "--payload")
    digits = digits_value(args.digits, "--digits")
    model = load_model(args.model, locked=parse_locked(args.locked or "", "--locked"))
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
    # a prismatic joint's entries are in m and m/s, the others' in deg and deg/s
    prismatic = np.array(prismatic_joints(model.arm))
    to_si = np.where(prismatic, 1.0, np.pi / 180)
    q, qdot = q_deg * to_si, qdot_deg * to_si
    D = model.inertia(q)
    N = model.bias(q, qdot)
    G = model.gravity(q)
    hand = model.hand_position(q)
    if args.json:
        print_json(
            {
                "model": model.describe(),
                "input_files": {"arm": shown_path(args.model)},
                "q_deg": q_deg,
                "qdot_deg_s": qdot_deg,
                "D": D,
                "N": N,
                "gravity": G,
                "hand_position_m": hand,
            }
        )
        return 0
    print(f"model: {model.describe()} (file {shown_path(args.model)})")
    metres = ", ".join(str(k + 1) for k in np.flatnonzero(prismatic))
    word = "joints" if "," in metres else "joint"
    q_unit = f"deg; {word} {metres} in m" if metres else "deg"
    qd_unit = f"deg/s; {word} {metres} in m/s" if metres else "deg/s"
    print(f"q    [{q_unit}]   = {np.round(q_deg, 6).tolist()}")
    print(f"qdot [{qd_unit}] = {np.round(qdot_deg, 6).tolist()}")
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
    from acm_design.model.trajectory_files import load_trajectory

    traj = load_trajectory(args.file)
    if args.t is not None:
        times = check_entries(parse_floats(args.t, "--t"), "t", "--t")
    else:
        times = np.array(sorted(set(traj.times) | {traj.hold_until}))
    # angles shown in deg, lengths (a prismatic joint's, by its file's unit) in m
    units = traj.units or ("rad",) * traj.n
    length = np.array([u in ("m", "mm") for u in units])
    scale = np.where(length, 1.0, 180 / np.pi)
    rows = []
    for t in times:
        q, v, a = traj(float(t))
        rows.append(
            {
                "t": float(t),
                "q_d_deg": (q * scale).tolist(),
                "qdot_d_deg_s": (v * scale).tolist(),
                "qddot_d_deg_s2": (a * scale).tolist(),
            }
        )
    shown = ["m" if x else "deg" for x in length]
    if args.json:
        print_json({"source": traj.source, "kind": traj.kind, "units": shown, "samples": rows})
        return 0
    n = traj.n
    head = ["t [s]"] + [f"q{j + 1} [{shown[j]}]" for j in range(n)]
    head += [f"qd{j + 1} [{shown[j]}/s]" for j in range(n)]
    head += [f"qdd{j + 1} [{shown[j]}/s2]" for j in range(n)]
    print(f"{traj.kind} reference trajectory from", traj.source)
    print(" ".join(f"{h:>14}" for h in head))
    for r in rows:
        vals = [r["t"], *r["q_d_deg"], *r["qdot_d_deg_s"], *r["qddot_d_deg_s2"]]
        print(" ".join(f"{x + 0.0:14.6f}" for x in np.round(vals, 9)))
    return 0


def cmd_analyze(args) -> int:
    """``acm-design analyze``: every design check and the Theorem 2.1 bounds."""
    from acm_design.analysis import analyze, format_text
    from acm_design.analysis.checks_text import format_stages

    save = save_design_target(args)  # checked before the analysis runs
    design = design_from_args(args)
    kappa = getattr(args, "max_condition", None)
    if kappa is not None and not args.optimize_q:
        raise InputError(f"--max-condition = {kappa!r} without --optimize-Q: it would be ignored")
    if kappa is not None:  # its declared range, checked before the analysis runs
        check_number(kappa, "max_condition", "--max-condition")
    from acm_design.analysis.environments import UncertaintyStore

    store = UncertaintyStore()
    result = analyze(design, store=store)
    tight = None
    if getattr(args, "optimize_q", None) and result.passed:
        from acm_design.simulation.simulate import Simulator
        from acm_design.studies.tighten_study import tighten_study

        sim = Simulator(design=design, progress=stderr_progress)
        tight = tighten_study(sim, args.optimize_q, store=store, max_condition=args.max_condition)
    if args.json:
        out = result.to_json()  # the analysis' document, then its stages' times (they vary)
        out["stages"] = [stage.to_json() for stage in result.stages]
        if tight is not None:  # its time goes to stderr: the same design, the same JSON
            out["optimize_q"] = {
                **tight.to_json(),
                "optimization": {k: v for k, v in tight.optimization.items() if k != "seconds"},
            }
            print(f"optimize-Q: {tight.optimization['seconds']:.1f} s", file=sys.stderr)
        print_json(out)
    else:
        print(format_text(result))
        print()
        print(format_stages(result))
        if tight is not None:
            from acm_design.outputs.tighten_study import format_tighten

            print(format_tighten(tight))
        print()
    if save is not None and result.passed:
        if tight is None:
            write_design(save, design, "the design analysed", args.json)
        else:
            q = np.array(tight.optimization["Q_optimal"])  # exact floats (tolist, back)
            best = replace(design, adaptive=replace(design.adaptive, Q=q))
            what = f"the design with the optimised Q ({args.optimize_q})"
            write_design(save, best, what, args.json)
    print_footer(design, args)  # with --json on stderr: the document is the analysis
    if not result.passed:  # the whole table is out; then one line and exit 1
        sys.stdout.flush()
        raise CheckFailed(
            result.failure() + ("" if save is None else f"; no design written to {save}")
        )
    return 0


def _export_hardware(args, sim):
    """The :class:`~acm_design.controllers.hardware.Hardware` of export-c's actuator options
    (None when none is given)."""
    from acm_design.commands.common import realism_from_args

    realism = realism_from_args(args, sim)
    return None if realism is None else realism.hardware


def _export_options(args, sim) -> dict:
    """The keywords export-c and export-fmu share, from their (shared) options."""
    return {
        "method": args.method,
        "rate_hz": check_number(args.rate, "sample_rate", "--rate"),
        "discretization": args.discretization,
        "prefix": args.prefix,
        "environment": args.environment,
        "force": args.force,
        "simulator": sim,
        "allow_unstable": args.allow_unstable,
        "hardware": _export_hardware(args, sim),
    }


def _exported(args, export, **more):
    """``export(args.out, **options, **more)`` of the command line's design (export-c's or
    export-fmu's): ``(design, its result)``, an unstable export said loudly."""
    from acm_design.simulation.simulate import Simulator

    design = design_from_args(args)  # every option is checked before anything is written
    sim = Simulator(design=design, progress=stderr_progress)
    try:
        res = export(args.out, **_export_options(args, sim), **more)
    except CheckFailed as exc:  # the command line's way past the check
        raise CheckFailed(f"{exc}, or anyway with --allow-unstable") from None
    _warn_if_unstable(res.manifest)
    return design, res


def cmd_export_c(args) -> int:
    """``acm-design export-c``: a designed controller as a standalone sampled-data C99 library."""
    from acm_design.outputs.export_c import export_c

    design, res = _exported(args, export_c, trajectory=args.trajectory)
    if args.json:
        print_json(
            {
                "out": str(res.out),
                "name": res.name,
                "files": res.files,
                "sample_time": res.sample_time,
                "steps_per_sample": res.steps_per_sample,
                "work": res.work,
                "input_files": files_of(design, args),
            }
        )
        print_footer(design, args, [f"{res.out}/"], in_json=True)
        return 0
    total = sum(res.files.values()) / 1024
    print(
        f"exported {args.method.upper()} as {res.name}_step() at {1 / res.sample_time:g} Hz "
        f"({args.discretization}) into {res.out}/: {len(res.files)} files, {total:.0f} kB"
    )
    print(f"  build and run the closed-loop example: make -C {res.out} run")
    print_footer(design, args, [f"{res.out}/"])
    return 0


def _warn_if_unstable(manifest: dict) -> None:
    """An export made with --allow-unstable: its closed loop's status said loudly, once."""
    verdict = manifest["closed_loop"]
    if verdict["verdict"] != "stable":
        print(
            f"acm-design: warning: the exported closed loop is {verdict['status']}",
            file=sys.stderr,
        )


def cmd_export_fmu(args) -> int:
    """``acm-design export-fmu``: a designed controller as an FMI 2.0 Co-Simulation FMU."""
    from acm_design.outputs.export_fmu import export_fmu

    design, res = _exported(args, export_fmu)
    if args.json:
        print_json(
            {
                "out": str(res.out),
                "name": res.name,
                "platform": res.platform,
                "sample_time": res.sample_time,
                "variables": res.variables,
                "entries": res.entries,
                "input_files": files_of(design, args),
            }
        )
        print_footer(design, args, [res.out], in_json=True)
        return 0
    print(
        f"exported {args.method.upper()} as the FMU {res.out} (FMI 2.0 Co-Simulation, model "
        f"identifier {res.name}, binary {res.platform}, communication step "
        f"{res.sample_time:g} s): {res.variables} variables, "
        f"{res.out.stat().st_size / 1024:.0f} kB"
    )
    print_footer(design, args, [res.out])
    return 0
