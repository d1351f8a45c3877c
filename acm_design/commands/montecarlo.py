"""``acm-design montecarlo``: robustness of the design over drawn true arms."""

from __future__ import annotations

import argparse
import sys

from acm_design.commands.common import (
    DESIGN_OPTION_DESTS,
    design_from_args,
    method_list,
    print_footer,
    print_json,
    realism_options,
)
from acm_design.errors import InputError
from acm_design.files import check_output_dir
from acm_design.limits import check_number
from acm_design.model.data_files import shown_path
from acm_design.model.friction import FrictionMode, check_mode
from acm_design.simulation.delay_mode import DelayMode
from acm_design.simulation.realism import LIMITED_SHARE
from acm_design.studies.montecarlo import ENGINES, make_context, run_study
from acm_design.studies.montecarlo_stats import summary_document
from acm_design.studies.montecarlo_study import (
    DISTRIBUTIONS,
    GROUPS,
    STUDY_DELAY_MODES,
    load_study,
    parse_factor,
    parse_value,
    realism_items,
    study_path,
    study_with,
)


def _float(text: str, option: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise InputError(f"{option} = {text!r}: expected a number") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise InputError(f"{option} = {text!r}: must be finite")
    return value


def parse_payload(text: str):
    """``LO:HI`` [kg] (uniform; ``M`` or ``M:M`` fixed) -> a ValueDistribution."""

    lo, sep, hi = text.partition(":")
    low = _float(lo, "--payload-range")
    high = _float(hi, "--payload-range") if sep else low
    if low > high:
        raise InputError(f"--payload-range = {text!r}: LO = {low:g} above HI = {high:g} kg")
    if low < 0:
        raise InputError(f"--payload-range = {text!r}: a payload mass is >= 0 kg")
    table = (
        {"distribution": "fixed", "value": low}
        if low == high
        else {"distribution": "uniform", "low": low, "high": high}
    )
    try:
        return parse_value(table, "--payload", 1, "payload", nonnegative=True)
    except InputError as exc:  # name the option as given, not the table's field
        raise InputError(f"--payload = {text!r}: {str(exc).partition(': ')[2]}") from None


def parse_position(text: str):
    """``R`` [m]: the payload uniform in [-R, R] on each axis of the hand frame (0: fixed)."""

    r = _float(text, "--payload-position")
    if r < 0:
        raise InputError(f"--payload-position = {text!r}: expected a half-width R >= 0 [m]")
    table = {"distribution": "uniform", "low": -r, "high": r} if r > 0 else {"value": 0.0}
    try:
        return parse_value(table, "--payload-position", 3, "payload_offset")
    except InputError as exc:
        raise InputError(f"--payload-position = {text!r}: {str(exc).partition(': ')[2]}") from None


def parse_spread(text: str, study) -> dict:
    """``FRACTION[:DISTRIBUTION]`` -> every parameter group's factor distribution."""

    frac, sep, kind = text.partition(":")
    spread = _float(frac, "--spread")
    if sep and kind.strip() not in DISTRIBUTIONS:
        raise InputError(
            f"--spread = {text!r}: distribution {kind.strip()!r} unknown "
            f"(known: {', '.join(DISTRIBUTIONS)})"
        )
    out = {}
    for g in GROUPS:
        own = study.parameters[g].kind
        dist = kind.strip() if sep else (own if own != "fixed" else "uniform")
        try:
            out[g] = parse_factor({"distribution": dist, "spread": spread}, "spread")
        except InputError as exc:
            raise InputError(f"--spread = {text!r}: {str(exc).partition(': ')[2]}") from None
    return out


def parse_delay(seconds: float, mode: str | None) -> tuple[float, str]:
    """``--delay T`` [s] and ``--delay-mode`` (model or loop) -> (T, mode); T = 0: no delay."""

    mode = "model" if mode is None else mode.strip()
    mode = DelayMode.parse(mode, "--delay-mode", known=STUDY_DELAY_MODES).value
    if seconds != 0:
        seconds = check_number(seconds, "delay", "--delay")
    return seconds, mode


def study_from_args(args):
    """The study file (``--study``, default the shipped one) with the options applied."""

    study = load_study("montecarlo" if args.study is None else args.study)
    changes = {}
    if args.samples is not None:
        changes["samples"] = check_number(args.samples, "mc_samples", "--samples")
    if args.seed is not None:
        changes["seed"] = check_number(args.seed, "seed", "--seed")
    if args.methods is not None:
        changes["methods"] = tuple(method_list(args.methods))
    if args.payload_range is not None:
        changes["payload_mass"] = parse_payload(args.payload_range)
    if args.payload_position is not None:
        changes["payload_position"] = parse_position(args.payload_position)
    if args.spread is not None:
        changes["parameters"] = parse_spread(args.spread, study)
    if args.friction is not None:
        changes["friction"] = check_mode(args.friction, "--friction")
    vs = getattr(args, "friction_vs", None)
    if vs is not None:
        changes["friction_vs"] = check_number(vs, "friction_vs", "--friction-vs")
        mode = changes.get("friction", study.friction)
        if not FrictionMode(mode).coulomb:
            raise InputError(
                f"--friction-vs = {vs!r} with friction {mode}: it would be ignored (it shapes "
                "the Coulomb term; add --friction coulomb or full)"
            )
    if args.delay is not None:
        changes["delay"], changes["delay_mode"] = parse_delay(args.delay, args.delay_mode)
    elif args.delay_mode is not None:
        raise InputError(f"--delay-mode = {args.delay_mode!r} without --delay: give the delay T")
    if args.tolerance is not None:
        changes["tolerance_mm"] = check_number(args.tolerance, "tolerance_mm", "--tolerance")
    for key in ("step", "horizon"):
        if getattr(args, key, None) is not None:
            changes[key] = _float(str(getattr(args, key)), f"--{key}")
    changes.update(_sampling_changes(args, study))
    return study_with(study, **changes)


def _sampling_changes(args, study) -> dict:
    """``--sample-rate``, ``--discretization`` and the actuator and sensor options as the
    study's ``sampling`` and ``realism`` (one-line errors)."""
    changes = {}
    if getattr(args, "sample_rate", None) is not None:
        changes["sample_rate"] = check_number(args.sample_rate, "sample_rate", "--sample-rate")
        changes["discretization"] = args.discretization
    elif getattr(args, "discretization", "euler") != "euler":
        raise InputError("--discretization: only with --sample-rate (or [montecarlo.sampling])")
    given = realism_options(args)
    if given is not None:
        if changes.get("sample_rate", study.sample_rate) is None:
            raise InputError(
                "actuator and sensor options (--torque-limit, --encoder-counts, ...) model the "
                "digital controller: give its rate, --sample-rate HZ"
            )
        limited = given["torque_limit"] is not None or given["torque_rate"] is not None
        table = {
            k: v
            for k, v in given.items()
            if v not in (None, 0.0)
            and (k != "anti_windup" or limited)
            and (k != "encoder_side" or given["encoder_counts"] is not None)
        }
        changes["realism"] = realism_items(table, "montecarlo")
    return changes


def _design(args):
    # montecarlo offers none of the design options but the arm (its locked joints, the true
    # arm) and its reference (its --payload-range and --samples are the study's): the design
    # is the design file's / experiments file's
    ns = argparse.Namespace(**{k: None for k in DESIGN_OPTION_DESTS})
    for key in ("arm", "locked", "true_arm", "reference"):
        setattr(ns, key, getattr(args, key, None))
    ns.experiments = getattr(args, "experiments", None) or "paper_experiments"
    ns.design = getattr(args, "design", None)
    ns.design_set = getattr(args, "design_set", None)
    return design_from_args(ns)


def _progress():
    if not sys.stderr.isatty():
        return None

    def show(p):
        end = "\n" if p.done >= p.total else ""
        print(f"\r... {p.text()}   ", end=end, file=sys.stderr, flush=True)

    return show


def _fmt(x, unit="") -> str:
    return "-" if x is None else f"{x:.4g}{unit}"


def _print_text(doc: dict, run: dict) -> None:
    st = doc["study"]
    print(
        f"Monte Carlo: {st['samples']} samples (seed {st['seed']}), methods "
        f"{', '.join(doc['methods'])}, tolerance {st['tolerance_mm']:g} mm, horizon "
        f"{st['horizon']:g} s"
    )
    if st.get("sampling"):
        sp = st["sampling"]
        extra = st.get("realism") or {}
        what = ", ".join(f"{k} = {v}" for k, v in extra.items()) or "ideal sensors and motors"
        print(
            f"sampled-data at {sp['rate_hz']:g} Hz ({sp['discretization']}): {what} (each "
            "sample's noise, drops and jitter from its own seed)"
        )
    for method, s in doc["methods"].items():
        lo, hi = s["failure_ci95"]
        print(
            f"\n{method}: {s['failures']}/{s['samples']} failed (unstable {s['unstable']}): "
            f"P(failure) = {s['failure_probability']:.4g}, 95 % CI [{lo:.4g}, {hi:.4g}]"
        )
        if s.get("limited") is not None:
            print(
                f"  failed by a torque limit binding on more than {100 * LIMITED_SHARE:g} % of "
                f"the samples (a loop chattering between its limits): {s['limited']}"
            )
        for key, label, unit in (("max_pe", "max P_e", " mm"), ("peak_tau", "peak |tau|", " N m")):
            q = s["quantiles"][key]
            if q:
                text = ", ".join(f"{p}%: {_fmt(v)}" for p, v in q.items())
                print(f"  {label} quantiles ({unit.strip()}): {text}")
        w = s["worst"]
        if w:
            what = (
                f"unstable at t = {w['unstable_at']:.4f} s"
                if w["unstable_at"] is not None
                else f"max P_e {_fmt(w['max_pe'], ' mm')}"
            )
            print(f"  worst sample: {w['index']} ({what})")
        print(f"  Assumptions 3.1/2.2 held (sampled): {s['assumptions_held']}/{s['samples']}")
        env = s["envelope"]
        if env:
            print(
                f"  Theorem 2.1 envelope held: {env['held']}/{env['checked']} checked; held "
                f"assumptions but not the envelope: {env['violated_with_assumptions']}"
                + (
                    f" (confirmed with analyze's constants: {env['confirmed_violations']})"
                    if env["violated_with_assumptions"]
                    else ""
                )
            )
    rate = run.get("runs_per_second")
    print(  # timings on stderr: stdout is the same for the same study
        f"{run['runs']} runs in {run['seconds']:.2f} s ({_fmt(rate)} runs/s, engine "
        f"{run['engine']}, {run['workers']} workers, batch {run['batch']})",
        file=sys.stderr,
    )


def cmd_montecarlo(args) -> int:
    """``acm-design montecarlo``: every option checked, the study run, summary printed/written."""
    from acm_design.outputs.montecarlo_folder import write_study

    out = None if getattr(args, "out", None) is None else check_output_dir(args.out, "--out")
    engine = getattr(args, "engine", None) or "local"
    if engine not in ENGINES:
        raise InputError(f"--engine = {engine!r}: expected one of {', '.join(ENGINES)}")
    scheduler = getattr(args, "dask_scheduler", None)
    if scheduler is not None and engine != "dask":
        raise InputError(f"--dask-scheduler = {scheduler!r}: only with --engine dask")
    workers = getattr(args, "workers", None)
    if scheduler is not None and workers is not None:
        raise InputError(
            f"--workers = {workers!r}: the cluster at --dask-scheduler has its own workers "
            "(--workers sizes a local cluster or the local threads)"
        )
    if engine == "dask":
        from acm_design.studies.montecarlo_dask import _dask

        _dask()  # Dask installed, or one line now
    study = study_from_args(args)
    design = _design(args)
    ctx = make_context(study, design)
    batch = getattr(args, "batch", None)
    result = run_study(
        ctx,
        engine=engine,
        workers=workers,
        batch=100 if batch is None else batch,
        scheduler=scheduler,
        progress=_progress(),
    )
    doc = summary_document(result)
    if out is not None:
        write_study(result, out)
    study_file = shown_path(study_path("montecarlo" if args.study is None else args.study))
    if getattr(args, "json", False):  # the same study, the same JSON: timings go to stderr
        print_json(doc)
        r = result.run
        print(
            f"montecarlo: {r['runs']} runs in {r['seconds']:.2f} s ({r['runs_per_second']:.1f} "
            f"runs/s, engine {r['engine']}, {r['workers']} workers, batch {r['batch']})",
            file=sys.stderr,
        )
    else:
        _print_text(doc, result.run)
    as_json = getattr(args, "json", False)  # the document is the study's: files on stderr
    print(f"study {study_file}", file=sys.stderr if as_json else sys.stdout)
    print_footer(design, args, [] if out is None else [f"{out}/"])
    return 0
