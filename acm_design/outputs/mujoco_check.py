"""The text of ``acm-design mujoco-check`` (:mod:`acm_design.studies.mujoco_check`)."""

from __future__ import annotations

from acm_design.outputs.text_table import aligned


def _mm(value) -> str:
    return "-" if value is None else f"{value:.6f}"


def _rel(value) -> str:
    return "-" if value is None else f"{value:.2e}"


def format_mujoco_check(data: dict) -> str:
    """The agreement table of a :class:`~acm_design.studies.mujoco_check.MujocoCheck`'s JSON.

    One row per case: experiment, arm, friction, max P_e of the toolkit's
    sampled-data run and of the exported C around MuJoCo [mm], their relative
    difference (and, with Coulomb friction, MuJoCo's with the toolkit's smooth
    Coulomb term), the D and N agreement of the MJCF; then the notes.
    """
    header = ["experiment", "arm (design)", "friction", "toolkit", "MuJoCo", "rel. diff"]
    header += ["smooth", "D rel", "N rel"]
    rows, notes = [], []
    for c in data["cases"]:
        mj = c["mujoco"]
        got = mj.get("max_pe")
        if got is None and "diverged_at" in mj:
            notes.append(
                f"{c['experiment']} ({c['arm']}): MuJoCo's loop diverged at {mj['diverged_at']:g} s"
            )
        rows.append(
            [
                c["experiment"],
                f"{c['arm']} ({c['design']})",
                c["friction"],
                _mm(c["toolkit"]["max_pe"]),
                _mm(got),
                _rel(c["relative_difference"]),
                _rel(c["relative_difference_smooth"]),
                _rel(c["dynamics"]["inertia"]),
                _rel(c["dynamics"]["bias"]),
            ]
        )
        if c["note"] and c["note"] not in notes:
            notes.append(c["note"])
    table = aligned(header, rows, left=3)  # a design file's path widens its column
    lines = [
        f"exported C (ctypes) around MuJoCo {data['mujoco_version']} (RK4, h = {data['step']:g} s) "
        f"vs the toolkit's sampled-data run; max P_e [mm], target {data['target']:.0%}",
        table[0],
        "-" * len(table[0]),
        *table[1:],
    ]
    proxies = sorted({p for c in data["cases"] for p in c["mapping"]["proxy_inertials"]})
    if proxies:
        notes.append(
            f"inertia of {', '.join(proxies)} not physical (MuJoCo's compiler refuses it): a proxy "
            "in the MJCF text, the exact values written into mjModel"
        )
    return "\n".join(lines + [f"note: {n}" for n in notes])


#: below this a relative difference is round-off: the report says so instead of its digits
ROUNDOFF = 1e-9


def _agreement(value) -> str:
    """A relative difference for a reader: "round-off" below :data:`ROUNDOFF` (its digits
    change from machine to machine), else a percentage."""
    if value is None:
        return "-"
    return "round-off" if value < ROUNDOFF else f"{value:.2%}"


def _sig(value) -> str:
    """A report table's figure: 4 significant digits."""
    return "-" if value is None else f"{value:.4g}"


def mujoco_section(doc, data: dict) -> None:
    """The report's section: the exported controller around MuJoCo against the toolkit's
    own sampled-data run (:func:`acm_design.studies.mujoco_check.report_section`)."""
    doc.heading("In a second physics engine")
    if not data["ran"]:
        doc.paragraph(
            f"Not run: {data['why_not']}. `acm-design mujoco-check` closes the exported C "
            "controller around MuJoCo's model of the same arm."
        )
        return
    doc.paragraph(
        f"The exported C controller (`acm-design export-c`, {data['rate_hz']:g} Hz, loaded "
        f"through ctypes) closed around MuJoCo {data['mujoco_version']}: the true arm built as "
        "MJCF from this toolkit's model (one body per link, the payload merged, Jm G^2 as "
        "`armature`), integrated by MuJoCo's RK4 at the toolkit's step. Before the runs, "
        "MuJoCo's mass matrix and bias forces are compared with D(q) and N(q, qdot) of (3.1) "
        f"at random states. Target: max P_e within {data['target']:.0%} of the toolkit's; "
        f"a relative difference below {ROUNDOFF:g} is shown as round-off."
    )
    rows = [
        [
            c["experiment"],
            _sig(c["toolkit_max_pe"]),
            _sig(c["mujoco_max_pe"]),
            _agreement(c["agreement"]["max_pe"]),
            "yes" if c["within_target"] else "no",
            _agreement(c["agreement"]["inertia"]),
            _agreement(c["agreement"]["bias"]),
        ]
        for c in data["cases"]
    ]
    doc.table(
        [
            "experiment",
            "toolkit max P_e [mm]",
            "MuJoCo max P_e [mm]",
            "relative difference",
            "within target",
            "D vs MuJoCo",
            "N vs MuJoCo",
        ],
        rows,
        caption="The exported controller in MuJoCo against the toolkit's sampled-data run",
    )
    notes = sorted({c["note"] for c in data["cases"] if c["note"]})
    if notes:
        doc.paragraph(" ".join(notes))
