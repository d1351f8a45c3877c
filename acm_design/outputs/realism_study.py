"""The text of ``acm-design realism`` (:mod:`acm_design.studies.realism_study`)."""

from __future__ import annotations

from acm_design.outputs.text_table import aligned


def _pe(r: dict) -> str:
    if r["max_pe"] is None:
        return r["status"]
    ratio = "" if r["ratio"] is None else f" (x{r['ratio']:.3g})"
    return f"{r['max_pe']:.4g}{ratio}"


def format_realism_study(data: dict) -> str:
    """Max P_e of every method per scenario (and over the ideal sampled run), what each
    setting breaks, and the Monte Carlo over the noise seed."""
    runs = data["runs"]
    methods = list(runs["ideal"])
    lines = [
        f"{data['arm']}, {data['environment']} sampled at {data['rate_hz']:g} Hz: max P_e [mm] "
        "(x the ideal sampled run's)",
        *aligned(
            ["scenario", *methods],
            [[s, *(_pe(by_method[m]) for m in methods)] for s, by_method in runs.items()],
        ),
    ]
    lines.append("")
    for name, level in data["levels"].items():
        if level["options"] is None:
            lines.append(f"{name}: not run ({level['why_not']})")
        else:
            opts = ", ".join(f"{k} = {v}" for k, v in level["options"].items())
            lines.append(f"{name} ({opts}): breaks that {level['breaks']}")
    s = data["seeds"]
    lo, hi = s["failure_ci95"]
    lines += [
        "",
        f"{s['method']} with every setting on, {s['samples']} noise seeds: {s['failures']} failed "
        f"(diverged or max P_e > {s['failure_factor']:g} x the ideal run's): P(failure) = "
        f"{s['failure_probability']:.3g}, 95 % CI [{lo:.3g}, {hi:.3g}]",
    ]
    if s["max_pe"]:
        q = s["max_pe"]
        lines.append(
            f"  max P_e quantiles [mm]: 5%: {q['q5']:.4g}, 50%: {q['q50']:.4g}, 95%: {q['q95']:.4g}"
        )
    return "\n".join(lines)


def _cell(r: dict) -> str:
    """A report table's cell: max P_e (4 significant digits) or the run's status."""
    return r["status"] if r["max_pe"] is None else f"{r['max_pe']:.4g}"


def realism_section(doc, data: dict) -> None:
    """The report's section: max P_e of every method per scenario, what each setting
    breaks, and the Monte Carlo over the noise seed (:mod:`acm_design.studies.realism_study`)."""
    doc.heading("Actuators and sensors")
    runs = data["runs"]
    methods = list(runs["ideal"])
    doc.paragraph(
        f"The controller sampled at {data['rate_hz']:g} Hz on {data['environment']}, with the "
        "motors and encoders of a real arm (acm-design realism): each setting alone at the "
        "level below, and all together. Theorem 2.1 is about the loop with the torque "
        "applied as computed and the state measured exactly; each setting breaks that, so "
        "these runs are not covered by its bounds."
    )
    doc.table(
        ["scenario", *(f"{m} max P_e [mm]" for m in methods)],
        [
            [scenario, *(_cell(by_method[m]) for m in methods)]
            for scenario, by_method in runs.items()
        ],
        caption="Maximum hand error with actuators and sensors",
    )
    notes = []
    for name, level in data["levels"].items():
        if level["options"] is None:
            notes.append(f"{name}: not run ({level['why_not']}).")
        else:
            opts = ", ".join(f"{k} = {v}" for k, v in level["options"].items())
            notes.append(f"{name} ({opts}): it breaks that {level['breaks']}.")
    doc.bullets(notes)
    s = data["seeds"]
    lo, hi = s["failure_ci95"]
    doc.paragraph(
        f"{s['method']} with every setting on over {s['samples']} noise seeds: {s['failures']} "
        f"failed (diverged, or max P_e above {s['failure_factor']:g} times the ideal sampled "
        f"run's), a failure probability of {s['failure_probability']:.3g} (95 % interval "
        f"{lo:.3g} to {hi:.3g})."
    )
