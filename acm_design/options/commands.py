"""Each command's own options (its shared ones: :mod:`.design`, :mod:`.simulation`)."""

from __future__ import annotations

from acm_design.options.declaration import Option, Range
from acm_design.options.design import DESIGN_SOURCES, SEED_RANGE, design_field
from acm_design.options.simulation import (
    DELAY_OPTIONS,
    DISCRETIZATION,
    FRICTION_OPTIONS,
    REALISM_OPTIONS,
    RUN_OPTIONS,
    SAMPLING_OPTIONS,
)

#: machine-readable output of a command
JSON = Option("json", "--json", "flag", "machine-readable output")
#: a study command's figure
PLOT = Option("plot", "--plot", "text", "write the figure (png, pdf or svg)")
#: the methods a command runs (comma-separated names of the experiments file's [methods])
METHODS = Option("methods", "--methods", "text", "comma-separated methods of the experiments file")
#: the experiment a command simulates: a method of the experiments file and an environment
EXPERIMENT = Option("experiment", "--experiment", "text", "METHOD/ENV of the experiments file")
#: the environment (true arm) a command simulates
ENVIRONMENT = Option("environment", "--environment", "text", "environment of the experiments file")
#: the folder a command writes
OUT = Option("out", "--out", "text", "folder to write")
#: a design a command arrives at, written as a design file (``--design FILE`` reads it back)
SAVE_DESIGN = Option(
    "save_design",
    "--save-design",
    "text",
    "write the design as a design file (TOML) that --design FILE reads back",
)

#: declared once: its choices are also OPTIMIZE_Q.choices where the code needs them
OPTIMIZE_Q = Option(
    "optimize_q",
    "--optimize-Q",
    "choice",
    "also choose Q of (2.5) (lambda_m(Q) = 1) for the smallest d1 of Theorem 2.1 and "
    "simulate the design with it",
    "Q (2.5), d1 (2.15)",
    choices=("diagonal", "full"),
    attribute="optimize_q",
)

#: declared once: its choices are also EXPORT_TRAJECTORY.choices where the code needs them
EXPORT_TRAJECTORY = Option(
    "trajectory",
    "--trajectory",
    "choice",
    "the reference inside the step, or q_d, qdot_d, qddot_d as inputs",
    choices=("embedded", "input"),
    default="embedded",
)

#: declared once: its choices are also ENGINE.choices where the code needs them
ENGINE = Option(
    "engine",
    "--engine",
    "choice",
    "local threads or Dask",
    choices=("local", "dask"),
    default="local",
)

#: ``analyze``'s own options
ANALYZE_OPTIONS = (
    OPTIMIZE_Q,
    Option(
        "max_condition",
        "--max-condition",
        "float",
        "with --optimize-Q: bound on kappa(Q) = lambda_M/lambda_m of the Q searched "
        "(default 1e6; about 10 keeps the ACM loop non-stiff at h = 0.5 ms)",
        valid=Range(
            1.0,
            1e8,
            why="kappa(Q) = lambda_M/lambda_m bound of the Q searched",
            where="`analyze --max-condition`",
        ),
    ),
    SAVE_DESIGN.but(
        help="write the design analysed as a design file (TOML) for --design FILE; with "
        "--optimize-Q, the design with the optimised Q"
    ),
    JSON,
)

#: the exported controller's sampling rate (export-c, mujoco-check)
RATE = Option(
    "rate",
    "--rate",
    "float",
    "sampling rate [Hz] (default %(default)s)",
    unit="Hz",
    default=1000.0,
)

#: ``export-c``'s own options (its design options: DESIGN_OPTIONS)
#: the actuator options an exported step carries (the sensors are the caller's hardware)
HARDWARE_OPTION_NAMES = ("torque_limit", "torque_rate", "anti_windup", "velocity_cutoff")

EXPORT_C_OPTIONS = (
    OUT.but(help="folder to write (new, or empty, or --force)", required=True),
    Option(
        "method",
        "--method",
        "text",
        "method of the experiments file (default %(default)s)",
        default="ACM",
    ),
    RATE,
    DISCRETIZATION,
    EXPORT_TRAJECTORY,
    Option("prefix", "--prefix", "text", "C symbol prefix NAME (default: the method, lower case)"),
    ENVIRONMENT.but(help="true arm of example.c (an environment without delay)", default="L"),
    Option("force", "--force", "flag", "replace an existing export"),
    Option(
        "allow_unstable",
        "--allow-unstable",
        "flag",
        "export even when the closed-loop example is not stable (unstable or marginal; "
        "refused otherwise, exit 1)",
    ),
    # the controller's side of the hardware, inside the exported step (declared once:
    # acm_design.options.simulation.REALISM_OPTIONS)
    *(o for o in REALISM_OPTIONS if o.name in HARDWARE_OPTION_NAMES),
)


