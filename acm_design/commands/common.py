"""Helpers every command uses: option parsing, the design and simulator from the options, output."""

from __future__ import annotations

import json
import sys

import numpy as np

from acm_design.errors import InputError
from acm_design.files import (
    check_distinct,
    check_output_file,
    dumps,
    write_text,
)
from acm_design.limits import check_number, number_list
from acm_design.model.friction import FRICTION_MODES, FrictionMode, check_mode
from acm_design.options import DESIGN_OPTIONS
from acm_design.simulation.delay_mode import DelayMode


def parse_floats(text: str, name: str, count: int | None = None) -> np.ndarray:
    """Parse ``"1,2,3"`` into floats, with a one-line error naming the option.

    :func:`acm_design.limits.number_list`'s rules (an empty entry is an error),
    then the count and finiteness.
    """
    from acm_design.limits import number_list

    values = np.array(number_list(text, name, "numbers"), dtype=float)
    if count is not None and values.size != count:
        raise InputError(f"{name} = {text!r}: expected {count} numbers, got {values.size}")
    if not np.all(np.isfinite(values)):
        raise InputError(f"{name} = {text!r}: values must be finite (no NaN or inf)")
    return values


def print_json(obj) -> None:
    """JSON on stdout: non-finite numbers are null, never NaN/Infinity."""
    print(dumps(obj, indent=2))


def files_of(design, args=None) -> dict:
    """The files a command's design is made of (experiments, design file, arm, true arm,
    reference), as every output names them (:func:`~acm_design.analysis.design_files.
    files_in_use`)."""
    from acm_design.analysis.design_files import files_in_use

    return files_in_use(design, getattr(args, "design", None))


def print_footer(design, args, written=(), in_json: bool = False) -> None:
    """The last lines of a command: the files in use and one ``written to PATH`` line per
    file or folder written.  With ``--json`` both go to stderr (stdout stays one JSON
    document), the files not at all when the document has them (``in_json``: its
    ``input_files``); a study's document is its ``to_json()``, so its files go to stderr."""
    from acm_design.analysis.design_files import files_text

    as_json = bool(getattr(args, "json", False))
    if design is not None and not (as_json and in_json):
        print(files_text(files_of(design, args)), file=sys.stderr if as_json else sys.stdout)
    print_written(written, as_json)


def print_written(written, to_stderr: bool = False) -> None:
    """``written to PATH`` for each path written (a folder with its trailing ``/``)."""
    for path in written:
        print(f"written to {path}", file=sys.stderr if to_stderr else sys.stdout)


def format_matrix(mat, fmt: str = "{:12.6f}") -> str:
    """Rows of a matrix (or a vector as one row), aligned."""
    arr = np.atleast_2d(np.asarray(mat, dtype=float)) + 0.0  # no "-0.000000"
    return "\n".join("  " + " ".join(fmt.format(x) for x in row) for row in arr)


# ---------------------------------------------------------------------- commands


def parse_matrix(text: str | None, name: str):
    """A scalar, comma-separated diagonal, or a JSON list of rows; None stays None."""
    if text is None:
        return None
    text = text.strip()
    if text.startswith("["):
        try:
            return json.loads(text)
        except (json.JSONDecodeError, RecursionError):
            raise InputError(f"{name} = {text!r}: not a valid matrix (JSON list of rows)") from None
    values = parse_floats(text, name)
    return float(values[0]) if values.size == 1 else values.tolist()


def design_options(args) -> dict:
    """The design options given (``--design FILE`` merged under the command line's).

    Returns the overrides of :func:`acm_design.analysis.design.load_design`,
    with ``design_set`` when one is chosen.
    """
    from acm_design.analysis.design_files import merged_options, read_design_file

    if args.box == "joint_limits" and args.box_margin is not None:
        raise InputError(
            f"--box-margin = {args.box_margin!r} with --box joint_limits: the margin widens the "
            "trajectory's box only"
        )
    options = {"design_set": args.design_set}
    for option in DESIGN_OPTIONS:  # declared once (acm_design.options)
        value = getattr(args, option.dest)
        options[option.name] = (
            parse_matrix(value, option.flag) if option.kind == "matrix" else value
        )
    given = {k: v for k, v in options.items() if v is not None}
    from_file = {} if args.design is None else read_design_file(args.design)
    return merged_options(from_file, given)  # the command line's Lambda replaces kp/kv


def design_from_args(args):
    """The Design of the shared design options (defaults from the experiments file)."""
    from acm_design.analysis.design import load_design_options

    return load_design_options(args.experiments, design_options(args))


