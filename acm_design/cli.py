"""Command-line interface: ``acm-design <command>``.

Exit status (README, "Errors and exit codes"):

* 0 -- done;
* 1 -- a check of the paper's assumptions failed (``analyze`` prints the whole
  PASS/FAIL table first; ``report`` stops before simulating);
* 2 -- bad input: an option, a data file or an environment variable; one line
  ``acm-design: error: ...`` on stderr naming the field and the value, never
  a traceback (argparse's usage errors too; the usage is shown by ``--help``);
  also a write the machine refuses (a full disk, a read-only folder):
  ``acm-design: error: cannot write FILE: ...``;
* 130 -- interrupted (SIGINT), 143 -- terminated (SIGTERM): one line, no
  partial output files;
* 141 -- the output pipe was closed (``| head``): quietly.
"""

from __future__ import annotations

import argparse
import errno
import os
import signal
import sys
import warnings

from acm_design.errors import SIGNALLED, CheckFailed, InputError
from acm_design.options import (
    ANALYZE_OPTIONS,
    BENCH_OPTIONS,
    DELAY_OPTIONS,
    DELAY_SWEEP_OPTIONS,
    DESIGN_OPTIONS,
    DESIGN_SOURCES,
    DISCRETIZATION,
    EXPLORE_OPTIONS,
    EXPORT_C_OPTIONS,
    FRICTION_OPTIONS,
    JSON,
    MODEL_OPTIONS,
    MONTECARLO_OPTIONS,
    MONTECARLO_OUTPUT_OPTIONS,
    PLOT,
    RATE_SWEEP_OPTIONS,
    REPORT_OPTIONS,
    REPRODUCE_OPTIONS,
    RUN_OPTIONS,
    SAMPLING_OPTIONS,
    SIMULATE_OPTIONS,
    SWEEP_OPTIONS,
    TABLE_OPTIONS,
    TRAJECTORY_OPTIONS,
)

#: what the machine answers a write (or an access) it refuses (a full disk, a read-only or
#: forbidden folder, a quota): one line naming the file, exit 2
WRITE_ERRORS = frozenset(
    {errno.ENOSPC, errno.EACCES, errno.EROFS, errno.EPERM, errno.EDQUOT, errno.EFBIG}
)


#: argparse keywords of each kind of option (acm_design.options.KINDS): a matrix and a
#: text stay strings (parsed with their own one-line errors), None meaning "not given"
_PARSE = {
    "matrix": lambda o: {},
    "text": lambda o: {},
    "float": lambda o: {"type": float},
    "int": lambda o: {"type": int},
    "choice": lambda o: {"choices": list(o.choices)},
    "flag": lambda o: {"action": "store_true"},
    "append": lambda o: {"action": "append"},
}


def add_options(p, options) -> None:
    """The argparse options of declarations (:mod:`acm_design.options`), in their order."""
    for option in options:
        extra = {"required": True} if option.required else {}
        if option.kind != "flag":
            extra["default"] = option.default
        p.add_argument(
            option.flag,
            dest=option.dest,
            help=option.help,
            **extra,
            **_PARSE[option.kind](option),
        )


def add_design_options(p: argparse.ArgumentParser) -> None:
    """The paper's design options (defaults: models/paper_experiments.toml)."""
    g = p.add_argument_group("design (defaults: the paper's, from the experiments file)")
    add_options(g, (*DESIGN_SOURCES, *DESIGN_OPTIONS))


def add_run_options(p) -> None:
    """Step and horizon of the simulations a command runs."""
    add_options(p, RUN_OPTIONS)


def add_output_options(p) -> None:
    """``--json`` and ``--plot FILE`` of the study commands (sweep, rate-sweep, reproduce, ...)."""
    add_options(p, (JSON, PLOT))


def add_friction_options(p) -> None:
    """Joint friction of the true arm (never of the controllers' nominal model)."""
    add_options(p, FRICTION_OPTIONS)


def add_sim_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``simulate`` and ``table``."""
    add_design_options(p)
    g = p.add_argument_group("simulation")
    add_options(g, DELAY_OPTIONS)
    add_run_options(g)
    add_friction_options(g)
    add_options(g, SAMPLING_OPTIONS)


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors turned into the one-line InputError (exit 2)."""

    def error(self, message):
        raise InputError(f"{message} (see '{self.prog} --help')")


