"""``acm-design realism``: what actuators and sensors do to the design."""

from __future__ import annotations

from acm_design.commands.common import (
    print_footer,
    print_json,
    simulator_from_args,
    stderr_progress,
)
from acm_design.outputs.realism_study import format_realism_study
from acm_design.studies.realism_study import realism_study


def cmd_realism(args) -> int:
    """``acm-design realism``: every method under each realism setting and all together."""
    sim = simulator_from_args(args, progress=stderr_progress)
    data = realism_study(sim, seeds=args.seeds, progress=stderr_progress).to_json()
    if args.json:
        print_json(data)
    else:
        print(format_realism_study(data))
    print_footer(sim.design, args)
    return 0
