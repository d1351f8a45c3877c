"""Measure the figures README and docs/ quote and write them into the *Measured* block.

    python scripts/measure.py            # measure, rewrite the block of docs/measured.md
    python scripts/measure.py --check    # exit 1 if the block is not in the form written here

Every time, size and count README and docs/ give comes from this block (in
``docs/measured.md``): the test suite
(``python -m pytest`` with an empty compile cache: its count, wall time and
slowest test) and ``acm-design bench --json`` (compile cost per controller, one
run compiled, on the VM and in a Python loop over roboticstoolbox, the exported
C step, the explorer, Monte Carlo throughput, a cold ``table`` and ``--help``,
``acm-design report`` cold and warm, one right-hand side against n beside
Pinocchio), ``acm-design analyze`` of each shipped design (its wall time and the
uncertainty search's), with the machine (CPU,
cores, load average before and after) they were measured on.  It takes about
five minutes on a 2-core machine; run it idle.  Nothing here is a test: the
figures are the machine's, never asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the page that holds the measured block
PAGE = ROOT / "docs" / "measured.md"
BEGIN = "<!-- measured: written by scripts/measure.py; do not edit by hand -->"
END = "<!-- /measured -->"
BIN = Path(sys.executable).parent
MEASURED_BY = "by `python scripts/measure.py`"  # a finished block (not the one under way)


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _load() -> str:
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:
        return "n/a"


def _run(cmd, env=None, cwd=ROOT) -> tuple[float, str]:
    start = time.perf_counter()
    done = subprocess.run(
        cmd, cwd=cwd, env={**os.environ, **(env or {})}, capture_output=True, text=True
    )
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))} failed:\n{done.stdout[-2000:]}{done.stderr}")
    return time.perf_counter() - start, done.stdout


def suite() -> dict:
    with tempfile.TemporaryDirectory() as cache:
        wall, out = _run(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"],
            {"ACM_DESIGN_CACHE": cache},
        )
    passed = re.search(r"(\d+) passed", out)
    slow = re.search(r"^([\d.]+)s (?:call|setup|teardown)\s+(\S+)", out, re.M)
    return {
        "passed": int(passed.group(1)) if passed else 0,
        "wall_s": wall,
        "slowest_s": float(slow.group(1)) if slow else None,
        "slowest": slow.group(2) if slow else None,
    }


def bench() -> dict:
    _, out = _run([BIN / "acm-design", "bench", "--json"])
    return json.loads(out)


#: the designs whose ``analyze`` is timed ("": the paper's)
ANALYZED = ("", "puma560_6dof_design", "ur5_design", "panda_design")


def analyze() -> dict:
    """Per design: ``analyze``'s process wall time, and its stages' (``--json`` stages)."""
    out = {}
    for design in ANALYZED:
        wall, text = _run(
            [BIN / "acm-design", "analyze", "--json", *(["--design", design] if design else [])]
        )
        stages = {st["key"]: st["seconds"] for st in json.loads(text)["stages"]}
        out[design.removesuffix("_design") or "puma560"] = {"wall_s": wall, **stages}
    return out


def _scaling_row(b: dict) -> str:
    """One RHS per arm, ours / Pinocchio's [us] (``bench``'s scaling section)."""
    sc = b.get("scaling") or {}
    cells = []
    for row in sc.get("rows", []):
        theirs = row["pinocchio"].get("rhs_s")
        pin = "--" if theirs is None else f"{theirs * 1e6:.2f}"
        cells.append(f"{row['arm']} {row['rhs_us']:.2f} / {pin}")
    return "; ".join(cells) + " us" if cells else "not measured"


def _analyze_row(a: dict) -> str:
    """``analyze`` per design: the process, and the search's sampling + refinement [s]."""
    return "; ".join(
        f"{name} {t['wall_s']:.1f} s ({t['uncertainty_sampling']:.1f} s + "
        f"{t['uncertainty_refinement']:.1f} s)"
        for name, t in a.items()
    )


