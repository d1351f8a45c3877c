"""The text of ``acm-design bench`` (:func:`format_bench`): one line per figure, then the targets.

The figures come from :func:`acm_design.outputs.bench.run_bench`; this module
only formats them.
"""

from __future__ import annotations

from acm_design.outputs.bench_startup import BASELINE_INSTRUCTIONS, ISSUE_BASELINE


def _count(value) -> str:
    """A rate to the unit, ``--`` for None (a run too short to time)."""
    return "--" if value is None else f"{value:.0f}"


def _ms(seconds, width: int = 9) -> str:
    """Seconds as milliseconds, ``--`` for None."""
    return f"{'--':>{width}}" if seconds is None else f"{seconds * 1e3:{width}.1f}"


def _s(seconds, width: int = 7) -> str:
    """Seconds, ``--`` for None."""
    return f"{'--':>{width}}" if seconds is None else f"{seconds:{width}.2f}"


def format_bench(r: dict) -> str:
    """The benchmark as text (figures that were not measured show as ``--``).

    Parameters
    ----------
    r : dict
        The result of :func:`run_bench`.

    Returns
    -------
    str
        Lines for a terminal.
    """
    rtb, ratios, agree = r["rtb"], r["ratios"], r["agreement"]
    lines = [
        f"acm-design bench: {r['experiment']}, {r['steps']} RK4 steps of h = {r['step_size']} s"
    ]
    if not r["compiled"]:
        lines += [
            "  !! NOT COMPILED: these runs used CasADi's VM (no usable C compiler, see the",
            "  !! warning above): the 'compiled' figures below are the VM's, not generated C.",
        ]
    lines += [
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
    lines.append(
        f"  compiled vs VM             max |dP_e| {agree['compiled_vs_vm_max_abs_mm']:.1e} mm"
    )
    if agree["compiled_vs_rtb_max_abs_mm"] is not None:
        lines.append(
            f"  compiled vs rtb loop       max |dP_e| {agree['compiled_vs_rtb_max_abs_mm']:.1e} mm "
            f"(first {rtb['steps_measured']} steps)"
        )
    if r["compile_s"] is not None:
        lines.append(
            f"  one-time compile (ACM)     {_s(r['compile_s'], 9)} s    "
            f"(with graph and code generation {r['build_total_s']:.2f} s, fresh cache)"
        )
    lines.append(
        f"  all {r['all_experiments']} paper experiments   {_ms(r['all_warm_s'])} ms   (warm)"
    )
    c = r.get("exported_c") or {}
    if c.get("step_us_mean") is not None:
        lines.append(
            f"  exported C step ({c['method']})    {c['step_us_mean']:9.2f} us per call (mean; max "
            f"{c['step_us_max']:.1f} us): {c['budget_used']:.3%} of a {c['rate_hz']:g} Hz period"
        )
    elif c:
        lines.append(f"  exported C step            skipped: {c.get('skipped')}")
    e = r.get("explorer")
    if e:
        lines.append(
            f"  explorer slider move       {_ms(e['total_median_s'])} ms   (median of "
            f"{e['moves']}: update {e['update_median_s'] * 1e3:.0f} ms = analysis + "
            f"{'/'.join(e['methods'])} runs, redraw {e['redraw_median_s'] * 1e3:.0f} ms)"
        )
        lines.append(f"    a payload move (new uncertainty constants) {e['payload_move_s']:.2f} s")
    ins = r.get("step_instructions")
    if ins:
        lines.append(
            "  one RK4 step (SX, expanded) "
            + ", ".join(
                f"{v}: {k:,} instructions ({k / base:.2f}x {base:,})"
                for v, k in ins.items()
                for base in [BASELINE_INSTRUCTIONS[v]]
            )
        )
        lines.append(
            f"    baseline: the ACM's step before the link-frame RNE and lumped parameters; "
            f"plain is {ins['plain'] / ISSUE_BASELINE:.2f}x the ~{ISSUE_BASELINE:,} of an "
            "earlier step without friction"
        )
    st = r.get("startup") or {}
    if "median_s" in st:
        lines.append(
            f"  cold `acm-design {st['command']}`   {_ms(st['median_s'])} ms   "
            "(a new process, the cache warm)"
        )
    nat = r.get("native") or {}
    if "run_s" in nat:
        lines.append(
            f"  -march=native build        {_ms(nat['run_s'])} ms   ({nat['relative']:.2f}x the "
            f"default build; max |dP_e| {nat['max_abs_dpe_mm']:.1e} mm, relative "
            f"{nat['max_rel_dpe']:.1e})"
        )
    elif nat:
        lines.append(f"  -march=native build        skipped: {nat['skipped']}")
    mc = r.get("montecarlo")
    if mc:
        b = mc["batch"]
        k = max(b["speedup"], key=lambda x: int(x))
        lines.append(
            f"  batch of {b['batch']} runs       {b['batch_s'][k] * 1e3:9.2f} ms per run with "
            f"{k} threads ({b['speedup'][k]:.2f}x sequential {b['sequential_s'] * 1e3:.2f} ms)"
        )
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
        il = mc.get("interleaved")
        if il:
            lines.append(
                f"    interleaved: {il['rounds']} rounds of a {il['samples']}-sample study and 10 "
                f"single runs: {il['ratio']:.2f}x a single run (median; rounds "
                f"{il['spread'][0]:.2f}-{il['spread'][1]:.2f}), {il['seconds_per_run'] * 1e3:.2f} "
                f"ms per run against {il['single_run_s'] * 1e3:.2f} ms"
            )
    lines.append("  per method (fresh cache)     C [kB]  compile [s]  build [s]  warm run [ms]")
    for row in r["methods"]:
        label = f"{row['method']} ({row['experiment']})"
        lines.append(
            f"    {label:<24} {row['c_kB']:8.0f}  {_s(row['compile_s'], 11)}  "
            f"{_s(row['build_s'], 9)}  {_ms(row['warm_run_s'], 13)}"
        )
    lines.append(
        "  targets: "
        + ", ".join(
            f"{k} {'--' if v is None else 'met' if v else 'NOT met'}"
            for k, v in r["targets"].items()
        )
    )
    m = r["machine"]
    lines += [
        f"  machine: {m['cpus']} CPUs, {m['platform']}",
        f"    Python {m['python']}, NumPy {m['numpy']}, CasADi {m['casadi']}, "
        f"roboticstoolbox {m['roboticstoolbox'] or '--'}; "
        + (f"{m['compiler']} {m['cflags']}" if m["compiler"] else "no C compiler"),
    ]
    return "\n".join(lines)
