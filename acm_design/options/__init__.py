"""User-settable options declared once: name, kind, unit, default, range, help, the paper's symbol.

Every ``--option`` of every command is an :class:`Option` here, in the order
its command shows it; :func:`acm_design.cli.add_options` adds them in one loop
(``tests/test_options.py`` checks that the parser has no option of its own).
A flag means one thing everywhere: where two commands share one (``--step``,
``--friction``, ``--methods``), the second is the first's declaration with its
own help or default (:meth:`Option.but`), and a test checks that name, kind,
unit and range agree.  Renamed options keep their old spelling for one release
(:attr:`Option.aliases`, :attr:`Option.old_name`), with a warning.

The design fields (the gains of the compensator (3.9)-(3.11), the adaptive law
(2.6)-(2.10), Q of (2.5), the analysed environment's payload and rounding, the
worst-case searches of Assumptions 3.1-3.2) are :data:`DESIGN_FIELDS`.  From
each one come the command line's ``--flag`` (those in :data:`DESIGN_OPTIONS`),
the keyword of ``load_design``, the field of a design file (read and written),
the experiments file's field (:attr:`Option.table`), the range checked
(:attr:`Option.valid`, collected in :data:`acm_design.limits.RANGES`), the
value when no file gives one (:attr:`Option.fallback`) and the docs' tables.

Adding a design option takes its :class:`Option` here and its field on the
Design's dataclass in :mod:`acm_design.analysis.design` (docs/extending.md, "Adding
an option"); ``tests/test_options.py`` checks that the two agree.
"""

from __future__ import annotations

from acm_design.options import commands, design, simulation
from acm_design.options.commands import (
    ANALYZE_OPTIONS,
    BENCH_OPTIONS,
    DELAY_SWEEP_OPTIONS,
    ENGINE,
    ENVIRONMENT,
    EXPERIMENT,
    EXPLORE_OPTIONS,
    EXPORT_C_OPTIONS,
    EXPORT_FMU_OPTIONS,
    EXPORT_TRAJECTORY,
    JOINT_SCALING_OPTIONS,
    JSON,
    METHODS,
    MODEL_OPTIONS,
    MONTECARLO_OPTIONS,
    MONTECARLO_OUTPUT_OPTIONS,
    MONTECARLO_SAMPLING_OPTIONS,
    MUJOCO_CHECK_OPTIONS,
    OPTIMIZE_Q,
    OUT,
    PLOT,
    RATE_SWEEP_OPTIONS,
    REALISM_STUDY_OPTIONS,
    REPORT_OPTIONS,
    REPRODUCE_OPTIONS,
    SAVE_DESIGN,
    SIMULATE_OPTIONS,
    SWEEP_OPTIONS,
    TABLE_OPTIONS,
    TRAJECTORY_OPTIONS,
)
from acm_design.options.declaration import KINDS, Option, Range
from acm_design.options.design import (
    DESIGN_FIELDS,
    DESIGN_OPTIONS,
    DESIGN_SOURCES,
    SEED_RANGE,
    design_field,
    options_table,
)
from acm_design.options.simulation import (
    DELAY_OPTIONS,
    DISCRETIZATION,
    FRICTION_OPTIONS,
    REALISM_OPTIONS,
    RUN_OPTIONS,
    SAMPLING_OPTIONS,
)

__all__ = [
    "OUT",
    "ENVIRONMENT",
    "EXPERIMENT",
    "METHODS",
    "MUJOCO_CHECK_OPTIONS",
    "OPTIMIZE_Q",
    "ENGINE",
    "EXPORT_TRAJECTORY",
    "ANALYZE_OPTIONS",
    "BENCH_OPTIONS",
    "DELAY_OPTIONS",
    "DELAY_SWEEP_OPTIONS",
    "DESIGN_FIELDS",
    "DESIGN_OPTIONS",
    "DESIGN_SOURCES",
    "DISCRETIZATION",
    "EXPLORE_OPTIONS",
    "EXPORT_C_OPTIONS",
    "EXPORT_FMU_OPTIONS",
    "FRICTION_OPTIONS",
    "JOINT_SCALING_OPTIONS",
    "REALISM_STUDY_OPTIONS",
    "JSON",
    "KINDS",
    "MODEL_OPTIONS",
    "MONTECARLO_OPTIONS",
    "MONTECARLO_OUTPUT_OPTIONS",
    "MONTECARLO_SAMPLING_OPTIONS",
    "Option",
    "PLOT",
    "RATE_SWEEP_OPTIONS",
    "REPORT_OPTIONS",
    "REPRODUCE_OPTIONS",
    "RUN_OPTIONS",
    "Range",
    "REALISM_OPTIONS",
    "SAMPLING_OPTIONS",
    "SAVE_DESIGN",
    "SEED_RANGE",
    "SIMULATE_OPTIONS",
    "SWEEP_OPTIONS",
    "TABLE_OPTIONS",
    "TRAJECTORY_OPTIONS",
    "all_options",
    "declared_ranges",
    "default",
    "design_field",
    "options_table",
]


def all_options() -> tuple[Option, ...]:
    """Every declaration of the package (each command's tuples, the shared ones), once each."""
    found = {}
    for module in (design, simulation, commands):
        for value in vars(module).values():
            for o in value if isinstance(value, tuple) else (value,):
                if isinstance(o, Option):
                    found.setdefault(id(o), o)
    return tuple(found.values())


def declared_ranges() -> dict[str, Range]:
    """{range key: Range} of every declaration with a valid range (one Range per key)."""
    ranges = {}
    for o in all_options():
        if o.valid is not None:
            if ranges.setdefault(o.range_key, o.valid) != o.valid:
                raise ValueError(f"option {o.flag or o.name}: two ranges under {o.range_key!r}")
    return ranges


def default(options, name: str):
    """The declared default of ``name`` among ``options``."""
    return next(o.default for o in options if o.name == name)
