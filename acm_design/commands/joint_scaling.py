"""``acm-design joint-scaling``: the paper's "independent of the number of joints", measured."""

from __future__ import annotations

import sys

from acm_design.analysis.design_files import files_in_use, files_text
from acm_design.commands.common import print_json, print_written, save_plot, stderr_progress
from acm_design.files import IMAGE_FORMATS, check_output_file
from acm_design.limits import check_number
from acm_design.model.data_files import shown_path
from acm_design.outputs.joint_scaling import format_joint_scaling, plot_joint_scaling
from acm_design.simulation.runspec import SimSettings
from acm_design.studies.joint_scaling import PAPERS, joint_scaling, load_named, parse_designs


def _draw(data: dict, fig) -> None:
    """The counts and, when measured, the hand errors side by side."""
    axes = fig.subplots(1, 2 if data["errors_measured"] else 1, squeeze=False)[0]
    plot_joint_scaling(data, *axes)


def cmd_joint_scaling(args) -> int:
    """``acm-design joint-scaling``: parameters estimated, states and hand errors per arm."""
    plot_path = None if args.plot is None else check_output_file(args.plot, "--plot", IMAGE_FORMATS)
    names = parse_designs(args.designs)
    if args.counts_only:
        for key in ("step", "horizon"):  # nothing is run: say so rather than drop it quietly
            if getattr(args, key) != args.defaults.get(key, getattr(args, key)):
                print(
                    f"acm-design: note: --{key} does not apply with --counts-only: no run is made",
                    file=sys.stderr,
                )
    settings = SimSettings(
        step=check_number(args.step, "step", "--step"),
        horizon=check_number(args.horizon, "horizon", "--horizon"),
    )
    result = joint_scaling(
        names, counts_only=args.counts_only, settings=settings, progress=stderr_progress
    )
    data = result.to_json()
    if plot_path:
        save_plot(plot_path, (11, 4) if data["errors_measured"] else (6, 4), _draw, data)
    files = {
        name: files_in_use(load_named(name), None if name == PAPERS else shown_path(name))
        for name in names
    }
    if args.json:
        print_json(data)
    else:
        print(format_joint_scaling(data))
    for name, used in files.items():  # on stderr with --json: stdout is the document
        print(f"{name}: {files_text(used)}", file=sys.stderr if args.json else sys.stdout)
    print_written([plot_path] if plot_path else [], to_stderr=args.json)
    return 0
