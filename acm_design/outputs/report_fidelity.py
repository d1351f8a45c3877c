"""The report's sections on the paper's open choices: which interpretation fits
Table 2 (:mod:`acm_design.studies.reproduce`), the delay claim over T
(:mod:`acm_design.studies.delay_sweep`) and the tightest guarantee over Q of (2.5)
(:mod:`acm_design.studies.tighten_study`)."""

from __future__ import annotations

from acm_design.outputs.report_format import num
from acm_design.studies.claims import CLAIM_SHORT


def _claims(ids) -> str:
    """Claim ids as their short statements (:data:`CLAIM_SHORT`), or ``none``."""
    order = list(CLAIM_SHORT)  # the claims' own order (as in the claims table)
    ids = sorted(ids, key=lambda k: order.index(k) if k in order else len(order))
    return ", ".join(CLAIM_SHORT.get(k, k) for k in ids) or "none"


def fit_sentence(r) -> str:
    """One line for *Assumptions and deviations*: the closest interpretation, with numbers."""
    fit = r["interpretations"]
    best, d = fit["top"][0], fit["default"]
    held = [k for k, v in sorted(best["claims"].items()) if v]
    failed = [k for k, v in sorted(best["claims"].items()) if not v]
    default = (
        ""
        if d is None
        else f"; this report's model ranks {d['rank']} of {fit['count']} (distance {num(d['distance'])})"
    )
    plain = (r["simulation"].get("friction") or {}).get("mode", "none") == "none"
    return (
        f"Closest interpretation found of {fit['count']} (see **Which interpretation fits**): "
        f"{best['label']}, distance {num(best['distance'])} to Table 2 (mean |log10(ours/paper)| over "
        f"{fit['figures']} figures){default}. Under it the claims {_claims(held)} hold"
        + (f" and {_claims(failed)} fail" if failed else "")
        + "."
        + (" This report keeps the paper's model (3.1), without friction." if plain else "")
    )


def interpretation_section(doc, r, figures):
    """The ranked grid's top rows, the default's rank, the best one's Table 2 beside the paper's."""
    fit = r["interpretations"]
    doc.heading("Which interpretation fits")
    doc.paragraph(
        f"The paper leaves open the rounding, the armature, friction and what the delay delays. "
        f"The report runs {fit['count']} interpretations (digits 2 or 1, armature on or off, friction "
        f"none, viscous, coulomb or full; the default delay mode) on all {fit['figures'] // 3} "
        "experiments and ranks them by their distance to Table 2: the mean over the "
        f"{fit['figures']} figures of |log10(ours / paper)| (0: a perfect match; an unstable run "
        f"counts {num(fit['penalty'])}, a factor of 100). `acm-design reproduce` runs the full grid "
        "(also over the delay modes and T)."
    )
    _ranking_table(doc, r)
    doc.table(
        ["experiment", "max P_e", "paper", "P_e(1)", "paper", "P_e(2)", "paper"],
        [
            [row["experiment"]]
            + [num(row[k]) for f in ("max_pe", "pe_1", "pe_2") for k in (f, f"paper_{f}")]
            for row in fit["best_rows"]
        ],
        caption=f"The closest interpretation found ({fit['top'][0]['label']}) beside Table 2 [mm]",
    )
    if "fit" in figures:
        doc.figure(
            figures["fit"],
            "Distance of each interpretation; the best one's figures against the paper's.",
        )
    mode = (r["simulation"].get("friction") or {}).get("mode", "none")
    here = (
        "the default (and this report) keeps (3.1); `--friction` runs any command with it"
        if mode == "none"
        else f"the default keeps (3.1); this report runs with `{mode}` friction (`--friction`)"
    )
    doc.paragraph(
        "This is the closest interpretation found on this grid, not the paper's model: the paper's "
        "exact parameter set is not printed. Friction is physically real on a PUMA 560 but absent "
        f"from the paper's model (3.1): {here}."
    )


