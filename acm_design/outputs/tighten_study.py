"""Text and figures of :mod:`acm_design.studies.tighten_study` (renderers: data in, text or
artists out; nothing here computes a study or writes a file)."""

from __future__ import annotations

from acm_design.studies.tighten_study import TightenStudy


def format_tighten(data: TightenStudy) -> str:
    """The before/after as text."""
    o = data.optimization
    lines = [
        f"optimize-Q ({o['mode']}, normalised {o['normalisation']}, kappa(Q) <= "
        f"{o['max_condition']:g}): d1 {o['objective_initial']:.4g} -> {o['objective_optimal']:.4g} "
        f"(x{o['improvement']:.3g} tighter; floor sqrt(2 eps_bar) = {o['d1_floor']:.4g}); "
        f"{o['seconds']:.1f} s",
        f"  {o['message']}",
        f"  {data.experiment}:{'':14}{'d1':>10} {'max ||x||':>10} {'d1/max||x||':>12} "
        f"{'mu':>9} {'d2':>9} {'max P_e':>9}",
    ]
    for r, label in ((data.before, "the design's Q"), (data.after, "optimised Q")):
        stiff = r.get("stiff")
        if r["max_pe"] is None:
            also = r.get("also_at")
            lines.append(
                f"  {label:<28} {r['status']} at h = {r['step']:g} s"
                + ("" if also is None else f" and {also['status']} at h = {also['step']:g} s")
            )
            continue
        lines.append(
            f"  {label:<28}{r['d1']:>10.4g} {r['max_x_norm']:>10.4g} {r['conservatism']:>12.4g} "
            f"{r['mu']:>9.3g} {r['d2']:>9.4g} {r['max_pe']:>9.4g}"
            + (
                ""
                if stiff is None
                else f"  at h = {r['step']:g} s (stiff: {stiff['status']} at h = "
                f"{stiff['step']:g} s)"
            )
        )
    if data.before.get("why"):  # the design's bound far above its run: why
        lines.append(f"  note: {data.before['why']}")
    return "\n".join(lines)
