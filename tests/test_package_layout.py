"""The package layout: sub-packages by pipeline stage, imports pointing down it only."""

from __future__ import annotations

import ast
import re
import sys
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
PACKAGE = ROOT / "acm_design"
STAGES = {  # top-level module or sub-package -> its stage
    "errors": 0,
    "limits": 0,
    "options": 0,
    "files": 0,
    "integrators": 0,
    "model": 1,
    "analysis": 2,
    "controllers": 3,
    "simulation": 4,
    "studies": 5,
    "outputs": 6,
    "cli": 7,
    "commands": 7,
    "__init__": 7,
}


def _stage_of(parts: list[str]) -> int:
    return STAGES[parts[0]]


def _imports(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.ImportFrom)
            and node.module
            and node.module.startswith("acm_design")
        ):
            names = node.module.split(".")[1:]
            if names:
                yield names, node.lineno
            else:  # from acm_design import x
                for alias in node.names:
                    yield [alias.name], node.lineno
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("acm_design."):
                    yield alias.name.split(".")[1:], node.lineno


def test_every_module_belongs_to_a_stage():
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).with_suffix("").parts
        assert rel[0] in STAGES, rel


def test_imports_point_down_the_pipeline():
    wrong = []
    for path in PACKAGE.rglob("*.py"):
        rel = list(path.relative_to(PACKAGE).with_suffix("").parts)
        own = _stage_of(rel)
        for names, line in _imports(path):
            if names[0] == "__version__":
                continue
            if _stage_of(names) > own:
                wrong.append(f"{'/'.join(rel)}.py:{line} imports acm_design.{'.'.join(names)}")
    assert not wrong, wrong


def test_modules_stay_small():
    big = [
        (str(p.relative_to(PACKAGE)), n)
        for p in PACKAGE.rglob("*.py")
        if (n := len(p.read_text(encoding="utf-8").splitlines())) > 600
    ]
    assert not big, big


def test_every_sub_package_is_installed():
    """pyproject's package list names every folder of acm_design (a wheel has only those)."""
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib

    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    on_disk = {
        "acm_design" + "".join("." + p for p in init.parent.relative_to(PACKAGE).parts)
        for init in PACKAGE.rglob("__init__.py")
    }
    assert on_disk <= listed, sorted(on_disk - listed)


def test_code_passes_the_linter_and_the_formatter():
    """``ruff check`` and ``ruff format --check`` (pyproject's settings): package and tests."""
    import subprocess
    import sys

    pytest.importorskip("ruff")
    for args in (["check"], ["format", "--check"]):
        done = subprocess.run(
            [sys.executable, "-m", "ruff", *args, "acm_design", "tests"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=False,
        )
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-500:]


TYPE_CHECKING = ("TYPE_CHECKING", "typing.TYPE_CHECKING")


def _module_imports():
    """{module: the acm_design modules it imports anywhere (functions too; not the
    ``if TYPE_CHECKING:`` blocks, which never run)}."""
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    graph = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        skip = {  # the body of `if TYPE_CHECKING:` only (its `else:` runs)
            id(n)
            for node in ast.walk(tree)
            if isinstance(node, ast.If) and ast.unparse(node.test) in TYPE_CHECKING
            for body in node.body
            for n in ast.walk(body)
        }
        found = set()
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            if isinstance(node, ast.ImportFrom):
                assert node.level == 0, f"{name}: a relative import (the package uses absolute)"
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("acm_design"):
                for alias in node.names:  # `from pkg import module` names the module
                    full = f"{node.module}.{alias.name}"
                    found.add(full if full in modules else node.module)
            elif isinstance(node, ast.Import):
                found |= {a.name for a in node.names if a.name.startswith("acm_design")}
        graph[name] = {m for m in found if m in modules and m != name}
    return graph


def _cycles(graph):
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle_even_inside_functions():
    """An import inside a function hides a cycle from the import system, not from here."""
    assert _cycles(_module_imports()) == []


def test_the_cycle_check_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_nothing_imports_the_command_line():
    """``acm_design.cli`` is the top: commands, studies and renderers never reach up to it."""
    users = sorted(m for m, deps in _module_imports().items() if "acm_design.cli" in deps)
    assert users == [], users


LONG, LONGEST, ALLOWED_LONG = 80, 120, 5


def _function_lengths():
    """[(lines, 'module.py:function')] for every function and method, docstring included."""
    found = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                found.append((length, f"{path.relative_to(PACKAGE)}:{node.name}"))
    return sorted(found, reverse=True)


def test_functions_are_sized_by_concept():
    """At most five functions over 80 lines and none over 120 (issue 19)."""
    lengths = _function_lengths()
    assert [f for n, f in lengths if n > LONGEST] == []
    long = [f"{f} ({n})" for n, f in lengths if n > LONG]
    assert len(long) <= ALLOWED_LONG, long


def test_the_length_check_sees_a_long_function(tmp_path, monkeypatch):
    body = "\n".join(f"    x{i} = {i}" for i in range(LONGEST + 1))
    (tmp_path / "m.py").write_text(f"def f():\n{body}\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", tmp_path)
    assert _function_lengths()[0] == (LONGEST + 2, "m.py:f")


