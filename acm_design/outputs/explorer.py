"""The design explorer's engine: change a design, see poles, guarantee and tracking at once.

:class:`Explorer` holds a design and recomputes, on every :meth:`Explorer.set`,
the poles of A (3.17), the Lyapunov solution (2.5), the Theorem 2.1 constants,
every check, and the simulated hand error and torques of the compared methods
(the proposed one and its baseline by default) in one environment, with the
envelopes (2.17)-(2.18) against the proposed method's simulated ||x(t)||.
The uncertainty constants depend only on the payload, the rounding and the
search box, so they are computed once per pair and reused: a change of gains
costs one analysis without sampling and one ~15 ms simulation per method.

The state after each move is an :class:`ExplorerState` (data);
:mod:`acm_design.outputs.explorer_window` draws it, with the sliders and
buttons, on a figure (drawing).  ``acm-design explore`` opens that window or,
with ``--snapshot``, saves it headless.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from acm_design.analysis.design import load_design_options
from acm_design.analysis.design_files import design_file_text, merged_options, options_over
from acm_design.analysis.environments import UncertaintyStore
from acm_design.analysis.experiments_file import current_name
from acm_design.errors import InputError
from acm_design.simulation.delay_mode import ACTING, DelayMode
from acm_design.simulation.surprises import why_envelope_far, why_unstable
from acm_design.studies.sweep import SWEEPABLE, WHOLE

DELAY_MODES = ACTING  # the modes a delay acts in


@dataclass(frozen=True)
class ExplorerState:
    """Everything the explorer shows for one design.

    Attributes
    ----------
    design : Design
        The design (validated like the command-line options).
    changes : dict
        The explorer's changes on top of the starting design.
    environment, delay_mode : str
        Environment simulated; delay mode (``"none"`` without delay).
    analysis : Analysis
        :func:`acm_design.analysis.checks.analyze` of the design.
    runs : dict of str to SimResult
        One run per compared method (empty when A is not Hurwitz).
    envelope : TheoremCheck or None
        (2.17)-(2.18) against the proposed method's run, when both exist.
    seconds : float
        Time the update took (analysis and simulations).
    methods : tuple of str
        The methods compared.
    notes : tuple of str
        What would surprise, explained (:mod:`acm_design.simulation.surprises`): a run
        that diverges although every check passes; an envelope far above the error.
    """

    design: object
    changes: dict
    environment: str
    delay_mode: str
    analysis: object
    runs: dict
    envelope: object = None
    seconds: float = 0.0
    methods: tuple = field(default=())
    notes: tuple = field(default=())

    @property
    def poles(self) -> np.ndarray:
        """Eigenvalues of A (3.17)."""
        return np.asarray(self.analysis.poles.poles)

    @property
    def slowest_pole(self) -> float:
        """max Re of the poles (the stability margin is its negative)."""
        return float(self.poles.real.max())

    @property
    def bounds(self):
        """TheoremBounds of Theorem 2.1, or None."""
        return self.analysis.bounds

    @property
    def checks(self) -> list:
        """(reference, statement, passed, detail) of every check."""
        return self.analysis.checks()

    @property
    def passed(self) -> bool:
        """Every check passes."""
        return self.analysis.passed

    @property
    def metrics(self) -> dict:
        """Metrics of each compared method's run (None: diverged)."""
        return {m: r.metrics for m, r in self.runs.items()}

    @property
    def x_max(self) -> float | None:
        """Simulated max ||x(t)|| of the proposed method (None: not available)."""
        return None if self.envelope is None else float(self.envelope.x_norm.max())

    def summary(self) -> dict:
        """The figures as plain data (JSON-able)."""
        b = self.bounds
        return {
            "environment": self.environment,
            "delay_mode": self.delay_mode,
            "changes": dict(self.changes),
            "passed": self.passed,
            "slowest_pole": self.slowest_pole,
            "bounds": None
            if b is None
            else {k: getattr(b, k) for k in ("mu", "eps_bar", "d0", "d1", "d2")},
            "x_max": self.x_max,
            "envelope_holds": None if self.envelope is None else self.envelope.holds,
            "notes": list(self.notes),
            "runs": {
                m: {
                    "status": r.status,
                    "max_pe_mm": None if r.metrics is None else r.metrics.max_pe,
                    "peak_tau_Nm": None if r.metrics is None else list(r.metrics.tau_max),
                }
                for m, r in self.runs.items()
            },
        }


