"""The text of ``acm-design bench`` (:func:`format_bench`): one line per figure, then the targets.

The figures come from :func:`acm_design.studies.bench.run_bench` (the document
of its :class:`~acm_design.studies.bench.BenchResult`); this module only
formats them, one section renderer per part of the text (:data:`SECTIONS`).
"""

from __future__ import annotations


def _count(value) -> str:
    """A rate to the unit, ``--`` for None (a run too short to time)."""
    return "--" if value is None else f"{value:.0f}"


def _ms(seconds, width: int = 9) -> str:
    """Seconds as milliseconds, ``--`` for None."""
    return f"{'--':>{width}}" if seconds is None else f"{seconds * 1e3:{width}.1f}"


def _s(seconds, width: int = 7) -> str:
    """Seconds, ``--`` for None."""
    return f"{'--':>{width}}" if seconds is None else f"{seconds:{width}.2f}"


def _header_lines(r: dict) -> list[str]:
    """The title (experiment, steps, h) and, on the VM, the loud warning.

    Parameters
    ----------
    r : dict
        The benchmark's document (:meth:`BenchResult.to_json`, or its JSON parsed).

    Returns
    -------
    list of str
        The section's lines.
    """
    lines = [
        f"acm-design bench: {r['experiment']}, {r['steps']} RK4 steps of h = {r['step_size']} s"
    ]
    if not r["compiled"]:
        lines += [
            "  !! NOT COMPILED: these runs used CasADi's VM (no usable C compiler, see the",
            "  !! warning above): the 'compiled' figures below are the VM's, not generated C.",
        ]
    return lines


def _loop_lines(r: dict) -> list[str]:
    """One run three ways: compiled, the same graph on the VM, the roboticstoolbox loop.

    Parameters
    ----------
    r : dict
        The benchmark's document.

    Returns
    -------
    list of str
        The section's lines (the rtb loop's as skipped, with the reason, when it is).
    """
    rtb, ratios = r["rtb"], r["ratios"]
    lines = [
        f"  compiled (generated C)     {_ms(r['compiled_s'])} ms",
        f"  CasADi VM (same graph)     {_ms(r['vm_s'])} ms   "
        f"({ratios['vm_vs_compiled']:.1f}x compiled)",
    ]
    if rtb["skipped"]:
        lines.append(f"  roboticstoolbox loop       skipped: {rtb['skipped']}")
    else:
        lines += [
            f"  roboticstoolbox loop       {_ms(rtb['scaled_s'])} ms   "
            f"({ratios['rtb_vs_compiled']:.0f}x compiled)",
            "    NumPy ACM over rtb rne/inertia, RK4 in a Python loop: measured on "
            f"{rtb['steps_measured']} of {rtb['steps_total']} steps",
            f"    ({rtb['measured_s']:.2f} s, {rtb['per_step_s'] * 1e3:.2f} ms per step), scaled",
        ]
    return lines


def _agreement_lines(r: dict) -> list[str]:
    """Max |dP_e| of the compiled loop against the VM and (when it ran) the rtb loop.

    Parameters
    ----------
    r : dict
        The benchmark's document.

    Returns
    -------
    list of str
        The section's lines.
    """
    agree = r["agreement"]
    lines = [f"  compiled vs VM             max |dP_e| {agree['compiled_vs_vm_max_abs_mm']:.1e} mm"]
    if agree["compiled_vs_rtb_max_abs_mm"] is not None:
        lines.append(
            f"  compiled vs rtb loop       max |dP_e| {agree['compiled_vs_rtb_max_abs_mm']:.1e} mm "
            f"(first {r['rtb']['steps_measured']} steps)"
        )
    return lines


def _cost_lines(r: dict) -> list[str]:
    """The proposed method's one-time compile (when compiled) and all experiments warm.

    Parameters
    ----------
    r : dict
        The benchmark's document.

    Returns
    -------
    list of str
        The section's lines.
    """
    lines = []
    if r["compile_s"] is not None:
        lines.append(
            f"  one-time compile (ACM)     {_s(r['compile_s'], 9)} s    "
            f"(with graph and code generation {r['build_total_s']:.2f} s, fresh cache)"
        )
    lines.append(
        f"  all {r['all_experiments']} paper experiments   {_ms(r['all_warm_s'])} ms   (warm)"
    )
    return lines