def _ranking_table(doc, r):
    """The top interpretations by distance to Table 2, and this report's model below them.

    Parameters
    ----------
    doc : Document
        The report being written.
    r : dict
        The results (``interpretations``; ``simulation.rows`` and ``claims``
        for this report's model when it is not among the top rows).
    """
    fit = r["interpretations"]
    d = fit["default"]
    body = [
        [
            str(t["rank"]),
            t["label"] + (" (this report's model)" if d and t["label"] == d["label"] else ""),
            num(t["distance"]),
            str(len(t["unstable"])),
            _claims(k for k, v in sorted(t["claims"].items()) if v),
        ]
        for t in fit["top"]
    ]
    if d is not None and all(
        t["label"] != d["label"] for t in fit["top"]
    ):  # this report's own runs and claims
        unstable = sum(row["max_pe"] is None for row in r["simulation"]["rows"])
        held = sorted(c["id"] for c in r.get("claims") or [] if c["confirmed"])
        body.append(
            [
                str(d["rank"]),
                d["label"] + " (this report's model)",
                num(d["distance"]),
                str(unstable),
                _claims(held),
            ]
        )
    doc.table(
        [
            "rank",
            "interpretation",
            "distance",
            "unstable runs",
            f"claims that hold (of {len(CLAIM_SHORT)})",
        ],
        body,
        caption="Interpretations ranked by their distance to Table 2",
    )


def delay_section(doc, r, figures):
    """max P_e with the delay against T for each delay mode, and what it says about the claim."""
    ds = r["delay_sweep"]
    doc.heading("The delay claim over T")
    doc.paragraph(
        f"The paper: with the computational delay (T = {num(r['simulation']['delay_seconds'])} s) the "
        f"maximum error of {r['roles']['proposed']} grows 2-3 times. Below: max P_e of "
        f"METHOD/{ds['environment']} for each delay mode and T, and its growth over METHOD/"
        f"{ds['reference']} (no delay)."
    )
    body = []
    for method, m in ds["methods"].items():
        for mode, runs in m["modes"].items():
            body.append(
                [f"{method}, {mode}"]
                + [
                    x["verdict"]
                    if x["max_pe"] is None
                    else f"{num(x['max_pe'])} (x{num(x['growth'])})"
                    for x in runs
                ]
            )
    doc.table(
        ["method, delay mode", *[f"T = {num(T)} s" for T in ds["delays"]]],
        body,
        caption=f"max P_e [mm] of the {ds['environment']} environment against the delay T "
        f"(x: growth over {ds['reference']})",
    )
    if "delay_sweep" in figures:
        doc.figure(figures["delay_sweep"], "Growth of max P_e with the delay T, per delay mode.")
    statement = ds["claim"]["statement"]
    doc.paragraph(statement[0].upper() + statement[1:] + ".")


def tightest_section(doc, r):
    """Theorem 2.1 with the design's Q and with the optimised one, simulated."""
    t = r["tightest_guarantee"]
    doc.heading("The tightest guarantee")
    if "not_applicable" in t:
        doc.paragraph(f"Not computed for this design: {t['not_applicable']}.")
        return
    o = t["optimization"]
    env = t["experiment"].split("/")[1]
    doc.paragraph(
        f"Q of (2.5) is free in the paper; through P it sets Theorem 2.1's constants and, through "
        f"alpha = B^T P x of (2.8), the controller. With Q normalised to {o['normalisation']} and "
        f"kappa(Q) <= {num(o['max_condition'])}, the {o['mode']} search ({o['method']}) brings the "
        f"ultimate bound d1 of the analysed environment from {num(o['objective_initial'])} to "
        f"{num(o['objective_optimal'])}; with {env}'s constants, as along the runs below, from "
        f"{num(t['before'].get('d1'))} to {num(t['after'].get('d1'))}. No Q with lambda_min(Q) = 1 "
        f"does better than sqrt(2 eps_bar) = {num(o['d1_floor'])}; a larger kappa(Q) gets closer "
        "(`acm-design analyze --optimize-Q full --max-condition K`), at the price of a larger P."
    )
    body = []
    for key, label in (("before", "the design's Q"), ("after", "optimised Q")):
        x = t[key]
        body.append(
            [label]
            + [num(x.get(k)) for k in ("d1", "mu", "d2", "max_x_norm", "conservatism", "max_pe")]
            + [x["status"]]
        )
    doc.table(
        ["Q", "d1", "mu", "d2", "max ‖x‖", "d1 / max ‖x‖", "max P_e [mm]", "status"],
        body,
        caption=f"Theorem 2.1 and the simulated {t['experiment']} before and after choosing Q "
        f"(bounds with the constants of {t['experiment'].split('/')[1]})",
    )
