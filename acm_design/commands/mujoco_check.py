"""``acm-design mujoco-check``: the exported C controller closed around MuJoCo."""

from __future__ import annotations

import tempfile

from acm_design.analysis.design_files import load_design_file
from acm_design.commands.common import (
    method_list,
    print_footer,
    print_json,
    simulator_from_args,
)
from acm_design.errors import InputError
from acm_design.outputs.export_c_ctypes import exported_controller
from acm_design.outputs.mujoco_check import format_mujoco_check
from acm_design.simulation import mjcf
from acm_design.simulation.simulate import Simulator
from acm_design.studies.mujoco_check import mujoco_check

#: The URDF arm checked beside the paper's when no ``--design`` is given, and its methods
URDF_DESIGN = ("ur5_design", ("ACM",))
#: The methods checked by default
METHODS = ("ACM", "CTM")
#: The environment of every case (no delay: the export's sampled-data loop)
ENVIRONMENT = "L"


def cmd_mujoco_check(args) -> int:
    """``acm-design mujoco-check``: max P_e of the exported C around MuJoCo vs the toolkit."""
    if mjcf.mujoco is None:
        raise InputError(f"mujoco-check {mjcf.MISSING}")
    sim = simulator_from_args(args)
    methods = sim.suite.check_methods(method_list(args.methods) if args.methods else list(METHODS))
    label = "paper" if args.design is None else args.design
    runs = [(label, sim, f"{m}/{ENVIRONMENT}") for m in methods]
    if args.design is None and sim.settings.friction == "none":  # the UR5 has no [friction]
        name, urdf_methods = URDF_DESIGN
        design = load_design_file(name, args.experiments)
        urdf = Simulator(design=design, settings=sim.settings, toolchain=sim.toolchain)
        runs += [(name, urdf, f"{m}/{ENVIRONMENT}") for m in urdf_methods]
    with tempfile.TemporaryDirectory(prefix="acm-mujoco-") as tmp:
        result = mujoco_check(
            runs, exported_controller, tmp, rate_hz=args.rate
        )  # export-c checks it
    data = result.to_json()
    if args.json:
        print_json(data)
    else:
        print(format_mujoco_check(data))
    print_footer(sim.design, args)
    return 0
