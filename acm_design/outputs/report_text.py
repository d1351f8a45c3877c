"""The design report's sections, laid out from ``results.json`` data.

Every number in a table is formatted by :func:`num` from a value that is in
the results dict, so the Markdown and ``results.json`` agree by construction
(the tests check it cell by cell).
"""

from __future__ import annotations

from acm_design.outputs.document import Document
from acm_design.outputs.joint_scaling import joint_scaling_section
from acm_design.outputs.mujoco_check import mujoco_section
from acm_design.outputs.realism_study import realism_section
from acm_design.outputs.report_arm import arm_name, hand_text, is_paper_arm, joints_text
from acm_design.outputs.report_fidelity import (
    delay_section,
    fit_sentence,
    interpretation_section,
    tightest_section,
)
from acm_design.outputs.report_format import (
    env_text,
    num,
    proposed_baseline,
    rows_by_run,
    run_status,
    vec,
)
from acm_design.outputs.report_studies import (
    baselines_section,
    headline_yours,
    implementation_section,
    robustness_section,
    sensitivity_section,
    table_yours,
)
from acm_design.studies.claims import claim

TITLE = "Design report: adaptive robust control of the {arm}"


def build_document(r: dict, figures: dict) -> Document:
    """The whole report as a :class:`~acm_design.outputs.document.Document`."""
    mine = "" if _papers(r) else ", your design"
    title = TITLE.format(arm=arm_name(r))
    doc = Document(f"{title} ({r['roles']['proposed']} vs {r['roles']['baseline']}{mine})")
    _summary(doc, r)
    _model(doc, r)
    _design(doc, r, figures)
    _guarantees(doc, r, figures)
    _simulations(doc, r, figures)
    baselines_section(doc, r, figures)
    if r.get("joint_scaling"):  # the paper's "independent of the number of joints"
        joint_scaling_section(doc, r["joint_scaling"])
    implementation_section(doc, r, figures)
    if r.get("second_engine"):  # the exported controller around MuJoCo
        mujoco_section(doc, r["second_engine"])
    if r.get("realism"):  # what actuators and sensors do to the design
        realism_section(doc, r["realism"], r.get("realism_urdf"))
    robustness_section(doc, r, figures)
    sensitivity_section(doc, r)
    if r.get("interpretations"):  # the paper's design: which reading of the paper fits
        interpretation_section(doc, r, figures)
        delay_section(doc, r, figures)
    tightest_section(doc, r)
    _deviations(doc, r)
    _reproducibility(doc, r)
    return doc


def _papers(r) -> bool:
    """The experiments file's own design (False: the user's, shown beside the paper's design)."""
    return r["design"].get("is_papers_design", True)


def _api(env) -> bool:
    """The report was made by a Python call (its ``command`` is the call)."""
    return env["command"].startswith("acm_design.")


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def _summary(doc, r):
    a, d = r["analysis"], r["design"]
    doc.heading("Summary")
    g = d["gains"]
    doc.paragraph(
        ("Designed" if _papers(r) else "Your design")
        + f": the adaptive control method (ACM) of Sections 2-3 for {joints_text(r, a)} -- "
        "nonlinear feedback (3.7) with the nominal model, the linear compensator (3.9) "
        f"with filter (3.11) (Kp = {g['Kp']}, Kv = {g['Kv']}, alpha = {g['filter_pole (alpha)']}, "
        f"beta = {g['beta']}, gamma = {g['gamma']}) and the adaptive robust control (2.6)-(2.10) "
        f"(design set {d['adaptive']['design set']}: eps = {d['adaptive']['eps']}, "
        f"lambda = {d['adaptive']['leakage (lambda)']}, L = {d['adaptive']['L']}). It is compared with "
        f"its baseline {r['roles']['baseline']} in the {len(r['roles']['environments'])} environments of "
        f"Table 1, and with every method of the experiments file in **Baselines**."
    )
    doc.table(
        ["check", "verdict", "detail"],
        [
            [c["ref"] + ": " + c["statement"], _verdict(c["passed"]), c["detail"]]
            for c in a["checks"]
        ],
        caption="Assumption and remark checks",
    )
    rows = rows_by_run(r)
    p, b = proposed_baseline(r)
    if not _papers(r):
        headline_yours(doc, r)
        return
    body = []
    for env, ratio in r["simulation"]["ratio"].items():
        ours, theirs = rows[(p, env)], rows[(b, env)]
        body.append(
            [
                f"{env} ({env_text(r, env)})",
                num(ours["max_pe"]),
                num(ours["paper_max_pe"]),
                num(theirs["max_pe"]),
                num(theirs["paper_max_pe"]),
                num(ratio),
            ]
        )
    doc.table(
        ["environment", f"{p} max P_e [mm]", "paper", f"{b} max P_e [mm]", "paper", f"{p}/{b}"],
        body,
        caption="Headline: maximum hand position error, ours beside the paper's Table 2",
    )
    confirmed = [c for c in r["claims"] if c["confirmed"]]
    doc.paragraph(
        f"Of the paper's claims checked, {len(confirmed)} of {len(r['claims'])} are "
        "confirmed by this reproduction (see **Assumptions and deviations**)."
    )


