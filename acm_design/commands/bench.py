"""``acm-design bench``: the benchmark study, the renderer probes it times passed in.

A module of its own: the benchmark's imports (the Monte Carlo study, the C
export, matplotlib for the explorer's probe) load only when ``bench`` runs,
never for the commands of :mod:`.runs` (a cold ``acm-design table`` is one of
the figures the benchmark reports).
"""

from __future__ import annotations

from acm_design.commands.common import print_json, stderr_progress
from acm_design.limits import check_number
from acm_design.outputs.bench_explorer import explorer_latency
from acm_design.outputs.bench_export_c import exported_step
from acm_design.outputs.bench_text import format_bench, format_scaling
from acm_design.studies import bench as bench_study
from acm_design.studies import bench_scaling

#: what the benchmark times of ``outputs/`` (a study never imports it)
PROBES = bench_study.RendererProbes(explorer=explorer_latency, exported_c=exported_step)


def cmd_bench(args) -> int:
    """``acm-design bench``: compiled vs VM vs a Python RK4 loop over roboticstoolbox-python
    (``--scaling-only``: the compiled run against n beside Pinocchio, alone)."""
    repeats = check_number(args.repeats, "repeats", "--repeats")
    if args.scaling_only:
        doc = bench_scaling.scaling_document(repeats=repeats, progress=stderr_progress)
        if args.json:
            print_json(doc)
        else:
            print(format_scaling(doc))
        return 0
    result = bench_study.run_bench(repeats=repeats, progress=stderr_progress, probes=PROBES)
    if args.json:
        print_json(result.to_json())
    else:
        print(format_bench(result.to_json()))
    return 0