def _export_c_option(name: str) -> Option:
    """The declaration of ``export-c``'s option ``name`` (``export-fmu`` reuses it)."""
    return next(o for o in EXPORT_C_OPTIONS if o.name == name)


#: ``export-fmu``'s own options: export-c's (the reference always inside), the file to write
EXPORT_FMU_OPTIONS = (
    OUT.but(help="the .fmu file to write (new, or --force)", required=True),
    *(_export_c_option(name) for name in ("method", "rate", "discretization", "prefix")),
    ENVIRONMENT.but(
        help="nominal model built in, true arm of the closed-loop check (no delay)", default="L"
    ),
    _export_c_option("force").but(help="replace an existing file"),
    _export_c_option("allow_unstable").but(
        help="export even when the sampled-data closed loop is not stable (refused otherwise, "
        "exit 1)"
    ),
    *(_export_c_option(name) for name in HARDWARE_OPTION_NAMES),
)

#: ``model``'s own options
MODEL_OPTIONS = (
    Option(
        "model",
        "--model",
        "text",
        "the arm: a shipped model file's name, a TOML or a URDF path",
        default="puma560",
    ),
    design_field("locked"),
    Option(
        "q",
        "--q",
        "text",
        "joint angles [deg] (a prismatic joint's position [m]), comma-separated",
        required=True,
    ),
    Option(
        "qdot",
        "--qdot",
        "text",
        "joint velocities [deg/s] (a prismatic joint's [m/s]), comma-separated (default 0)",
    ),
    design_field("payload").but(help="point-mass payload at the hand [kg]", default=0.0),
    design_field("digits").but(
        help="nominal model: round inertial parameters to N significant digits (or 'none')"
    ),
    Option("no_armature", "--no-armature", "flag", "leave out the motor inertia Jm*G^2"),
)

#: ``trajectory``'s own options
TRAJECTORY_OPTIONS = (
    Option(
        "file", "--file", "text", "trajectory name, TOML or CSV path", default="paper_trajectory"
    ),
    Option("t", "--t", "text", "times [s], comma-separated (default: the via-point times)"),
)

#: ``simulate``'s own options
SIMULATE_OPTIONS = (
    Option("csv", "--csv", "text", "write every step's signals to this CSV file"),
    PLOT.but(help="write a figure (hand error, joint errors, estimates): png, pdf or svg"),
    Option(
        "from_sample",
        "--from-sample",
        "text",
        "DIR:INDEX: re-run one sample of a Monte Carlo study folder alone (the experiment "
        "is then the METHOD, e.g. simulate ACM --from-sample mc:17)",
    ),
)

#: ``table``'s own options
TABLE_OPTIONS = (
    METHODS.but(
        help="comma-separated methods of the experiments file (default: the paper's ACM,CTM)"
    ),
)

#: ``explore``'s own options
EXPLORE_OPTIONS = (
    Option("set", "--set", "append", "NAME=VALUE, a design change (repeatable)"),
    EXPERIMENT.but(help="METHOD/ENV: the method shown first and the environment (ACM/L)"),
    ENVIRONMENT.but(help="environment simulated (default: the payload one, L)"),
    METHODS.but(help="methods compared (default: the proposed one and baseline)"),
    DELAY_OPTIONS[0].but(help="delay mode of delay environments: model (default), loop, sampled"),
    Option(
        "snapshot",
        "--snapshot",
        "text",
        "no window: write the explorer's figure (png, pdf or svg) and exit",
    ),
    SAVE_DESIGN.but(
        help="write the design as a design file (TOML) for --design FILE: the snapshot's; in "
        "the window, where 'save design' writes (default explore_design.toml) and, when "
        "given, the sliders' design as the window closes"
    ),
    Option(
        "export_dir",
        "--export-dir",
        "text",
        "folder the window's 'export C' button writes (default explore_export)",
        default="explore_export",
    ),
)