def _model(doc, r):
    m = r["model"]
    doc.heading("Model")
    if m.get("urdf"):
        doc.paragraph(
            f"Arm from `{m['file']}`: {m['description']}; URDF: {m['source'].get('urdf', '')} "
            f"(driven joints: {m['source'].get('joints', '')}); fixed and locked joints merged "
            "into their parent body, gravity -9.81 m/s² along the base's z."
        )
    else:
        doc.paragraph(
            f"Parameters from `{m.get('path', 'models/' + m['file'])}`: "
            f"{m['source'].get('inertial', '')}; "
            f"kinematics: {m['source'].get('kinematics', '')}; motors: "
            f"{m['source'].get('motor', '')}."
        )
    doc.bullets(
        [
            f"True arm: {m['variants']['true']}.",
            f"With payload (unknown to the designer, D_p and N_p of (3.2)): {m['variants']['payload']}.",
            f"Nominal model known to the designer (D_o, N_o): {m['variants']['nominal']}.",
            f"Rounding rule: {m['rounding']['digits']} {m['rounding']['rule']}; geometry and gear ratios "
            "are not rounded.",
            "Armature: reflected motor inertia Jm G^2 on the diagonal of D "
            f"({'on' if m['armature'] else 'off'}). Friction: {_friction_text(r['simulation'])}.",
            hand_text(r),
        ]
    )
    doc.table(
        ["quantity", "value", "attained at q [deg]"],
        [["max ‖D⁻¹ΔD‖ (Assumption 3.1)", num(m["max_DinvdD"]), vec(m["max_DinvdD_q_deg"])]],
        caption="Largest relative inertia uncertainty over the search box (payload + rounding)",
    )


def _design(doc, r, figures):
    a = r["analysis"]
    doc.heading("Design")
    doc.paragraph("Error system (3.16)-(3.17) with x = [e, edot, x_f]. Poles of A:")
    doc.table(
        ["#", "Re", "Im"],
        [[str(i + 1), num(p[0]), num(p[1])] for i, p in enumerate(a["poles"]["values"])],
        caption="The 9 poles of A (Assumption 2.1)",
    )
    doc.figure(figures["poles"], "Pole map of A (3.17).")
    t31 = a["theorem_3_1"]
    doc.paragraph(
        "Theorem 3.1: the gains are of the form Kv = 2 Lambda, Kp = Lambda^2 "
        f"({'yes' if t31 else 'no'}); A is Hurwitz with stability margin "
        f"{num(a['poles']['max_real'])} 1/s."
    )
    ly = a["lyapunov"]
    doc.table(
        ["quantity", "value"],
        [
            ["lambda_m(P)", num(ly["lambda_min_P"])],
            ["lambda_M(P)", num(ly["lambda_max_P"])],
            ["lambda_m(P^-1 Q)", num(ly["lambda_min_PinvQ"])],
            ["residual ‖AᵀP + PA + Q‖", num(ly["residual"])],
        ],
        caption=f"Lyapunov equation (2.5) with Q = {_q_text(r)}"
        + (" (the paper does not state Q)" if _papers(r) else ""),
    )
    r4 = a["remark_3_4"]
    doc.table(
        ["gain", "value (joint 1, all gains diagonal)"],
        [
            ["K1 = Kv + gamma I", num(r4["K1"][0][0])],
            ["K2 = Kp + beta gamma Kv", num(r4["K2"][0][0])],
            ["K3 = beta gamma (Kp - alpha Kv)", num(r4["K3"][0][0])],
            ["PID limit (alpha = 0): K_D", num(r4["pid_limit"]["K_D"][0][0])],
            ["PID limit: K_P", num(r4["pid_limit"]["K_P"][0][0])],
            ["PID limit: K_I", num(r4["pid_limit"]["K_I"][0][0])],
            ["PD limit (gamma = 0): K_D", num(r4["pd_limit"]["K_D"][0][0])],
            ["PD limit: K_P", num(r4["pd_limit"]["K_P"][0][0])],
            ["max relative error, frequency responses", num(r4["max_relative_error"])],
        ],
        caption="Remark 3.4: the compensator as K1 s + K2 + K3/(s + alpha) (3.22)-(3.23)",
    )
    doc.figure(
        figures["bode"],
        "Remark 3.4: compensator built from (3.9), (3.11) and the form "
        "(3.23) coincide; PD and PID limits for comparison.",
    )
    r5 = a["remark_3_5"]
    if r5:
        doc.paragraph(
            "Remark 3.5: with alpha = 0 and beta = 1, det(sI - A) equals prod_i (s^2 + kv_i s + kp_i)"
            f"(s + gamma): {'confirmed' if r5['holds'] else 'NOT confirmed'} (largest relative "
            f"coefficient error {num(r5['coefficient_error'])}, pole error {num(r5['pole_error'])})."
        )


