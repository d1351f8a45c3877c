"""report.py: the end-to-end report, its tables against results.json cell by cell, the
committed copy (to a tolerance across machines), determinism and output safety."""

from __future__ import annotations

import copy
import json
import math
import os
import re
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from conftest import another_machine

import acm_design.outputs.report as report_mod
from acm_design.analysis.design import load_design
from acm_design.cli import main
from acm_design.errors import InputError
from acm_design.outputs import plots
from acm_design.outputs.report_format import env_text, num
from acm_design.outputs.report_format import vec as _vec
from acm_design.outputs.report_text import build_document
from acm_design.simulation.codegen import STORE
from acm_design.simulation.experiments import Roles
from acm_design.simulation.simulate import Simulator
from acm_design.simulation.toolchain import compiler_flags, find_compiler
from acm_design.simulation.verdict import AMPLIFICATION_LIMIT
from acm_design.studies.report_results import report_jobs

ROOT = Path(__file__).parents[1]
SECTIONS = [
    "Summary",
    "Model",
    "Design",
    "Guarantees",
    "Simulations",
    "Baselines",
    "Independent of the number of joints?",
    "Implementation",
    "In a second physics engine",
    "Actuators and sensors",
    "Robustness",
    "Sensitivity",
    "Which interpretation fits",
    "The delay claim over T",
    "The tightest guarantee",
    "Assumptions and deviations",
    "Reproducibility",
]


_COMPUTED = {}  # what the `report` fixture's run computed, reused by `computed`


@pytest.fixture(scope="module")
def native_artifacts():
    """Every compiled artifact the report uses (report_jobs), built as another machine's (an
    FMA build, conftest.another_machine) -- first, so that the report fixture below only
    computes, and compiles nothing on demand if report_jobs names everything it runs."""
    with another_machine():
        sim = Simulator()
        jobs = report_jobs(sim, Roles.of(sim.suite), papers=True)
        STORE.prefetch(jobs, sim.toolchain)  # the compilers in the background, as the report's
        built = [STORE.load(key, build, sim.toolchain) for key, build in jobs]
        flags = codegen_flags()
    return built, flags


def codegen_flags():
    return compiler_flags()


def test_the_report_s_artifacts_build_for_another_cpu(native_artifacts):
    built, flags = native_artifacts
    if not built[0].compiled and find_compiler() is None:
        pytest.skip("no C compiler: the report runs on CasADi's VM")
    assert "-march=native" in flags
    assert built and all(a.compiled for a in built), [a for a in built if not a.compiled]
    assert all(a.library.is_file() for a in built)


@pytest.fixture(scope="module")
def report(tmp_path_factory, native_artifacts):
    """The report as another machine computes it (conftest.another_machine: parameters and
    initial state perturbed by 1e-12, an FMA build), so that the golden comparison
    (test_committed_report_matches) is the test of "the same figures on any machine"."""
    out = tmp_path_factory.mktemp("report") / "report"  # created by the report itself
    original = report_mod.compute_results

    def keep(*args, **kwargs):
        results, runs = original(*args, **kwargs)
        _COMPUTED["paper"] = (copy.deepcopy(results), runs)
        return results, runs

    report_mod.compute_results = keep
    try:
        with another_machine():
            assert main(["report", "--out", str(out)]) == 0
    finally:
        report_mod.compute_results = original
    return out


@pytest.fixture(scope="module")
def results(report):
    return json.loads((report / "results.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def md(report):
    return (report / "design-report.md").read_text(encoding="utf-8")


def flatten(obj, numbers, strings):
    if isinstance(obj, dict):
        for v in obj.values():
            flatten(v, numbers, strings)
    elif isinstance(obj, list):
        for v in obj:
            flatten(v, numbers, strings)
    elif isinstance(obj, bool):
        pass
    elif isinstance(obj, (int, float)):
        numbers.add(f"{obj:.4g}")
    elif isinstance(obj, str):
        strings.append(obj)


def markdown_tables(text):
    """Every Markdown table: list of (caption, header, rows); caption is the *...* line above."""
    tables, current, caption = [], None, None
    for line in text.splitlines():
        if line.startswith("|"):
            cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line)[1:-1]]
            if current is None:
                current = (caption, cells, [])
                tables.append(current)
            elif not all(set(c) <= {"-"} for c in cells):
                current[2].append(cells)
        else:
            current = None
            if line.strip():
                m = re.fullmatch(r"\*(.+)\*", line.strip())
                caption = m.group(1) if m else None
    return tables


