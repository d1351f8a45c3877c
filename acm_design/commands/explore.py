"""Commands that vary a design: the parameter sweep and the explorer (window or snapshot)."""

from __future__ import annotations

import os
import sys

from acm_design.commands.common import (
    design_options,
    method_list,
    print_footer,
    print_json,
    save_design_target,
    save_plot,
    simulator_from_args,
    stderr_progress,
    write_design,
)
from acm_design.errors import CheckFailed, InputError
from acm_design.files import (
    IMAGE_FORMATS,
    check_distinct,
    check_output_dir,
    check_output_file,
    write_text,
)


def cmd_sweep(args) -> int:
    """``acm-design sweep NAME=START:STOP:N ...``: the design analysed and simulated on a grid."""
    from acm_design.outputs.sweep import format_sweep, plot_sweep
    from acm_design.studies.sweep import BEST_POINT, best_point, parse_range, point_design, sweep

    plot_path = None if args.plot is None else check_output_file(args.plot, "--plot", IMAGE_FORMATS)
    save = save_design_target(args)
    check_distinct({"--plot": plot_path, "--save-design": save})
    ranges = dict(parse_range(text, args.log) for text in args.ranges)
    if len(ranges) != len(args.ranges):
        raise InputError("sweep: a parameter is named twice")
    base = design_options(args)
    for name in ranges:
        if name in base:
            raise InputError(f"sweep {name}: also given as an option or in the design file")
    sim = simulator_from_args(args, progress=stderr_progress)
    result = sweep(sim, ranges, args.experiment)  # around the design of the options
    if plot_path:
        save_plot(plot_path, (11, 4), plot_sweep, result)
    best = best_point(result)
    if args.json:
        print_json(result.to_json())
    else:
        print(format_sweep(result))
    if save is not None:
        out = sys.stderr if args.json else sys.stdout  # --json: stdout is the document
        if best is None:
            sys.stdout.flush()
            raise CheckFailed(
                f"sweep: no grid point passes every check with a stable run; no design written "
                f"to {save}"
            )
        values = ", ".join(f"{k} = {v:g}" for k, v in best["values"].items())
        print(f"best point ({BEST_POINT}): {values}, max P_e {best['max_pe']:.4g} mm", file=out)
        design = point_design(sim, best["values"])
        write_design(save, design, f"the best point, {values}", args.json)
    print_footer(sim.design, args, [plot_path] if plot_path else [])
    return 0