# ------------------------------------------------------------------- no literal joint count
#: a joint count written as a number: an array sized 3, 6 or 7, a range over them, n set to,
#: defaulted to or compared with one, a slice or reshape by one
JOINT_COUNT = re.compile(
    r"\b(zeros|ones|eye|identity|empty|full)\(\s*(3|6|7)\b|range\((3|6|7)\)"
    r"|\bn(_\w+)?\s*(:\s*int\s*)?=\s*(3|6|7)\b|\bn(_\w+)?\s*(==|!=|<=|>=|<|>)\s*(3|6|7)\b"
    r"|\[:(3|6|7)\]|\[(3|6|7):\]|reshape\((3|6|7)\b"
)
#: modules about 3-D space (positions, rotations, inertia tensors): their 3s are not joints
SPATIAL = {"kinematics", "rigid_body", "urdf", "dh_chain", "joint_chain", "params", "variants"}
#: the literal 3s, 6s and 7s that are not a joint count, each with why (module, code)
NOT_A_JOINT_COUNT = {
    ("model/trajectory.py", "for piece in range(3):"): "the 4-3-4 has three pieces",
    ("model/trajectory.py", "offsets[k + 1]] for k in range(3)]"): "the 4-3-4's three pieces",
    ("model/trajectory.py", "starts[k], derivative) for k in range(3)]"): "the three pieces",
    ("model/friction.py", "np.zeros(3 * n + 1)"): "B, Tc+, Tc- per joint and v_s",
    ("simulation/runspec.py", "np.zeros(3 * n + 1)"): "B, Tc+, Tc- per joint and v_s",
    ("studies/montecarlo_draws.py", "reshape(3, n)"): "B, Tc+, Tc- per joint",
    ("outputs/explorer_window.py", "for j in range(3)]"): "the window's 2 x 3 grid of plots",
    ("studies/montecarlo_confirm.py", "np.full(3, np.inf)"): "theta of (2.7) has 3 entries",
    ("studies/montecarlo_checks.py", "np.full(3, np.inf)"): "theta of (2.7) has 3 entries",
    ("analysis/uncertainty.py", "np.full(3, np.inf)"): "theta of (2.7) has 3 entries",
    ("analysis/design.py", "np.zeros(3))"): "theta_hat(t0) of (2.7): 3 entries for any n",
    ("studies/montecarlo_checks.py", "ca.SX.eye(3)"): "the closed-form 3x3 eigenvalues",
    ("studies/montecarlo_checks.py", "if n != 3:"): "closed-form eigenvalues up to 3 joints",
    ("studies/bench_rtb.py", "np.eye(3)"): "a link's inertia tensor (3-D)",
    ("studies/bench_rtb.py", "np.zeros(3), np.zeros(6)"): "RTB's PUMA: its frozen joints",
}


def literal_joint_counts(root: Path) -> list[tuple[str, str]]:
    """``(module, line)`` of every :data:`JOINT_COUNT` match outside :data:`SPATIAL` modules."""
    found = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if path.stem in SPATIAL and rel.startswith("model/"):
            continue
        for code in _code_lines(path):
            if JOINT_COUNT.search(code):
                found.append((rel, code.strip()))
    return found


def _code_lines(path: Path) -> list[str]:
    """The module's lines with its strings (docstrings, messages) and comments blanked."""
    lines = path.read_text(encoding="utf-8").splitlines()
    blank = [list(line) for line in lines]
    with open(path, "rb") as fh:
        for tok in tokenize.tokenize(fh.readline):
            if tok.type in (tokenize.STRING, tokenize.COMMENT) or tok.type == getattr(
                tokenize, "FSTRING_MIDDLE", -1
            ):
                (r0, c0), (r1, c1) = tok.start, tok.end
                for r in range(r0, r1 + 1):
                    row = blank[r - 1]
                    start = c0 if r == r0 else 0
                    end = c1 if r == r1 else len(row)
                    row[start:end] = " " * (end - start)
    return ["".join(row) for row in blank]


def test_no_literal_joint_count():
    """n comes from the arm: no number of joints is written in the library (issue 20)."""
    found = literal_joint_counts(PACKAGE)
    unexplained = [
        (rel, code)
        for rel, code in found
        if not any(rel == m and snippet in code for m, snippet in NOT_A_JOINT_COUNT)
    ]
    assert not unexplained, unexplained
    # every allowance is still used: a stale one would hide a new literal on its line
    used = {(m, s) for m, s in NOT_A_JOINT_COUNT for rel, code in found if rel == m and s in code}
    assert used == set(NOT_A_JOINT_COUNT), set(NOT_A_JOINT_COUNT) - used


def test_the_joint_count_check_finds_one(tmp_path):
    (tmp_path / "mod.py").write_text("def f(n: int = 3):\n    q = np.zeros(6)\n    return q[:7]\n")
    assert len(literal_joint_counts(tmp_path)) == 3