def _guarantees(doc, r, figures):
    """The *Guarantees* section: the uncertainty and Theorem 2.1 constants, checked along the runs."""
    b = r["analysis"]["theorem_2_1"]
    doc.heading("Guarantees")
    if (r["simulation"].get("friction") or {}).get("mode", "none") != "none":
        doc.paragraph(
            "**Note:** the true arm of these simulations has joint friction, which the uncertainty "
            "constants below (of the model (3.1)) leave out: the envelopes are checked along the runs, "
            "but Theorem 2.1 does not cover that arm."
        )
    _uncertainty_table(doc, r)
    doc.table(
        ["constant", "value"],
        [[k, num(b[k])] for k in ("l_min", "l_max", "mu", "eps_bar", "d0", "d1", "d2")],
        caption="Theorem 2.1 constants (2.11)-(2.16)",
    )
    doc.paragraph(
        "The simplified bounds (2.19)-(2.20) apply only when lambda_m(P^-1 Q) >= lambda: "
        + (
            "they do here."
            if b["simplified"]
            else "not here, so the general (2.12)-(2.16) are used."
        )
    )
    _theorem_check_table(doc, r, figures)


def _uncertainty_table(doc, r):
    """The constants of Assumptions 3.1-3.2 and Lemmas 3.1-3.2, where their worst cases lie."""
    u = r["analysis"]["uncertainty"]
    box = r["analysis"]["design"]["box_deg"]
    doc.paragraph(
        "Uncertainty constants of Assumptions 3.1-3.2 and Lemmas 3.1-3.2 for the analysed environment "
        f"({r['analysis']['design']['true_model']} vs {r['analysis']['design']['nominal_model']}), "
        f"worst cases over the joint box {box} deg (dense sampling, then IPOPT). q1 does not enter D "
        "or N, so the searches run over q2 and q3."
    )
    labels = [
        ("c = 1 - max ‖D⁻¹ΔD‖", "c", "DinvdD"),
        ("b1 = min ‖D⁻¹‖", "b1", "Dinv_min"),
        ("b2 = max ‖D⁻¹‖", "b2", "Dinv_max"),
        ("b3 (Coriolis part)", "b3", "b3"),
        ("b4 (gravity part)", "b4", "b4"),
        ("min 1 + lambda_m(sym E) (Lemma 3.1)", "lemma_3_1_min", "lemma_3_1"),
    ]
    doc.table(
        ["constant", "value", "attained at q [deg]"],
        [[label, num(u[key]), vec(u["worst"][w]["q_deg"])] for label, key, w in labels]
        + [["theta (Lemma 3.2)", vec(u["theta"]), "-"]],
        caption="Uncertainty constants",
    )


