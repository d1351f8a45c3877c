"""Command-line interface: ``acm-design <command>``.

Exit status (docs/errors.md):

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
    EXPORT_FMU_OPTIONS,
    FRICTION_OPTIONS,
    JOINT_SCALING_OPTIONS,
    JSON,
    MODEL_OPTIONS,
    MONTECARLO_OPTIONS,
    MONTECARLO_OUTPUT_OPTIONS,
    MONTECARLO_SAMPLING_OPTIONS,
    MUJOCO_CHECK_OPTIONS,
    PLOT,
    RATE_SWEEP_OPTIONS,
    REALISM_OPTIONS,
    REALISM_STUDY_OPTIONS,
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
    "whole_or_none": lambda o: {},
    "float": lambda o: {"type": float},
    "int": lambda o: {"type": int},
    "choice": lambda o: {"choices": list(o.choices)},
    "flag": lambda o: {"action": "store_true"},
    "append": lambda o: {"action": "append"},
}


class DeprecatedOption(FutureWarning):
    """An option given under its old spelling (renamed; kept for one release)."""


def _deprecated(option, action_class):
    """An argparse action that warns when ``option`` is given under one of its aliases."""

    class Deprecated(action_class):
        def __call__(self, parser, namespace, values, option_string=None):
            given = namespace.__dict__.setdefault("_spellings_given", {})
            if self.dest in given and given[self.dest] != option_string:
                raise InputError(
                    f"{given[self.dest]} and {option_string} are the same option: give it once"
                )
            given[self.dest] = option_string
            if option_string in option.aliases:
                warnings.warn(
                    f"{option_string} is now {option.flag} (the old spelling goes in the next "
                    "release)",
                    DeprecatedOption,
                    stacklevel=2,
                )
            super().__call__(parser, namespace, values, option_string)

    return Deprecated


_ACTIONS = {
    "flag": argparse._StoreTrueAction,
    "append": argparse._AppendAction,
}


def add_options(p, options) -> None:
    """The argparse options of declarations (:mod:`acm_design.options`), in their order;
    a renamed option also answers to its old spelling, with a warning."""
    for option in options:
        if not option.flag:  # a field only files and the Python API set (theta0)
            continue
        extra = {"required": True} if option.required else {}
        if option.kind != "flag":
            extra["default"] = option.default
        extra |= _PARSE[option.kind](option)
        if option.aliases:
            base = _ACTIONS.get(option.kind, argparse._StoreAction)
            extra["action"] = _deprecated(option, base)
        p.add_argument(
            option.flag, *option.aliases, dest=option.dest, help=option.help_text, **extra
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
    add_options(p.add_argument_group("actuators and sensors (with --sample-rate)"), REALISM_OPTIONS)


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors turned into the one-line InputError (exit 2)."""

    def error(self, message):
        raise InputError(f"{message} (see '{self.prog} --help')")


#: the shared option sets a command's parts may name (each adds its group)
DESIGN, RUN, OUTPUT, FRICTION = (
    add_design_options,
    add_run_options,
    add_output_options,
    add_friction_options,
)
EXPERIMENT = ("experiment", "METHOD/ENV: ACM, CTM, PID, SL (the experiments file's) / P, PD, ...")
RANGES_ARG = ("ranges", "NAME=START:STOP:N, e.g. gamma=0:200:21")