def cmd_explore(args) -> int:
    """``acm-design explore``: the design explorer's window, or its snapshot (headless)."""
    from acm_design.outputs.explorer import Explorer, parse_set

    snapshot = (
        None
        if args.snapshot is None
        else check_output_file(args.snapshot, "--snapshot", IMAGE_FORMATS)
    )
    save = save_design_target(args)
    at_exit = save is not None  # given: the window also writes the sliders' design as it closes
    if snapshot is None:  # the window's targets, checked before anything runs
        export_dir = check_output_dir(args.export_dir, "--export-dir")
        save = save or check_output_file("explore_design.toml", "save design (explore_design.toml)")
    check_distinct({"--snapshot": snapshot, "--save-design": save}, inputs=[args.design])
    changes = parse_set(args.set)
    base = design_options(args)
    for name in changes:
        if name in base:  # one value per option, as in sweep
            raise InputError(f"--set {name}: also given as an option or in the design file")
    environment = args.environment
    methods = method_list(args.methods) if args.methods is not None else None
    if args.experiment:
        method, _, env = args.experiment.partition("/")
        if not env:
            raise InputError(f"--experiment {args.experiment!r}: expected METHOD/ENV, e.g. ACM/L")
        for option, value in (("--environment", args.environment), ("--methods", args.methods)):
            if value is not None:
                raise InputError(
                    f"{option} = {value!r} with --experiment {args.experiment}: give one of them"
                )
        environment, methods = env, [method]
    pyplot = None if snapshot else _interactive_pyplot()
    sim = simulator_from_args(args, progress=stderr_progress)
    if methods is not None and len(methods) == 1:
        other = (
            sim.suite.baseline if methods[0].upper() != sim.suite.baseline else sim.suite.proposed
        )
        methods = [methods[0], other]
    env = sim.suite.environments.get(
        (
            environment or sim.suite.environment(payload=True, rounded=False, delay=False).name
        ).upper()
    )
    if snapshot is not None and args.delay_mode is not None and env is not None and not env.delay:
        raise InputError(
            f"--delay-mode = {args.delay_mode!r}: environment {env.name} has no delay (the "
            "snapshot would not use it)"
        )
    explorer = Explorer(sim, environment, methods=methods, delay_mode=args.delay_mode)
    state = explorer.set(**changes) if changes else explorer.state
    if snapshot is None:
        return _explore_window(pyplot, explorer, save, export_dir, at_exit)
    from acm_design.outputs.explorer_window import SIZE, ExplorerWindow
    from acm_design.outputs.plots import new_figure, save_figure

    fig = new_figure(SIZE)
    ExplorerWindow(explorer, fig)
    save_figure(fig, snapshot, tight=False)
    if save is not None:
        write_design(save, state.design, "the explorer's design")
    m = state.metrics
    summary = ", ".join(
        f"{k} max P_e {v.max_pe:.4g} mm" if v is not None else f"{k} unstable" for k, v in m.items()
    )
    fr = sim.settings.friction
    print(
        f"explore: checks {'pass' if state.passed else 'FAIL'}; slowest pole "
        f"{state.slowest_pole:.4g}; {summary or 'not simulated (A is not Hurwitz)'}"
        + ("" if fr == "none" else f" (friction {fr} in the true arm)")
    )
    for note in state.notes:
        print(f"  note: {note}")
    print_footer(sim.design, args, [p for p in (snapshot, save) if p is not None])
    return 0


def _interactive_pyplot():
    """pyplot on an interactive backend, or one line saying there is none (exit 2)."""
    import matplotlib

    if (
        "MPLBACKEND" not in os.environ
        and not os.environ.get("DISPLAY")
        and not os.environ.get("WAYLAND_DISPLAY")
        and sys.platform.startswith("linux")
    ):
        raise InputError(
            "explore: no display for the window (DISPLAY is not set); give --snapshot FILE.png "
            "for a headless figure, or run under a display (e.g. xvfb-run)"
        )
    import matplotlib.pyplot as plt

    backend = matplotlib.get_backend().lower()
    if backend in ("agg", "pdf", "svg", "ps", "cairo", "template", "pgf"):
        raise InputError(
            f"explore: matplotlib backend {backend!r} cannot open a window; give --snapshot "
            "FILE.png, or set MPLBACKEND to an interactive one (tkagg, qtagg)"
        )
    return plt


def _explore_window(plt, explorer, save, export_dir, at_exit: bool = False) -> int:
    """Open the window; save design / export C go to ``save`` / ``export_dir``; with
    ``at_exit`` (``--save-design`` given) the sliders' design is written when it closes."""
    from acm_design.outputs.explorer_window import SIZE, ExplorerWindow
    from acm_design.outputs.plots import DPI

    def on_save(text):
        target = save
        write_text(target, text)
        return f"saved the design to {target} (use it with --design {target})"

    def on_export(design):
        from acm_design.outputs.export_c import export_c
        from acm_design.outputs.export_c_folder import is_export

        sim = explorer.sim
        s = sim.variant(design=design)
        res = export_c(
            export_dir,
            method=sim.suite.proposed,
            simulator=s,
            force=is_export(export_dir),  # an earlier export is replaced, nothing else
        )
        return f"exported {res.name}_step() into {res.out}/ (make -C {res.out} run)"

    fig = plt.figure(figsize=SIZE, dpi=DPI)
    window = ExplorerWindow(explorer, fig, on_save=on_save, on_export=on_export, show_timing=True)
    fig._acm_design_window = window  # widgets are held weakly: keep them alive with the figure
    plt.show()
    if at_exit:  # the sliders as the window closed
        write_design(save, explorer.state.design, "the sliders' design as the window closed")
    return 0