def simulator_from_args(args, progress=None, experiment: str | None = None):
    """A Simulator for the simulation options (design set, step, horizon, delay).

    With ``experiment``, ``--delay`` and ``--delay-mode`` are refused for an
    experiment whose environment has no delay (they would be ignored).
    """
    from dataclasses import replace

    from acm_design.simulation.experiments import load_experiments
    from acm_design.simulation.simulate import SimSettings, Simulator

    delay, delay_mode = getattr(args, "delay", None), getattr(args, "delay_mode", None)
    if delay_mode is not None:  # the one check of a delay mode, naming the option
        delay_mode = DelayMode.parse(delay_mode.strip(), "--delay-mode").value
    design = design_from_args(args)
    suite = load_experiments(args.experiments)
    if delay is not None:
        if delay_mode == "none":
            raise InputError(f"--delay = {delay!r} with --delay-mode none: it would be ignored")
        suite = replace(suite, delay_seconds=check_number(delay, "delay", "--delay"))
    settings = SimSettings(
        step=check_number(args.step, "step", "--step"),
        horizon=check_number(args.horizon, "horizon", "--horizon"),
        delay_mode=delay_mode or "model",
        **friction_from_args(args),
    )
    if experiment is not None:
        exp = suite.get(experiment)
        if not exp.environment.delay:
            for option, value in (("--delay", delay), ("--delay-mode", delay_mode)):
                if value is not None:
                    with_delay = ", ".join(e for e, env in suite.environments.items() if env.delay)
                    raise InputError(
                        f"{option} = {value!r}: {exp.name} has no computational delay "
                        f"(environment {exp.environment.name}); the delay environments are "
                        f"{with_delay}"
                    )
    if delay is not None:
        settings.delay_steps(suite.delay_seconds)  # a whole number of steps, checked now
    return Simulator(design=design, suite=suite, settings=settings, progress=progress)


def friction_from_args(args) -> dict:
    """``friction``/``friction_vs`` keywords of ``SimSettings`` (checked there)."""
    mode, vs = getattr(args, "friction", None), getattr(args, "friction_vs", None)
    if mode is None:
        mode = "none"
    elif not mode.strip():
        raise InputError(f"--friction: empty (known: {', '.join(FRICTION_MODES)})")
    mode = check_mode(mode, "--friction")  # the one check of a friction mode
    if vs is not None and not FrictionMode(mode).coulomb:
        raise InputError(
            f"--friction-vs = {vs!r} with --friction {mode}: it would be ignored (it shapes "
            "the Coulomb term: --friction coulomb or full)"
        )
    return {"friction": mode, "friction_vs": vs}


def sampling_from_args(args, sim, experiment=None) -> dict:
    """``sample_rate``/``discretization`` keywords of ``Simulator.run`` (checked now).

    ``experiment`` (simulate's): one with a computational delay is refused with
    ``--sample-rate`` (the sampled-data loop has no delay of its own to add).
    """
    realism = realism_from_args(args, sim)
    if args.sample_rate is None:
        if args.discretization != "euler":
            raise InputError("--discretization: only with --sample-rate")
        if realism is not None:
            raise InputError(
                "actuator and sensor options (--torque-limit, --encoder-counts, ...) model the "
                "digital controller: give its rate, --sample-rate HZ"
            )
        return {}
    from acm_design.simulation.sampled import refuse_delayed, sample_steps

    if args.delay_mode is not None:
        raise InputError(
            "--delay-mode with --sample-rate: the sampled-data loop is its own delay model "
            "(the 'sampled' mode is --sample-rate 1/T)"
        )
    sample_steps(args.sample_rate, sim.settings.step)  # a whole number of steps, or one line
    if experiment is not None and experiment.environment.delay:
        without = [e.name for e in sim.suite.environments.values() if not e.delay]
        refuse_delayed(f"--sample-rate with {experiment.name}", sim.suite.delay_seconds, without)
    return {
        "sample_rate": args.sample_rate,
        "discretization": args.discretization,
        **({} if realism is None else {"realism": realism}),
    }


def realism_from_args(args, sim):
    """The :class:`~acm_design.simulation.realism.Realism` of the actuator and sensor options
    (:data:`acm_design.options.REALISM_OPTIONS`), None when none is given (one-line errors)."""
    from acm_design.simulation.realism import realism_for

    given = realism_options(args)
    if given is None:
        return None
    return realism_for(sim.model.arm, **given, seed=getattr(args, "realism_seed", 0) or 0)


