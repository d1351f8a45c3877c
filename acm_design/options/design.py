"""The design fields: gains (3.9)-(3.11), adaptive law (2.6)-(2.10), Q of (2.5), the analysed
environment and the worst-case searches of Assumptions 3.1-3.2; each declared once."""

from __future__ import annotations

from acm_design.options.declaration import Option, Range

#: where a design comes from: the experiments file, a design file, a design set
DESIGN_SOURCES = (
    Option("experiments", "--experiments", "text", "experiments file", default="paper_experiments"),
    Option(
        "design",
        "--design",
        "text",
        "design file (TOML, any subset of these options; options override it)",
    ),
    Option(
        "design_set",
        "--design-set",
        "text",
        "footnote design set of Table 1: '*', '+' or '#'",
        table="analysis",
        fallback="*",
    ),
)

#: seed of a sampling (the worst-case searches, a Monte Carlo study)
SEED_RANGE = Range(
    0,
    2**63 - 1,
    integer=True,
    why="seed of the sampling",
    where="`analysis.seed`, `montecarlo --seed`, `[montecarlo] seed`",
)

#: every design field, in the order of a design file; the command line has those with a flag
DESIGN_FIELDS = (
    Option(
        "arm",
        "--arm",
        "text",
        "the arm: a shipped model file's name, a TOML or a URDF path (default: the "
        "experiments file's `model`); its driven joints are n",
    ),
    Option(
        "locked",
        "--locked",
        "text",
        "URDF joints held fixed, NAME=VALUE[,NAME=VALUE...] [rad or m] (default: none); "
        "the other movable joints are driven",
    ),
    Option(
        "true_arm",
        "--true-arm",
        "text",
        "the simulated (true) arm when it is not the designer's --arm: a model file with the "
        "same joints and geometry (identified values; a perturbation file: `arm` plus "
        "`[perturbation]`); default: the experiments file's `true_model`, else the arm itself",
        "D, N vs D_o, N_o (3.3)",
    ),
    Option(
        "reference",
        "--reference",
        "text",
        "the reference trajectory q_d: a shipped trajectory file's name, a TOML or a CSV path "
        "(default: the experiments file's `trajectory`)",
        "q_d (3.10)",
    ),
    Option(
        "kp",
        "--kp",
        "matrix",
        "Kp: scalar (x I), diagonal a,b,c or JSON rows",
        "K_p (3.9)",
        valid=Range(
            -1e6,
            1e6,
            why="entries of K_p; K_p must also be positive definite (3.11)",
            where="`--kp`, `gains.kp`",
        ),
        table="gains",
        size="n",
    ),
    Option(
        "kv",
        "--kv",
        "matrix",
        "Kv: scalar (x I), diagonal or JSON rows",
        "K_v (3.9)",
        valid=Range(
            -1e6,
            1e6,
            why="entries of K_v; K_v must also be positive definite (3.11)",
            where="`--kv`, `gains.kv`",
        ),
        table="gains",
        size="n",
    ),
    Option(
        "Lambda",
        "--Lambda",
        "matrix",
        "Theorem 3.1: Kv = 2 Lambda, Kp = Lambda^2 (diagonal)",
        "Lambda (Theorem 3.1)",
        valid=Range(
            1e-6,
            1e3,
            why="Theorem 3.1: Lambda = diag(lambda_i), lambda_i > 0",
            where="`--Lambda`",
        ),
        size="n",
    ),
    Option(
        "filter_pole",
        "--filter-pole",
        "float",
        "alpha of the filter (3.11)",
        "alpha (3.11)",
        valid=Range(
            0,
            1e4,
            why="alpha of the filter (3.11), alpha in R+",
            where="`--filter-pole`, `gains.filter_pole`",
        ),
        table="gains",
    ),
    Option(
        "beta",
        "--beta",
        "float",
        "beta of (3.9)",
        "beta (3.9)",
        valid=Range(0, 1e4, why="beta of (3.9), beta in R+", where="`--beta`, `gains.beta`"),
        table="gains",
    ),
    Option(
        "gamma",
        "--gamma",
        "float",
        "gamma of (3.9)",
        "gamma (3.9)",
        valid=Range(0, 1e4, why="gamma of (3.9), gamma in R+", where="`--gamma`, `gains.gamma`"),
        table="gains",
    ),
    Option(
        "eps",
        "--eps",
        "float",
        "epsilon of (2.9)",
        "epsilon (2.9)",
        valid=Range(
            1e-9,
            1e6,
            why="epsilon of (2.9) is a positive design parameter",
            where="`--eps`, `design_sets.*.eps`",
        ),
        table="design_sets",
    ),
    Option(
        "leakage",
        "--leakage",
        "float",
        "lambda of the adaptive law (2.7)",
        "lambda (2.7)",
        valid=Range(
            1e-9,
            1e6,
            why="lambda of (2.7) is a positive design parameter",
            where="`--leakage`, `design_sets.*.leakage`",
        ),
        table="design_sets",
    ),
    Option(
        "L",
        "--L",
        "matrix",
        "adaptation gain L of (2.7): scalar, diagonal or JSON rows",
        "L (2.7)",
        valid=Range(
            -1e9,
            1e9,
            why="entries of L; L must also be positive definite (2.7)",
            where="`--L`, `design_sets.*.L`",
        ),
        table="design_sets",
        size="p",
    ),
    Option(
        "Q",
        "--Q",
        "matrix",
        "Q of the Lyapunov equation (2.5) (paper: unstated; default I)",
        "Q (2.5)",
        valid=Range(
            -1e9,
            1e9,
            why="entries of Q; Q must also be positive definite (2.5)",
            where="`--Q`, `analysis.Q`",
        ),
        table="analysis",
        size="3n",
        fallback=1.0,
    ),
    Option(
        "theta0",
        "",
        "vector",
        "initial estimate theta_hat(t0) of (2.7), p = 3 numbers",
        "theta_hat(t0) (2.7)",
        valid=Range(-1e9, 1e9, why="theta_hat(t0) of (2.7)", where="`analysis.theta0` (3 entries)"),
        table="analysis",
        size="p",
        fallback=(0.0, 0.0, 0.0),
    ),
    Option(
        "payload",
        "--payload",
        "float",
        "payload of the true arm [kg]",
        "Section 4",
        "kg",
        valid=Range(
            0,
            1e3,
            unit="kg",
            why="point-mass payload at the hand (3.2)",
            where="`--payload`, `analysis.payload`",
        ),
        table="analysis",
        fallback=5.0,
    ),
    Option(
        "digits",
        "--digits",
        "whole_or_none",
        "nominal model's significant digits, or 'none'",
        valid=Range(
            1,
            15,
            integer=True,
            why="significant digits of a float64 (1..15)",
            where="`--digits` (or `none`), `analysis.digits`",
        ),
        table="analysis",
        fallback=2,
    ),
    Option(
        "box",
        "--box",
        "choice",
        "worst-case search box",
        "Assumptions 3.1-3.2",
        choices=("trajectory", "joint_limits"),
        table="analysis",
        search=True,
        fallback="trajectory",
    ),
    Option(
        "box_margin_deg",
        "--box-margin",
        "float",
        "margin around the trajectory box [deg] (a prismatic joint's: the same number in mm); "
        "the box stays inside a URDF's joint limits",
        "",
        "deg",
        valid=Range(
            0,
            180,
            unit="deg",
            why="margin around the trajectory's box",
            where="`--box-margin`, `analysis.box_margin_deg`",
        ),
        table="analysis",
        search=True,
        fallback=5.0,
    ),
    Option(
        "search_samples",
        "--search-samples",
        "int",
        "dense samples per worst-case search",
        "Assumptions 3.1-3.2",
        valid=Range(
            10,
            1e6,
            integer=True,
            why="dense samples per worst-case search",
            where="`--search-samples`, `analysis.search_samples`",
        ),
        table="analysis",
        search=True,
        fallback=10000,
        aliases=("--samples",),
        old_name="samples",
    ),
    Option(
        "refine_starts",
        "",
        "int",
        "IPOPT refinements from the best samples of each worst-case search",
        valid=Range(
            0,
            100,
            integer=True,
            why="IPOPT refinements per search",
            where="`analysis.refine_starts`",
        ),
        table="analysis",
        search=True,
        fallback=6,
    ),
    Option(
        "seed",
        "",
        "int",
        "seed of the worst-case searches' sampling (results are deterministic)",
        valid=SEED_RANGE,
        table="analysis",
        search=True,
        fallback=1,
    ),
)

#: the design options of the command line, in the order of ``--help`` (defaults: the
#: experiments file's)
DESIGN_OPTIONS = tuple(o for o in DESIGN_FIELDS if o.flag)


def design_field(name: str) -> Option:
    """The declaration of the design field ``name`` (its old name is found too)."""
    for o in (*DESIGN_FIELDS, DESIGN_SOURCES[2]):
        if name in (o.name, o.old_name):
            return o
    raise KeyError(name)


def options_table(options=DESIGN_FIELDS) -> str:
    """The docs' table of the design fields (Markdown), generated from the declarations:
    the command line's flag, the design file's key, the kind, the paper's symbol."""
    lines = [
        "| option | design file | value | paper | meaning |",
        "|---|---|---|---|---|",
    ]
    for o in options:
        value = " \\| ".join(o.choices) if o.kind == "choice" else o.kind
        unit = f" [{o.unit}]" if o.unit else ""
        flag = f"`{o.flag}`" if o.flag else "(files, API)"
        lines.append(f"| {flag} | `{o.name}` | {value}{unit} | {o.symbol or '-'} | {o.help_text} |")
    return "\n".join(lines)