def _theorem_check_table(doc, r, figures):
    """The simulated error state and parameter error against the envelopes of Theorem 2.1."""
    rows = []
    for name, c in r["theorem_check"].items():
        rows.append(
            [
                name,
                _verdict(c["holds"]),
                num(c.get("max_x_norm")),
                num(c.get("d1")),
                num(c.get("max_theta_error")),
                num(c.get("d2")),
                num(c.get("conservatism")),
            ]
        )
    doc.table(
        ["experiment", "inside (2.17)-(2.18)", "max ‖x‖", "d1", "max ‖θ̃‖", "d2", "d1 / max ‖x‖"],
        rows,
        caption="Simulated error state and parameter error against Theorem 2.1",
    )
    p_run = f"{r['roles']['proposed']}/{r['roles']['payload_env']}"
    if r["theorem_check"].get(p_run, {}).get("why"):  # far above the error: why, in a sentence
        doc.paragraph(r["theorem_check"][p_run]["why"] + ".")
    if "theorem" in figures:
        doc.figure(
            figures["theorem"], f"{p_run}: simulated norms against the envelopes (2.17)-(2.18)."
        )


def _simulations(doc, r, figures):
    """The *Simulations* section: Table 2, Figs. 1-3, the torques and the delay interpretations."""
    s = r["simulation"]
    doc.heading("Simulations")
    doc.paragraph(
        f"True arm of each environment driven by the controller with the nominal model; {s['integrator']}, "
        f"h = {s['step']} s, horizon {s['horizon']} s; computational delay {s['delay_seconds']} s in the "
        f"D environments, delay mode `{s['delay_mode']}`; {_friction_text(s)}."
    )
    if not _papers(r):
        table_yours(doc, r)
    _table_2(doc, r)
    _run_figures(doc, r, figures)
    _torque_table(doc, r, figures)
    _delay_table(doc, r, figures)


def _table_2(doc, r):
    """Table 2 reproduced: every experiment's errors beside the paper's (the paper's design only)."""
    body = []
    for row in r["simulation"]["rows"] if _papers(r) else []:
        if row["max_pe"] is None:
            body.append([row["experiment"], row["status"], "-", "-", "-", "-", "-", "-", "-", "-"])
            continue
        body.append(
            [row["experiment"]]
            + [
                num(row[k])
                for k in (
                    "max_pe",
                    "paper_max_pe",
                    "ratio_max_pe",
                    "pe_1",
                    "paper_pe_1",
                    "ratio_pe_1",
                    "pe_2",
                    "paper_pe_2",
                    "ratio_pe_2",
                )
            ]
        )
    if body:
        doc.table(
            [
                "experiment",
                "max P_e",
                "paper",
                "ratio",
                "P_e(1)",
                "paper",
                "ratio",
                "P_e(2)",
                "paper",
                "ratio",
            ],
            body,
            caption="Table 2 reproduced: position errors of the hand [mm]",
        )


def _run_figures(doc, r, figures):
    """Figs. 1-3 of the payload environment's runs and the hand error of every experiment."""
    p, b = proposed_baseline(r)
    env = r["roles"]["payload_env"]
    doc.figure(
        figures["fig1"],
        f"Fig. 1{' reproduced' if _papers(r) else ', your design'}: position errors of the joints for {p}/{env} [deg].",
    )
    doc.figure(
        figures["fig2"],
        f"Fig. 2{' reproduced' if _papers(r) else ', your design'}: position errors of the joints for {b}/{env} [deg].",
    )
    if "fig3" in figures:
        doc.figure(
            figures["fig3"],
            f"Fig. 3{' reproduced' if _papers(r) else ', your design'}: parameter estimates theta_hat(t) for {p}/{env}.",
        )
    payload_envs = [e for e, f in r["roles"]["environments"].items() if f["payload"]]
    doc.figure(
        figures["hand"],
        f"Hand position error P_e(t) of all {len(r['simulation']['rows'])} experiments (the payload environments "
        f"{', '.join(payload_envs)} nearly coincide).",
    )