def _exported_c_lines(r: dict) -> list[str]:
    """The exported C step: µs per call and the share of a period, or why it was skipped.

    Parameters
    ----------
    r : dict
        The benchmark's document.

    Returns
    -------
    list of str
        The section's lines (none when it is absent).
    """
    c = r.get("exported_c") or {}
    if c.get("step_us_mean") is not None:
        return [
            f"  exported C step ({c['method']})    {c['step_us_mean']:9.2f} us per call (mean; max "
            f"{c['step_us_max']:.1f} us): {c['budget_used']:.3%} of a {c['rate_hz']:g} Hz period"
        ]
    if c:
        return [f"  exported C step            skipped: {c.get('skipped')}"]
    return []


def _explorer_lines(r: dict) -> list[str]:
    """The explorer's slider move (update and redraw) and a payload move, when timed.

    Parameters
    ----------
    r : dict
        The benchmark's document.

    Returns
    -------
    list of str
        The section's lines (none when the explorer was not timed).
    """
    e = r.get("explorer")
    if not e:
        return []
    return [
        f"  explorer slider move       {_ms(e['total_median_s'])} ms   (median of "
        f"{e['moves']}: update {e['update_median_s'] * 1e3:.0f} ms = analysis + "
        f"{'/'.join(e['methods'])} runs, redraw {e['redraw_median_s'] * 1e3:.0f} ms)",
        f"    a payload move (new uncertainty constants) {e['payload_move_s']:.2f} s",
    ]


def _instruction_lines(r: dict) -> list[str]:
    """The instructions of one RK4 step per variant, and against the textbook step.

    Parameters
    ----------
    r : dict
        The benchmark's document.

    Returns
    -------
    list of str
        The section's lines (none when not counted).
    """
    ins = r.get("step_instructions")
    if not ins:
        return []
    variants = {k: v for k, v in ins.items() if k != "state_update"}
    u = ins["state_update"]
    return [
        "  one RK4 step (SX, expanded) "
        + ", ".join(f"{v}: {k:,} instructions" for v, k in variants.items()),
        f"    its state update {u['closed_loop']:,} instructions, {u['ratio']:.2f}x the "
        f"textbook step's {u['textbook']:,} (built now: the dynamics from the runtime "
        "parameters at every stage, a reference per stage)",
    ]


def _startup_lines(r: dict) -> list[str]:
    """Cold ``acm-design table`` and ``--help``, and the ``-march=native`` build, when measured.

    Parameters
    ----------
    r : dict
        The benchmark's document.

    Returns
    -------
    list of str
        The section's lines (the native build as skipped, with the reason, when it is).
    """
    lines = []
    for st in (r.get("startup") or {}).values():
        label = f"cold `acm-design {st['command']}`"
        if "median_s" in st:
            lines.append(
                f"  {label:<26} {_ms(st['median_s'])} ms   (a new process, the cache warm)"
            )
        else:
            lines.append(f"  {label:<26} skipped: {st['skipped']}")
    nat = r.get("native") or {}
    if "run_s" in nat:
        lines.append(
            f"  -march=native build        {_ms(nat['run_s'])} ms   ({nat['relative']:.2f}x the "
            f"default build; max |dP_e| {nat['max_abs_dpe_mm']:.1e} mm, relative "
            f"{nat['max_rel_dpe']:.1e})"
        )
    elif nat:
        lines.append(f"  -march=native build        skipped: {nat['skipped']}")
    return lines


def _report_lines(r: dict) -> list[str]:
    """One line per run of ``acm-design report`` (empty compile cache, warm) in ``r``."""
    lines = []
    for run, rep in (r.get("report") or {}).items():
        if "skipped" in rep:
            lines.append(f"  report ({run})              skipped: {rep['skipped']}")
            continue
        ahead = rep["compiled_ahead"]
        built = f"; {ahead} libraries compiled beside the computations" if ahead else ""
        lines.append(
            f"  report ({run:4})              {_s(rep['wall_s'])} s    (a new process: "
            f"computations {rep['compute_s']:.1f} s, figures {rep['figures_s']:.1f} s{built})"
        )
    return lines


