"""``acm-design report``: the design report (Markdown, self-contained HTML, PNGs, JSON).

:func:`compute_results` runs everything -- the design analysis first (it stops
on a violated assumption before any simulation), then the twelve experiments,
the delay interpretations, the design-set sensitivity and a what-if study of
the model choices -- and returns one JSON-ready dict.  :func:`write_report`
draws the figures, lays the report out (:mod:`acm_design.report_text`) and
writes ``design-report.md``, ``design-report.html``, the PNGs and
``results.json``.

``results.json`` schema (``"schema": "acm-design-report/1"``); every number the
report shows is in it.  Keys: ``design`` (gains, adaptive parameters,
settings), ``model`` (source, variants, choices), ``analysis`` (the output of
``acm-design analyze --json``), ``theorem_check`` (per no-delay ACM experiment:
holds, conservatism, d1, d2, peaks), ``simulation`` (settings, ``rows`` of
Table 2, ``acm_ctm_ratio``), ``delay_modes`` (mode -> experiment -> figures),
``sensitivity`` (design set -> ACM experiment -> figures), ``what_if``,
``claims`` (statement, confirmed, evidence), ``figures`` (file names) and
``run`` (date, command, versions, timings, cache -- the only part that
changes between two runs of the same command).
"""

from __future__ import annotations

import json
import platform
import time
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from acm_design import plots
from acm_design.analysis import analyze
from acm_design.design import Design, load_design
from acm_design.errors import InputError
from acm_design.guarantees import theorem_check
from acm_design.robot import load_model
from acm_design.simulate import Simulator
from acm_design.table import method_ratios, table_rows

SCHEMA = "acm-design-report/1"
FORMATS = ("md", "html")
DESIGN_SETS = ("*", "+", "#")
DELAY_MODES_SHOWN = ("none", "model", "loop", "sampled")


def parse_formats(text: str) -> tuple[str, ...]:
    """``"md,html"`` -> ("md", "html"), with a one-line error for anything else."""
    items = tuple(x.strip().lower() for x in text.split(",") if x.strip())
    bad = [x for x in items if x not in FORMATS]
    if not items or bad:
        raise InputError(f"--format = {text!r}: expected a comma-separated subset of md,html")
    return items