def _torque_table(doc, r, figures):
    """Peak and RMS torques per joint of the proposed method and its baseline, per environment."""
    p, b = proposed_baseline(r)
    rows = rows_by_run(r)
    torque = []
    for env in r["simulation"]["ratio"]:
        a, c = rows[(p, env)], rows[(b, env)]
        if "tau_max" in a and "tau_max" in c:
            torque.append(
                [
                    env,
                    vec(a["tau_max"]),
                    vec(c["tau_max"]),
                    vec(a["tau_rms"]),
                    vec(c["tau_rms"]),
                ]
            )
    doc.table(
        ["environment", f"{p} peak |τᵢ| [N m]", f"{b} peak |τᵢ|", f"{p} RMS tau", f"{b} RMS tau"],
        torque,
        caption=f"Torques per joint, {p} vs {b}",
    )
    doc.figure(figures["torques"], f"Peak and RMS torques per joint: {p} (solid) vs {b} (light).")


def _delay_table(doc, r, figures):
    """The delay environment's runs under each delay interpretation, and what each one delays."""
    delay = []
    for mode, runs in r["delay_modes"].items():
        for name, f in runs.items():
            delay.append(
                [f"{name}, {mode}", run_status(f), num(f["max_pe"]), num(f["pe_1"]), num(f["pe_2"])]
            )
    doc.table(
        ["experiment, delay mode", "status", "max P_e", "P_e(1)", "P_e(2)"],
        delay,
        caption="Delay interpretations side by side (the paper does not say what is delayed)",
    )
    T = num(r["simulation"]["delay_seconds"])
    doc.paragraph(
        f"`none`: no delay. `model`: the model terms N_o, D_o of (3.7) use the state {T} s old while "
        f"the compensator and the adaptive law act at once. `loop`: the whole torque reaches the arm "
        f"{T} s late. `sampled`: sampled-data control, the controller evaluated every {T} s from the sampled state with its torque held (zero-order hold). All are solved exactly on the integration grid (method of steps)."
    )
    doc.figure(
        figures["delay"],
        f"Hand error of the {r['roles']['delay_env']} environment under each delay interpretation.",
    )


def _q_text(r) -> str:
    q = r["design"]["adaptive"]["Q"]
    return "I" if q == "1 I" else q


def _friction_text(s) -> str:
    f = s.get("friction") or {"mode": "none"}
    if f["mode"] == "none":
        return "no joint friction in the true arm (the paper's model (3.1))"
    vs = f" with smooth sign tanh(qdot / {num(f['v_s'])} rad/s)" if f.get("v_s") else ""
    return (
        f"joint friction `{f['mode']}` in the true arm{vs} (the model file's `[friction]` values; "
        "the controllers' nominal model has none)"
    )


def _deviations(doc, r):

    doc.heading("Assumptions and deviations")
    rows = rows_by_run(r)
    s, m = r["simulation"], r["model"]
    doc.bullets(
        [
            (
                "Parameter set: roboticstoolbox-python's Puma560 (Armstrong, Khatib & Burdick 1986 "
                "via Corke & Armstrong-Helouvry 1994); the paper cites [17], [18], whose exact "
                "numbers it does not print."
                if is_paper_arm(r)
                else f"Arm: {r['model']['description']} (`{r['model']['file']}`), not the paper's "
                "PUMA 560: every number here is of this arm."
            ),
            f"Q of the Lyapunov equation (2.5) is not stated in the paper: Q = {_q_text(r)}.",
            f"Delay model: `{s['delay_mode']}` in Table 2 (other interpretations in **Simulations**).",
            f"Rounding rule: {m['rounding']['digits']} significant digits kept (the paper's phrase is "
            "ambiguous: 'rounding off in its second significant digit' may also mean keeping one).",
            f"Armature inertia Jm G^2 {'included' if m['armature'] else 'excluded'}; "
            + hand_text(r)[0].lower()
            + hand_text(r)[1:],
            f"Integration: {s['integrator']}, h = {s['step']} s "
            + (
                "(halving h changes Table 2 by < 0.1 %)."
                if _papers(r)
                else "(for the paper's design halving h changes Table 2 by < 0.1 %; not checked for yours: `acm-design simulate --step`)."
            ),
            f"Friction: {_friction_text(s)}.",
            *([fit_sentence(r)] if r.get("interpretations") else []),
        ]
    )
    names = list(r["what_if"][0]["runs"]) if r["what_if"] else []
    body = []
    for w in r["what_if"]:
        body.append(
            [f"digits {w['digits']}, armature {'on' if w['armature'] else 'off'}"]
            + [num(w["runs"][n]["max_pe"]) for n in names]
        )
    if not _papers(r):
        doc.table(
            ["model choice", *names],
            body,
            caption="What-if: max P_e [mm] of your design under the model choices the paper "
            "leaves open",
        )
        return  # the claims and the differences below are about the paper's design
    body.append(
        ["paper (Table 2)"] + [num(rows[tuple(n.split("/"))]["paper_max_pe"]) for n in names]
    )
    doc.table(
        ["model choice", *names],
        body,
        caption="What-if: max P_e [mm] under the model choices the paper leaves open",
    )
    doc.table(
        ["claim of the paper", "confirmed here"],
        [[c["claim"], "yes" if c["confirmed"] else "no"] for c in r["claims"]],
        caption="The paper's claims against this reproduction",
    )
    growth = claim(r, "delay_growth")["evidence"]["growth"]
    p, b = proposed_baseline(r)
    rp, lp = r["roles"]["rounded_env"], r["roles"]["payload_env"]
    doc.paragraph(
        f"Differences, plainly: with these parameters the rounding to {m['rounding']['digits']} digits is a much smaller "
        f"uncertainty than the paper's ({b}/{rp} max P_e {num(rows[(b, rp)]['max_pe'])} mm vs "
        f"{num(rows[(b, rp)]['paper_max_pe'])} mm); the payload case reproduces {p}'s magnitude "
        f"({p}/{lp} ratio {num(rows[(p, lp)]['ratio_max_pe'])}) while {b}/{lp} is "
        f"{num(rows[(b, lp)]['ratio_max_pe'])} of the paper's. Under the `{s['delay_mode']}` delay {p}'s maximum "
        f"error grows by {', '.join(f'{k}: {num(v)}x' for k, v in growth.items())} "
        "rather than the paper's 2-3 times."
    )