NUMBER = re.compile(r"(?<![\w.^])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def test_every_section_is_present(md):
    headings = re.findall(r"^## (.+)$", md, flags=re.M)
    assert headings == SECTIONS


def test_every_table_number_is_in_results_json(results, md):
    numbers, strings = set(), []
    flatten(results, numbers, strings)
    text_tokens = {tok for s in strings for tok in NUMBER.findall(s)}
    tables = markdown_tables(md)
    assert len(tables) >= 15
    checked = 0
    for _caption, header, rows in tables:
        for row in rows:
            assert len(row) == len(header), row
            for cell in row[1:]:  # the first column holds labels
                for token in NUMBER.findall(cell):
                    assert token in numbers or token in text_tokens, (token, cell, header)
                    checked += 1
    assert checked > 300


# ------------------------------------------------- table cells by (table, row, column)
def _column_keys(header):
    """Column names; a repeated name (``paper``, ``ratio``) becomes ``<group>/<name>``,
    the group being the last name that occurs once (``P_e(1)/paper``)."""
    keys, group = [], None
    for h in header:
        if header.count(h) == 1:
            group = h
            keys.append(h)
        else:
            keys.append(f"{group}/{h}")
    assert len(set(keys)) == len(keys), header
    return keys


def table_cells(md, caption):
    """{row label: {column: cell}} of the one table whose caption starts with ``caption``,
    and the row labels in order."""
    found = [t for t in markdown_tables(md) if t[0] and t[0].startswith(caption)]
    assert len(found) == 1, (caption, [t[0] for t in markdown_tables(md)])
    _, header, rows = found[0]
    keys = _column_keys(header)
    labels = [r[0] for r in rows]
    assert len(set(labels)) == len(labels), labels
    return {r[0]: dict(zip(keys[1:], r[1:], strict=True)) for r in rows}, labels


def _status(f):
    if f.get("verdict") == "marginal":
        return "marginal (at the edge of stability)"
    return "stable" if f["unstable_at"] is None else f"unstable at t = {num(f['unstable_at'])} s"


def expected_tables(r):
    """What each table must show, written from results.json independently of the layout code:
    {caption prefix: {row label: {column: text}}} (exactly these rows)."""
    a, m, s = r["analysis"], r["model"], r["simulation"]
    rows = {row["experiment"]: row for row in s["rows"]}
    u, ly, r4, b = a["uncertainty"], a["lyapunov"], a["remark_3_4"], a["theorem_2_1"]
    ex = {}
    ex["Assumption and remark checks"] = {
        f"{c['ref']}: {c['statement']}": {
            "verdict": "PASS" if c["passed"] else "FAIL",
            "detail": c["detail"],
        }
        for c in a["checks"]
    }
    ex["Headline"] = {
        f"{env} ({env_text(r, env)})": {
            "ACM max P_e [mm]": num(rows[f"ACM/{env}"]["max_pe"]),
            "ACM max P_e [mm]/paper": num(rows[f"ACM/{env}"]["paper_max_pe"]),
            "CTM max P_e [mm]": num(rows[f"CTM/{env}"]["max_pe"]),
            "CTM max P_e [mm]/paper": num(rows[f"CTM/{env}"]["paper_max_pe"]),
            "ACM/CTM": num(ratio),
        }
        for env, ratio in s["ratio"].items()
    }
    ex["Largest relative inertia uncertainty"] = {
        "max ‖D⁻¹ΔD‖ (Assumption 3.1)": {
            "value": num(m["max_DinvdD"]),
            "attained at q [deg]": _vec(m["max_DinvdD_q_deg"]),
        }
    }
    ex["The 9 poles of A"] = {
        str(i + 1): {"Re": num(p[0]), "Im": num(p[1])} for i, p in enumerate(a["poles"]["values"])
    }
    ex["Lyapunov equation (2.5)"] = {
        "lambda_m(P)": {"value": num(ly["lambda_min_P"])},
        "lambda_M(P)": {"value": num(ly["lambda_max_P"])},
        "lambda_m(P^-1 Q)": {"value": num(ly["lambda_min_PinvQ"])},
        "residual ‖AᵀP + PA + Q‖": {"value": num(ly["residual"])},
    }
    col = "value (joint 1, all gains diagonal)"
    ex["Remark 3.4"] = {
        "K1 = Kv + gamma I": {col: num(r4["K1"][0][0])},
        "K2 = Kp + beta gamma Kv": {col: num(r4["K2"][0][0])},
        "K3 = beta gamma (Kp - alpha Kv)": {col: num(r4["K3"][0][0])},
        "PID limit (alpha = 0): K_D": {col: num(r4["pid_limit"]["K_D"][0][0])},
        "PID limit: K_P": {col: num(r4["pid_limit"]["K_P"][0][0])},
        "PID limit: K_I": {col: num(r4["pid_limit"]["K_I"][0][0])},
        "PD limit (gamma = 0): K_D": {col: num(r4["pd_limit"]["K_D"][0][0])},
        "PD limit: K_P": {col: num(r4["pd_limit"]["K_P"][0][0])},
        "max relative error, frequency responses": {col: num(r4["max_relative_error"])},
    }

    def const(key, worst):
        return {"value": num(u[key]), "attained at q [deg]": _vec(u["worst"][worst]["q_deg"])}

    ex["Uncertainty constants"] = {
        "c = 1 - max ‖D⁻¹ΔD‖": const("c", "DinvdD"),
        "b1 = min ‖D⁻¹‖": const("b1", "Dinv_min"),
        "b2 = max ‖D⁻¹‖": const("b2", "Dinv_max"),
        "b3 (Coriolis part)": const("b3", "b3"),
        "b4 (gravity part)": const("b4", "b4"),
        "min 1 + lambda_m(sym E) (Lemma 3.1)": const("lemma_3_1_min", "lemma_3_1"),
        "theta (Lemma 3.2)": {"value": _vec(u["theta"]), "attained at q [deg]": "-"},
    }
    ex["Theorem 2.1 constants"] = {
        k: {"value": num(b[k])} for k in ("l_min", "l_max", "mu", "eps_bar", "d0", "d1", "d2")
    }
    ex["Simulated error state"] = {
        name: {
            "inside (2.17)-(2.18)": "PASS" if c["holds"] else "FAIL",
            "max ‖x‖": num(c.get("max_x_norm")),
            "d1": num(c.get("d1")),
            "max ‖θ̃‖": num(c.get("max_theta_error")),
            "d2": num(c.get("d2")),
            "d1 / max ‖x‖": num(c.get("conservatism")),
        }
        for name, c in r["theorem_check"].items()
    }
    table2 = {}
    for name, row in rows.items():
        cells = {}
        for key, head in (("max_pe", "max P_e"), ("pe_1", "P_e(1)"), ("pe_2", "P_e(2)")):
            cells[head] = num(row[key]) if row[key] is not None else "-"
            cells[f"{head}/paper"] = num(row[f"paper_{key}"]) if row[key] is not None else "-"
            cells[f"{head}/ratio"] = num(row[f"ratio_{key}"]) if row[key] is not None else "-"
        if row["max_pe"] is None:
            cells["max P_e"] = row["status"]
        table2[name] = cells
    ex["Table 2 reproduced"] = table2
    ex["Torques per joint"] = {
        env: {
            "ACM peak |τᵢ| [N m]": _vec(rows[f"ACM/{env}"]["tau_max"]),
            "CTM peak |τᵢ|": _vec(rows[f"CTM/{env}"]["tau_max"]),
            "ACM RMS tau": _vec(rows[f"ACM/{env}"]["tau_rms"]),
            "CTM RMS tau": _vec(rows[f"CTM/{env}"]["tau_rms"]),
        }
        for env in s["ratio"]
        if "tau_max" in rows[f"ACM/{env}"] and "tau_max" in rows[f"CTM/{env}"]
    }
    sweep = r["implementation"]["rate_sweep"]
    ex["Sampling-rate study"] = {
        method: {
            "continuous": num(m["continuous_max_pe"]),
            **{
                f"{num(run['rate_hz'])} Hz": (
                    run["verdict"]  # unstable or marginal
                    if run["max_pe"] is None
                    else f"{num(run['max_pe'])} (x{num(run['relative'])})"
                )
                for run in m["runs"]
            },
        }
        for method, m in sweep["methods"].items()
    }
    bl = r["baselines"]
    ex["Every method on every environment"] = {
        row["experiment"]: (
            {"max P_e [mm]": row["status"]}
            if row["max_pe"] is None
            else {
                "max P_e [mm]": num(row["max_pe"]),
                "/ ACM's": num(bl["relative_max_pe"][row["method"]][row["environment"]]),
                "P_e(1)": num(row["pe_1"]),
                "P_e(2)": num(row["pe_2"]),
                "peak |τᵢ| [N m]": _vec(row["tau_max"]),
                "RMS τᵢ [N m]": _vec(row["tau_rms"]),
            }
        )
        for row in bl["rows"]
    }
    ex["Delay interpretations"] = {
        f"{name}, {mode}": {
            "status": _status(f),
            "max P_e": num(f["max_pe"]),
            "P_e(1)": num(f["pe_1"]),
            "P_e(2)": num(f["pe_2"]),
        }
        for mode, runs in r["delay_modes"].items()
        for name, f in runs.items()
    }
    ex["Table 2's ACM rows for the three design sets"] = {
        f"{exp} ({name})": {
            "eps": num(ds["eps"]),
            "lambda": num(ds["leakage"]),
            "L": num(ds["L"]),
            "status": _status(f),
            "max P_e": num(f["max_pe"]),
            "P_e(1)": num(f["pe_1"]),
            "P_e(2)": num(f["pe_2"]),
        }
        for name, ds in r["sensitivity"].items()
        for exp, f in ds["runs"].items()
    }
    what_if = {
        f"digits {w['digits']}, armature {'on' if w['armature'] else 'off'}": {
            n: num(w["runs"][n]["max_pe"]) for n in ("ACM/P", "CTM/P", "ACM/L", "CTM/L")
        }
        for w in r["what_if"]
    }
    what_if["paper (Table 2)"] = {
        n: num(rows[n]["paper_max_pe"]) for n in ("ACM/P", "CTM/P", "ACM/L", "CTM/L")
    }
    ex["What-if"] = what_if
    ex["The paper's claims"] = {
        c["claim"]: {"confirmed here": "yes" if c["confirmed"] else "no"} for c in r["claims"]
    }
    fit = r["interpretations"]
    d = fit["default"]
    short = {  # the claims in their order, in a few words
        "smaller_errors": "smaller errors",
        "torque": "no larger torque",
        "delay_growth": "delay x2-3",
        "delay_still_smaller": "smaller with delay",
        "magnitude": "Table 2 magnitude",
    }

    def held(ids):
        return ", ".join(short[k] for k in short if k in ids) or "none"

    ranked = {
        str(t["rank"]): {
            "interpretation": t["label"]
            + (" (this report's model)" if t["rank"] == d["rank"] else ""),
            "distance": num(t["distance"]),
            "unstable runs": str(len(t["unstable"])),
            "claims that hold (of 5)": held({k for k, v in t["claims"].items() if v}),
        }
        for t in fit["top"]
    }
    if d["rank"] > len(fit["top"]):  # the report's own runs and claims
        ranked[str(d["rank"])] = {
            "interpretation": d["label"] + " (this report's model)",
            "distance": num(d["distance"]),
            "unstable runs": str(sum(row["max_pe"] is None for row in r["simulation"]["rows"])),
            "claims that hold (of 5)": held({c["id"] for c in r["claims"] if c["confirmed"]}),
        }
    ex["Interpretations ranked"] = ranked
    ex["The closest interpretation found"] = {
        row["experiment"]: {
            **{
                head: num(row[k])
                for k, head in (("max_pe", "max P_e"), ("pe_1", "P_e(1)"), ("pe_2", "P_e(2)"))
            },
            **{
                f"{head}/paper": num(row[f"paper_{k}"])
                for k, head in (("max_pe", "max P_e"), ("pe_1", "P_e(1)"), ("pe_2", "P_e(2)"))
            },
        }
        for row in fit["best_rows"]
    }
    t = r["tightest_guarantee"]
    ex["Theorem 2.1 and the simulated"] = {
        label: {
            **{
                head: num(t[key].get(k))
                for k, head in (
                    ("d1", "d1"),
                    ("mu", "mu"),
                    ("d2", "d2"),
                    ("max_x_norm", "max ‖x‖"),
                    ("conservatism", "d1 / max ‖x‖"),
                    ("max_pe", "max P_e [mm]"),
                )
            },
            "status": t[key]["status"],
        }
        for key, label in (("before", "the design's Q"), ("after", "optimised Q"))
    }
    rows_rb = {}
    for method, m in r["robustness"]["methods"].items():
        q, env, ci = m["quantiles"]["max_pe"] or {}, m["envelope"], m["failure_ci95"]
        rows_rb[method] = {
            "failed": f"{m['failures']}/{m['samples']}",
            "P(failure) [95 % CI]": f"{num(m['failure_probability'])} [{num(ci[0])}, {num(ci[1])}]",
            "max P_e 50 %": num(q.get("50")),
            "95 %": num(q.get("95")),
            "99 %": num(q.get("99")),
            "worst": num(m["worst"]["max_pe"]),
            "Theorem 2.1 envelope held": "-"
            if env is None
            else f"{env['held']}/{env['checked']} ({env['violated_with_assumptions']} violated)",
        }
    ex["Monte Carlo robustness"] = rows_rb
    ds = r["delay_sweep"]
    ex[f"max P_e [mm] of the {ds['environment']} environment against the delay T"] = {
        f"{method}, {mode}": {
            f"T = {num(x['delay'])} s": x["verdict"]  # unstable or marginal
            if x["max_pe"] is None
            else f"{num(x['max_pe'])} (x{num(x['growth'])})"
            for x in runs
        }
        for method, m in ds["methods"].items()
        for mode, runs in m["modes"].items()
    }
    js = r["joint_scaling"]  # the default report: the counts only
    ex["Parameters estimated and controller states per arm"] = {
        a["arm"]: {
            "n": str(a["n"]),
            "bodies": str(a["bodies"]),
            "ACM estimated": str(a["methods"]["ACM"]["estimated"]),
            "SL estimated": str(a["methods"]["SL"]["estimated"]),
            "10 n": str(a["ten_per_link"]),
            "ACM states": str(a["methods"]["ACM"]["states"]),
            "PID states": str(a["methods"]["PID"]["states"]),
            "SL states": str(a["methods"]["SL"]["states"]),
        }
        for a in js["arms"]
    }

    def pe_cell(run):
        if run["max_pe"] is None:
            return run["status"]
        k, n = run["samples_limited"], run["samples"]
        return f"{run['max_pe']:.4g}" + (f" ({k} of {n} samples limited)" if k else "")

    def envelope_cell(env):
        if env["margin"] is None:
            return env["verdict"]
        return f"{env['verdict']} (x: {env['x_margin']:.4g}x, theta: {env['theta_margin']:.4g}x)"

    for realism in (r["realism"], r["realism_urdf"]):  # the paper's arm, then the UR5's
        if realism is None:  # the UR5's only with --realism-urdf
            continue
        proposed = realism["seeds"]["method"]
        ex[f"Maximum hand error with actuators and sensors ({realism['arm']})"] = {
            scenario: {
                **{f"{m} max P_e [mm]": pe_cell(run) for m, run in by_method.items()},
                f"{proposed} envelope": envelope_cell(by_method[proposed]["envelope"]),
            }
            for scenario, by_method in realism["runs"].items()
        }
    engine = r["second_engine"]  # the exported controller around MuJoCo (test extra)

    def agreement(x):  # round-off shown as such (outputs/mujoco_check.py), else a percentage
        return "round-off" if x < 1e-9 else f"{x:.2%}"

    ex["The exported controller in MuJoCo"] = {
        c["experiment"]: {
            "toolkit max P_e [mm]": f"{c['toolkit_max_pe']:.4g}",
            "MuJoCo max P_e [mm]": f"{c['mujoco_max_pe']:.4g}",
            "relative difference": agreement(c["agreement"]["max_pe"]),
            "within target": "yes" if c["within_target"] else "no",
            "D vs MuJoCo": agreement(c["agreement"]["inertia"]),
            "N vs MuJoCo": agreement(c["agreement"]["bias"]),
        }
        for c in engine["cases"]
    }
    return ex


def check_tables(md, r):
    """Every table of the report: its rows and each cell under its column."""
    expected = expected_tables(r)
    captions = [t[0] for t in markdown_tables(md)]
    assert all(any(c and c.startswith(p) for p in expected) for c in captions), captions
    for caption, want in expected.items():
        cells, labels = table_cells(md, caption)
        # results.json sorts its keys, so the order of dict-made rows is not compared
        assert sorted(labels) == sorted(want), (caption, labels)
        for label, columns in want.items():
            for column, text in columns.items():
                assert cells[label][column] == text, (caption, label, column)


def test_table_cells_are_the_right_results(results, md):
    check_tables(md, results)


def _fake_figures(r):
    keys = [
        "poles",
        "bode",
        "fig1",
        "fig2",
        "fig3",
        "hand",
        "torques",
        "baselines",
        "delay",
        "rates",
        "fit",
        "delay_sweep",
        "robustness",
        "theorem",
    ]
    return dict(zip(keys, (Path(n) for n in r["figures"]), strict=True))


def _swap_columns(doc, caption, i, j):
    for block in doc.blocks:
        if block[0] == "table" and block[3].startswith(caption):
            for row in block[2]:
                row[i], row[j] = row[j], row[i]
            return
    raise AssertionError(caption)


def _swap_rows(doc, caption, i, j, column):
    for block in doc.blocks:
        if block[0] == "table" and block[3].startswith(caption):
            rows = block[2]
            rows[i][column], rows[j][column] = rows[j][column], rows[i][column]
            return
    raise AssertionError(caption)


@pytest.mark.parametrize(
    "mutate",
    [
        lambda d: _swap_columns(d, "Table 2 reproduced", 4, 7),  # P_e(1) <-> P_e(2)
        lambda d: _swap_columns(d, "Table 2 reproduced", 2, 5),  # paper max P_e <-> paper P_e(1)
        lambda d: _swap_rows(d, "Lyapunov equation", 0, 1, 1),  # lambda_m(P) <-> lambda_M(P)
        lambda d: _swap_rows(d, "Theorem 2.1 constants", 5, 6, 1),  # d1 <-> d2
        lambda d: _swap_rows(d, "Uncertainty constants", 1, 2, 1),  # b1 <-> b2
        lambda d: _swap_columns(d, "Headline", 1, 3),  # ACM <-> CTM
        lambda d: _swap_columns(d, "Delay interpretations", 3, 4),
        lambda d: _swap_columns(d, "Table 2's ACM rows", 1, 2),  # eps <-> lambda
        lambda d: _swap_columns(d, "Torques per joint", 1, 2),
        lambda d: _swap_columns(d, "What-if", 1, 3),
    ],
    ids=[
        "table2-pe1-pe2",
        "table2-paper-columns",
        "lyapunov-min-max",
        "theorem-d1-d2",
        "uncertainty-b1-b2",
        "headline-acm-ctm",
        "delay-columns",
        "sensitivity-eps-lambda",
        "torques-acm-ctm",
        "what-if-columns",
    ],
)
def test_a_swapped_column_or_row_is_caught(results, mutate):
    doc = build_document(results, _fake_figures(results))
    check_tables(doc.to_markdown(), results)  # the unchanged layout passes
    mutate(doc)
    with pytest.raises(AssertionError):
        check_tables(doc.to_markdown(), results)


def test_pngs_are_valid_and_not_blank(report, results):
    import matplotlib.image as mpimg

    pngs = sorted(report.glob("*.png"))
    assert len(pngs) >= 9 and sorted(p.name for p in pngs) == sorted(results["figures"])
    for png in pngs:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = mpimg.imread(png)
        assert img.shape[0] > 200 and img.shape[1] > 300
        assert np.std(img[..., :3]) > 0.02, png.name  # not a blank canvas


def test_no_figure_of_the_report_has_overlapping_or_cut_off_texts(computed, tmp_path, monkeypatch):
    """Every figure of the report, as it is saved (each one drawn again from the report's runs
    and kept as saving it): the boxes of the rendered Text artists (titles, axis and tick
    labels, legends, annotations) overlap nowhere and none runs past the figure's edge."""
    from conftest import text_overlaps, texts_outside

    from acm_design.outputs.report_figures import draw_figures

    results, runs = computed
    kept, save = [], plots.save_figure

    def keep(fig, path, tight=True):
        kept.append((Path(path).name, fig))
        return save(fig, path, tight=tight)

    monkeypatch.setattr(plots, "save_figure", keep)
    drawn = draw_figures(tmp_path, copy.deepcopy(results).to_json(), runs, runs.simulator.design)
    assert sorted(name for name, _ in kept) == sorted(p.name for p in drawn.values())
    for name, fig in kept:
        assert text_overlaps(fig) == [], name
        assert texts_outside(fig) == [], name


def test_the_report_command_says_where_it_wrote_and_which_files_it_read(fast, capsys, tmp_path):
    """One line for the folder written (its files listed), one naming the experiments file,
    the arm and the reference; the report's Reproducibility section names them too."""
    out = tmp_path / "rep"
    assert main(["report", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    (written,) = [line for line in lines if line.startswith("written to ")]
    assert written.startswith(f"written to {out}/ (design-report.md, design-report.html, ")
    files = (
        "experiments models/paper_experiments.toml, arm models/puma560.toml, reference "
        "models/paper_trajectory.toml"
    )
    assert f"files: {files}" in lines
    md = (out / "design-report.md").read_text(encoding="utf-8")
    assert (
        "- Files: experiments `models/paper_experiments.toml`, arm `models/puma560.toml`, "
        "reference `models/paper_trajectory.toml`" in md.splitlines()
    )


class _Collector(HTMLParser):
    def __init__(self):
        super().__init__()
        self.imgs, self.refs, self.ids, self.tags = [], [], [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append(tag)
        if tag == "img":
            self.imgs.append(a.get("src", ""))
        for key in ("href", "src"):
            if key in a and tag != "img":
                self.refs.append(a[key])
        if "id" in a:
            self.ids.append(a["id"])


def test_html_is_self_contained(report):
    html = (report / "design-report.html").read_text(encoding="utf-8")
    parser = _Collector()
    parser.feed(html)
    parser.close()
    assert {"html", "head", "body", "table", "nav", "style"} <= set(parser.tags)
    assert "link" not in parser.tags and "script" not in parser.tags
    assert len(parser.imgs) == len(list(report.glob("*.png")))
    assert all(src.startswith("data:image/png;base64,") for src in parser.imgs)
    assert all(ref.startswith("#") for ref in parser.refs)  # only in-page links (the TOC)
    assert all(ref[1:] in parser.ids for ref in parser.refs)
    assert "url(" not in html


# ------------------------------------------- the committed report, to a tolerance
# A fresh run on another machine (other BLAS, compiler) differs from the committed
# results.json at ~1e-10 relative, so numbers are compared to RTOL.  A component that is
# zero in exact arithmetic (the imaginary part of a real pole, an off-diagonal gain, q1 of
# a worst case) carries round-off of eps times the size of its neighbours, so the absolute
# floor is ATOL times the largest magnitude in the same list (at least 1): far above
# round-off (2e-16) and below 1e-6 of the smallest real figure (P_e(2) of ACM/P, 4.4e-6 mm).
RTOL = 1e-6
ATOL = 1e-12
# Round-off diagnostics, by (parent key, key): their value is round-off itself and differs
# by tens of percent between machines; both must be below the bound the check itself uses
# (a number, or the name of the sibling key holding it).
ROUNDOFF = {
    ("lyapunov", "residual"): 1e-9,  # analysis: residual < 1e-9
    ("remark_3_4", "max_relative_error"): 1e-9,  # compensator.check_remark_3_4 tol
    ("remark_3_4", "gains_error"): 1e-9,
    ("remark_3_5", "coefficient_error"): 1e-9,  # compensator.check_remark_3_5 tol
    ("remark_3_5", "pole_error"): "pole_tolerance",  # multiple roots: max(tol, 10 eps^(1/m))
    ("optimization", "residual"): 1e-9,  # ||A^T P + P A + Q|| / ||Q|| at the optimised Q
    # the exported controller in MuJoCo against the toolkit (studies/mujoco_check.py):
    # max P_e within the target; the MJCF's D and N equal the toolkit's to round-off
    ("agreement", "max_pe"): 0.01,
    ("agreement", "inertia"): 1e-9,
    ("agreement", "bias"): 1e-9,
}
# Quantities a last-bit change moves far more than RTOL, by (parent key, key) -> rtol:
# the time a diverging run leaves the divergence limits (round-off grows exponentially
# until then; an FMA build moves it by ~2 %), and the tightened design's P_e at 2 s (its
# robust term chatters from ~0.85 s on; an FMA build of the same code moves P_e(2) by
# ~2e-4 relative).  Measured by running the same commit with -march=native.
SENSITIVE = {
    ("*", "unstable_at"): 0.05,
    ("*", "status"): 0.05,  # "unstable at t = 0.9685 s"
    ("after", "pe_2"): 2e-3,
    # every realism setting on (studies/realism_study.py): the loops chatter between their
    # torque limits, and a 1e-12 change of the initial state moves max P_e by ~1e-6, the
    # samples limited by ~0.1 % and the envelope margin of x by ~1 % (measured: the fresh
    # report of this test against the committed one); their verdicts (failed: limited on
    # over 74 % of the samples against the 10 % threshold) are far from their edges
    ("runs", "all"): 0.05,
    ("seeds", "max_pe"): 0.05,
}
# A number printed inside a text ("residual 2.32e-13, lambda_m(P) = 0.00407268") agrees to
# RTOL or one unit of its last printed digit; printed round-off (both below this) is bounded.
ROUNDOFF_IN_TEXT = 1e-9
# Sections left out across machines: the machine itself (versions, platform, library hash).
MACHINE_KEYS = ("environment", "run")
_TOKEN = re.compile(r"[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def _last_digit(token):
    mantissa, _, exp = token.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exp or 0) - decimals)


def _texts_agree(a, b, rtol=RTOL):
    if _TOKEN.split(a) != _TOKEN.split(b):
        return False
    ta, tb = _TOKEN.findall(a), _TOKEN.findall(b)
    if len(ta) != len(tb):
        return False
    for x, y in zip(ta, tb, strict=True):
        if x == y:
            continue
        if not any(c in x + y for c in ".eE"):  # integers in text: exact
            return False
        fx, fy = float(x), float(y)
        if abs(fx) < ROUNDOFF_IN_TEXT and abs(fy) < ROUNDOFF_IN_TEXT:
            continue
        unit = max(_last_digit(x), _last_digit(y))
        if abs(fx - fy) > max(rtol * max(abs(fx), abs(fy)), unit * (1 + 1e-9)):
            return False
    return True


def _is_number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)


# A judged run (acm_design.simulation.verdict) is "stable", "unstable" or "marginal": a flip
# between marginal and either verdict is what round-off may do at the edge of stability (the
# run's figures are then not compared); stable <-> unstable is a difference.  Its margin (the
# twin's amplification, chaotic when marginal) is a diagnostic: the verdict says on which side
# of the limit it is.  What a study derives from its verdicts (the slowest stable rate, the
# delay claim's sentence) is compared only where every verdict below it agrees.
VERDICT_DIAGNOSTICS = ("margin", "amplification")
# A committed stable or unstable run may come back marginal only if it was near the edge
# already (its amplification within three decades of the limit): a loop that contracts or
# diverges by itself measures 1-730, so a change that makes clear runs marginal is caught.
EDGE = 1e-3
JUDGED_RUN_IDS = ("delay", "rate_hz")  # what names a judged run in its study
DERIVED_FROM_VERDICTS = ("claim", "slowest_stable_hz", "slowest_within_tolerance_hz", "marginal_hz")


def _verdicts(obj):
    if isinstance(obj, dict):
        own = [obj["verdict"]] if "verdict" in obj else []
        return own + [v for x in obj.values() for v in _verdicts(x)]
    if isinstance(obj, list):
        return [v for x in obj for v in _verdicts(x)]
    return []


def compare_results(committed, fresh, path=(), scale=0.0, rtol=RTOL):
    """Differences between two results dicts (empty list: they agree), see RTOL etc."""
    where = "/".join(map(str, path)) or "."
    if isinstance(committed, dict) and isinstance(fresh, dict):
        skip = set(MACHINE_KEYS) if not path else set()
        if set(committed) - skip != set(fresh) - skip:
            return [f"{where}: keys {sorted((set(committed) ^ set(fresh)) - skip)}"]
        if "verdict" in committed:
            a, b = committed["verdict"], fresh["verdict"]
            if a != b:
                ids = [k for k in JUDGED_RUN_IDS if committed.get(k) != fresh.get(k)]
                if ids:  # another run altogether
                    return [f"{where}: {ids[0]} {committed[ids[0]]!r} != {fresh[ids[0]]!r}"]
                edge = committed["amplification"] >= EDGE * AMPLIFICATION_LIMIT
                ok = a == "marginal" or (b == "marginal" and edge)
                return [] if ok else [f"{where}: verdict {a!r} != {b!r}"]
            skip |= set(VERDICT_DIAGNOSTICS)
            if a == "marginal":  # its status is "marginal (<the margin>)"
                skip.add("status")
        if "marginal" in committed and "failures" in committed:  # a Monte Carlo count
            edge = max(committed["marginal"], fresh["marginal"])
            if abs(committed["failures"] - fresh["failures"]) <= edge:  # round-off's flips
                skip |= {"failures", "failure_probability", "failure_ci95"}
        if any(k in committed for k in DERIVED_FROM_VERDICTS):
            if _verdicts(committed) != _verdicts(fresh):
                skip |= set(DERIVED_FROM_VERDICTS)
        diffs = []
        for k in sorted(set(committed) - skip):
            key = (path[-1] if path else None, k)
            if key in ROUNDOFF:
                bound = ROUNDOFF[key]
                bound = committed[bound] if isinstance(bound, str) else bound
                a, b = committed[k], fresh[k]
                if not (_is_number(a) and _is_number(b) and 0 <= a < bound and 0 <= b < bound):
                    diffs.append(f"{where}/{k}: round-off {a} / {b} not both in [0, {bound})")
                continue
            parent = path[-1] if path else None
            sensitive = SENSITIVE.get((parent, k), SENSITIVE.get(("*", k), rtol))
            diffs += compare_results(committed[k], fresh[k], (*path, k), rtol=sensitive)
        return diffs
    if isinstance(committed, list) and isinstance(fresh, list):
        if len(committed) != len(fresh):
            return [f"{where}: length {len(committed)} != {len(fresh)}"]
        numbers = [abs(x) for x in committed + fresh if _is_number(x) and math.isfinite(x)]
        scale = max(numbers, default=0.0)
        diffs = []
        for i, (a, b) in enumerate(zip(committed, fresh, strict=True)):
            diffs += compare_results(a, b, (*path, i), scale=scale, rtol=rtol)
        return diffs
    if _is_number(committed) and _is_number(fresh):
        tol = max(rtol * max(abs(committed), abs(fresh)), ATOL * max(1.0, scale))
        ok = abs(committed - fresh) <= tol
        return [] if ok else [f"{where}: {committed!r} != {fresh!r} (tolerance {tol:.3g})"]
    if isinstance(committed, str) and isinstance(fresh, str):
        agree = _texts_agree(committed, fresh, rtol)
        return [] if agree else [f"{where}: {committed!r} != {fresh!r}"]
    if type(committed) is not type(fresh) or committed != fresh:  # bool, None, type change
        return [f"{where}: {committed!r} != {fresh!r}"]
    return []


def committed_text(name: str) -> str:
    """``reports/<name>`` as committed (git HEAD), not as ``acm-design report`` last rewrote
    it: the quick start's first command cannot overwrite the reference.  Outside a git
    checkout (an unpacked source archive) the file itself."""
    try:
        done = subprocess.run(
            ["git", "show", f"HEAD:./reports/{name}"],
            cwd=ROOT,
            capture_output=True,
            check=True,
        )
    except (OSError, subprocess.CalledProcessError):
        return (ROOT / "reports" / name).read_text(encoding="utf-8")
    return done.stdout.decode("utf-8")


@pytest.fixture(scope="module")
def committed():
    return json.loads(committed_text("results.json"))


def test_committed_report_matches(committed, results):
    assert committed["schema"] == results["schema"] == report_mod.SCHEMA
    diffs = compare_results(committed, results)
    assert not diffs, "\n".join(diffs[:20])
    for name in results["figures"] + ["design-report.md", "design-report.html", ".gitignore"]:
        assert (ROOT / "reports" / name).is_file(), name
    assert (ROOT / "reports" / ".gitignore").read_text().split() == ["run.json"]


def test_committed_tables_match_committed_results(committed):
    """The committed Markdown shows the committed numbers, cell by cell (any machine)."""
    check_tables(committed_text("design-report.md"), committed)


def _perturbed(obj, path, new):
    """A copy of ``obj`` with ``new(old)`` at ``path``; a str in ``path`` may be a check's
    ``ref`` (``"(2.5)"``) inside ``analysis/checks``."""
    obj = copy.deepcopy(obj)
    node = obj
    for key in path[:-1]:
        if isinstance(node, list) and isinstance(key, str):
            key = next(i for i, c in enumerate(node) if c.get("ref") == key)
        node = node[key]
    node[path[-1]] = new(node[path[-1]])
    return obj


_DECIMAL = re.compile(r"[-+]?\d+\.\d+")  # the figures of a text ("D^-1" is not one)


def _scale_numbers(factor):
    """Each figure of a text scaled by ``factor``."""
    return lambda s: _DECIMAL.sub(lambda m: f"{float(m.group()) * factor:.6g}", s)


def _next_digit(s):
    """Each figure of a text one unit up in its last printed digit."""

    def up(m):
        tok = m.group()
        decimals = len(tok.partition(".")[2])
        return f"{float(tok) + _last_digit(tok):.{decimals}f}"

    return _DECIMAL.sub(up, s)


CHECKS = ("analysis", "checks")
REAL_FIGURES = [
    ("simulation", "rows", 2, "max_pe"),
    ("simulation", "rows", 0, "pe_2"),  # the smallest figure, 4.4e-6 mm
    ("analysis", "lyapunov", "lambda_max_P"),
    ("analysis", "uncertainty", "theta", 0),
    ("analysis", "poles", "values", 3, 0),
    ("analysis", "remark_3_5", "pole_tolerance"),
    ("theorem_check", "ACM/L", "d2"),
    ("delay_modes", "sampled", "ACM/LD", "unstable_at"),
    ("sensitivity", "#", "runs", "ACM/P", "pe_1"),
    ("tightest_guarantee", "after", "pe_2"),  # SENSITIVE: 2e-3
]


@pytest.mark.parametrize("path", REAL_FIGURES, ids=lambda p: "/".join(map(str, p)))
def test_comparison_fails_when_a_real_figure_changes(committed, path):
    assert compare_results(committed, copy.deepcopy(committed)) == []
    # a diverging run's time is compared to SENSITIVE's 5 %: change it by 10 %
    factor = {"unstable_at": 1.1, "pe_2": 1.01 if "after" in path else 1 + 1e-4}.get(
        path[-1], 1 + 1e-4
    )  # a diverging time and the chattering run's P_e(2): beyond SENSITIVE's tolerance
    changed = _perturbed(committed, path, lambda x: x * factor)
    assert compare_results(committed, changed)
    if path[-1] == "unstable_at":  # and 1 %, what an FMA build moves it by, is accepted
        assert not compare_results(committed, _perturbed(committed, path, lambda x: x * 1.01))


@pytest.mark.parametrize(
    "path,new",
    [
        ((*CHECKS, "Assumption 3.1", "detail"), _scale_numbers(1 + 1e-4)),  # "c = 0.464255"
        (("analysis", "poles", "values", 0, 1), lambda _x: 1e-8),  # a real pole turned complex
        (("analysis", "lyapunov", "residual"), lambda _x: 2e-9),  # above its bound
        (("analysis", "remark_3_5", "pole_error"), lambda _x: 0.03),
        (("analysis", "remark_3_4", "K3", 0, 1), lambda _x: 1e-6),
        (("claims", 2, "confirmed"), lambda x: not x),
        (("simulation", "rows", 0, "status"), lambda _s: "unstable"),
        (("model", "payload_kg"), lambda _x: 5.0001),
    ],
    ids=[
        "text-figure",
        "pole-im",
        "residual-above",
        "pole-error-above",
        "zero-gain",
        "bool",
        "str",
        "setting",
    ],
)
def test_comparison_fails_on_other_changes(committed, path, new):
    assert compare_results(committed, _perturbed(committed, path, new))


@pytest.mark.parametrize(
    "path,new",
    [
        (("analysis", "lyapunov", "residual"), lambda x: 3.7 * x),
        (("analysis", "lyapunov", "residual"), lambda _x: 9e-10),
        (("analysis", "remark_3_4", "max_relative_error"), lambda _x: 1.1e-15),
        (("analysis", "remark_3_4", "gains_error"), lambda _x: 4e-13),
        (("analysis", "remark_3_5", "coefficient_error"), lambda _x: 6.3e-16),
        (("analysis", "remark_3_5", "pole_error"), lambda _x: 1e-6),
        ((*CHECKS, "(2.5)", "detail"), lambda s: re.sub(r"residual \S+,", "residual 7.1e-14,", s)),
        ((*CHECKS, "Remark 3.4", "detail"), lambda s: re.sub(r"error \S+", "error 1.1e-15", s)),
        ((*CHECKS, "Remark 3.5", "detail"), lambda s: re.sub(r"error \S+", "error 4e-16", s)),
        (("analysis", "poles", "values", 0, 1), lambda _x: 2e-13),  # round-off imaginary part
        (("simulation", "rows", 2, "max_pe"), lambda x: x * (1 + 3e-10)),
        ((*CHECKS, "Assumption 3.1", "detail"), _next_digit),  # a printed digit flipped
    ],
    ids=[
        "residual-x3.7",
        "residual-near-bound",
        "remark-3-4",
        "gains-error",
        "remark-3-5",
        "pole-error",
        "residual-text",
        "remark-3-4-text",
        "remark-3-5-text",
        "pole-im-roundoff",
        "figure-3e-10",
        "text-last-digit",
    ],
)
def test_comparison_passes_within_round_off(committed, path, new):
    changed = _perturbed(committed, path, new)
    assert changed != committed
    assert compare_results(committed, changed) == []


def _judged(verdict, max_pe=None, at=None):
    return {
        "delay": 0.004,
        "status": verdict if verdict != "unstable" else f"unstable at t = {at:.4f} s",
        "verdict": verdict,
        "margin": "amplification 3e+08 (limit 1e+06)",
        "amplification": 3e8,
        "unstable_at": at,
        "max_pe": max_pe,
        "growth": None if max_pe is None else max_pe / 1.28,
    }


def _sweep(*runs, claim="no delay mode makes it grow"):
    return {"claim": {"statement": claim}, "methods": {"ACM": {"modes": {"sampled": list(runs)}}}}


def test_a_flip_to_or_from_marginal_is_accepted_and_nothing_else():
    """The edge of stability: stable/unstable <-> marginal is what round-off may do there,
    with everything derived from the verdicts; stable <-> unstable is a real change."""
    stable, unstable = _judged("stable", 1.38), _judged("unstable", at=0.9685)
    stable["amplification"] = unstable["amplification"] = 5e4  # near the edge already
    marginal = _judged("marginal")
    for a, b in ((stable, marginal), (marginal, unstable), (unstable, marginal)):
        assert compare_results(_sweep(a, claim="x"), _sweep(b, claim="y")) == []
    clear = {**stable, "amplification": 1.25}  # a clear run turned marginal: a real change
    assert compare_results(_sweep(clear), _sweep(marginal)) == [
        "methods/ACM/modes/sampled/0: verdict 'stable' != 'marginal'"
    ]
    other = {**marginal, "delay": 0.01}  # not the same run
    assert compare_results(_sweep(stable), _sweep(other))
    assert compare_results(_sweep(stable), _sweep(unstable)) == [
        "methods/ACM/modes/sampled/0: verdict 'stable' != 'unstable'"
    ]
    # the same verdicts: the derived sentence and the figures are compared; the margin not
    assert compare_results(_sweep(stable, claim="x"), _sweep(stable, claim="y"))
    assert compare_results(_sweep(stable), _sweep(_judged("stable", 1.39)))
    noisy = {**marginal, "amplification": 5e9, "margin": "amplification 5e+09 (limit 1e+06)"}
    assert compare_results(_sweep(marginal), _sweep(noisy)) == []


# ------------------------------------------------------------ determinism, run.json

#: run.json's timings that are no phase of the computation (its sum, parts of a phase, the
#: figures drawn after it)
NOT_PHASES = ("total_s", "compile_s", "figures_s")


def test_results_json_is_finite_and_has_nothing_volatile(report, results):
    def refuse(token):
        raise AssertionError(f"non-finite {token} in results.json")

    text = (report / "results.json").read_text(encoding="utf-8")
    json.loads(text, parse_constant=refuse)
    data = json.loads(text)
    volatile = re.findall(r'"(evaluations|iterations|nfev|nit|wall_s|compile_s|total_s)"\s*:', text)
    assert volatile == [], volatile  # an optimiser's path and timings: run.json
    data["environment"].pop("command")  # the user's command line, as typed
    assert str(ROOT) not in json.dumps(data) and str(report.parent) not in json.dumps(data)
    assert "run" not in results and set(results["environment"]) == {
        "command",
        "versions",
        "platform",
        "artifact",
    }
    run = json.loads((report / "run.json").read_text(encoding="utf-8"), parse_constant=refuse)
    assert run["schema"] == report_mod.RUN_SCHEMA
    assert {"date", "timings", "wall_s", "cache"} <= set(run)
    t = run["timings"]  # every phase timed: together they are the computation's total
    phases = sum(v for k, v in t.items() if k.endswith("_s") and k not in NOT_PHASES)
    assert 0.9 * t["total_s"] <= phases <= t["total_s"] + 0.01
    assert 0 < t["figures_s"] <= run["wall_s"] - t["total_s"] + 0.01
    # report_jobs names every library the report runs (all built ahead by native_artifacts)
    assert run["cache"]["compiled_on_demand"] == []
    md = (report / "design-report.md").read_text(encoding="utf-8")
    assert run["date"] not in md and "run.json" in md
    assert (report / ".gitignore").read_text() == "run.json\n"


def test_a_second_run_is_byte_identical(report, results, tmp_path, monkeypatch):
    """Drawing and writing are deterministic (the numbers: test_committed_report_matches)."""
    paper, runs = _COMPUTED["paper"]
    monkeypatch.setattr(
        report_mod, "compute_results", lambda *_a, **_k: (copy.deepcopy(paper), runs)
    )
    again = tmp_path / "again"
    out = report_mod.write_report(load_design(), again, command=results["environment"]["command"])
    assert "timings" in out["run"] and "built_now" in out["run"]["cache"]  # for the CLI
    names = sorted(p.name for p in report.iterdir())
    assert names == sorted(p.name for p in again.iterdir())
    for name in names:
        if name != "run.json":
            assert (report / name).read_bytes() == (again / name).read_bytes(), name


def test_a_second_computation_gives_the_same_numbers(report):
    """The numbers themselves are deterministic, not only drawing and writing.

    The whole computation again in this process (its caches warm this time:
    a stale or wrongly keyed cache would show here): the same results, bit for
    bit -- the same machine, so exact equality is the right test.
    """
    from acm_design.files import dumps

    first, _ = _COMPUTED["paper"]
    with another_machine():  # as the first computation
        again, _ = report_mod.compute_results(
            load_design(), None, None, False, report_mod.exported_controller
        )
    assert dumps(again.to_json(), sort_keys=True) == dumps(first.to_json(), sort_keys=True)


# --------------------------------------------------------------------- output safety
@pytest.fixture(scope="module")
def computed(report):
    """compute_results of the paper's design, as the `report` fixture's run computed it."""
    return _COMPUTED["paper"]


_PNG = (ROOT / "reports" / "poles.png").read_bytes() if (ROOT / "reports").is_dir() else b""


@pytest.fixture
def fast(monkeypatch, computed):
    """write_report on precomputed results, figures stubbed (the moves are under test)."""
    results, runs = computed
    monkeypatch.setattr(
        report_mod,
        "compute_results",
        lambda *_a, **_k: (copy.deepcopy(results), runs),
    )

    def draws_nothing(*_args, **_kw):
        return []

    def stub_save(_fig, path, tight=True):
        Path(path).write_bytes(_PNG)
        return Path(path)

    for name in (
        "pole_map",
        "bode_compensator",
        "time_series",
        "hand_errors_all",
        "torque_bars",
        "baseline_bars",
        "delay_modes",
        "theorem_envelopes",
    ):
        monkeypatch.setattr(plots, name, draws_nothing)
    monkeypatch.setattr(plots, "save_figure", stub_save)
    design = load_design()
    return lambda out, **kw: report_mod.write_report(design, out, **kw)


def snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_prepare_out_creates_nothing(tmp_path):
    assert report_mod.prepare_out(tmp_path / "a" / "b") == tmp_path / "a" / "b"
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="--out"):
        report_mod.prepare_out(tmp_path / "file")


@pytest.mark.parametrize("error", [KeyboardInterrupt, RuntimeError])
def test_an_error_midway_leaves_the_previous_report(fast, monkeypatch, tmp_path, error):
    out = tmp_path / "out"
    fast(out)
    before = snapshot(out)

    def boom(*_a, **_k):
        raise error("fake failure while drawing")

    monkeypatch.setattr(plots, "hand_errors_all", boom)
    with pytest.raises(error):
        fast(out)
    assert snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temporary folder
    with pytest.raises(error):
        fast(tmp_path / "new" / "deeper" / "out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # nor created parents


def test_a_failed_move_puts_everything_back(fast, monkeypatch, tmp_path):
    out = tmp_path / "out"
    fast(out)
    (out / "notes.txt").write_text("mine")  # one-by-one install
    before = snapshot(out)
    real, moves = os.replace, []

    def flaky(src, dst):
        if Path(dst).parent == out:
            moves.append(dst)
            if len(moves) == 4:
                raise OSError("disk full")
        return real(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(OSError, match="disk full"):
        fast(out)
    assert len(moves) >= 4
    assert snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_failed_folder_swap_puts_the_old_folder_back(fast, monkeypatch, tmp_path):
    out = tmp_path / "out"
    fast(out)
    before = snapshot(out)
    real = os.rename

    def flaky(src, dst):
        if Path(dst) == out and ".tmp-" in Path(src).name:
            raise OSError("no")
        return real(src, dst)

    monkeypatch.setattr(os, "rename", flaky)
    with pytest.raises(OSError):
        fast(out)
    assert snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_read_only_parent_stages_inside_out(fast, monkeypatch, tmp_path):
    out = tmp_path / "out"
    fast(out)
    (out / "notes.txt").write_text("mine")
    real = os.mkdir

    def no_write_beside(path, *a, **k):
        if Path(path).parent == tmp_path:
            raise PermissionError(13, "read-only", str(path))
        return real(path, *a, **k)

    monkeypatch.setattr(os, "mkdir", no_write_beside)
    fast(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert not [p for p in out.iterdir() if ".tmp-" in p.name]
    assert (out / "notes.txt").read_text() == "mine" and (out / "results.json").is_file()


def _list_old_figure(out, name="old-figure.png"):
    (out / name).write_bytes(_PNG)
    r = json.loads((out / "results.json").read_text(encoding="utf-8"))
    r["figures"].append(name)
    (out / "results.json").write_text(json.dumps(r))


def test_an_older_reports_files_are_removed(fast, tmp_path):
    out = tmp_path / "out"
    fast(out)
    _list_old_figure(out)
    (out / ".gitignore").write_text("run.json\n*.bak\n")  # kept as it is
    fast(out, formats=("md",))
    names = {p.name for p in out.iterdir()}
    assert "old-figure.png" not in names and "design-report.html" not in names
    assert "design-report.md" in names and "run.json" in names
    assert (out / ".gitignore").read_text() == "run.json\n*.bak\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_unrelated_files_in_out_survive(fast, tmp_path, monkeypatch):
    out = tmp_path / "home"
    out.mkdir()
    (out / "notes.txt").write_text("my notes")
    (out / "holiday.png").write_bytes(b"not a report figure")
    (out / "sub").mkdir()
    (out / "sub" / "f").write_text("x")
    fast(out)
    _list_old_figure(out)
    fast(out, formats=("md",))
    assert (out / "notes.txt").read_text() == "my notes"
    assert (out / "holiday.png").read_bytes() == b"not a report figure"
    assert (out / "sub" / "f").read_text() == "x"
    assert not (out / "old-figure.png").exists() and not (out / "design-report.html").exists()
    assert not (out / ".gitignore").exists()  # never written into a folder of the user's
    assert (out / "results.json").is_file() and (out / "design-report.md").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["home"]
    # --out . : the current folder is never renamed, even if it holds only a report
    report_only = tmp_path / "cwd"
    fast(report_only)
    inode = report_only.stat().st_ino
    monkeypatch.chdir(report_only)
    fast(Path("."))
    assert report_only.stat().st_ino == inode and (report_only / "results.json").is_file()


def test_a_foreign_results_json_does_not_delete_its_figures(fast, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.png").write_bytes(b"x")
    (out / "results.json").write_text(json.dumps({"figures": ["mine.png"]}))  # not a report
    fast(out)
    assert (out / "mine.png").read_bytes() == b"x"


def test_a_non_finite_figure_is_null(fast, computed, monkeypatch, tmp_path):
    from acm_design.studies.report_results import ReportResults

    results, runs = computed
    bad = copy.deepcopy(results.to_json())
    bad["theorem_check"]["ACM/L"]["conservatism"] = float("inf")
    bad["simulation"]["rows"][2]["pe_1"] = float("nan")
    bad = ReportResults(**bad)
    monkeypatch.setattr(
        report_mod,
        "compute_results",
        lambda *_a, **_k: (bad, runs),
    )
    fast(tmp_path / "out")

    def refuse(token):
        raise AssertionError(token)

    text = (tmp_path / "out" / "results.json").read_text(encoding="utf-8")
    written = json.loads(text, parse_constant=refuse)
    assert written["theorem_check"]["ACM/L"]["conservatism"] is None
    assert written["simulation"]["rows"][2]["pe_1"] is None
    md = (tmp_path / "out" / "design-report.md").read_text(encoding="utf-8")
    assert "nan" not in md.lower().split() and "inf" not in md.lower().split()
    cells, _ = table_cells(md, "Table 2 reproduced")
    assert cells["ACM/L"]["P_e(1)"] == "-"


@pytest.mark.parametrize(
    "argv,code,message",
    [
        (["--eps", "-1"], 2, "acm-design: error: --eps = -1.0: must be"),
        (["--kp", "-400"], 1, "acm-design: check failed: (3.11) fails"),
        (["--format", "pdf"], 2, "acm-design: error: --format = 'pdf'"),
        (
            ["--payload", "10", "--box", "joint_limits", "--search-samples", "500"],
            1,
            "acm-design: check failed: Assumption 3.1 fails (c = -0.06",
        ),
    ],
)
def test_bad_options_fail_before_simulating(capsys, tmp_path, argv, code, message, monkeypatch):
    import acm_design.simulation.simulate as simulate

    def no_simulation(*_a, **_k):
        raise AssertionError("a simulation ran")

    monkeypatch.setattr(simulate.Simulator, "run", no_simulation)
    status = main(["report", "--out", str(tmp_path / "r"), *argv])
    err = capsys.readouterr().err
    assert status == code and err.count("\n") == 1 and err.startswith(message), err
    assert list(tmp_path.iterdir()) == []  # nothing created


def test_your_design_is_reported_beside_the_paper_s_design_without_the_paper_s_figures(results):
    r = copy.deepcopy(results)
    r["design"]["is_papers_design"] = False
    r["interpretations"] = r["delay_sweep"] = None  # not computed for your design
    r["simulation"]["papers_design"] = {  # made-up figures of the paper's design, to be found
        row["experiment"]: {
            "status": "stable",
            "unstable_at": None,
            **{k: 7.77 * (i + 1) for k in ("max_pe", "pe_1", "pe_2")},
        }
        for i, row in enumerate(r["simulation"]["rows"])
    }
    figures = {k: v for k, v in _fake_figures(results).items() if k not in ("fit", "delay_sweep")}
    md = build_document(r, figures).to_markdown()
    assert md.splitlines()[0].endswith("your design)")
    headers = [line for line in md.splitlines() if line.startswith("| ")]
    assert not any("| paper |" in h for h in headers)  # no column of the paper's numbers
    compared = "\n".join(
        str(t) for t in markdown_tables(md) if t[0] and t[0].startswith(("Headline", "Position"))
    )
    assert compared.count("paper's design") >= 2  # the two comparison tables are there
    for row in r["simulation"]["rows"]:  # and hold none of the paper's Table 2 numbers
        assert (
            f"'{num(row['paper_max_pe'])}'" not in compared or row["paper_max_pe"] == row["max_pe"]
        )
    assert num(7.77) in md and "paper's design" in md
    for gone in (
        "Table 2 reproduced",
        "The paper's claims against this reproduction",
        "Differences, plainly",
        "Fig. 1 reproduced",
    ):
        assert gone not in md
    papers = build_document(results, _fake_figures(results)).to_markdown()
    assert "Table 2 reproduced" in papers and "your design" not in papers


def test_the_paper_s_design_in_other_experiments_is_not_set_beside_itself(results):
    """``report --payload 3``: the design is the paper's, the experiments are not.

    The comparison runs would repeat the report's own runs (the same design), so
    none are made: the tables show one column per figure and say why.
    """
    from dataclasses import replace

    from acm_design.analysis.design_files import design_file_text, is_papers_design

    other = load_design(payload=3.0)
    assert not is_papers_design(other)  # other experiments: no paper columns, no claims
    reference = replace(load_design(other.source), settings=other.settings)
    assert design_file_text(reference) == design_file_text(other)  # what compute_results tests
    r = copy.deepcopy(results)
    r["design"]["is_papers_design"] = False
    r["interpretations"] = r["delay_sweep"] = None
    r["simulation"]["papers_design"] = None
    figures = {k: v for k, v in _fake_figures(results).items() if k not in ("fit", "delay_sweep")}
    md = build_document(r, figures).to_markdown()
    tables = [str(t) for t in markdown_tables(md) if t[0] and t[0].startswith(("Headline", "Pos"))]
    assert len(tables) == 2 and not any("paper's design" in t for t in tables)
    assert "The design is the paper's; its experiments are not" in md


def test_the_report_results_read_back_equal(computed):
    """ReportResults at the edge: to_json() is results.json's sections, from_json() the same
    results again; a document of another kind is refused in one line."""
    from acm_design.studies.report_results import ReportResults

    results, _ = computed
    document = json.loads(json.dumps(results.to_json()))  # through real JSON text
    assert ReportResults.from_json(document) == results
    with pytest.raises(InputError, match=r"results.json: not a ReportResults document \(unknown"):
        ReportResults.from_json({**document, "extra": 1}, "results.json")


def test_the_report_s_studies_read_back_and_are_its_sections(computed, results, committed):
    """The rate sweep, the delay sweep and the grid of interpretations the report ran (live
    RateSweep, DelaySweep, Reproduction): each reads back from its JSON text, results.json
    holds their to_json() (the grid's as fit_section), and that is the committed section."""
    from acm_design.studies.delay_sweep import DelaySweep
    from acm_design.studies.rate_sweep import RateSweep
    from acm_design.studies.report_sections import fit_section
    from acm_design.studies.reproduce import Reproduction

    _, runs = computed
    studies = (
        (RateSweep, runs.rate_sweep, ("implementation", "rate_sweep"), None),
        (DelaySweep, runs.delay_sweep, ("delay_sweep",), None),
        (Reproduction, runs.reproduction, ("interpretations",), fit_section),
    )
    for cls, study, path, section in studies:
        assert isinstance(study, cls)
        document = json.loads(json.dumps(study.to_json()))  # through real JSON text
        assert cls.from_json(document) == study
        written, golden = results, committed
        for key in path:
            written, golden = written[key], golden[key]
        ours = document if section is None else json.loads(json.dumps(section(study)))
        assert ours == written, path
        diffs = compare_results(golden, ours, path)
        assert not diffs, "\n".join(diffs[:20])


@pytest.fixture(scope="module")
def custom_report(tmp_path_factory):
    """A report of a design of one's own (other gains, eps, Q), made through the Python API."""
    from conftest import CUSTOM_DESIGN

    from acm_design import write_report

    out = tmp_path_factory.mktemp("custom") / "mine"
    results = write_report(load_design(**CUSTOM_DESIGN), out)
    return out, results, (out / "design-report.md").read_text(encoding="utf-8")


def test_a_custom_design_is_custom_in_every_table_of_the_report(custom_report):
    from conftest import CUSTOM_DESIGN

    _, results, md = custom_report
    tables = {t[0]: t for t in markdown_tables(md) if t[0]}
    summary = md.split("## Summary\n\n", 1)[1].split("\n", 1)[0]  # its first paragraph
    assert "Kp = diag(144, 100, 100), Kv = diag(24, 20, 20)" in summary
    assert "gamma = 40.0" in summary and "eps = 0.2" in summary
    assert any(c.startswith("Lyapunov equation (2.5) with Q = diag(2, 2, 2, 1,") for c in tables)
    sens = next(t for c, t in tables.items() if c.startswith("Table 2's ACM rows with your"))
    yours = {row[0]: row for row in sens[2] if row[0].endswith("(yours)")}
    assert len(yours) == 6 and all(row[1] == "0.2" for row in yours.values())  # your eps
    sim = Simulator(design=load_design(**CUSTOM_DESIGN))  # the same runs, computed here
    for name, row in yours.items():
        experiment = name.split(" ")[0]
        assert row[5] == num(sim.run(experiment).metrics.max_pe)
    assert [c for c in tables if "Table 2 reproduced" in c] == []
    assert "not checked for yours" in md  # the step claim is the paper's design's
    why = results["theorem_check"]["ACM/L"]["why"]
    assert why and "docs/choices.md#when-the-envelope-is-far-above-the-error" in why and why in md


def test_a_report_made_through_the_api_records_the_call(custom_report):
    from conftest import CUSTOM_DESIGN

    import acm_design
    from acm_design.analysis.design_files import design_file_text

    out, results, md = custom_report
    call = results["environment"]["command"]
    assert call.startswith("acm_design.write_report(acm_design.load_design(kp=[144.0, 100.0")
    assert call.endswith(f", {str(out)!r})") and f"- Made through the Python API: `{call}`" in md
    design_call = call.removeprefix("acm_design.write_report(").rsplit(", ", 1)[0]
    again = eval(design_call, {"acm_design": acm_design})  # the call, run again
    assert design_file_text(again) == design_file_text(load_design(**CUSTOM_DESIGN))


def test_report_settings_it_would_not_use_are_refused(tmp_path):
    from acm_design import write_report
    from acm_design.simulation.runspec import SimSettings

    for settings, field in ((SimSettings(step=0.001), "step"), (SimSettings(horizon=1.0), "hor")):
        with pytest.raises(InputError, match=rf"write_report: settings\.{field}"):
            write_report(load_design(), tmp_path / "r", settings=settings)
    assert list(tmp_path.iterdir()) == []