#: ``sweep``'s own options
SWEEP_OPTIONS = (
    EXPERIMENT.but(help="METHOD/ENV simulated (default %(default)s)", default="ACM/L"),
    Option("log", "--log", "flag", "log-spaced values"),
    SAVE_DESIGN.but(
        help="write the best grid point as a design file (TOML) for --design FILE: the "
        "smallest max P_e among the points that pass every check with a stable run"
    ),
)

#: ``rate-sweep``'s own options
RATE_SWEEP_OPTIONS = (
    EXPERIMENT.but(help="METHOD/ENV (default %(default)s)", default="ACM/L"),
    METHODS.but(help="comma-separated methods (default: the experiment's)"),
    Option(
        "rates",
        "--rates",
        "text",
        "comma-separated rates [Hz] (default 20,50,100,200,500,1000,2000)",
    ),
)

#: ``mujoco-check``'s own options (its design, run and friction options: the shared sets)
MUJOCO_CHECK_OPTIONS = (
    RATE.but(help="sampling rate of the exported controller [Hz] (default %(default)s)"),
    METHODS.but(help="comma-separated methods exported and checked (default ACM,CTM)"),
)

#: ``reproduce``'s own options
REPRODUCE_OPTIONS = (
    Option(
        "grid_digits", "--grid-digits", "text", "digits kept in the rounded model (default 2,1)"
    ),
    Option(
        "grid_armature", "--grid-armature", "text", "armature inertia: on, off or on,off (default)"
    ),
    Option(
        "grid_frictions",
        "--grid-frictions",
        "text",
        "friction modes of the true arm (default none,viscous,coulomb,full)",
    ),
    Option(
        "grid_delay_modes", "--grid-delay-modes", "text", "delay modes (default model,loop,sampled)"
    ),
    Option(
        "grid_delays",
        "--grid-delays",
        "text",
        "delays T [s] (default: the experiments file's, 0.05)",
    ),
    Option("grid_Q", "--grid-Q", "text", "scales q of Q = q I in (2.5) (default 1: Q = I)"),
    Option(
        "top",
        "--top",
        "int",
        "rows shown (default %(default)s)",
        default=15,
        valid=Range(
            1, 1e6, integer=True, why="rows of the ranking shown", where="`reproduce --top`"
        ),
    ),
)

#: ``delay-sweep``'s own options
DELAY_SWEEP_OPTIONS = (
    Option("delays", "--delays", "text", "delays T [s] (default 0.001,...,0.05)"),
    Option("delay_modes", "--delay-modes", "text", "delay modes (default model,loop,sampled)"),
    METHODS.but(help="methods (default: the proposed one and its baseline)"),
)

#: ``montecarlo``'s own options
MONTECARLO_OPTIONS = (
    Option(
        "study", "--study", "text", "study file (TOML [montecarlo]; default models/montecarlo.toml)"
    ),
    Option(
        "samples",
        "--samples",
        "int",
        "number of samples N (default: the study's)",
        valid=Range(
            1,
            10_000_000,
            integer=True,
            why="drawn arms of a study",
            where="`montecarlo --samples`, `[montecarlo] samples`",
        ),
        limit="mc_samples",
    ),
    Option(
        "seed",
        "--seed",
        "int",
        "seed S: sample i draws from SeedSequence(S).spawn(N)[i]",
        valid=SEED_RANGE,
    ),
    METHODS.but(help="comma-separated methods (default: the study's, ACM,CTM)"),
    Option(
        "payload_range",
        "--payload-range",
        "text",
        "payload mass LO:HI [kg], uniform (M alone: fixed)",
        unit="kg",
        aliases=("--payload",),
    ),
    Option(
        "payload_position",
        "--payload-position",
        "text",
        "payload offset R [m]: uniform in [-R, R] per axis",
    ),
    Option(
        "spread",
        "--spread",
        "text",
        "every inertial parameter off by FRACTION[:uniform|normal|log-uniform]",
    ),
    FRICTION_OPTIONS[0].but(
        help="friction of the true arms: none, viscous, coulomb, full", default=None
    ),
    FRICTION_OPTIONS[1].but(
        help="v_s [rad/s] of the Coulomb term's smooth sign (default: the study's or model file's)"
    ),
    DELAY_OPTIONS[1].but(help="computational delay T [s] (0: none; default: the study's)"),
    DELAY_OPTIONS[0].but(
        help="how the delay acts: model (N_o, D_o late; default) or loop (torque late)"
    ),
    Option(
        "tolerance",
        "--tolerance",
        "float",
        "a stable sample fails above this max P_e [mm]",
        unit="mm",
        valid=Range(
            0,
            1e6,
            low_open=True,
            unit="mm",
            why="max P_e above which a stable sample fails",
            where="`montecarlo --tolerance`, `[montecarlo] tolerance_mm`",
        ),
        limit="tolerance_mm",
    ),
    ENGINE,
    Option(
        "dask_scheduler",
        "--dask-scheduler",
        "text",
        "address of a running Dask scheduler (tcp://host:8786)",
    ),
    Option(
        "workers",
        "--workers",
        "int",
        "threads (local; default the CPUs) or Dask workers (2)",
        valid=Range(
            1,
            256,
            integer=True,
            why="threads of a compiled call, or Dask worker processes",
            where="`montecarlo --workers`",
        ),
    ),
    Option(
        "batch",
        "--batch",
        "int",
        "samples per task / compiled call (default %(default)s)",
        default=100,
        valid=Range(
            1,
            100_000,
            integer=True,
            why="runs per compiled call, samples per task",
            where="`montecarlo --batch`",
        ),
    ),
    RUN_OPTIONS[0].but(help="RK4 step h [s] (default: the study's)", default=None),
    RUN_OPTIONS[1].but(help="final time [s] (default: the study's)", default=None),
    DESIGN_SOURCES[0],  # --experiments, as every design command has it
    DESIGN_SOURCES[1].but(help="design file (TOML)"),
    DESIGN_SOURCES[2],
    design_field("arm"),
    design_field("locked"),
    design_field("true_arm"),
    design_field("reference"),
)