def _search(r) -> str:
    """The uncertainty search's size: its samples, its box's dimension, the IPOPT starts."""
    s, searched = r["design"]["settings"], r["analysis"]["design"]["searched_joints"]
    return (
        f"{s['search_samples']} samples of the {len(searched)}-D box, IPOPT from the "
        f"{s['refine_starts']} best of each worst case"
    )


def _reproducibility(doc, r):
    env = r["environment"]
    art = env["artifact"]
    doc.heading("Reproducibility")
    doc.bullets(
        [
            ("Made through the Python API: " if _api(env) else "Command: ") + f"`{env['command']}`",
            "Files: "
            + ", ".join(f"{kind} `{path}`" for kind, path in r["design"]["input_files"].items()),
            f"Platform: {env['platform']}",
            "Versions: " + ", ".join(f"{k} {v}" for k, v in env["versions"].items()),
            "Closed loop: "
            + (
                f"compiled C, `{art['library']}`."
                if art["compiled"]
                else "CasADi's virtual machine (no C compiler found)."
            ),
            "Every number of this report is in `results.json` (schema in `acm_design/outputs/report.py`). "
            "The date, the timings and whether the compiled library was built in this run are in "
            "`run.json` beside it, which changes with every run and is meant to stay out of version "
            "control (the report folder's `.gitignore`). Its `timings` give each phase of the "
            "computation and its `analysis_stages` each stage of the design analysis, as "
            "`acm-design analyze` prints them: the error system, the Lyapunov equation, the "
            "search box, the uncertainty constants' global sampling and their refinement "
            f"({_search(r)}; each worst case apart) and Theorem 2.1's constants.",
            "Two runs of the same command on the same machine give byte-identical `results.json`, "
            "Markdown, HTML and figures. On another machine (other BLAS, compiler) the numbers agree "
            "to about 1e-6 relative, and the round-off diagnostics (Lyapunov residual, Remark 3.4/3.5 "
            "errors) differ but stay below their tolerances. The time at which a diverging run "
            "leaves the limits amplifies a last-bit difference (round-off grows exponentially "
            "until then)"
            + (
                "; so does P_e late in the run of the tightened design, whose robust term chatters "
                "from ~0.85 s (both measured with an FMA build: ~2 % and ~2e-4 relative)"
                if _papers(r)
                else ""
            )
            + "; and so do the actuator-and-sensor runs with every setting on, which chatter "
            "between their torque limits (max P_e ~1e-6 relative, the samples limited ~0.1 %, "
            "the margin of x ~1 %).",
        ]
    )
