"""How the report names and describes its arm: the paper's PUMA 560 or another arm.

Text from the ``model`` section of ``results.json``
(:func:`acm_design.studies.report_sections.model_section`): the arm's name in
prose, the joints the design drives, and where the hand point is.
"""

from __future__ import annotations


def arm_name(r: dict) -> str:
    """The arm's name in prose: "PUMA 560" for the paper's model files, else the first part
    of the model's description ("Universal Robots UR5")."""
    m = r["model"]
    if str(m["name"]).startswith("puma560"):
        return "PUMA 560"
    return str(m.get("description", m["name"])).split(",")[0].split(" (")[0] or str(m["name"])


def is_paper_arm(r: dict) -> bool:
    """Whether the arm is the paper's PUMA 560 model file (its DH data and provenance)."""
    return str(r["model"]["name"]).startswith("puma560") and not r["model"].get("urdf", False)


def joints_text(r: dict, a: dict) -> str:
    """ "the first 3 joints of a PUMA 560" (frozen joints after them) or "the 7 joints of ..."."""
    n = r["model"].get("n_driven", len(a["poles"]["values"]) // 3)
    if r["model"].get("frozen_joints_rad"):
        return f"the first {n} joints of a {arm_name(r)}"
    return f"the {n} driven joints of the {arm_name(r)}"


def hand_text(r: dict) -> str:
    """Where the hand point is, and which joints are frozen (a DH file) or locked (a URDF)."""
    m = r["model"]
    hp = m["hand_point"]
    if m.get("urdf"):
        locked = m["source"].get("locked", "-")
        return (
            f"Hand point: origin of link `{m['source'].get('hand_link', '?')}` of the URDF "
            f"(body {hp['frame']}, offset {hp['tool_offset_m']} m in its frame); locked joints: "
            f"{locked}."
        )
    text = f"Hand point: origin of frame {hp['frame']} plus tool offset {hp['tool_offset_m']} m"
    if is_paper_arm(r) and hp["frame"] == 6:
        text += " (the wrist centre)"
    if m["frozen_joints_rad"]:
        which = ", ".join(str(j) for j in m.get("frozen_joints", [])) or "the others"
        text += f"; joints {which} frozen at {m['frozen_joints_rad']} rad"
    return text + "."