def _montecarlo_lines(r: dict) -> list[str]:
    """Batch against sequential runs, the study per engine, the interleaved ratio.

    Parameters
    ----------
    r : dict
        The benchmark's document.

    Returns
    -------
    list of str
        The section's lines (none when the study was not timed).
    """
    mc = r.get("montecarlo")
    if not mc:
        return []
    b = mc["batch"]
    k = max(b["speedup"], key=lambda x: int(x))
    lines = [
        f"  batch of {b['batch']} runs       {b['batch_s'][k] * 1e3:9.2f} ms per run with "
        f"{k} threads ({b['speedup'][k]:.2f}x sequential {b['sequential_s'] * 1e3:.2f} ms)"
    ]
    for engine in ("local", "dask"):
        e = mc.get(engine) or {}
        if "skipped" in e:
            lines.append(f"  Monte Carlo ({engine})        skipped: {e['skipped']}")
        elif e:
            lines.append(
                f"  Monte Carlo ({engine:5})      {e['seconds_per_run'] * 1e3:9.2f} ms per run "
                f"({_count(e['runs_per_second'])} runs/s; {mc['samples']} ACM samples, "
                f"{e['relative_to_single_run']:.2f}x one warm single run, timed "
                f"{_ms(mc['single_run_s'], 0).strip()} ms before and "
                f"{_ms(e['single_run_after_s'], 0).strip()} ms after)"
            )
    d, even = mc.get("dask") or {}, mc.get("dask_break_even")
    if "again" in d:
        lines.append(
            f"    Dask again on its running cluster: {d['again']['seconds_per_run'] * 1e3:.2f} ms "
            f"per run; starting the cluster {d['start_s']:.1f} s"
        )
    if even:
        lines.append(
            "    Dask pays off on this machine from "
            + (
                f"~{_count(even['runs'])} runs in a process's first study (its start-up "
                "over the time a run saves)"
                if even["faster_per_run"]
                else "no study size (its runs are not faster than the local engine's)"
            )
        )
    il = mc.get("interleaved")
    if il:
        small, big = il["samples"]
        lines.append(
            f"    interleaved: {il['rounds']} rounds of a {small}- and a {big}-sample study and "
            f"10 single runs: a run's time (their difference over {big - small} runs, the fixed "
            f"start-up of {il['fixed_s']:.2f} s left out) {il['ratio']:.2f}x a single run "
            f"(median; rounds {il['spread'][0]:.2f}-{il['spread'][1]:.2f}), "
            f"{il['seconds_per_run'] * 1e3:.2f} ms per run against "
            f"{il['single_run_s'] * 1e3:.2f} ms"
        )
    prof = mc.get("profile")
    if prof:
        lines.append(
            f"    where a {prof['samples']}-sample local study's {prof['seconds']:.2f} s go "
            "(cProfile, own time; the compiled calls run in a worker thread):"
        )
        lines += [
            f"      {row['share'] * 100:5.1f}%  {row['own_s']:6.3f} s  {row['function']}"
            for row in prof["top"]
        ]
    return lines


def _scaling_row(row: dict) -> str:
    """One arm of the study against n: times, Pinocchio's, instructions, size of the C."""
    pin = row["pinocchio"]
    theirs = "--" if pin.get("rhs_s") is None else f"{pin['rhs_s'] * 1e6:.2f}"
    ratio = "--" if row["ratio"] is None else f"{row['ratio']:.2f}"
    return (
        f"    {row['arm']:<13} {row['n']:>2} {_ms(row['run_s'], 9)} {row['rhs_us']:9.2f} "
        f"{theirs:>10} {ratio:>6} {row['step_instructions']['plain']:>9,} "
        f"{row['forward_dynamics_instructions']:>8,} {row['inverse_dynamics_instructions']:>7,} "
        f"{row['c_kB']:7.0f}"
    )


