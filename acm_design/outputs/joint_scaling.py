"""Text, report section and figure of :mod:`acm_design.studies.joint_scaling` (renderers:
its JSON document in, text or artists out; nothing here computes a study or writes a file).

The verdict on the paper's "independent of the number of joints" is phrased from the
study's ``findings``: every statement follows a number of the tables.
"""

from __future__ import annotations

import numpy as np

from acm_design.outputs.report_format import num
from acm_design.outputs.text_table import aligned

#: where the full study comes from when a report shows the counts only
FULL_TABLE = "`acm-design joint-scaling` (or `acm-design report --joint-scaling`)"


def _span(values) -> str:
    """``3`` when every value is one number, else ``63-77`` (smallest to largest)."""
    values = [v for v in values if v is not None]
    if not values:
        return "-"
    lo, hi = min(values), max(values)
    return num(lo) if lo == hi else f"{num(lo)}-{num(hi)}"


def _adaptive(data: dict) -> list[str]:
    """The methods that estimate parameters (the proposed one first)."""
    found = data["findings"]["independent"]
    return sorted(found, key=lambda m: m != data["proposed"])


def count_table(data: dict) -> tuple[list, list]:
    """Header and rows of the counts: per arm n, bodies, each adaptive method's estimated
    parameters, 10 n, the regressor's columns and rank (when measured: with the runs), each
    method's states."""
    adaptive = _adaptive(data)
    stateful = list(data["findings"]["states_grow"])
    regressor = data["errors_measured"]  # its columns and rank: with the runs
    header = [
        "arm",
        "n",
        "bodies",
        *(f"{m} estimated" for m in adaptive),
        "10 n",
        *(("Y columns", "Y rank") if regressor else ()),
        *(f"{m} states" for m in stateful),
    ]
    rows = []
    for a in data["arms"]:
        meth = a["methods"]
        rows.append(
            [
                a["arm"],
                num(a["n"]),
                num(a["bodies"]),
                *(num(meth[m]["estimated"]) for m in adaptive),
                num(a["ten_per_link"]),
                *((num(a["regressor_columns"]), num(a["regressor_rank"])) if regressor else ()),
                *(num(meth[m]["states"]) for m in stateful),
            ]
        )
    return header, rows


def error_table(data: dict) -> tuple[list, list]:
    """Header and rows of the maximum hand errors (a diverged run: its status), with each
    other method's error over the proposed method's."""
    p = data["proposed"]
    rel = data["findings"].get("relative", {})
    header = ["arm", "n", "payload [kg]", "digits", *(f"{m} max P_e [mm]" for m in data["methods"])]
    rows = []
    for i, a in enumerate(data["arms"]):
        cells = []
        for m in data["methods"]:
            run = a["methods"][m]
            if run["max_pe"] is None:
                cells.append(run["status"] or "-")
            elif m == p:
                cells.append(num(run["max_pe"]))
            else:
                cells.append(f"{num(run['max_pe'])} (x{num(rel[m][i])})")
        digits = "none" if a["digits"] is None else num(a["digits"])
        rows.append([a["arm"], num(a["n"]), num(a["payload_kg"]), digits, *cells])
    return header, rows


def _ns(data: dict, values) -> str:
    """``3 at n = 3, 6 at n = 6, ...`` (one per arm)."""
    return ", ".join(f"{num(v)} ({a['arm']})" for a, v in zip(data["arms"], values, strict=True))


def verdict(data: dict) -> list[str]:
    """The verdict on "independent of the number of joints", sentence by sentence."""
    f, p = data["findings"], data["proposed"]
    ns = f["n"]
    joints = f"n = {num(min(ns))} to {num(max(ns))}" if len(set(ns)) > 1 else f"n = {num(ns[0])}"
    names = ", ".join(data["arms"][0]["methods"][p]["estimates"])
    est = f["estimated"][p]
    if f["independent"][p]:
        out = [
            f"Parameters estimated: confirmed. {p} estimates {num(est[0])} parameters ({names}) "
            f"on every arm, {joints}."
        ]
    else:
        out = [
            f"Parameters estimated: not confirmed. {p} estimates {_ns(data, est)} parameters "
            f"({names}) on the arms of {joints}."
        ]
    for m in _adaptive(data)[1:]:
        ranks = [a["regressor_rank"] for a in data["arms"]]
        notes = [f"10 n = {_span(a['ten_per_link'] for a in data['arms'])}"]
        if f["per_body_and_joint"][m]:
            locked = any(a["bodies"] > a["n"] for a in data["arms"])
            notes.insert(
                0,
                f"10 per rigid body{', locked ones included,' if locked else ''} and one "
                "motor inertia per joint",
            )
        if None not in ranks:
            notes.append(
                f"the rank of its regressor, its identifiable combinations: {_span(ranks)}"
            )
        out.append(
            f"{m} estimates {_ns(data, f['estimated'][m])}: "
            f"{'it grows' if f['grows'][m] else 'it does not grow'} with n ({'; '.join(notes)})."
        )
    states = f["states"][p]
    if p in f["states_grow"] and f["states_grow"][p]:
        fewer = [
            m
            for m in _adaptive(data)[1:]
            if all(s < o for s, o in zip(states, f["states"][m], strict=True))
        ]
        owners = " and ".join(f"{m}'s" for m in fewer)
        than = f", fewer than {owners} on every arm" if fewer else ""
        only = "; only its estimated parameters are independent of n" if f["independent"][p] else ""
        out.append(
            f"{p}'s controller state does grow with n: {_span(states)} states in all{than}{only}."
        )
    if "max_pe" not in f:
        out.append(
            "Maximum hand errors: not measured here; " + FULL_TABLE + " runs every method "
            f"on each arm's task ({data['environment']})."
        )
        return out
    return out + _error_verdict(data)


