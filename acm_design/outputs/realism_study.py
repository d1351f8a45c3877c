"""The text of ``acm-design realism`` (:mod:`acm_design.studies.realism_study`)."""

from __future__ import annotations

from acm_design.outputs.text_table import aligned


def _limited(r: dict) -> str:
    """`` limited N %`` when a torque limit changed some samples, else nothing."""
    if not r["samples_limited"]:
        return ""
    return f", {100 * r['samples_limited'] / max(r['samples'], 1):.0f} % limited"


def _pe(r: dict) -> str:
    if r["max_pe"] is None:
        return r["status"]
    ratio = "" if r["ratio"] is None else f"x{r['ratio']:.3g}"
    return f"{r['max_pe']:.4g} ({ratio}{_limited(r)})"


def _envelope(r: dict) -> str:
    """The proposed method's envelope verdict of (2.17)-(2.18) and its margin."""
    env = r.get("envelope")
    if env is None:
        return "-"
    if env["margin"] is None:
        return env["verdict"]
    return f"{env['verdict']} (x: {env['x_margin']:.4g}x, theta: {env['theta_margin']:.4g}x)"


def _level_text(level: dict) -> str:
    """A level's options and what they are on this arm (one count, the limits)."""
    text = ", ".join(f"{k} = {v}" for k, v in level["options"].items())
    if level.get("count_rad"):
        text += f": one count is {max(level['count_rad']):.4g} rad at most"
    if level.get("torque_limit"):
        text += f": {', '.join(f'{x:g}' for x in level['torque_limit'])} N m"
    return text


def format_realism_study(data: dict) -> str:
    """Max P_e of every method per scenario (and over the ideal sampled run), what each
    setting breaks, and the Monte Carlo over the noise seed."""
    runs = data["runs"]
    methods = list(runs["ideal"])
    proposed = data["seeds"]["method"]
    lines = [
        f"{data['arm']}, {data['environment']} sampled at {data['rate_hz']:g} Hz: max P_e [mm] "
        f"(x the ideal sampled run's); {proposed}'s envelopes (2.17)-(2.18) (x their margin)",
        *aligned(
            ["scenario", *methods, f"{proposed} envelope"],
            [
                [s, *(_pe(by_method[m]) for m in methods), _envelope(by_method[proposed])]
                for s, by_method in runs.items()
            ],
        ),
    ]
    lines.append("")
    for name, level in data["levels"].items():
        if level["options"] is None:
            lines.append(f"{name}: not run ({level['why_not']})")
        else:
            opts = _level_text(level)
            lines.append(f"{name} ({opts}): breaks that {level['breaks']}")
    s = data["seeds"]
    lo, hi = s["failure_ci95"]
    lines += [
        "",
        f"{s['method']} with every setting on, {s['samples']} noise seeds: {s['failures']} failed "
        f"(diverged, max P_e > {s['failure_factor']:g} x the ideal run's, or limited on more "
        f"than {100 * s['limited_share']:g} % of the samples): P(failure) = "
        f"{s['failure_probability']:.3g}, 95 % CI [{lo:.3g}, {hi:.3g}]; "
        f"{s['envelope_held']} stayed inside the envelopes",
    ]
    if s["max_pe"]:
        q = s["max_pe"]
        lines.append(
            f"  max P_e quantiles [mm]: 5%: {q['q5']:.4g}, 50%: {q['q50']:.4g}, 95%: {q['q95']:.4g}"
        )
    return "\n".join(lines)


def _cell(r: dict) -> str:
    """A report table's cell: max P_e (4 significant digits) or the run's status."""
    if r["max_pe"] is None:
        return r["status"]
    if not r["samples_limited"]:
        return f"{r['max_pe']:.4g}"
    return f"{r['max_pe']:.4g} ({r['samples_limited']} of {r['samples']} samples limited)"


def realism_section(doc, data: dict, urdf: dict | None = None) -> None:
    """The report's section: max P_e of every method per scenario, what each setting
    breaks, the proposed method's envelopes and the Monte Carlo over the noise seed
    (:mod:`acm_design.studies.realism_study`), for the design's arm and (``urdf``) the
    URDF arm's study."""
    doc.heading("Actuators and sensors")
    proposed = data["seeds"]["method"]
    doc.paragraph(
        f"The controller sampled at {data['rate_hz']:g} Hz on {data['environment']}, with the "
        "motors and encoders of a real arm (acm-design realism): each setting alone at the "
        "level below, and all together. Theorem 2.1 is about the loop with the torque "
        "applied as computed and the state measured exactly; each setting breaks that, so "
        "these runs are not covered by its bounds. The last column says whether the "
        f"{proposed} run stayed inside the envelopes (2.17)-(2.18) anyway, with their margins "
        "(the smallest ratio of envelope to norm over the run: of x for (2.17), of "
        "theta_hat - theta for (2.18)). A run that a "
        "torque limit changed shows how many of its samples were limited."
    )
    _arm_table(doc, data)
    notes = []
    for name, level in data["levels"].items():
        if level["options"] is None:
            notes.append(f"{name}: not run ({level['why_not']}).")
        else:
            opts = _level_text(level)
            notes.append(f"{name} ({opts}): it breaks that {level['breaks']}.")
    doc.bullets(notes)
    _seeds_paragraph(doc, data)
    if urdf is None:
        doc.paragraph(
            "On an arm read from URDF: `acm-design realism --design ur5_design`, or "
            "`acm-design report --realism-urdf` for the same study in this section (off by "
            "default: its libraries double a cold report's compile time); the toolkit's "
            "docs/realism.md gives its findings."
        )
    else:
        doc.paragraph(
            f"The same study on {urdf['arm']}, an arm read from URDF (its shipped design), "
            "with its URDF's effort limits:"
        )
        _arm_table(doc, urdf)
        _seeds_paragraph(doc, urdf)


def _arm_table(doc, data: dict) -> None:
    runs = data["runs"]
    methods = list(runs["ideal"])
    proposed = data["seeds"]["method"]
    doc.table(
        ["scenario", *(f"{m} max P_e [mm]" for m in methods), f"{proposed} envelope"],
        [
            [scenario, *(_cell(by_method[m]) for m in methods), _envelope(by_method[proposed])]
            for scenario, by_method in runs.items()
        ],
        caption=f"Maximum hand error with actuators and sensors ({data['arm']})",
    )


def _seeds_paragraph(doc, data: dict) -> None:
    s = data["seeds"]
    lo, hi = s["failure_ci95"]
    doc.paragraph(
        f"{data['arm']}: {s['method']} with every setting on over {s['samples']} noise seeds: "
        f"{s['failures']} failed (diverged, max P_e above {s['failure_factor']:g} times the "
        f"ideal sampled run's, or a torque limit binding on more than "
        f"{100 * s['limited_share']:g} % of the samples: a loop chattering between its "
        f"motors' limits), a failure probability of {s['failure_probability']:.3g} (95 % "
        f"interval {lo:.3g} to {hi:.3g}); {s['envelope_held']} of the {s['samples']} runs "
        "stayed inside the envelopes."
    )