class Explorer:
    """A design under exploration (module doc).

    Parameters
    ----------
    simulator : Simulator
        Experiments file, model, settings, and the starting design: its design.
    environment : str, optional
        The environment simulated (default: the payload one, the paper's L).
    base : dict, optional
        Design options applied over the simulator's design to start from
        (:func:`~acm_design.analysis.design_files.options_over`: one that
        contradicts a value the simulator's design sets is refused in one line);
        :meth:`set` changes are applied on top of them.
    methods : sequence of str, optional
        Methods compared (default: the proposed one and its baseline).
    delay_mode : str, optional
        Delay mode of delay environments (default: the simulator's).

    Examples
    --------
    >>> ex = Explorer(Simulator(design=load_design(eps=0.05)))   # doctest: +SKIP
    >>> ex.set(gamma=50).metrics["ACM"].max_pe                   # doctest: +SKIP
    """

    def __init__(
        self,
        simulator,
        environment: str | None = None,
        base: dict | None = None,
        methods=None,
        delay_mode: str | None = None,
    ):
        self.sim = simulator
        suite = simulator.suite
        # the starting design's options (the simulator's design, base= over it), kept under
        # every change
        self.base = options_over(simulator.design, base, "Explorer")
        self.start = dict(self.base)
        methods = list(methods or (suite.proposed, suite.baseline))
        self.methods = tuple(dict.fromkeys(suite.check_methods(methods)))
        self.environment = self._environment(
            environment or suite.environment(payload=True, rounded=False, delay=False).name
        )
        self.delay_mode = self._delay_mode(delay_mode or simulator.settings.delay_mode)
        self.changes: dict = {}
        self.history: list[tuple] = []
        self.store = UncertaintyStore()
        self.previous: ExplorerState | None = None
        self.state = self._compute(self._design({}))

    # ----------------------------------------------------------------- moves
    def set(self, **changes) -> ExplorerState:
        """Change design options (``gamma=50``, ``payload=3``); returns the new state."""
        changes = {current_name(k, "explore"): v for k, v in changes.items()}
        unknown = sorted(set(changes) - set(SWEEPABLE))
        if unknown:
            raise InputError(
                f"explore: unknown parameter(s) {', '.join(unknown)} "
                f"(known: {', '.join(SWEEPABLE)})"
            )
        merged = merged_options(self.changes, changes)
        design = self._design(merged)  # validated like the options, before anything changes
        self._push()
        self.changes = merged
        return self._update(design)

    def select(self, environment: str | None = None, delay_mode: str | None = None):
        """Simulate another environment and/or delay mode; returns the new state."""
        env = self._environment(environment) if environment else self.environment
        mode = self._delay_mode(delay_mode) if delay_mode else self.delay_mode
        if (env, mode) == (self.environment, self.delay_mode):
            return self.state  # nothing changes: no move to undo
        self._push()
        self.environment, self.delay_mode = env, mode
        return self._update(self.state.design)

    def reset(self) -> ExplorerState:
        """Back to the paper's design (the experiments file's, no options); undoable."""
        self._push()
        self.base, self.changes = {}, {}
        return self._update(self._design({}))

    def undo(self) -> ExplorerState:
        """Back to the design (and environment) before the last move."""
        if self.history:
            self.base, self.changes, self.environment, self.delay_mode = self.history.pop()
            self._update(self._design(self.changes))
        return self.state

    def starting_design(self):
        """The design the explorer started from (the options it was given, no changes)."""
        return load_design_options(self.sim.design.source, self.start)

    def design_file(self) -> str:
        """The current design as a design file (``--design FILE``)."""
        return design_file_text(self.state.design)

    # -------------------------------------------------------------- internals
    def _push(self):
        self.history.append(
            (dict(self.base), dict(self.changes), self.environment, self.delay_mode)
        )

    def _environment(self, name: str) -> str:
        name = str(name).upper()
        if name not in self.sim.suite.environments:
            raise InputError(
                f"environment {name!r} unknown (known: {', '.join(self.sim.suite.environments)})"
            )
        return name

    @staticmethod
    def _delay_mode(mode: str) -> str:
        return DelayMode.parse(mode, known=DELAY_MODES).value

    def _design(self, changes: dict):
        return load_design_options(self.sim.design.source, merged_options(self.base, changes))

    def _update(self, design) -> ExplorerState:
        self.previous = self.state
        self.state = self._compute(design)
        return self.state

    def _compute(self, design) -> ExplorerState:
        from acm_design.analysis.checks import analyze
        from acm_design.simulation.guarantees import theorem_check

        start = time.perf_counter()
        a = analyze(design, store=self.store)
        suite = self.sim.suite
        env = suite.environments[self.environment]
        mode = self.delay_mode if env.delay else "none"
        runs = {}
        if a.poles.holds:
            for method in self.methods:
                name = f"{method}/{self.environment}"
                runs[method] = self.sim.run(name, design=design, delay_mode=mode)
        envelope = None
        proposed = runs.get(suite.proposed)
        if (
            proposed is not None
            and proposed.metrics is not None
            and a.bounds is not None
            and not env.delay
            and self.sim.controller(suite.proposed).theorem_2_1
        ):
            name = f"{suite.proposed}/{self.environment}"
            envelope = theorem_check(self.sim, name, proposed, store=self.store, design=design)
        return ExplorerState(
            design=design,
            changes=dict(self.changes),
            environment=self.environment,
            delay_mode=mode,
            analysis=a,
            runs=runs,
            envelope=envelope,
            seconds=time.perf_counter() - start,
            methods=self.methods,
            notes=self._notes(a, runs, envelope, design),
        )

    def _notes(self, a, runs: dict, envelope, design) -> tuple:
        """The state's surprises explained (:mod:`acm_design.simulation.surprises`)."""
        notes = []
        if a.passed:
            for method, res in runs.items():
                why = why_unstable(self.sim, f"{method}/{self.environment}", res, design)
                notes += [why] if why else []
        if envelope is not None:
            far = why_envelope_far(
                envelope.bounds,
                float(envelope.x_norm.max()),
                design.adaptive.leakage,
                envelope.constants.c,
                envelope.constants.theta,
                f"{self.sim.suite.proposed}/{self.environment}",
            )
            notes += [far] if far else []
        return tuple(notes)


def parse_set(items) -> dict:
    """``["gamma=50", "eps=0.1"]`` -> {"gamma": 50.0, "eps": 0.1} (one-line errors)."""
    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        name = current_name(name.strip(), f"--set {item!r}")
        if not sep or name not in SWEEPABLE:
            raise InputError(
                f"--set {item!r}: expected NAME=VALUE with NAME one of {', '.join(SWEEPABLE)}"
            )
        if name in out:
            raise InputError(f"--set {item!r}: {name} is set twice")
        try:
            out[name] = float(value)
        except ValueError:
            raise InputError(f"--set {item!r}: the value must be a number") from None
        if name in WHOLE:
            out[name] = int(out[name]) if out[name] == int(out[name]) else out[name]
    return out