def build_parser() -> argparse.ArgumentParser:
    """The ``acm-design`` argument parser with all subcommands."""
    parser = _Parser(prog="acm-design", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    parser.commands = sub.choices  # name -> its parser (the defaults of a command: main)

    p = sub.add_parser("model", help="inertia matrix, bias torques, gravity and hand position")
    add_options(p, MODEL_OPTIONS)
    add_options(p, (JSON,))
    p.set_defaults(func="cmd_model")

    p = sub.add_parser("trajectory", help="the 4-3-4 reference trajectory q_d(t)")
    add_options(p, TRAJECTORY_OPTIONS)
    add_options(p, (JSON,))
    p.set_defaults(func="cmd_trajectory")

    p = sub.add_parser(
        "analyze", help="poles, Lyapunov P, uncertainty constants, Theorem 2.1 bounds"
    )
    add_design_options(p)
    add_options(p, ANALYZE_OPTIONS)
    p.set_defaults(func="cmd_analyze")

    p = sub.add_parser("simulate", help="simulate one experiment of Table 1 (e.g. ACM/L)")
    p.add_argument(
        "experiment", help="METHOD/ENV: ACM, CTM, PID, SL (the experiments file's) / P, PD, ..."
    )
    add_sim_options(p)
    add_options(p, (JSON,))
    add_options(p, SIMULATE_OPTIONS)
    p.set_defaults(func="cmd_simulate")

    p = sub.add_parser("table", help="Table 2 reproduced beside the paper (any methods)")
    add_sim_options(p)
    add_options(p, TABLE_OPTIONS)
    add_options(p, (JSON,))
    p.set_defaults(func="cmd_table")

    p = sub.add_parser(
        "export-c", help="a designed controller as a standalone sampled-data C99 library"
    )
    add_options(p, EXPORT_C_OPTIONS)
    add_design_options(p)
    add_options(p, (JSON,))
    p.set_defaults(func="cmd_export_c")

    p = sub.add_parser(
        "explore", help="interactive window: sliders, poles, guarantee and tracking of a design"
    )
    add_options(p, EXPLORE_OPTIONS)
    add_design_options(p)
    add_run_options(p)
    add_friction_options(p)
    p.set_defaults(func="cmd_explore")

    p = sub.add_parser("sweep", help="the design analysed and simulated over a parameter grid")
    p.add_argument("ranges", nargs="+", help="NAME=START:STOP:N, e.g. gamma=0:200:21")
    add_options(p, SWEEP_OPTIONS)
    add_design_options(p)
    add_run_options(p)
    add_friction_options(p)
    add_output_options(p)
    p.set_defaults(func="cmd_sweep")

    p = sub.add_parser(
        "rate-sweep", help="max P_e and stability against the controller's sampling rate"
    )
    add_options(p, RATE_SWEEP_OPTIONS)
    add_options(p, (DISCRETIZATION,))
    add_design_options(p)
    add_run_options(p)
    add_output_options(p)
    p.set_defaults(func="cmd_rate_sweep")

    p = sub.add_parser(
        "reproduce", help="which modelling choices fit the paper's Table 2, ranked by distance"
    )
    add_options(p, REPRODUCE_OPTIONS)
    add_design_options(p)
    add_run_options(p)
    add_output_options(p)
    p.set_defaults(func="cmd_reproduce")

    p = sub.add_parser(
        "delay-sweep", help="the delay claim over T: max P_e against the delay, per delay mode"
    )
    add_options(p, DELAY_SWEEP_OPTIONS)
    add_design_options(p)
    add_run_options(p)
    add_friction_options(p)
    add_output_options(p)
    p.set_defaults(func="cmd_delay_sweep")

    p = sub.add_parser("montecarlo", help="robustness over drawn true arms: failure probability")
    add_options(p, MONTECARLO_OPTIONS)
    add_options(p, (JSON,))
    add_options(p, MONTECARLO_OUTPUT_OPTIONS)
    p.set_defaults(func="cmd_montecarlo")

    p = sub.add_parser("report", help="the complete design report (Markdown, HTML, PNG, JSON)")
    add_options(p, REPORT_OPTIONS)
    add_design_options(p)
    add_friction_options(p)
    p.set_defaults(func="cmd_report")

    p = sub.add_parser(
        "bench", help="benchmark: compiled closed loop vs CasADi VM vs a roboticstoolbox RK4 loop"
    )
    add_options(p, BENCH_OPTIONS)
    add_options(p, (JSON,))
    p.set_defaults(func="cmd_bench")
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is so that ``finally`` blocks clean up."""


class _Signals:
    """SIGINT/SIGTERM handlers for one :func:`main` call.

    Each raises at once (KeyboardInterrupt / :class:`Terminated`) so that
    ``finally`` blocks remove temporary files; it also records the signal,
    because an exception raised inside a call into CasADi's C++ may come back
    as another exception type (SWIG reports it as a failed argument
    conversion).
    """

    EXIT = {signal.SIGINT: (130, "interrupted"), signal.SIGTERM: (143, "terminated")}

    def __init__(self):
        self.received = None
        self.previous = {}

    def __enter__(self):
        for sig in self.EXIT:
            try:
                self.previous[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread: leave signals alone
                pass
        return self

    def _handle(self, signum, _frame):
        self.received = signum
        SIGNALLED.append(signum)
        raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt

    def __exit__(self, *_exc):
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        SIGNALLED.clear()
        return False


def _signalled(signals) -> int:
    status, word = _Signals.EXIT[signals.received]
    print(f"acm-design: {word}", file=sys.stderr)
    return status


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _warning_line(message, category, filename, lineno, line=None):
    text = _one_line(message).removeprefix("acm-design: ")
    return f"acm-design: warning: {text}\n"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acm-design`` console script (exit status: module doc)."""
    old_format = warnings.formatwarning
    warnings.formatwarning = _warning_line
    with _Signals() as signals:
        try:
            argv = _join_negative_values(list(sys.argv[1:] if argv is None else argv))
            parser = build_parser()
            args = parser.parse_args(argv)
            args.argv = argv
            command = parser.commands[args.command]  # what each option is when not given
            args.defaults = {dest: command.get_default(dest) for dest in vars(args)}
            check_mplbackend()
            from acm_design import commands  # the heavy imports, after the signal handlers

            status = getattr(commands, args.func)(args)
            if signals.received is not None:  # a signal a library swallowed: honour it
                status, word = _Signals.EXIT[signals.received]
                print(f"acm-design: {word}", file=sys.stderr)
            return status
        except InputError as exc:
            if signals.received is not None:  # a signal a library call turned into this
                return _signalled(signals)
            print(f"acm-design: error: {_one_line(exc)}", file=sys.stderr)
            return 2
        except CheckFailed as exc:
            if signals.received is not None:
                return _signalled(signals)
            print(f"acm-design: check failed: {_one_line(exc)}", file=sys.stderr)
            return 1
        except BrokenPipeError:
            _silence_stdout()
            return 141
        except OSError as exc:
            if signals.received is not None:
                return _signalled(signals)
            if exc.errno not in WRITE_ERRORS:
                raise  # not the machine refusing a write: a bug, keep its traceback
            verb = "access" if exc.errno in (errno.EACCES, errno.EPERM) else "write"
            where = f" {exc.filename}" if exc.filename else ""
            why = exc.strerror or str(exc)
            print(f"acm-design: error: cannot {verb}{where}: {why}", file=sys.stderr)
            return 2
        except (KeyboardInterrupt, Exception):
            if isinstance(sys.exc_info()[1], Terminated):
                signals.received = signal.SIGTERM
            elif isinstance(sys.exc_info()[1], KeyboardInterrupt):
                signals.received = signals.received or signal.SIGINT
            if signals.received is None:
                raise  # a bug: keep its traceback
            status, word = _Signals.EXIT[signals.received]
            print(f"acm-design: {word}", file=sys.stderr)
            return status
        finally:
            warnings.formatwarning = old_format


#: matplotlib's own backends (``MPLBACKEND``, case-insensitive): known without importing it
BACKENDS = frozenset(
    "agg cairo pdf pgf ps svg template tkagg tkcairo qtagg qtcairo qt5agg qt5cairo gtk3agg "
    "gtk3cairo gtk4agg gtk4cairo macosx nbagg notebook webagg wx wxagg wxcairo".split()
)


def check_mplbackend() -> None:
    """``MPLBACKEND``, when set, names a backend matplotlib has (one line, exit 2, otherwise).

    matplotlib itself fails on import with a traceback.  A built-in name or a
    ``module://`` backend passes as it is; another name (a backend a package
    registers) is set through matplotlib's own validator, matplotlib imported
    with the variable unset.
    """
    value = os.environ.get("MPLBACKEND")
    if not value or value.lower() in BACKENDS or value.startswith("module://"):
        return  # unset or empty (matplotlib's default), a built-in name, a backend module
    os.environ.pop("MPLBACKEND")  # matplotlib would fail on import with it
    try:
        import matplotlib  # noqa: PLC0415 (only for a name not known above)

        matplotlib.rcParams["backend"] = value  # validated: as matplotlib would have read it
    except (ValueError, ImportError):
        raise InputError(
            f"MPLBACKEND = {value!r}: not a matplotlib backend (agg writes files; tkagg or "
            "qtagg open a window)"
        ) from None
    finally:
        os.environ["MPLBACKEND"] = value


def _join_negative_values(argv: list[str]) -> list[str]:
    """``--q -10,45,45`` -> ``--q=-10,45,45``: a value may start with a minus sign.

    argparse takes ``-10,45,45`` for an option; every option of ``acm-design``
    that takes a value accepts a negative number, so a token that parses as
    comma-separated numbers right after an option is that option's value.
    """
    out, i = [], 0
    while i < len(argv):
        tok = argv[i]
        nxt = argv[i + 1] if i + 1 < len(argv) else None
        if tok.startswith("--") and "=" not in tok and nxt is not None and _is_negative(nxt):
            out.append(f"{tok}={nxt}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def _is_negative(token: str) -> bool:
    if not token.startswith("-") or token.startswith("--"):
        return False
    try:
        [float(x) for x in token.split(",")]
    except ValueError:
        return False
    return True


def _silence_stdout() -> None:
    """After a closed pipe: point stdout at /dev/null so the exit flush stays quiet."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
