"""The paper's claims (Section 4) checked against our numbers.

Each claim has an ``id`` (the report refers to claims by it), the statement,
whether our simulations confirm it and the evidence.  The proposed method,
its baseline and the environments come from the results' ``roles`` (the
experiments file), not from names written here.
"""

from __future__ import annotations

#: a few words per claim, for tables that list which claims hold
CLAIM_SHORT = {
    "smaller_errors": "smaller errors",
    "torque": "no larger torque",
    "delay_growth": "delay x2-3",
    "delay_still_smaller": "smaller with delay",
    "magnitude": "Table 2 magnitude",
}


def _has_none(obj) -> bool:
    if isinstance(obj, dict):
        return any(_has_none(v) for v in obj.values())
    return obj is None


def claims(r: dict) -> list[dict]:
    """The claims of Section 4 with their evidence (module doc)."""
    roles = r["roles"]
    p, b = roles["proposed"], roles["baseline"]
    rows = {(row["method"], row["environment"]): row for row in r["simulation"]["rows"]}
    ratio = r["simulation"]["ratio"]
    ok_ratio = all(v is not None and v <= 0.2 for v in ratio.values())
    torque_ok, worst_torque = True, 0.0
    for env in ratio:
        a, c = rows[(p, env)].get("tau_max"), rows[(b, env)].get("tau_max")
        if a is None or c is None:
            torque_ok = False
            continue
        worst_torque = max(worst_torque, max(x / y for x, y in zip(a, c, strict=True)))
        torque_ok &= all(x <= 1.1 * y for x, y in zip(a, c, strict=True))
    growth = {}
    for env, twin in roles["delay_twins"].items():
        a, d = rows[(p, env)]["max_pe"], rows[(p, twin)]["max_pe"]
        growth[env] = None if a is None or d is None else d / a
    delay_ok = bool(growth) and all(g is not None and 2 <= g <= 3 for g in growth.values())
    twins = list(roles["delay_twins"].values())
    still_smaller = all(ratio.get(t) is not None and ratio[t] < 1 for t in twins)
    magnitude = rows[(p, roles["payload_env"])].get("ratio_max_pe")
    out = [
        {
            "id": "smaller_errors",
            "claim": f"{p} gives much smaller tracking errors than {b} "
            "under uncertain environments",
            "confirmed": ok_ratio,
            "evidence": {
                "max_ratio": max((v for v in ratio.values() if v is not None), default=None)
            },
        },
        {
            "id": "torque",
            "claim": f"{p} does not require larger input torque than {b}",
            "confirmed": torque_ok,
            "evidence": {"max_peak_torque_ratio": worst_torque},
        },
        {
            "id": "delay_growth",
            "claim": f"with the computational delay the maximum error of {p} grows 2-3 times",
            "confirmed": delay_ok,
            "evidence": {"growth": growth},
        },
        {
            "id": "delay_still_smaller",
            "claim": f"with the delay {p}'s error is still much smaller than {b}'s",
            "confirmed": still_smaller,
            "evidence": {"ratios": {t: ratio.get(t) for t in twins}},
        },
        {
            "id": "magnitude",
            "claim": f"{p}/{roles['payload_env']} magnitude reproduces Table 2 "
            "(max P_e within a factor 1.5)",
            "confirmed": magnitude is not None and 1 / 1.5 <= magnitude <= 1.5,
            "evidence": {"ratio_to_paper": magnitude},
        },
    ]
    unstable = [row["experiment"] for row in rows.values() if row["max_pe"] is None]
    for claim in out:
        if _has_none(claim["evidence"]):
            claim["evidence"]["note"] = (
                f"null where a run is unstable ({', '.join(unstable) or 'none here'}) "
                "or the paper gives no value"
            )
    return out


def claim(r: dict, claim_id: str) -> dict:
    """The claim with ``id`` ``claim_id``."""
    for c in r["claims"]:
        if c["id"] == claim_id:
            return c
    raise KeyError(claim_id)