def prepare_out(out) -> Path:
    """Create the output folder (one-line error if it cannot be)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out = {str(out)!r}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out = {str(out)!r}: cannot create it ({exc.strerror})") from None
    return out


def _figures_of(res) -> dict:
    m = res.metrics
    return {
        "status": "stable" if m else "unstable",
        "unstable_at": res.unstable_at,
        "max_pe": m and m["max_pe"],
        "pe_1": m and m["pe_1"],
        "pe_2": m and m["pe_2"],
    }


def compute_results(design: Design, progress=None):
    """Everything the report shows, as (results dict, runs for the figures).

    Raises
    ------
    InputError
        Before any simulation, if an assumption of the paper fails.
    """
    say = progress or (lambda _m: None)
    timings = {}
    start = time.perf_counter()
    say("design analysis (poles, Lyapunov, uncertainty constants)")
    analysis = analyze(design)
    timings["analysis_s"] = time.perf_counter() - start

    sim = Simulator(design=design, progress=say, lyapunov=analysis.lyapunov)
    t0 = time.perf_counter()
    artifact = sim.artifact()
    timings["compile_s"] = artifact.compile_seconds
    timings["build_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    results = []
    for exp in sim.suite.experiments():
        say(f"simulating {exp.name}")
        results.append(sim.run(exp))
    by_name = {r.name: r for r in results}
    rows = table_rows(sim, results)
    timings["simulations_s"] = time.perf_counter() - t0

    say("Theorem 2.1 along the no-delay ACM runs")
    checks = {}
    for name in ("ACM/P", "ACM/L", "ACM/LP"):
        res = by_name[name]
        if res.metrics is None:
            checks[name] = {"holds": False, "note": res.status}
            continue
        chk = theorem_check(sim, sim.suite.get(name), res)
        checks[name] = {
            "holds": chk.holds,
            "conservatism": chk.conservatism,
            "d0": chk.bounds.d0,
            "d1": chk.bounds.d1,
            "d2": chk.bounds.d2,
            "mu": chk.bounds.mu,
            "c": chk.constants.c,
            "theta": chk.constants.theta.tolist(),
            "theta_norm": float(np.linalg.norm(chk.constants.theta)),
            "max_x_norm": float(chk.x_norm.max()),
            "max_theta_error": float(chk.theta_error_norm.max()),
            "_check": chk,
        }

    say("delay interpretations")
    delay_runs = {
        mode: {n: sim.run(n, delay_mode=mode) for n in ("ACM/LD", "CTM/LD")}
        for mode in DELAY_MODES_SHOWN
    }
    delay = {
        mode: {n: _figures_of(r) for n, r in runs.items()} for mode, runs in delay_runs.items()
    }

    say("design-set sensitivity")
    sensitivity = {}
    for name in DESIGN_SETS:
        a = load_design(design.source, design_set=name).adaptive
        a = replace(a, Q=design.adaptive.Q, theta0=design.adaptive.theta0)
        sensitivity[name] = {
            "eps": a.eps,
            "leakage": a.leakage,
            "L": float(np.diag(a.L)[0]),
            "runs": {
                e.name: _figures_of(sim.run(e, adaptive=a))
                for e in sim.suite.experiments()
                if e.method == "ACM"
            },
        }

    say("what-if: rounding rule and armature inertia")
    what_if = []
    for digits in (2, 1):
        for armature in (True, False):
            d = replace(design, settings=replace(design.settings, digits=digits))
            w = Simulator(
                design=d,
                model=load_model(design.model).with_armature(armature),
                lyapunov=analysis.lyapunov,
            )
            what_if.append(
                {
                    "digits": digits,
                    "armature": armature,
                    "runs": {
                        n: _figures_of(w.run(n)) for n in ("ACM/P", "CTM/P", "ACM/L", "CTM/L")
                    },
                }
            )

    results_dict = {
        "schema": SCHEMA,
        "design": {
            "gains": design.gains.describe(),
            "adaptive": {
                k: (v.tolist() if isinstance(v, np.ndarray) else v)
                for k, v in design.adaptive.describe().items()
            },
            "settings": {
                k: getattr(design.settings, k) for k in design.settings.__dataclass_fields__
            },
            "experiments_file": Path(design.source).name,
        },
        "model": model_section(sim, analysis),
        "analysis": analysis.as_dict(),
        "theorem_check": {
            k: {kk: vv for kk, vv in v.items() if not kk.startswith("_")} for k, v in checks.items()
        },
        "simulation": {
            "step": sim.settings.step,
            "horizon": sim.settings.horizon,
            "delay_mode": sim.settings.delay_mode,
            "delay_seconds": sim.suite.delay_seconds,
            "integrator": "classical RK4, fixed step",
            "rows": rows,
            "acm_ctm_ratio": method_ratios(rows),
        },
        "delay_modes": delay,
        "sensitivity": sensitivity,
        "what_if": what_if,
    }
    results_dict["claims"] = claims(results_dict)
    timings["total_s"] = time.perf_counter() - start
    runs = {
        "results": by_name,
        "checks": checks,
        "delay": delay_runs,
        "analysis": analysis,
        "artifact": artifact,
        "timings": timings,
        "simulator": sim,
    }
    return results_dict, runs


def model_section(sim: Simulator, analysis) -> dict:
    """Parameter source, variants and the deliberate choices."""
    arm = sim.model.arm
    worst = analysis.uncertainty.worst["DinvdD"]
    return {
        "name": arm.name,
        "file": Path(arm.path).name,
        "source": arm.source,
        "variants": {
            "true": sim.model.describe(),
            "payload": sim.model.with_payload(sim.design.settings.payload).describe(),
            "nominal": (
                sim.model.rounded(sim.design.settings.digits).describe()
                if sim.design.settings.digits
                else sim.model.describe()
            ),
        },
        "payload_kg": sim.design.settings.payload,
        "rounding": {
            "digits": sim.design.settings.digits,
            "rule": "significant digits, half away from zero on the decimal value; "
            "masses, centres of mass, inertia entries, motor inertias",
        },
        "armature": sim.model.armature,
        "hand_point": {"frame": arm.hand_frame + 1, "tool_offset_m": list(arm.tool_offset)},
        "frozen_joints_rad": list(arm.frozen_rad),
        "max_DinvdD": worst.value,
        "max_DinvdD_q_deg": np.degrees(worst.q).tolist(),
    }


def claims(r: dict) -> list[dict]:
    """The paper's claims checked against our numbers."""
    rows = {row["experiment"]: row for row in r["simulation"]["rows"]}
    ratio = r["simulation"]["acm_ctm_ratio"]
    ok_ratio = all(v is not None and v <= 0.2 for v in ratio.values())
    torque_ok, worst_torque = True, 0.0
    for env in ratio:
        a, c = rows[f"ACM/{env}"].get("tau_max"), rows[f"CTM/{env}"].get("tau_max")
        if a is None or c is None:
            torque_ok = False
            continue
        worst_torque = max(worst_torque, max(x / y for x, y in zip(a, c, strict=True)))
        torque_ok &= all(x <= 1.1 * y for x, y in zip(a, c, strict=True))
    growth = {}
    for base in ("P", "L", "LP"):
        a, d = rows[f"ACM/{base}"]["max_pe"], rows[f"ACM/{base}D"]["max_pe"]
        growth[base] = None if a is None or d is None else d / a
    delay_ok = all(g is not None and 2 <= g <= 3 for g in growth.values())
    still_smaller = all(ratio.get(f"{b}D") is not None and ratio[f"{b}D"] < 1 for b in growth)
    paper_l = rows["ACM/L"].get("ratio_max_pe")
    return [
        {
            "claim": "ACM gives much smaller tracking errors than CTM under uncertain environments",
            "confirmed": ok_ratio,
            "evidence": {
                "max_acm_ctm_ratio": max((v for v in ratio.values() if v is not None), default=None)
            },
        },
        {
            "claim": "ACM does not require larger input torque than CTM",
            "confirmed": torque_ok,
            "evidence": {"max_peak_torque_ratio": worst_torque},
        },
        {
            "claim": "with the computational delay the maximum error of ACM grows 2-3 times",
            "confirmed": delay_ok,
            "evidence": {"growth": growth},
        },
        {
            "claim": "with the delay ACM's error is still much smaller than CTM's",
            "confirmed": still_smaller,
            "evidence": {"ratios": {f"{b}D": ratio.get(f"{b}D") for b in growth}},
        },
        {
            "claim": "ACM/L magnitude reproduces Table 2 (max P_e within a factor 1.5)",
            "confirmed": paper_l is not None and 1 / 1.5 <= paper_l <= 1.5,
            "evidence": {"ratio_to_paper": paper_l},
        },
    ]


