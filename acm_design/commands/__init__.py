"""The ``acm-design`` commands: one function per subcommand, on parsed arguments.

Each ``cmd_*`` checks every option before any computation (one-line
:class:`~acm_design.errors.InputError`) and returns the exit status; the
parser and the error handling are in :mod:`acm_design.cli`.  The commands are
grouped by what they do: :mod:`.inspect` (model, trajectory, analyze,
export-c, export-fmu), :mod:`.runs` (simulate, table, rate-sweep, report), :mod:`.bench` (bench),
:mod:`.explore` (sweep, explore), :mod:`.studies` (reproduce,
delay-sweep), :mod:`.joint_scaling` (joint-scaling), :mod:`.mujoco_check`
(mujoco-check); :mod:`.common` holds the shared option handling.
``getattr(commands, "cmd_x")`` imports only the module it needs.
"""

from __future__ import annotations

import importlib

#: command function -> the module defining it
COMMANDS = {
    "cmd_model": "inspect",
    "cmd_trajectory": "inspect",
    "cmd_analyze": "inspect",
    "cmd_export_c": "inspect",
    "cmd_export_fmu": "inspect",
    "cmd_simulate": "runs",
    "cmd_table": "runs",
    "cmd_rate_sweep": "runs",
    "cmd_bench": "bench",
    "cmd_report": "runs",
    "cmd_sweep": "explore",
    "cmd_reproduce": "studies",
    "cmd_montecarlo": "montecarlo",
    "cmd_delay_sweep": "studies",
    "cmd_joint_scaling": "joint_scaling",
    "cmd_realism": "realism",
    "cmd_explore": "explore",
    "cmd_mujoco_check": "mujoco_check",
}


def __getattr__(name: str):
    if name in COMMANDS:
        module = importlib.import_module(f"acm_design.commands.{COMMANDS[name]}")
        return getattr(module, name)
    raise AttributeError(f"module 'acm_design.commands' has no attribute {name!r}")


def __dir__():
    return sorted(COMMANDS)