def realism_options(args) -> dict | None:
    """The keywords of :func:`~acm_design.simulation.realism.realism_for` that the actuator
    and sensor options give (their values checked, one-line errors), None when none is."""
    given = {
        name: getattr(args, name, None)
        for name in (
            "torque_limit",
            "torque_rate",
            "encoder_counts",
            "q_noise",
            "qdot_noise",
            "velocity_cutoff",
            "drop_probability",
            "jitter",
        )
    }
    if all(v is None for v in given.values()):
        return None
    limit = given["torque_limit"]
    if limit is not None:
        limit = limit.strip()
        if limit != "effort":
            limit = number_list(limit, "--torque-limit", "torques [N m]")
    rate = given["torque_rate"]
    if rate is not None:
        rate = number_list(rate, "--torque-rate", "torque rates [N m/s]")
    for key in (
        "q_noise",
        "qdot_noise",
        "velocity_cutoff",
        "drop_probability",
        "jitter",
        "encoder_counts",
    ):
        if given[key] is not None:
            check_number(given[key], key, f"--{key.replace('_', '-')}")
    out = {
        "torque_limit": limit,
        "torque_rate": rate,
        "encoder_counts": given["encoder_counts"],
        "q_noise": given["q_noise"] or 0.0,
        "qdot_noise": given["qdot_noise"] or 0.0,
        "velocity_cutoff_hz": given["velocity_cutoff"],
        "drop_probability": given["drop_probability"] or 0.0,
        "jitter": given["jitter"] or 0.0,
        "anti_windup": getattr(args, "anti_windup", "hold") or "hold",
        "encoder_side": getattr(args, "encoder_side", "motor") or "motor",
    }
    return out


def stderr_progress(message: str) -> None:
    if sys.stderr.isatty():
        print(f"... {message}", file=sys.stderr, flush=True)


def method_list(text: str) -> list[str]:
    """``"ACM,SL"`` -> names; an empty entry (``"ACM,,SL"``) is an error."""
    names = [m.strip() for m in text.split(",")]
    if not all(names):
        raise InputError(f"--methods = {text!r}: an empty method name")
    return names


#: argparse names of the design options of ``cli.add_design_options`` (besides
#: --design and --design-set): the declarations' (acm_design.options)
DESIGN_OPTION_DESTS = tuple(option.dest for option in DESIGN_OPTIONS)


#: design options only the analysis reads (the worst-case searches of Assumptions 3.1-3.2)
ANALYSIS_ONLY = ("box", "box_margin_deg", "search_samples")
#: the task's files (the arm, its locked joints, the true arm, the reference): every run uses them
TASK_FILES = ("arm", "locked", "true_arm", "reference")


def note_unused_options(args, sim, experiments) -> list[str]:
    """One note on stderr for each design option given on the command line that changes none
    of ``experiments``: its method does not read it (``Controller.design_options``), no
    environment has a payload (``--payload``) or a rounded model (``--digits``), or only
    the analysis does (``--box``, ``--box-margin``, ``--search-samples``).  Returns the notes.
    """
    one = len(experiments) == 1
    names = experiments[0].name if one else f"the {len(experiments)} runs"
    notes = []
    for option in DESIGN_OPTIONS:
        name = option.name
        if getattr(args, option.dest, None) is None or name in TASK_FILES:
            continue
        if name in ANALYSIS_ONLY:
            used, why = False, "only the analysis' worst-case searches read it (analyze, report)"
        elif name == "payload":
            used = any(e.environment.payload for e in experiments)
            why = "its environment has no payload" if one else "none of them has a payload"
        elif name == "digits":
            used = any(e.environment.rounded for e in experiments)
            why = "the nominal model is not rounded" + ("" if one else " in any of them")
        else:
            readers = {e.method for e in experiments}
            used = any(name in sim.controller(m).design_options for m in readers)
            verb = "does" if len(readers) == 1 else "do"
            why = f"{', '.join(sorted(readers))} {verb} not read it"
        if not used:
            notes.append(f"acm-design: note: {option.flag} does not apply to {names}: {why}")
    for note in notes:
        print(note, file=sys.stderr)
    return notes


def save_plot(path, size, draw, *data, **kwargs) -> None:
    """``draw(*data, fig, **kwargs)`` on a new figure in the toolkit's style, saved to ``path``."""
    from acm_design.outputs.plots import new_figure, save_figure, styled

    fig = new_figure(size)
    styled(draw)(*data, fig, **kwargs)
    save_figure(fig, path)


def save_design_target(args, option: str = "--save-design"):
    """The ``--save-design`` file, checked before any computation (a ``.toml`` that
    ``--design`` reads back, not the design file read); None when not given."""
    path = getattr(args, "save_design", None)
    if path is None:
        return None
    target = check_output_file(path, option, ("toml",))
    check_distinct({option: target}, inputs=[getattr(args, "design", None)])
    return target


def write_design(path, design, what: str, json: bool = False) -> None:
    """Write ``design`` as a design file and say so in one line (``what`` it is; on stderr
    with ``json``: stdout is the document)."""
    from acm_design.analysis.design_files import design_file_text

    write_text(path, design_file_text(design))
    print(
        f"design written to {path} ({what}; use it with --design {path})",
        file=sys.stderr if json else sys.stdout,
    )
