"""The text of ``acm-design mujoco-check`` (:mod:`acm_design.studies.mujoco_check`)."""

from __future__ import annotations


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
    head = (
        f"{'experiment':<11} {'arm (design)':<22} {'friction':<8} {'toolkit':>10} "
        f"{'MuJoCo':>10} {'rel. diff':>9} {'smooth':>9} {'D rel':>8} {'N rel':>8}"
    )
    lines = [
        f"exported C (ctypes) around MuJoCo {data['mujoco_version']} (RK4, h = {data['step']:g} s) "
        f"vs the toolkit's sampled-data run; max P_e [mm], target {data['target']:.0%}",
        head,
        "-" * len(head),
    ]
    notes = []
    for c in data["cases"]:
        mj = c["mujoco"]
        got = mj.get("max_pe")
        if got is None and "diverged_at" in mj:
            notes.append(
                f"{c['experiment']} ({c['arm']}): MuJoCo's loop diverged at {mj['diverged_at']:g} s"
            )
        smooth = c["relative_difference_smooth"]
        lines.append(
            f"{c['experiment']:<11} {c['arm'] + ' (' + c['design'] + ')':<22} {c['friction']:<8} "
            f"{_mm(c['toolkit']['max_pe']):>10} {_mm(got):>10} {_rel(c['relative_difference']):>9} "
            f"{_rel(smooth):>9} {_rel(c['dynamics']['inertia']):>8} "
            f"{_rel(c['dynamics']['bias']):>8}"
        )
        if c["note"] and c["note"] not in notes:
            notes.append(c["note"])
    proxies = sorted({p for c in data["cases"] for p in c["mapping"]["proxy_inertials"]})
    if proxies:
        notes.append(
            f"inertia of {', '.join(proxies)} not physical (MuJoCo's compiler refuses it): a proxy "
            "in the MJCF text, the exact values written into mjModel"
        )
    return "\n".join(lines + [f"note: {n}" for n in notes])
