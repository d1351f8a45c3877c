"""The report's sections beyond the paper: Baselines and Implementation; the tables of
a design that is not the paper's (beside the paper's design).

Laid out from ``results.json`` data like :mod:`acm_design.outputs.report_text`.
"""

from __future__ import annotations

from acm_design.outputs.report_format import (
    env_text,
    num,
    proposed_baseline,
    rows_by_run,
    run_status,
    vec,
)


def baselines_section(doc, r, figures):
    """Every method of the experiments file on every environment, and what it shows."""
    bl = r["baselines"]
    p = r["roles"]["proposed"]
    doc.heading("Baselines")
    doc.bullets(
        [
            f"{m}: {info['description']} (`{info['controller']}`)"
            for m, info in bl["methods"].items()
        ]
    )
    body = []
    for row in bl["rows"]:
        if row["max_pe"] is None:
            body.append([row["experiment"], row["status"], "-", "-", "-", "-", "-"])
            continue
        rel = bl["relative_max_pe"][row["method"]][row["environment"]]
        body.append(
            [
                row["experiment"],
                num(row["max_pe"]),
                num(rel),
                num(row["pe_1"]),
                num(row["pe_2"]),
                vec(row["tau_max"]),
                vec(row["tau_rms"]),
            ]
        )
    doc.table(
        [
            "experiment",
            "max P_e [mm]",
            f"/ {p}'s",
            "P_e(1)",
            "P_e(2)",
            "peak |τᵢ| [N m]",
            "RMS τᵢ [N m]",
        ],
        body,
        caption="Every method on every environment (same gains where a method shares them)",
    )
    doc.figure(
        figures["baselines"],
        "Maximum hand error (log scale) and largest peak torque of every method.",
    )
    doc.paragraph(baseline_sentence(r))


def implementation_section(doc, r, figures):
    """The controller sampled at each rate against the continuous design."""
    imp = r["implementation"]
    sweep = imp["rate_sweep"]
    doc.heading("Implementation")
    doc.paragraph(
        f"A real-time target runs the controller at a fixed rate from the sampled joint state and holds the torque until the next sample; `acm-design export-c` writes exactly that as C (`acm-design simulate --sample-rate` runs it in Python). Below: the {sweep['environment']} environment with the controller sampled at each rate (states by forward Euler), against the continuous design."
    )
    rates = sweep["rates"]
    body = []
    for method, m in sweep["methods"].items():
        cells = [num(m["continuous_max_pe"])]
        for run in m["runs"]:
            cells.append(
                run["verdict"]
                if run["max_pe"] is None
                else f"{num(run['max_pe'])} (x{num(run['relative'])})"
            )
        body.append([method, *cells])
    doc.table(
        ["method", "continuous", *[f"{num(x)} Hz" for x in rates]],
        body,
        caption="Sampling-rate study: max P_e [mm] (x the continuous design)",
    )
    doc.figure(
        figures["rates"],
        "max P_e against the controller's sampling rate; dashed: the continuous design.",
    )
    T = imp["paper_sampling_period_s"]
    parts = []
    for method, m in sweep["methods"].items():
        parts.append(
            f"{method} is stable from {num(m['slowest_stable_hz'])} Hz and within {sweep['tolerance']:.0%} of its continuous maximum error from {num(m['slowest_within_tolerance_hz'])} Hz"
            if m["slowest_stable_hz"] is not None
            else f"{method} is unstable at every tested rate"
        )
    at_paper = []
    for method, m in sweep["methods"].items():
        run = next((r for r in m["runs"] if abs(r["rate_hz"] * T - 1) < 1e-9), None)
        if run is not None:
            at_paper.append(
                f"{method} {'is ' + run['verdict'] if run['max_pe'] is None else 'stays stable (max P_e x' + num(run['relative']) + ')'}"
            )
    paper = (
        f" Read as sampled-data control at that rate, {', '.join(at_paper)}." if at_paper else ""
    )
    doc.paragraph(
        "; ".join(parts)
        + f". The paper's computational delay of {num(T)} s 'coincides with the sampling period', i.e. {num(1 / T)} Hz.{paper}"
    )