def write_report(design: Design, out, formats=FORMATS, progress=None, command: str = "") -> dict:
    """Compute everything and write the report files into ``out``.

    Returns the results dict (as written to ``results.json``).
    """
    from acm_design.report_text import build_document

    out = prepare_out(out)
    wall = time.perf_counter()
    results, runs = compute_results(design, progress)
    say = progress or (lambda _m: None)
    say("drawing figures")
    figures = draw_figures(out, results, runs, design)
    results["figures"] = [p.name for p in figures.values()]
    results["run"] = run_section(command, runs, time.perf_counter() - wall)
    doc = build_document(results, figures)
    if "md" in formats:
        (out / "design-report.md").write_text(doc.to_markdown(), encoding="utf-8")
    if "html" in formats:
        (out / "design-report.html").write_text(doc.to_html(), encoding="utf-8")
    (out / "results.json").write_text(
        json.dumps(results, indent=2, sort_keys=True) + "\n", encoding="utf-8"
    )
    results["run"]["total_s"] = time.perf_counter() - wall
    return results


def draw_figures(out: Path, results: dict, runs: dict, design: Design) -> dict:
    """All PNGs of the report; returns {key: path}."""
    a = runs["analysis"]
    by = runs["results"]
    f = {
        "poles": plots.pole_map(a.poles.poles, out / "poles.png"),
        "bode": plots.bode_compensator(design.gains, out / "bode-compensator.png"),
        "fig1": plots.time_series(
            by["ACM/L"],
            "e",
            out / "fig1-acm-l-joint-errors.png",
            "Fig. 1: position errors for ACM/L [deg]",
            "position error e [deg]",
            "joint {i}",
            degrees=True,
        ),
        "fig2": plots.time_series(
            by["CTM/L"],
            "e",
            out / "fig2-ctm-l-joint-errors.png",
            "Fig. 2: position errors for CTM/L [deg]",
            "position error e [deg]",
            "joint {i}",
            degrees=True,
        ),
        "fig3": plots.time_series(
            by["ACM/L"],
            "theta_hat",
            out / "fig3-acm-l-estimates.png",
            "Fig. 3: parameter estimates for ACM/L",
            "estimate [-]",
            "theta_hat_{i}",
        ),
        "hand": plots.hand_errors_all(list(by.values()), out / "hand-errors-all.png"),
        "torques": plots.torque_bars(results["simulation"]["rows"], out / "torques.png"),
        "delay": plots.delay_modes(runs["delay"], out / "delay-modes.png"),
    }
    chk = runs["checks"].get("ACM/L", {}).get("_check")
    if chk is not None:
        f["theorem"] = plots.theorem_envelopes(chk, out / "theorem-2-1-acm-l.png", "ACM/L")
    return f


def run_section(command: str, runs: dict, wall: float) -> dict:
    """Date, command, versions, timings and cache use (changes from run to run)."""
    import casadi
    import control
    import matplotlib
    import scipy

    from acm_design import __version__

    art = runs["artifact"]
    return {
        "date": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
        "command": command,
        "versions": {
            "acm-design": __version__,
            "python": platform.python_version(),
            "casadi": casadi.__version__,
            "control": control.__version__,
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "matplotlib": matplotlib.__version__,
        },
        "platform": platform.platform(),
        "timings": {k: round(v, 3) for k, v in runs["timings"].items()},
        "cache": {
            "compiled": art.compiled,
            "built_now": art.built,
            "library": art.library.name if art.library else None,
        },
        "wall_s": round(wall, 3),
    }