#: every subcommand: (name, help, positional argument or None, its options in order);
#: its function is ``acm_design.commands.cmd_<name>``
SUBCOMMANDS = (
    (
        "model",
        "inertia matrix, bias torques, gravity and hand position",
        None,
        (MODEL_OPTIONS, (JSON,)),
    ),
    (
        "trajectory",
        "a reference trajectory q_d(t) (4-3-4, via points or CSV)",
        None,
        (TRAJECTORY_OPTIONS, (JSON,)),
    ),
    (
        "analyze",
        "poles, Lyapunov P, uncertainty constants, Theorem 2.1 bounds",
        None,
        (DESIGN, ANALYZE_OPTIONS),
    ),
    (
        "simulate",
        "simulate one experiment of Table 1 (e.g. ACM/L)",
        EXPERIMENT,
        (add_sim_options, (JSON,), SIMULATE_OPTIONS),
    ),
    (
        "table",
        "Table 2 reproduced beside the paper (any methods)",
        None,
        (add_sim_options, TABLE_OPTIONS, (JSON,)),
    ),
    (
        "export-c",
        "a designed controller as a standalone sampled-data C99 library",
        None,
        (EXPORT_C_OPTIONS, DESIGN, (JSON,)),
    ),
    (
        "export-fmu",
        "a designed controller as an FMI 2.0 Co-Simulation FMU (the export-c C inside)",
        None,
        (EXPORT_FMU_OPTIONS, DESIGN, (JSON,)),
    ),
    (
        "explore",
        "interactive window: sliders, poles, guarantee and tracking of a design",
        None,
        (EXPLORE_OPTIONS, DESIGN, RUN, FRICTION),
    ),
    (
        "sweep",
        "the design analysed and simulated over a parameter grid",
        RANGES_ARG,
        (SWEEP_OPTIONS, DESIGN, RUN, FRICTION, OUTPUT),
    ),
    (
        "rate-sweep",
        "max P_e and stability against the controller's sampling rate",
        None,
        (RATE_SWEEP_OPTIONS, (DISCRETIZATION,), DESIGN, RUN, OUTPUT),
    ),
    (
        "reproduce",
        "which modelling choices fit the paper's Table 2, ranked by distance",
        None,
        (REPRODUCE_OPTIONS, DESIGN, RUN, OUTPUT),
    ),
    (
        "delay-sweep",
        "the delay claim over T: max P_e against the delay, per delay mode",
        None,
        (DELAY_SWEEP_OPTIONS, DESIGN, RUN, FRICTION, OUTPUT),
    ),
    (
        "realism",
        "actuators and sensors: each setting alone and all together, every method, noise seeds",
        None,
        (REALISM_STUDY_OPTIONS, DESIGN, RUN, (JSON,)),
    ),
    (
        "joint-scaling",
        "the paper's 'independent of the number of joints': parameters, states, errors per arm",
        None,
        (JOINT_SCALING_OPTIONS, RUN, OUTPUT),
    ),
    (
        "montecarlo",
        "robustness over drawn true arms: failure probability",
        None,
        (MONTECARLO_OPTIONS, MONTECARLO_SAMPLING_OPTIONS, (JSON,), MONTECARLO_OUTPUT_OPTIONS),
    ),
    (
        "mujoco-check",
        "the exported C controller closed around MuJoCo, beside the toolkit's own run",
        None,
        (MUJOCO_CHECK_OPTIONS, DESIGN, RUN, FRICTION, (JSON,)),
    ),
    (
        "report",
        "the complete design report (Markdown, HTML, PNG, JSON)",
        None,
        (REPORT_OPTIONS, DESIGN, FRICTION),
    ),
    (
        "bench",
        "benchmark: compiled closed loop vs CasADi VM vs a roboticstoolbox RK4 loop",
        None,
        (BENCH_OPTIONS, (JSON,)),
    ),
)


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The ``acm-design`` argument parser with all subcommands (:data:`SUBCOMMANDS`).

    ``only``: the subcommand whose options are added (the others are named,
    with their help line, but empty): what :func:`main` parses needs no more,
    and ``acm-design --help`` starts faster.  Default: every subcommand's.
    """
    parser = _Parser(prog="acm-design", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    parser.commands = sub.choices  # name -> its parser (the defaults of a command: main)
    for name, text, positional, parts in SUBCOMMANDS:
        p = sub.add_parser(name, help=text)
        if only is not None and name != only:
            continue
        if positional is not None:
            dest, what = positional
            p.add_argument(dest, help=what, **({"nargs": "+"} if dest == "ranges" else {}))
        for part in parts:  # a shared set (a function) or a tuple of declarations
            if callable(part):
                part(p)
            else:
                add_options(p, part)
        p.set_defaults(func="cmd_" + name.replace("-", "_"))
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
        self.raised = False  # this handler raised for a signal
        self.stopping = False  # main() is ending the command (it caught what stops it)

    def __enter__(self):
        for sig in self.EXIT:
            try:
                self.previous[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread: leave signals alone
                pass
        return self

    def _handle(self, signum, _frame):
        # A signal main() already acts on -- it is ending the command, or it recorded a
        # KeyboardInterrupt a library raised before this handler ran (the signal still
        # pending) -- is recorded, not raised: raised then, it would escape main()
        # (signal.signal() in __exit__ runs a pending handler) and end the process by the
        # signal instead of its exit status.  Any other signal raises, also a second one
        # after a library swallowed the first.
        acted_on = self.stopping or (self.received is not None and not self.raised)
        self.received = self.received or signum
        SIGNALLED.append(signum)
        if acted_on:
            return
        self.raised = True
        raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt

    def __exit__(self, *_exc):
        self.stopping = True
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
    finished = False
    with _Signals() as signals:
        try:
            argv = _join_negative_values(list(sys.argv[1:] if argv is None else argv))
            argv = _old_delay_spelling(argv)
            parser = build_parser(only=next((a for a in argv if not a.startswith("-")), ""))
            args = parser.parse_args(argv)
            args.argv = argv
            vars(args).pop("_spellings_given", None)  # the spelling check's record (_deprecated)
            command = parser.commands[args.command]  # what each option is when not given
            args.defaults = {dest: command.get_default(dest) for dest in vars(args)}
            check_mplbackend()
            from acm_design import commands  # the heavy imports, after the signal handlers

            status = getattr(commands, args.func)(args)
            if signals.received is not None:  # a signal a library swallowed: honour it
                status, word = _Signals.EXIT[signals.received]
                print(f"acm-design: {word}", file=sys.stderr)
            else:
                finished = True
            return status
        except InputError as exc:
            if signals.received is not None:  # a signal a library call turned into this
                return _signalled(signals)
            print(f"acm-design: error: {_one_line(exc)}", file=sys.stderr)
            return 2
        except Warning as exc:  # a warning made an error (python -W error, PYTHONWARNINGS)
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
            signals.stopping = True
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
            signals.stopping = True
            warnings.formatwarning = old_format
            if not finished:  # an error or a signal: no compiler left running in the background
                _cancel_background_compiles()


def _cancel_background_compiles() -> None:
    """:meth:`~acm_design.simulation.codegen.ArtifactStore.cancel` of the store, if the
    command imported it (nothing is imported here: ``--help`` stays light)."""
    codegen = sys.modules.get("acm_design.simulation.codegen")
    if codegen is not None:
        codegen.STORE.cancel()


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


def _old_delay_spelling(argv: list[str]) -> list[str]:
    """``montecarlo --delay T:MODE`` (the spelling before ``--delay-mode``) ->
    ``--delay T --delay-mode MODE``, with a warning; kept for one release."""
    if not argv or argv[0] != "montecarlo":
        return argv
    old = [t for i, t in enumerate(argv) if i and argv[i - 1] == "--delay" and ":" in t]
    old += [t for t in argv if t.startswith("--delay=") and ":" in t]
    if old and any(t == "--delay-mode" or t.startswith("--delay-mode=") for t in argv):
        raise InputError(f"--delay {old[0]} gives a mode already: do not also give --delay-mode")
    out = []
    for i, tok in enumerate(argv):
        before = argv[i - 1] if i else ""
        value = tok.partition("=")[2] if tok.startswith("--delay=") else tok
        if (before == "--delay" or tok.startswith("--delay=")) and ":" in value:
            seconds, _, mode = value.partition(":")
            warnings.warn(
                f"--delay {value}: T:MODE is now --delay {seconds} --delay-mode {mode} (the old "
                "spelling goes in the next release)",
                DeprecatedOption,
                stacklevel=2,
            )
            out += [f"--delay={seconds}"] if tok.startswith("--delay=") else [seconds]
            out += ["--delay-mode", mode]
        else:
            out.append(tok)
    return out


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


def entry() -> int:
    """The ``acm-design`` console script: :func:`main`, and after a command a signal stopped
    (exit status 130 or 143) SIGINT and SIGTERM ignored while the interpreter shuts down.

    Python resets its signal handlers to the defaults during finalisation: a signal
    delivered then (a repeated Ctrl-C, or one the kernel held back while a library
    blocked it) would end the process by the signal instead of the status the command
    chose and printed.
    """
    status = main()
    if status in {code for code, _word in _Signals.EXIT.values()}:
        for sig in _Signals.EXIT:
            try:
                signal.signal(sig, signal.SIG_IGN)
            except ValueError:  # not the main thread
                pass
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(entry())