#: ``montecarlo``'s sampled-data study: every sample at the controller's rate, with
#: actuators and sensors (each sample draws its own noise: no --realism-seed)
MONTECARLO_SAMPLING_OPTIONS = (
    SAMPLING_OPTIONS[0].but(
        help="run every sample sampled-data at this controller rate [Hz] (the exported C's "
        "loop, one run at a time, not the compiled batches); [montecarlo.sampling] rate_hz"
    ),
    *SAMPLING_OPTIONS[1:],
    *(o for o in REALISM_OPTIONS if o.name != "realism_seed"),
)

#: ``montecarlo``'s output folder (after its --json)
MONTECARLO_OUTPUT_OPTIONS = (
    OUT.but(help="folder: montecarlo.json, samples.csv, figures, study/design TOML"),
)

#: ``report``'s own options
REPORT_OPTIONS = (
    OUT.but(help="output folder (default %(default)s/)", default="reports"),
    Option(
        "format", "--format", "text", "md, html or md,html (default %(default)s)", default="md,html"
    ),
    Option(
        "joint_scaling",
        "--joint-scaling",
        "flag",
        "also run every method on each shipped arm for the section on the number of joints "
        "(without it: the counts only; its libraries take minutes to compile once)",
    ),
    Option(
        "realism_urdf",
        "--realism-urdf",
        "flag",
        "also run the actuator-and-sensor study on a URDF arm (the shipped ur5_design) beside "
        "the design's (its libraries double a cold report's compile time)",
    ),
)

#: ``joint-scaling``'s own options (with the run options and --json, --plot)
JOINT_SCALING_OPTIONS = (
    Option(
        "designs",
        "--designs",
        "text",
        "comma-separated designs: paper (the experiments file's own) or design files, "
        "shipped ones by name (default: paper and every shipped design)",
    ),
    Option(
        "counts_only",
        "--counts-only",
        "flag",
        "only the counts the controllers declare (no regressor rank, no runs)",
    ),
)

#: ``realism``'s own options
REALISM_STUDY_OPTIONS = (
    Option(
        "seeds",
        "--seeds",
        "int",
        "noise seeds of the Monte Carlo with every setting on (default %(default)s)",
        default=50,
        valid=Range(1, 100000, integer=True, why="noise seeds", where="`realism --seeds`"),
    ),
)

#: ``bench``'s own options
BENCH_OPTIONS = (
    Option(
        "repeats",
        "--repeats",
        "int",
        "timed runs per variant (median)",
        default=5,
        valid=Range(
            1, 1000, integer=True, why="timed runs per benchmark variant", where="`bench --repeats`"
        ),
    ),
    Option(
        "scaling_only",
        "--scaling-only",
        "flag",
        "time only the compiled run against n (the Panda with 1 to 7 joints, the PUMA, the UR5) "
        "beside Pinocchio (about 15 s warm)",
    ),
)