def _error_verdict(data: dict) -> list[str]:
    """The sentences on the hand errors."""
    f, p = data["findings"], data["proposed"]
    arms = data["arms"]
    out = []
    if f["diverged"]:
        out.append(f"Diverged: {', '.join(f['diverged'])}.")
    best = sum(m == p for m in f["smallest"])
    others = sorted({m for m in f["smallest"] if m not in (p, None)})
    out.append(
        f"Maximum hand error on {data['environment']} (payload and rounded parameters): {p}'s "
        f"is the smallest of the {len(data['methods'])} methods on {best} of {len(arms)} arms"
        + (f" ({', '.join(others)} smaller elsewhere)" if others else "")
        + "; the others' over "
        + p
        + "'s: "
        + ", ".join(f"{m} x{_span(v)}" for m, v in f["relative"].items())
        + "."
    )
    grows = f["proposed_error_grows"]
    if grows is not None:
        out.append(
            f"{p}'s maximum error {'grows' if grows else 'does not grow'} with n: "
            f"{_ns(data, f['max_pe'][p])} mm. The arms, their tasks and payloads "
            f"({_span(a['payload_kg'] for a in arms)} kg) differ, so this compares tasks as "
            "much as joint counts."
        )
    return out


def format_joint_scaling(data: dict) -> str:
    """The study as aligned text: the counts, the hand errors (when run), the verdict."""
    lines = [
        "Parameters estimated (adaptive states) and controller states per arm; Y: "
        "Slotine-Li's regressor",
        *aligned(*count_table(data)),
    ]
    if data["errors_measured"]:
        lines += [
            "",
            f"Maximum hand error on {data['environment']} (x {data['proposed']}'s)",
            *aligned(*error_table(data)),
        ]
    return "\n".join([*lines, "", "Verdict:", *(f"  {s}" for s in verdict(data))])


def joint_scaling_section(doc, data: dict) -> None:
    """The report's section: the counts, the hand errors when measured, the verdict."""
    doc.heading("Independent of the number of joints?")
    doc.paragraph(
        "The paper (Section 1): the method 'needs a relatively small number of parameters to "
        "be estimated, which is independent of the number of joints'. Below, what each "
        "controller declares it estimates (its adaptive states) on the arms this toolkit "
        "ships, beside ten inertial parameters per link (10 n) and Slotine-Li's regressor Y."
    )
    doc.table(*count_table(data), caption="Parameters estimated and controller states per arm")
    if data["errors_measured"]:
        doc.table(
            *error_table(data),
            caption=f"Maximum hand error on {data['environment']} of each arm's task "
            f"(x {data['proposed']}'s)",
        )
    doc.paragraph(" ".join(verdict(data)))


def plot_joint_scaling(data: dict, ax_counts, ax_errors=None) -> list:
    """Estimated parameters against n (with 10 n) and, when measured, the maximum hand
    error against n (log scale) per method.  Returns the artists drawn."""
    ns = np.array(data["findings"]["n"], dtype=float)
    artists = []
    for k, m in enumerate(_adaptive(data)):
        (line,) = ax_counts.plot(ns, data["findings"]["estimated"][m], "o-", color=f"C{k}", label=m)
        artists.append(line)
    (ten,) = ax_counts.plot(
        ns, [a["ten_per_link"] for a in data["arms"]], "k--", lw=0.8, label="10 n"
    )
    artists.append(ten)
    ax_counts.set_xticks(sorted(set(ns)))
    ax_counts.set_xlabel("driven joints n")
    ax_counts.set_ylabel("parameters estimated")
    ax_counts.grid(alpha=0.3)
    ax_counts.legend(fontsize=8)
    if ax_errors is not None and data["errors_measured"]:
        methods = data["methods"]
        dodge = 0.09  # the methods side by side at each n, so that none hides another
        shift = {m: (k - (len(methods) - 1) / 2) * dodge for k, m in enumerate(methods)}
        for k, m in enumerate(methods):
            pe = [np.nan if v is None else v for v in data["findings"]["max_pe"][m]]
            (line,) = ax_errors.semilogy(ns + shift[m], pe, "o", color=f"C{k}", label=m)
            artists.append(line)
        first = methods[0]
        for a in data["arms"]:  # the arm's name left of its group, at the proposed method's error
            y = a["methods"][data["proposed"]]["max_pe"] or 1.0
            artists.append(
                ax_errors.annotate(
                    a["arm"],
                    (a["n"] + shift[first], y),
                    xytext=(-7, 0),
                    textcoords="offset points",
                    ha="right",
                    va="center",
                    fontsize=7,
                )
            )
        ax_errors.set_xlim(min(ns) - 1.0, max(ns) + 0.5)
        ax_errors.set_xticks(sorted(set(ns)))
        ax_errors.set_xlabel("driven joints n")
        ax_errors.set_ylabel(f"max P_e on {data['environment']} [mm]")
        ax_errors.grid(alpha=0.3, which="both")
        ax_errors.legend(fontsize=8)
    return artists
