"""Which modelling choices reproduce the paper's Table 2: ``acm-design reproduce``.

The paper does not print its parameter set and leaves several modelling
choices open.  An *interpretation* fixes each of them:

* ``digits`` -- significant digits kept in the designer's rounded model (the
  paper's "rounding off in its second significant digit": 2, or 1);
* ``armature`` -- the reflected motor inertia J_m G^2 in the arm (true and
  nominal alike) or not;
* ``friction`` -- joint friction of the true arm (:mod:`acm_design.model.friction`);
* ``delay_mode``, ``delay`` -- what the computational delay T delays, and T;
* ``Q`` -- the scale q of Q = q I in the Lyapunov equation (2.5), which the
  paper does not state (P, hence B^T P x of (2.8), scales with it).

The rounding *rule* is significant digits throughout (the toolkit's one rule,
:meth:`RobotModel.rounded`); armature is switched in the true and the nominal
arm together.

Every interpretation runs all the experiments of the paper's comparison (12:
ACM and CTM in six environments) on the one compiled artifact per controller
(the choices are runtime inputs), and is scored by its :func:`distance` to
Table 2: the mean over the 36 figures (max P_e, P_e(1), P_e(2)) of
|log10(ours / paper)| -- 0 is a perfect match, 1 a factor of ten on average;
a figure of an unstable run counts :data:`UNSTABLE_PENALTY` (a factor of 100).
The no-delay experiments do not depend on the delay choices and are run once
per (digits, armature, friction).

:func:`reproduce` computes the ranked grid (data); its text and figure are
:mod:`acm_design.outputs.reproduce`'s.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from acm_design.errors import InputError
from acm_design.files import JsonDocument
from acm_design.model.friction import FRICTION_MODES, check_mode
from acm_design.simulation.delay_mode import ACTING, DelayMode
from acm_design.simulation.experiments import Roles
from acm_design.studies.claims import claims
from acm_design.studies.table import FIGURES, method_ratios, table_rows

#: distances within this relative difference rank as a tie (the figures agree to ~1e-10
#: across machines, so a nearer pair is not ordered by the design but by round-off)
TIE_RTOL = 1e-6
#: |log10 ratio| counted for a figure of an unstable run (a factor of 100)
UNSTABLE_PENALTY = 2.0
DELAY_MODES = ACTING  # the modes a delay acts in
#: the command's default grid: 2 x 2 x 4 x 3 = 48 interpretations
DEFAULT_GRID = {
    "digits": (2, 1),
    "armature": (True, False),
    "friction": FRICTION_MODES,
    "delay_mode": DELAY_MODES,
}


@dataclass(frozen=True)
class Interpretation:
    """One set of the modelling choices the paper leaves open (module doc)."""

    digits: int
    armature: bool
    friction: str
    delay_mode: str
    delay: float
    Q: float = 1.0

    def label(self) -> str:
        """``digits 2, armature on, friction none, delay model 0.05 s`` (``, Q = 10 I``)."""
        return (
            f"digits {self.digits}, armature {'on' if self.armature else 'off'}, friction "
            f"{self.friction}, delay {self.delay_mode} {self.delay:g} s"
            + ("" if self.Q == 1.0 else f", Q = {self.Q:g} I")
        )


@dataclass(frozen=True)
class Reproduction(JsonDocument):
    """The ranked grid of interpretations: :func:`reproduce`'s result.

    The command's ``--json`` document is :meth:`to_json` without ``seconds``
    (the same input gives the same JSON).

    Attributes
    ----------
    interpretations : list of dict
        The interpretations ranked by distance, nearest first; each: the
        choices (``digits``, ``armature``, ``friction``, ``delay_mode``,
        ``delay`` [s], ``Q`` [-], as :class:`Interpretation`), ``label``,
        ``distance`` to Table 2 (mean |log10(ours / paper)| [-]),
        ``unstable`` (the experiments that are), ``rows`` (per experiment:
        ``status`` and the figures max P_e, P_e(1), P_e(2) [mm] beside the
        paper's), ``claims`` (claim id -> confirmed) and ``rank`` (ties share
        one, :func:`rank_by_distance`).
    penalty : float
        The |log10 ratio| counted for a figure of an unstable run [-]
        (:data:`UNSTABLE_PENALTY`).
    figures : int
        The figures of Table 2 each distance is the mean over [-].
    default : dict or None
        The toolkit's own interpretation (the simulator's settings):
        ``label``, ``rank``, ``distance`` [-]; None when it is not in the grid.
    seconds : float or None
        Wall-clock time of the grid [s] (volatile: not in ``--json``, so a
        document read back from the command's output has None).
    """

    interpretations: list
    penalty: float
    figures: int
    default: dict | None
    seconds: float | None = None


def distance(ours: dict, paper: dict, penalty: float = UNSTABLE_PENALTY) -> float:
    """Mean |log10(ours / paper)| over the figures both have (module doc).

    Parameters
    ----------
    ours, paper : dict
        Figure name -> value; ``ours[k]`` None (an unstable run) or <= 0 counts
        ``penalty``.  Figures the paper does not give are left out.
    """
    terms = []
    for key, ref in paper.items():
        if ref is None or not ref > 0:
            continue
        value = ours.get(key)
        terms.append(penalty if value is None or not value > 0 else abs(math.log10(value / ref)))
    if not terms:
        raise InputError("distance: no figure of the paper to compare with")
    return float(np.mean(terms))


def parse_grid(
    digits=None,
    armature=None,
    friction=None,
    delay_modes=None,
    delays=None,
    step: float = 5e-4,
    default_delay: float = 0.05,
    Q=None,
) -> list[Interpretation]:
    """The interpretations of a grid (each axis a sequence; None: the default axis)."""
    axes = {
        "digits": tuple(digits or DEFAULT_GRID["digits"]),
        "armature": tuple(DEFAULT_GRID["armature"] if armature is None else armature),
        "friction": tuple(friction or DEFAULT_GRID["friction"]),
        "delay_mode": tuple(delay_modes or DEFAULT_GRID["delay_mode"]),
        "delay": tuple(delays or (default_delay,)),
        "Q": tuple(Q or (1.0,)),
    }
    axes = {k: tuple(dict.fromkeys(v)) for k, v in axes.items()}  # each value once
    for q in axes["Q"]:
        if not (isinstance(q, (int, float)) and 1e-6 <= q <= 1e6):
            raise InputError(f"reproduce: Q scale = {q!r}: expected a number in [1e-06, 1e+06]")
    for d in axes["digits"]:
        if d not in (1, 2, 3, 4):
            raise InputError(f"reproduce: digits = {d!r}: expected 1, 2, 3 or 4")
    for f in axes["friction"]:
        check_mode(f, "reproduce: friction")
    for m in axes["delay_mode"]:
        DelayMode.parse(m, "reproduce: delay_modes", known=DELAY_MODES)
    for T in axes["delay"]:
        k = T / step
        if not 0 < T <= 1.0 or abs(k - round(k)) > 1e-9 or round(k) < 2:
            raise InputError(
                f"reproduce: delay T = {T!r} s must be in (0, 1] and a whole number of steps "
                f"h = {step:g} s"
            )
    out = [Interpretation(*p) for p in itertools.product(*axes.values())]
    if len(out) > 400:
        raise InputError(f"reproduce: {len(out)} interpretations; at most 400")
    return out


def reproduce(sim, interpretations, progress=None) -> Reproduction:
    """Run every interpretation and rank them by their distance to Table 2.

    Parameters
    ----------
    sim : Simulator
        The design, the experiments file (Table 2), the model and the settings
        (step, horizon) all interpretations share; its own settings are the
        default interpretation.
    interpretations : sequence of Interpretation
    progress : callable, optional
        ``progress(message)`` per group of runs.

    Returns
    -------
    Reproduction
        The interpretations ranked, and the default's rank and distance.
    """
    say = progress or (lambda _m: None)
    start = time.perf_counter()
    suite = sim.suite
    roles = Roles.of(suite).to_json(suite)
    exps = suite.experiments()
    no_delay = [e for e in exps if not e.environment.delay]
    with_delay = [e for e in exps if e.environment.delay]
    models = {}
    steady = {}  # (digits, armature, friction) -> no-delay results
    out = []
    for it in interpretations:
        key = (it.digits, it.armature, it.friction, it.Q)
        s = _interpretation_simulator(sim, it, models)
        if key not in steady:
            say(f"reproduce: {it.label()} (no-delay runs)")
            steady[key] = [s.run(e) for e in no_delay]
        say(f"reproduce: {it.label()}")
        results = steady[key] + [s.run(e) for e in with_delay]
        out.append(_scored(it, table_rows(suite, results), roles))
    out = rank_by_distance(out)
    here = _default_interpretation(sim)
    default = next((r for r in out if r["label"] == here.label()), None)
    return Reproduction(
        interpretations=out,
        penalty=UNSTABLE_PENALTY,
        figures=len(FIGURES) * len(exps),
        default=None
        if default is None
        else {"label": default["label"], "rank": default["rank"], "distance": default["distance"]},
        seconds=time.perf_counter() - start,
    )


def _interpretation_simulator(sim, it: Interpretation, models: dict):
    """A variant of ``sim`` with the choices of ``it`` (its design, settings, delay and arm).

    Parameters
    ----------
    sim : Simulator
        The shared design, experiments file, model file and settings.
    it : Interpretation
        The choices.
    models : dict
        Armature flag -> arm, filled on first use (one model load per flag).

    Returns
    -------
    Simulator
    """
    if it.armature not in models:
        models[it.armature] = sim.design.true_arm().with_armature(it.armature)
    design = replace(
        sim.design,
        settings=replace(sim.design.settings, digits=it.digits),
        adaptive=replace(sim.design.adaptive, Q=it.Q * np.eye(sim.design.adaptive.Q.shape[0])),
    )
    settings = replace(sim.settings, friction=it.friction, delay_mode=it.delay_mode)
    return sim.variant(
        design=design,
        suite=replace(sim.suite, delay_seconds=it.delay),
        settings=settings,
        model=models[it.armature],
    )


def _scored(it: Interpretation, rows: list[dict], roles: dict) -> dict:
    """One interpretation's entry of the grid: its distance to Table 2, figures and claims.

    Parameters
    ----------
    it : Interpretation
        The choices.
    rows : list of dict
        Its Table 2 rows (:func:`~acm_design.studies.table.table_rows`).
    roles : dict
        The experiments file's roles (proposed method and baseline).

    Returns
    -------
    dict
        The choices, ``label``, ``distance``, ``unstable``, ``rows``, ``claims``
        (unranked).
    """
    ours, paper = {}, {}
    for row in rows:
        for k, _, _ in FIGURES:
            ours[(row["experiment"], k)] = row[k]
            paper[(row["experiment"], k)] = row[f"paper_{k}"]
    ratio = method_ratios(rows, roles["proposed"], roles["baseline"])
    mini = {"roles": roles, "simulation": {"rows": rows, "ratio": ratio}}
    return {
        **asdict(it),
        "label": it.label(),
        "distance": distance(ours, paper),
        "unstable": [r["experiment"] for r in rows if r["max_pe"] is None],
        "rows": [{k: r[k] for k in ("experiment", "status", *_figure_keys())} for r in rows],
        "claims": {c["id"]: c["confirmed"] for c in claims(mini)},
    }


def _default_interpretation(sim) -> Interpretation:
    """The interpretation ``sim`` itself runs (Q scale NaN when its Q is not a multiple of I)."""
    Q0 = sim.design.adaptive.Q
    q0 = float(Q0[0, 0]) if np.array_equal(Q0, Q0[0, 0] * np.eye(Q0.shape[0])) else None
    return Interpretation(
        sim.design.settings.digits,
        bool(sim.model.arm.armature),
        sim.settings.friction,
        sim.settings.delay_mode,
        sim.suite.delay_seconds,
        q0 if q0 is not None else float("nan"),
    )


def rank_by_distance(rows: list[dict]) -> list[dict]:
    """``rows`` sorted by ``distance`` with a ``rank`` each; distances within
    :data:`TIE_RTOL` of a group's first are a tie: one rank (1, 2, 2, 4), the
    group in ``label`` order -- round-off never reorders near-equal distances."""
    ordered = sorted(rows, key=lambda r: (r["distance"], r["label"]))
    groups = []
    for r in ordered:
        first = groups[-1][0]["distance"] if groups else None
        if first is not None and r["distance"] <= first + TIE_RTOL * max(abs(first), 1e-300):
            groups[-1].append(r)
        else:
            groups.append([r])
    out = []
    for group in groups:
        rank = len(out) + 1
        for r in sorted(group, key=lambda r: r["label"]):
            r["rank"] = rank
            out.append(r)
    return out


def _figure_keys():
    return tuple(k for f, _, _ in FIGURES for k in (f, f"paper_{f}"))
