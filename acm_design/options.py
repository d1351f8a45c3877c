"""User-settable options declared once: name, kind, unit, help, the paper's symbol.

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
KINDS = ("matrix", "float", "int", "text", "choice", "flag")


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
        on when given.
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