def block(s: dict, b: dict, a: dict, machine: dict) -> str:
    per = {m["method"]: m for m in b["methods"]}
    compile_ = ", ".join(f"{k} {v['compile_s']:.1f} s" for k, v in per.items())
    mc = b.get("montecarlo") or {}
    local, dask = mc.get("local") or {}, mc.get("dask") or {}
    rtb, rep, start = b["rtb"], b["report"], b["startup"]
    ex, explorer = b["exported_c"], b["explorer"]
    update = b["step_instructions"]["state_update"]
    rows = [
        (
            "test suite, `python -m pytest` (empty compile cache)",
            f"{s['passed']} passed in {s['wall_s']:.0f} s; slowest {s['slowest_s']:.1f} s "
            f"(`{s['slowest']}`)",
            "pytest",
        ),
        (
            "`acm-design report`, empty compile cache / warm",
            f"{rep['cold']['wall_s']:.0f} s / {rep['warm']['wall_s']:.0f} s (computing "
            f"{rep['cold']['compute_s']:.0f} s / {rep['warm']['compute_s']:.0f} s of it, "
            f"figures {rep['warm']['figures_s']:.0f} s)",
            "bench",
        ),
        ("compile, once per controller", compile_, "bench"),
        (
            f"one {b['experiment']} run ({b['steps']} RK4 steps), compiled",
            f"{b['compiled_s'] * 1e3:.1f} ms",
            "bench",
        ),
        (
            "the same on CasADi's VM",
            f"{b['vm_s'] * 1e3:.0f} ms ({b['ratios']['vm_vs_compiled']:.1f}x)",
            "bench",
        ),
        (
            "the same in a Python RK4 loop over roboticstoolbox",
            "skipped"
            if rtb.get("skipped")
            else f"{rtb['scaled_s']:.1f} s ({b['ratios']['rtb_vs_compiled']:.0f}x)",
            "bench",
        ),
        ("all 12 experiments of Table 1, warm", f"{b['all_warm_s']:.2f} s", "bench"),
        (
            f"exported C step at {ex['rate_hz']:g} Hz",
            f"{ex['step_us_mean']:.2f} us mean, {ex['step_us_max']:.0f} us max",
            "bench",
        ),
        (
            "explorer slider move: update / redraw",
            f"{explorer['update_median_s'] * 1e3:.0f} ms / "
            f"{explorer['redraw_median_s'] * 1e3:.0f} ms; a payload move "
            f"{explorer['payload_move_s']:.1f} s",
            "bench",
        ),
        (
            "Monte Carlo, 1000 ACM samples: local / Dask",
            f"{local.get('runs_per_second', 0):.0f} / {dask.get('runs_per_second', 0):.0f} runs/s"
            f"; a study's time per run {mc['interleaved']['ratio']:.2f}x a single run's "
            "(local, its fixed start-up left out; interleaved rounds)",
            "bench",
        ),
        (
            "Dask: starting its cluster / a study on the running cluster / pays off from",
            _dask_row(mc),
            "bench",
        ),
        (
            "cold `acm-design table` / `--help` (a new process, libraries cached)",
            f"{start['table']['median_s']:.2f} s / {start['help']['median_s']:.2f} s",
            "bench",
        ),
        (
            "one RK4 step",
            f"{b['step_instructions']['plain']:,} SX instructions; its state update "
            f"{update['ratio']:.2f}x the textbook step's",
            "bench",
        ),
        (
            "one right-hand side of ACM/L, compiled / Pinocchio's `rnea` + `aba` (Panda with "
            "1-7 joints, PUMA, 6-joint PUMA, UR5)",
            _scaling_row(b),
            "bench",
        ),
        (
            "`acm-design analyze` per design (its search: global sampling + IPOPT refinement)",
            _analyze_row(a),
            "analyze",
        ),
    ]
    lines = [
        BEGIN,
        f"*Measured on {machine['date']} {MEASURED_BY} on {machine['cpu']}, "
        f"{machine['cores']} cores, Python {machine['python']}; load average "
        f"{machine['load_before']} before, {machine['load_after']} after.*",
        "",
        "| what | measured | by |",
        "|---|---|---|",
        *[f"| {a} | {v} | {by} |" for a, v, by in rows],
        END,
    ]
    return "\n".join(lines)


def _dask_row(mc: dict) -> str:
    dask, even = mc.get("dask") or {}, mc.get("dask_break_even")
    if "again" not in dask or not even:
        return "not measured (" + dask.get("skipped", "no Dask study") + ")"
    pays = (
        f"~{even['runs']:.0f} runs in a first study"
        if even["faster_per_run"]
        else "no study size (its runs are not faster)"
    )
    return f"{dask['start_s']:.1f} s / {dask['again']['runs_per_second']:.0f} runs/s / {pays}"


def replace_block(text: str, new: str) -> str:
    start, end = text.find(BEGIN), text.find(END)
    if start < 0 or end < start:
        raise SystemExit(f"{PAGE.name} has no block {BEGIN!r} ... {END!r}")
    return text[:start] + new + text[end + len(END) :]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check the block")
    args = parser.parse_args()
    text = PAGE.read_text(encoding="utf-8")
    if args.check:
        start, end = text.find(BEGIN), text.find(END)
        ok = 0 <= start < end and MEASURED_BY in text[start:end]
        print(f"{PAGE.name}'s measured block: " + ("present" if ok else "missing or malformed"))
        return 0 if ok else 1
    machine = {
        "date": time.strftime("%Y-%m-%d"),
        "cpu": _cpu(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "load_before": _load(),
    }
    # while measuring, the block names the machine and says so (the suite checks its form)
    pending = f"{BEGIN}\n*Measured on {machine['date']}: measurement under way*\n{END}"
    PAGE.write_text(replace_block(text, pending), encoding="utf-8")
    try:
        s, b, a = suite(), bench(), analyze()
    except BaseException:
        PAGE.write_text(text, encoding="utf-8")  # as it was
        raise
    machine["load_after"] = _load()
    PAGE.write_text(replace_block(text, block(s, b, a, machine)), encoding="utf-8")
    print(block(s, b, a, machine))
    return 0


if __name__ == "__main__":
    sys.exit(main())