def baseline_sentence(r) -> str:
    """What the adaptive robust term adds beyond PID, and how the proposed method compares."""
    bl, p = r["baselines"], r["roles"]["proposed"]
    parts = []
    for method, info in bl["methods"].items():
        if method == p:
            continue
        values = [v for v in bl["relative_max_pe"][method].values() if v is not None]
        unstable = [e for e, v in bl["relative_max_pe"][method].items() if v is None]
        if not values:
            parts.append(f"{method} is unstable in every environment")
            continue
        lo, hi = min(values), max(values)
        text = f"{method}'s maximum error is between {num(lo)} and {num(hi)} times {p}'s"
        if info["controller"] == "pid":
            text += f" (what the adaptive robust term (2.6)-(2.7) adds to the same linear compensator: a factor of up to {num(hi)})"
        if unstable:
            text += f", unstable in {', '.join(unstable)}"
        parts.append(text)
    return "Across the environments: " + "; ".join(parts) + "."


def headline_yours(doc, r):
    """Your design's headline: beside the paper's design, not the paper's numbers."""
    rows, ref = rows_by_run(r), r["simulation"]["papers_design"]
    p, b = proposed_baseline(r)
    if ref is None:  # the paper's gains and design parameters, in other experiments
        _headline_papers_gains(doc, r, rows, p, b)
        return
    body = []
    for env, ratio in r["simulation"]["ratio"].items():
        ours, theirs = rows[(p, env)], rows[(b, env)]
        body.append(
            [
                f"{env} ({env_text(r, env)})",
                num(ours["max_pe"]),
                num(ref[f"{p}/{env}"]["max_pe"]),
                num(theirs["max_pe"]),
                num(ref[f"{b}/{env}"]["max_pe"]),
                num(ratio),
            ]
        )
    doc.table(
        [
            "environment",
            f"{p} max P_e [mm]",
            f"{p}, paper's design",
            f"{b} max P_e [mm]",
            f"{b}, paper's design",
            f"{p}/{b}",
        ],
        body,
        caption="Headline: maximum hand position error of your design beside the paper's design "
        "(its gains and design parameters on the same arms, payload and rounding)",
    )
    doc.paragraph(
        "The paper's claims are statements about its own design and are not checked for yours; "
        "`acm-design report` without `--design` or design options checks them."
    )


def _headline_papers_gains(doc, r, rows, p, b):
    """The paper's design in your experiments: one column per method (nothing to set beside)."""
    body = [
        [
            f"{env} ({env_text(r, env)})",
            num(rows[(p, env)]["max_pe"]),
            num(rows[(b, env)]["max_pe"]),
            num(ratio),
        ]
        for env, ratio in r["simulation"]["ratio"].items()
    ]
    doc.table(
        ["environment", f"{p} max P_e [mm]", f"{b} max P_e [mm]", f"{p}/{b}"],
        body,
        caption="Headline: maximum hand position error of the paper's gains and design "
        "parameters in your experiments (payload, rounding)",
    )
    doc.paragraph(
        "The design is the paper's; its experiments are not, so the paper's Table 2 and its "
        "claims do not apply; `acm-design report` without experiment options checks them."
    )


def table_yours(doc, r):
    ref = r["simulation"]["papers_design"]
    if ref is None:  # the paper's design in your experiments: the runs themselves
        body = [
            [row["experiment"], run_status(row)] + [num(row[k]) for k in ("max_pe", "pe_1", "pe_2")]
            for row in r["simulation"]["rows"]
        ]
        doc.table(
            ["experiment", "status", "max P_e", "P_e(1)", "P_e(2)"],
            body,
            caption="Position errors of the hand [mm]",
        )
        return
    body = []
    for row in r["simulation"]["rows"]:
        theirs = ref[row["experiment"]]
        body.append(
            [row["experiment"], run_status(row)]
            + [num(x) for k in ("max_pe", "pe_1", "pe_2") for x in (row[k], theirs[k])]
        )
    doc.table(
        [
            "experiment",
            "status",
            "max P_e",
            "paper's design",
            "P_e(1)",
            "paper's design",
            "P_e(2)",
            "paper's design",
        ],
        body,
        caption="Position errors of the hand [mm]: your design beside the paper's design",
    )