def _scaling_lines(r: dict) -> list[str]:
    """The compiled run and one right-hand side against n, beside Pinocchio's rnea + aba.

    Parameters
    ----------
    r : dict
        The benchmark's document.

    Returns
    -------
    list of str
        The section's lines (none when the study was not run).
    """
    sc = r.get("scaling")
    if not sc:
        return []
    pin = sc["pinocchio"]
    where = (
        f"Pinocchio {pin['version']}: rnea + aba per call pair from Python, after both "
        "dynamics agreed to 1e-9"
        if pin["skipped"] is None
        else f"Pinocchio skipped: {pin['skipped']}"
    )
    verdict = {None: "not measured", True: "yes", False: "NO"}[sc["targets_not_slower"]]
    lines = [
        f"  against n ({sc['experiment']}, {sc['steps']} RK4 steps, 4 right-hand sides each; "
        f"{where})",
        "    arm            n  run [ms]  RHS [us] Pinocchio  ratio  step [SX]  D^-1(..)     RNE "
        " C [kB]",
    ]
    lines += [_scaling_row(row) for row in sc["rows"]]
    skipped = {row["pinocchio"]["skipped"] for row in sc["rows"]} - {None, pin["skipped"]}
    lines += [f"    Pinocchio skipped: {why}" for why in sorted(skipped)]
    lines.append(
        "    RHS: the run over 4 x steps (controller, arm, reference, signals, chunk calls); "
        "step, D^-1(..), RNE: SX instructions"
    )
    lines.append(
        "      of one RK4 step, of the forward dynamics and of the inverse dynamics; C: the "
        "generated C of the chunk"
    )
    lines.append(
        f"    forward dynamics: {sc['forward_dynamics']}; the shipped design files' arms no "
        f"slower per RHS than Pinocchio: {verdict}"
    )
    return lines


def _method_lines(r: dict) -> list[str]:
    """The per-method table: size of the C, compile, build and one warm run.

    Parameters
    ----------
    r : dict
        The benchmark's document.

    Returns
    -------
    list of str
        The table's heading and one line per method.
    """
    lines = ["  per method (fresh cache)     C [kB]  compile [s]  build [s]  warm run [ms]"]
    for row in r["methods"]:
        label = f"{row['method']} ({row['experiment']})"
        lines.append(
            f"    {label:<24} {row['c_kB']:8.0f}  {_s(row['compile_s'], 11)}  "
            f"{_s(row['build_s'], 9)}  {_ms(row['warm_run_s'], 13)}"
        )
    return lines


def _target_lines(r: dict) -> list[str]:
    """Every target: met, NOT met, or ``--`` when not measured.

    Parameters
    ----------
    r : dict
        The benchmark's document.

    Returns
    -------
    list of str
        One line.
    """
    return [
        "  targets: "
        + ", ".join(
            f"{k} {'--' if v is None else 'met' if v else 'NOT met'}"
            for k, v in r["targets"].items()
        )
    ]


def _machine_lines(r: dict) -> list[str]:
    """Where it ran: CPUs, platform, the libraries' versions and the C toolchain.

    Parameters
    ----------
    r : dict
        The benchmark's document.

    Returns
    -------
    list of str
        The section's lines.
    """
    m = r["machine"]
    before, after = m.get("load_before"), m.get("load_after")
    load = "" if before is None else f"; load average {before:g} before, {after:g} after"
    return [
        f"  machine: {m['cpus']} CPUs, {m['platform']}{load}",
        f"    Python {m['python']}, NumPy {m['numpy']}, CasADi {m['casadi']}, "
        f"roboticstoolbox {m['roboticstoolbox'] or '--'}; "
        + (f"{m['compiler']} {m['cflags']}" if m["compiler"] else "no C compiler"),
    ]


#: the text's sections, in order: each renders its lines of the benchmark's document
SECTIONS = (
    _header_lines,
    _loop_lines,
    _agreement_lines,
    _cost_lines,
    _exported_c_lines,
    _explorer_lines,
    _instruction_lines,
    _startup_lines,
    _report_lines,
    _montecarlo_lines,
    _scaling_lines,
    _method_lines,
    _target_lines,
    _machine_lines,
)


def format_bench(r: dict) -> str:
    """The benchmark as text (figures that were not measured show as ``--``).

    Parameters
    ----------
    r : dict
        The document of :func:`~acm_design.studies.bench.run_bench`'s result
        (:meth:`~acm_design.studies.bench.BenchResult.to_json`, or its JSON parsed).

    Returns
    -------
    str
        Lines for a terminal, :data:`SECTIONS` in order.
    """
    return "\n".join(line for section in SECTIONS for line in section(r))


def format_scaling(r: dict) -> str:
    """``acm-design bench --scaling-only`` as text: the study against n and the machine.

    Parameters
    ----------
    r : dict
        :func:`~acm_design.studies.bench_scaling.scaling_document`'s document.

    Returns
    -------
    str
        Lines for a terminal.
    """
    lines = ["acm-design bench --scaling-only: the compiled closed loop against n"]
    return "\n".join(lines + _scaling_lines(r) + _machine_lines(r))
