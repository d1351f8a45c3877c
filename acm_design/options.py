"""User-settable options declared once: name, kind, unit, default, help, the paper's symbol.

Every ``--option`` of every command is an :class:`Option` here, in the order
its command shows it; :func:`acm_design.cli.add_options` adds them in one loop
(``tests/test_options.py`` checks that the parser has no option of its own).
A name that means different things in different commands (``--payload`` a mass
for ``model``, a range for ``montecarlo``; ``--samples``; ``--friction``) is
declared once per meaning, in its command's tuple.

The design options (the gains of the compensator (3.9)-(3.11), the adaptive
law (2.6)-(2.10), Q of (2.5), the environments' payload and rounding, the
worst-case searches of Assumptions 3.1-3.2) are shared by ten commands.  Each
is one :class:`Option` in :data:`DESIGN_OPTIONS`; from it come the command
line's ``--flag`` (:func:`acm_design.cli.add_design_options`), the overrides
``load_design`` takes (:func:`acm_design.commands.common.design_options`), the
flag named in messages (``analysis.design.OPTION``) and README's table
(:func:`options_table`).  The valid range of an option is its entry of
:data:`acm_design.limits.RANGES`, under the same name; its default is the
experiments file's (``models/paper_experiments.toml``).

Adding a design option takes its :class:`Option` here, its ``RANGES`` entry and
its field in :mod:`acm_design.analysis.design` (``OVERRIDES``, the Design's
dataclasses, the experiments file's default); the parser, the merging with a
design file, the messages and the tables follow (``tests/test_options.py``
checks that the declarations and the overrides agree).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "DELAY_OPTIONS",
    "DESIGN_OPTIONS",
    "FRICTION_OPTIONS",
    "Option",
    "RUN_OPTIONS",
    "SAMPLING_OPTIONS",
    "ANALYZE_OPTIONS",
    "EXPORT_C_OPTIONS",
    "JSON",
    "default",
    "options_table",
]

#: how a value is read from the command line
KINDS = ("matrix", "float", "int", "text", "choice", "flag", "append")


@dataclass(frozen=True)
class Option:
    """One user-settable quantity.

    Attributes
    ----------
    name : str
        The key of the overrides of ``load_design`` (``"filter_pole"``).
    flag : str
        The command line's spelling (``"--filter-pole"``); its argparse
        attribute is :attr:`dest`.
    kind : {"matrix", "float", "int", "text", "choice", "flag"}
        ``matrix``: a scalar (x I), a diagonal ``a,b,c`` or JSON rows; ``flag``:
        on when given; ``append``: text, repeatable (a list).
    help : str
        One line for ``--help`` and README.
    symbol : str
        The paper's symbol and equation, where it has one.
    unit : str
        Unit of the value ("" for none).
    choices : tuple of str
        The values a ``choice`` takes.
    default : object
        The command line's default; None: not given (the one that applies is
        the experiments file's, the study's or the model file's).
    required : bool
        The command needs it.
    attribute : str
        The argparse attribute where argparse's own spelling would not do ("" otherwise).
    """

    name: str
    flag: str
    kind: str
    help: str
    symbol: str = ""
    unit: str = ""
    choices: tuple = ()
    default: object = None
    required: bool = False
    attribute: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"option {self.name}: kind {self.kind!r} not one of {KINDS}")
        if not self.flag.startswith("--"):
            raise ValueError(f"option {self.name}: flag {self.flag!r} must start with --")

    @property
    def dest(self) -> str:
        """The argparse attribute of the option: ``attribute``, or the flag as argparse
        spells it (``--box-margin`` -> ``box_margin``, ``--Lambda`` -> ``Lambda``)."""
        return self.attribute or self.flag[2:].replace("-", "_")


#: where a design comes from: the experiments file, a design file, a design set
DESIGN_SOURCES = (
    Option("experiments", "--experiments", "text", "experiments file", default="paper_experiments"),
    Option(
        "design",
        "--design",
        "text",
        "design file (TOML, any subset of these options; options override it)",
    ),
    Option("design_set", "--design-set", "text", "footnote design set of Table 1: '*', '+' or '#'"),
)

#: the design options, in the order of ``--help`` (defaults: the experiments file's)
DESIGN_OPTIONS = (
    Option("kp", "--kp", "matrix", "Kp: scalar (x I), diagonal a,b,c or JSON rows", "K_p (3.9)"),
    Option("kv", "--kv", "matrix", "Kv: scalar (x I), diagonal or JSON rows", "K_v (3.9)"),
    Option(
        "Lambda",
        "--Lambda",
        "matrix",
        "Theorem 3.1: Kv = 2 Lambda, Kp = Lambda^2 (diagonal)",
        "Lambda (Theorem 3.1)",
    ),
    Option("filter_pole", "--filter-pole", "float", "alpha of the filter (3.11)", "alpha (3.11)"),
    Option("beta", "--beta", "float", "beta of (3.9)", "beta (3.9)"),
    Option("gamma", "--gamma", "float", "gamma of (3.9)", "gamma (3.9)"),
    Option("eps", "--eps", "float", "epsilon of (2.9)", "epsilon (2.9)"),
    Option("leakage", "--leakage", "float", "lambda of the adaptive law (2.7)", "lambda (2.7)"),
    Option(
        "L",
        "--L",
        "matrix",
        "adaptation gain L of (2.7): scalar, diagonal or JSON rows",
        "L (2.7)",
    ),
    Option(
        "Q",
        "--Q",
        "matrix",
        "Q of the Lyapunov equation (2.5) (paper: unstated; default I)",
        "Q (2.5)",
    ),
    Option("payload", "--payload", "float", "payload of the true arm [kg]", "Section 4", "kg"),
    Option("digits", "--digits", "text", "nominal model's significant digits, or 'none'"),
    Option(
        "box",
        "--box",
        "choice",
        "worst-case search box",
        "Assumptions 3.1-3.2",
        choices=("trajectory", "joint_limits"),
    ),
    Option(
        "box_margin_deg",
        "--box-margin",
        "float",
        "margin around the trajectory box [deg]",
        "",
        "deg",
    ),
    Option("samples", "--samples", "int", "dense samples per worst-case search"),
)


#: the integration of every simulation (SimSettings' defaults are these)
RUN_OPTIONS = (
    Option(
        "step", "--step", "float", "RK4 step h [s] (default %(default)s)", "", "s", default=0.0005
    ),
    Option(
        "horizon",
        "--horizon",
        "float",
        "final time [s] (default %(default)s)",
        "Section 4",
        "s",
        default=2.0,
    ),
)
#: the true arm's joint friction (never the controllers' nominal model's)
FRICTION_OPTIONS = (
    Option(
        "friction",
        "--friction",
        "text",
        "joint friction of the true arm: none (the paper's (3.1); default), viscous, "
        "coulomb, full (roboticstoolbox's Puma560 values)",
        default="none",
    ),
    Option(
        "friction_vs",
        "--friction-vs",
        "float",
        "v_s [rad/s] of the Coulomb term's smooth sign tanh(qdot/v_s) (default: the model file's)",
        unit="rad/s",
    ),
)
#: how a sampled-data controller's states advance over a period (simulate, table,
#: rate-sweep, export-c)
DISCRETIZATION = Option(
    "discretization",
    "--discretization",
    "choice",
    "how a sampled-data controller's states advance over a period (default %(default)s)",
    choices=("euler", "rk4"),
    default="euler",
)
#: how the delay of the delay environments acts
DELAY_OPTIONS = (
    Option(
        "delay_mode",
        "--delay-mode",
        "text",
        "how the delay acts (delay environments only): model (N_o, D_o late; default), "
        "loop (torque late), sampled (controller every T, zero-order hold), none",
    ),
    Option(
        "delay",
        "--delay",
        "float",
        "computational delay T [s] (default: the file's)",
        "Section 4",
        "s",
    ),
)
#: a sampled-data run of simulate and table
SAMPLING_OPTIONS = (
    Option(
        "sample_rate",
        "--sample-rate",
        "float",
        "run the controller sampled-data at this rate [Hz] (zero-order hold; what the "
        "exported C does); its period must be a whole number of steps",
        unit="Hz",
    ),
    DISCRETIZATION,
)


#: machine-readable output of a command
JSON = Option("json", "--json", "flag", "machine-readable output")
#: a study command's figure
PLOT = Option("plot", "--plot", "text", "write the figure (png, pdf or svg)")

#: ``analyze``'s own options
ANALYZE_OPTIONS = (
    Option(
        "optimize_q",
        "--optimize-Q",
        "choice",
        "also choose Q of (2.5) (lambda_m(Q) = 1) for the smallest d1 of Theorem 2.1 and "
        "simulate the design with it",
        "Q (2.5), d1 (2.15)",
        choices=("diagonal", "full"),
        attribute="optimize_q",
    ),
    Option(
        "max_condition",
        "--max-condition",
        "float",
        "with --optimize-Q: bound on kappa(Q) = lambda_M/lambda_m of the Q searched "
        "(default 1e6; about 10 keeps the ACM loop non-stiff at h = 0.5 ms)",
    ),
    JSON,
)

#: ``export-c``'s own options (its design options: DESIGN_OPTIONS)
EXPORT_C_OPTIONS = (
    Option("out", "--out", "text", "folder to write (new, or empty, or --force)", required=True),
    Option(
        "method",
        "--method",
        "text",
        "method of the experiments file (default %(default)s)",
        default="ACM",
    ),
    Option(
        "rate",
        "--rate",
        "float",
        "sampling rate [Hz] (default %(default)s)",
        unit="Hz",
        default=1000.0,
    ),
    DISCRETIZATION,
    Option(
        "trajectory",
        "--trajectory",
        "choice",
        "the 4-3-4 reference inside the step, or q_d, qdot_d, qddot_d as inputs",
        choices=("embedded", "input"),
        default="embedded",
    ),
    Option("prefix", "--prefix", "text", "C symbol prefix NAME (default: the method, lower case)"),
    Option(
        "environment",
        "--environment",
        "text",
        "true arm of example.c (an environment without delay)",
        default="L",
    ),
    Option("force", "--force", "flag", "replace an existing export"),
    Option(
        "allow_unstable",
        "--allow-unstable",
        "flag",
        "export even when the closed-loop example is not stable (unstable or marginal; "
        "refused otherwise, exit 1)",
    ),
)


#: ``model``'s own options
MODEL_OPTIONS = (
    Option("model", "--model", "text", "model name in models/ or a TOML path", default="puma560"),
    Option("q", "--q", "text", "joint angles [deg], comma-separated", required=True),
    Option("qdot", "--qdot", "text", "joint velocities [deg/s], comma-separated (default 0)"),
    Option("payload", "--payload", "float", "point-mass payload at the hand [kg]", default=0.0),
    Option("digits", "--digits", "int", "nominal model: round inertial parameters to N digits"),
    Option("no_armature", "--no-armature", "flag", "leave out the motor inertia Jm*G^2"),
)

#: ``trajectory``'s own options
TRAJECTORY_OPTIONS = (
    Option("file", "--file", "text", "trajectory name or TOML path", default="paper_trajectory"),
    Option("t", "--t", "text", "times [s], comma-separated (default: the via-point times)"),
)

#: ``simulate``'s own options
SIMULATE_OPTIONS = (
    Option("csv", "--csv", "text", "write every step's signals to this CSV file"),
    Option(
        "plot", "--plot", "text", "write a figure (hand error, joint errors, estimates) to a PNG"
    ),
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
    Option(
        "methods",
        "--methods",
        "text",
        "comma-separated methods of the experiments file (default: the paper's ACM,CTM)",
    ),
)

#: ``explore``'s own options
EXPLORE_OPTIONS = (
    Option("set", "--set", "append", "NAME=VALUE, a design change (repeatable)"),
    Option(
        "experiment",
        "--experiment",
        "text",
        "METHOD/ENV: the method shown first and the environment (ACM/L)",
    ),
    Option(
        "environment",
        "--environment",
        "text",
        "environment simulated (default: the payload one, L)",
    ),
    Option(
        "methods", "--methods", "text", "methods compared (default: the proposed one and baseline)"
    ),
    Option(
        "delay_mode",
        "--delay-mode",
        "text",
        "delay mode of delay environments: model (default), loop, sampled",
    ),
    Option(
        "snapshot",
        "--snapshot",
        "text",
        "no window: write the explorer's figure (png, pdf or svg) and exit",
    ),
    Option(
        "save_design",
        "--save-design",
        "text",
        "write the design as a design file (TOML); in the window, where 'save design' "
        "writes (default explore_design.toml)",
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
    Option(
        "experiment",
        "--experiment",
        "text",
        "METHOD/ENV simulated (default ACM/L)",
        default="ACM/L",
    ),
    Option("log", "--log", "flag", "log-spaced values"),
)

#: ``rate-sweep``'s own options
RATE_SWEEP_OPTIONS = (
    Option("experiment", "--experiment", "text", "METHOD/ENV (default ACM/L)", default="ACM/L"),
    Option("methods", "--methods", "text", "comma-separated methods (default: the experiment's)"),
    Option(
        "rates",
        "--rates",
        "text",
        "comma-separated rates [Hz] (default 20,50,100,200,500,1000,2000)",
    ),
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
    Option("top", "--top", "int", "rows shown (default 15)", default=15),
)

#: ``delay-sweep``'s own options
DELAY_SWEEP_OPTIONS = (
    Option("delays", "--delays", "text", "delays T [s] (default 0.001,...,0.05)"),
    Option("delay_modes", "--delay-modes", "text", "delay modes (default model,loop,sampled)"),
    Option("methods", "--methods", "text", "methods (default: the proposed one and its baseline)"),
)

#: ``montecarlo``'s own options
MONTECARLO_OPTIONS = (
    Option(
        "study", "--study", "text", "study file (TOML [montecarlo]; default models/montecarlo.toml)"
    ),
    Option("samples", "--samples", "int", "number of samples N (default: the study's)"),
    Option("seed", "--seed", "int", "seed S: sample i draws from SeedSequence(S).spawn(N)[i]"),
    Option(
        "methods", "--methods", "text", "comma-separated methods (default: the study's, ACM,CTM)"
    ),
    Option("payload", "--payload", "text", "payload mass LO:HI [kg], uniform (M alone: fixed)"),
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
    Option(
        "friction", "--friction", "text", "friction of the true arms: none, viscous, coulomb, full"
    ),
    Option(
        "friction_vs",
        "--friction-vs",
        "float",
        "v_s [rad/s] of the Coulomb term's smooth sign (default: the study's or model file's)",
    ),
    Option("delay", "--delay", "text", "computational delay T[:model|loop] [s] (0: none)"),
    Option("tolerance", "--tolerance", "float", "a stable sample fails above this max P_e [mm]"),
    Option(
        "engine",
        "--engine",
        "choice",
        "local threads or Dask",
        choices=("local", "dask"),
        default="local",
    ),
    Option(
        "dask_scheduler",
        "--dask-scheduler",
        "text",
        "address of a running Dask scheduler (tcp://host:8786)",
    ),
    Option("workers", "--workers", "int", "threads (local; default the CPUs) or Dask workers (2)"),
    Option("batch", "--batch", "int", "samples per task / compiled call (100)", default=100),
    Option("step", "--step", "float", "RK4 step h [s] (default: the study's)"),
    Option("horizon", "--horizon", "float", "final time [s] (default: the study's)"),
    DESIGN_SOURCES[0],  # --experiments, as every design command has it
    Option("design", "--design", "text", "design file (TOML)"),
    Option("design_set", "--design-set", "text", "footnote design set of Table 1: '*', '+' or '#'"),
)

#: ``montecarlo``'s output folder (after its --json)
MONTECARLO_OUTPUT_OPTIONS = (
    Option(
        "out", "--out", "text", "folder: montecarlo.json, samples.csv, figures, study/design TOML"
    ),
)

#: ``report``'s own options
REPORT_OPTIONS = (
    Option("out", "--out", "text", "output folder (default reports/)", default="reports"),
    Option("format", "--format", "text", "md, html or md,html (default)", default="md,html"),
)

#: ``bench``'s own options
BENCH_OPTIONS = (
    Option("repeats", "--repeats", "int", "timed runs per variant (median)", default=5),
)


def default(options, name: str):
    """The declared default of ``name`` among ``options``."""
    return next(o.default for o in options if o.name == name)


def options_table(options=DESIGN_OPTIONS) -> str:
    """README's table of the design options (Markdown), generated from the declarations."""
    lines = ["| option | value | paper | meaning |", "|---|---|---|---|"]
    for o in options:
        value = " \\| ".join(o.choices) if o.kind == "choice" else o.kind
        unit = f" [{o.unit}]" if o.unit else ""
        lines.append(f"| `{o.flag}` | {value}{unit} | {o.symbol or '-'} | {o.help} |")
    return "\n".join(lines)