def robustness_section(doc, r, figures):
    """The Monte Carlo study: failure probability with its interval, quantiles, the worst arm."""
    rb = r["robustness"]
    st = rb["study"]
    doc.heading("Robustness")
    doc.paragraph(
        f"Beyond the six environments of Table 1: {st['samples']} true arms drawn by `acm-design "
        f"montecarlo` from `models/montecarlo.toml` (seed {st['seed']}): a payload of "
        f"{_dist(st['payload']['mass'], 'kg')} at a drawn position, every inertial parameter off by a "
        "drawn factor"
        + ("" if st["friction"]["mode"] == "none" else f", `{st['friction']['mode']}` friction")
        + ", the controllers keeping the designer's nominal model. A sample fails when it "
        f"is unstable or its max P_e exceeds {num(st['tolerance_mm'])} mm. `acm-design montecarlo "
        "--samples N` runs larger studies, locally or on a Dask cluster."
    )
    body = []
    for method, m in rb["methods"].items():
        q, env = m["quantiles"]["max_pe"] or {}, m.get("envelope")
        ci = m["failure_ci95"] or [None, None]
        body.append(
            [
                method,
                f"{m['failures']}/{m['samples']}",
                f"{num(m['failure_probability'])} [{num(ci[0])}, {num(ci[1])}]",
                num(q.get("50")),
                num(q.get("95")),
                num(q.get("99")),
                num((m["worst"] or {}).get("max_pe")),
                "-"
                if env is None
                else f"{env['held']}/{env['checked']} ({env['violated_with_assumptions']} violated"
                + (
                    f", {env['confirmed_violations']} confirmed)"
                    if env["violated_with_assumptions"]
                    else ")"
                ),
            ]
        )
    doc.table(
        [
            "method",
            "failed",
            "P(failure) [95 % CI]",
            "max P_e 50 %",
            "95 %",
            "99 %",
            "worst",
            "Theorem 2.1 envelope held",
        ],
        body,
        caption="Monte Carlo robustness: failure probability (Clopper-Pearson interval) and "
        "quantiles of max P_e [mm]",
    )
    if "robustness" in figures:
        doc.figure(figures["robustness"], "Empirical CDF of max P_e over the drawn arms.")


def _dist(d, unit: str) -> str:
    """A drawn value's distribution in words, the unit after the numbers: ``0-10 kg (uniform)``."""
    kind = d.get("distribution")
    if kind == "fixed":
        return f"{num(d.get('value'))} {unit}"
    if kind in ("uniform", "log-uniform"):
        return f"{num(d.get('low'))}-{num(d.get('high'))} {unit} ({kind})"
    return f"{num(d.get('mean'))} +- {num(d.get('std'))} {unit} ({kind})"


def sensitivity_section(doc, r):
    """The proposed method's rows with each design set of Table 1, your design's own first."""
    doc.heading("Sensitivity")
    body = []
    for name, ds in r["sensitivity"].items():
        for exp, f in ds["runs"].items():
            body.append(
                [
                    f"{exp} ({name})",
                    num(ds["eps"]),
                    num(ds["leakage"]),
                    num(ds["L"]) if isinstance(ds["L"], (int, float)) else ds["L"],
                    run_status(f),
                    num(f["max_pe"]),
                    num(f["pe_1"]),
                    num(f["pe_2"]),
                ]
            )
    p = r["roles"]["proposed"]
    yours = "yours" in r["sensitivity"]
    gains = "the paper's gains" if r["design"].get("is_papers_design", True) else "your gains"
    doc.table(
        ["experiment (design set)", "eps", "lambda", "L", "status", "max P_e", "P_e(1)", "P_e(2)"],
        body,
        caption=(
            f"Table 2's {p} rows with your design's eps, lambda, L (yours) and the three "
            f"design sets of Table 1 (*, +, #), {gains} and Q kept"
            if yours
            else f"Table 2's {p} rows for the three design sets of Table 1 (*, +, #), {gains} "
            "and Q kept"
        ),
    )
