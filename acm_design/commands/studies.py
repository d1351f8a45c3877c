"""Commands that study the paper's open choices: reproduce (which interpretation fits
Table 2) and delay-sweep (the delay claim over T)."""

from __future__ import annotations

import sys

from acm_design.commands.common import (
    method_list,
    print_footer,
    print_json,
    save_plot,
    simulator_from_args,
    stderr_progress,
)
from acm_design.errors import InputError
from acm_design.files import IMAGE_FORMATS, check_output_file
from acm_design.limits import check_number


def _list(text: str | None, name: str, convert=str) -> list | None:
    """``"a,b"`` -> [a, b] (None stays None; an empty entry is an error)."""
    if text is None:
        return None
    items = [x.strip() for x in text.split(",")]
    if not all(items):
        raise InputError(f"{name} = {text!r}: an empty entry")
    try:
        return [convert(x) for x in items]
    except ValueError:
        raise InputError(
            f"{name} = {text!r}: expected comma-separated values "
            f"({'on/off' if convert is _on_off else convert.__name__})"
        ) from None


def _on_off(text: str) -> bool:
    if text not in ("on", "off"):
        raise ValueError(text)
    return text == "on"


def cmd_reproduce(args) -> int:
    """``acm-design reproduce``: interpretations of the paper ranked by distance to Table 2."""
    from acm_design.outputs.reproduce import format_reproduce
    from acm_design.studies.reproduce import parse_grid, reproduce

    plot_path = None if args.plot is None else check_output_file(args.plot, "--plot", IMAGE_FORMATS)
    check_number(args.top, "top", "--top")  # its declared range
    for option, value, axis in (
        ("--digits", args.digits, "--grid-digits"),
        ("--Q", args.Q, "--grid-Q"),
    ):
        if value is not None:
            raise InputError(f"{option} = {value!r}: reproduce varies it (use {axis})")
    if args.horizon < 2.0:
        raise InputError(
            f"--horizon = {args.horizon!r}: reproduce compares P_e(2) of Table 2 (at least 2 s)"
        )
    armature = _list(args.grid_armature, "--grid-armature", _on_off)
    sim = simulator_from_args(args, progress=stderr_progress)
    grid = parse_grid(
        digits=_list(args.grid_digits, "--grid-digits", int),
        armature=armature,
        friction=_list(args.grid_frictions, "--grid-frictions"),
        delay_modes=_list(args.grid_delay_modes, "--grid-delay-modes"),
        delays=_list(args.grid_delays, "--grid-delays", float),
        Q=_list(args.grid_Q, "--grid-Q", float),
        step=sim.settings.step,
        default_delay=sim.suite.delay_seconds,
    )
    fit = reproduce(sim, grid, progress=stderr_progress)
    if plot_path:
        from acm_design.outputs.reproduce import plot_reproduce

        save_plot(plot_path, (12, 5), plot_reproduce, fit, top=args.top)
    if args.json:  # same input, same JSON: the wall time goes to stderr
        print_json({k: v for k, v in fit.to_json().items() if k != "seconds"})
        print(f"reproduce: {fit.seconds:.1f} s", file=sys.stderr)
    else:
        print(format_reproduce(fit, top=args.top))
    print_footer(sim.design, args, [plot_path] if plot_path else [])
    return 0


def cmd_delay_sweep(args) -> int:
    """``acm-design delay-sweep``: max P_e against the delay T for each delay mode."""
    from acm_design.outputs.delay_sweep import format_delay_sweep
    from acm_design.simulation.delay_mode import DelayMode
    from acm_design.studies.delay_sweep import MODES, delay_sweep, parse_delays

    plot_path = None if args.plot is None else check_output_file(args.plot, "--plot", IMAGE_FORMATS)
    sim = simulator_from_args(args, progress=stderr_progress)
    modes = _list(args.delay_modes, "--delay-modes") or list(MODES)
    for mode in modes:  # the one check of a delay mode, naming the option
        DelayMode.parse(mode, "--delay-modes", known=MODES)
    methods = method_list(args.methods) if args.methods else None
    sweep = delay_sweep(sim, parse_delays(args.delays, sim.settings.step), modes, methods)
    if plot_path:
        from acm_design.outputs.delay_sweep import plot_delay_sweep
        from acm_design.outputs.plots import SIZES

        save_plot(plot_path, SIZES["delay_sweep"], plot_delay_sweep, sweep)
    if args.json:
        print_json(sweep.to_json())
    else:
        print(format_delay_sweep(sweep))
    print_footer(sim.design, args, [plot_path] if plot_path else [])
    return 0
