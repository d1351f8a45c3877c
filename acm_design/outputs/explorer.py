"""The design explorer's engine: change a design, see poles, guarantee and tracking at once.

:class:`Explorer` holds a design and recomputes, on every :meth:`Explorer.set`,
the poles of A (3.17), the Lyapunov solution (2.5), the Theorem 2.1 constants,
every check, and the simulated hand error and torques of the proposed method
and its baseline in one environment.  The uncertainty constants depend only
on the payload and rounding, so they are computed once per pair and reused
(a change of gains costs one analysis without sampling and two ~15 ms
simulations).  :meth:`Explorer.draw` lays the state out on a figure (data and
drawing apart); ``acm-design explore --snapshot`` saves it headless.  The
interactive window with sliders is not built yet.
"""

from __future__ import annotations

import numpy as np

from acm_design.analysis.design import load_design_options
from acm_design.analysis.design_files import design_file_text
from acm_design.analysis.environments import UncertaintyStore
from acm_design.errors import InputError
from acm_design.outputs.sweep import SWEEPABLE


class Explorer:
    """A design under exploration (module doc).

    Parameters
    ----------
    simulator : Simulator
        Experiments file, model, settings (its design is the starting point).
    environment : str
        The environment simulated (default: the payload one, the paper's L).
    base : dict, optional
        Design options of the starting design (command line, design file);
        :meth:`set` changes are applied on top of them.
    """

    def __init__(self, simulator, environment: str | None = None, base: dict | None = None):
        self.sim = simulator
        self.base = dict(base or {})  # the starting design's options, kept under every change
        suite = simulator.suite
        self.environment = (
            environment or suite.environment(payload=True, rounded=False, delay=False).name
        ).upper()
        if self.environment not in suite.environments:
            raise InputError(
                f"environment {environment!r} unknown (known: {', '.join(suite.environments)})"
            )
        self.changes: dict = {}
        self.history: list[dict] = []
        self.store = UncertaintyStore()
        self.state = self._compute(self._design({}))

    def set(self, **changes) -> dict:
        """Change design options (``gamma=50``, ``payload=3``); returns the new state."""
        unknown = sorted(set(changes) - set(SWEEPABLE))
        if unknown:
            raise InputError(
                f"explore: unknown parameter(s) {', '.join(unknown)} "
                f"(known: {', '.join(SWEEPABLE)})"
            )
        merged = {**self.changes, **changes}
        design = self._design(merged)  # validated like the options
        self.history.append(self.changes)
        self.changes = merged
        self.state = self._compute(design)
        return self.state

    def undo(self) -> dict:
        """Back to the design before the last :meth:`set`."""
        if self.history:
            self.changes = self.history.pop()
            self.state = self._compute(self._design(self.changes))
        return self.state

    def _design(self, changes: dict):
        return load_design_options(self.sim.design.source, {**self.base, **changes})

    def design_file(self) -> str:
        """The current design as a design file (``--design FILE``)."""
        return design_file_text(self.state["design"])

    def _compute(self, design) -> dict:
        from acm_design.analysis.checks import analyze

        a = analyze(design, store=self.store)
        suite = self.sim.suite
        runs = {}
        if a.poles.holds:
            for method in (suite.proposed, suite.baseline):
                runs[method] = self.sim.run(f"{method}/{self.environment}", design=design)
        b = a.bounds
        return {
            "design": design,
            "changes": dict(self.changes),
            "poles": a.poles.poles,
            "slowest_pole": float(a.poles.poles.real.max()),
            "bounds": None
            if b is None
            else {k: getattr(b, k) for k in ("mu", "eps_bar", "d0", "d1", "d2")},
            "checks": a.checks(),
            "passed": a.passed,
            "runs": runs,
            "metrics": {m: r.metrics for m, r in runs.items()},
        }

    def draw(self, fig):
        """The state on ``fig``: poles, guarantee vs simulation, P_e(t), torques, checks."""
        s = self.state
        axes = fig.subplots(2, 3)
        ax = axes[0][0]
        p = np.asarray(s["poles"])
        ax.scatter(p.real, p.imag, marker="x", color="C3")
        ax.axvline(0, color="k", lw=0.8)
        ax.set_title(f"poles of A (3.17): slowest {s['slowest_pole']:.4g}")
        ax.set_xlabel("Re(s)")
        ax.grid(alpha=0.3)
        ax = axes[0][1]
        if s["bounds"]:
            names = list(s["bounds"])
            ax.bar(names, [s["bounds"][k] for k in names], color="C0", label="Theorem 2.1")
            acm = s["runs"].get(self.sim.suite.proposed)
            if acm is not None and "xf" in acm.signals:
                sig = acm.signals
                x = np.linalg.norm(np.vstack([sig["e"], sig["edot"], sig["xf"]]), axis=0)
                ax.bar(["max ||x||"], [x.max()], color="C1", label="simulated")
            ax.set_yscale("log")
            ax.legend(fontsize=7)
        ax.set_title("guarantee (2.12)-(2.16) beside the simulation")
        ax = axes[0][2]
        for k, (method, run) in enumerate(s["runs"].items()):
            t, pe = run.signals["t"][0], run.signals["hand_error"][0]
            ax.semilogy(
                t[1:], np.maximum(pe[1:], 1e-7), color=f"C{k}", label=f"{method}: {run.status}"
            )
        ax.set_title(f"P_e(t) [mm], environment {self.environment}")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
        ax = axes[1][0]
        for k, (method, m) in enumerate(s["metrics"].items()):
            if m is not None:
                joints = np.arange(len(m.tau_max))
                ax.bar(joints + 0.4 * k, m.tau_max, 0.4, color=f"C{k}", label=method)
        n = self.sim.model.n
        ax.set_xticks(np.arange(n) + 0.2, [f"joint {j + 1}" for j in range(n)])
        ax.set_title("peak |tau_i| [N m]")
        ax.legend(fontsize=7)
        ax = axes[1][1]
        ax.axis("off")
        lines = [f"[{'PASS' if ok else 'FAIL'}] {ref}" for ref, _, ok, _ in s["checks"]]
        ax.text(0, 1, "\n".join(lines), va="top", family="monospace", fontsize=7)
        ax.set_title("checks")
        ax = axes[1][2]
        ax.axis("off")
        changed = ", ".join(f"{k} = {v:g}" for k, v in s["changes"].items()) or "the paper's"
        ax.text(0, 1, f"design: {changed}", va="top", fontsize=8, wrap=True)
        return [a for row in axes for a in row]


def parse_set(items) -> dict:
    """``["gamma=50", "eps=0.1"]`` -> {"gamma": 50.0, "eps": 0.1} (one-line errors)."""
    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or name not in SWEEPABLE:
            raise InputError(
                f"--set {item!r}: expected NAME=VALUE with NAME one of {', '.join(SWEEPABLE)}"
            )
        try:
            out[name] = float(value)
        except ValueError:
            raise InputError(f"--set {item!r}: the value must be a number") from None
        if name in ("digits", "samples"):
            out[name] = int(out[name]) if out[name] == int(out[name]) else out[name]
    return out
