"""The paper's delay claim over the delay T: ``acm-design delay-sweep``.

The paper states that with the computational delay (T = 0.05 s) the maximum
error of ACM grows 2-3 times.  What is delayed is not said (the three delay
modes of :mod:`acm_design.simulation.closed_loop` and
:mod:`acm_design.simulation.sampled`), and one T says little about the trend.
For every delay mode and every T of a grid this runs the payload environment
with the delay (LD) for the proposed method and its baseline, and divides its
max P_e by that of the same environment without delay (L): the *growth*.
:func:`delay_claim` then says at which T and under which mode the proposed
method's growth lies in [2, 3], or that none does in the tested range.

:func:`delay_sweep` computes (data); its text and figure are
:mod:`acm_design.outputs.delay_sweep`'s.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from acm_design.errors import InputError
from acm_design.files import JsonDocument
from acm_design.limits import number_list
from acm_design.simulation.delay_mode import ACTING
from acm_design.simulation.verdict import judged_row

DEFAULT_DELAYS = (
    0.001,
    0.002,
    0.003,
    0.004,
    0.005,
    0.01,
    0.02,
    0.03,
    0.05,
)  # [s]: at least 2 steps of h
MODES = ACTING  # the modes a delay acts in
CLAIM = (2.0, 3.0)  # "grows 2-3 times"


@dataclass(frozen=True)
class DelaySweep(JsonDocument):
    """The delay claim over T: :func:`delay_sweep`'s result (the ``--json`` document).

    Attributes
    ----------
    environment : str
        The payload environment with the delay (LD) that every run uses.
    reference : str
        The same environment without the delay (L): the growth's denominator.
    delays : list of float
        The delays T swept [s], in the order run.
    modes : list of str
        The delay modes swept (:data:`MODES`).
    friction : str
        The true arm's joint friction mode (``none``: the paper's (3.1)).
    methods : dict
        Method -> ``reference_max_pe`` (max P_e of METHOD/reference [mm]; None
        when unstable) and ``modes``: mode -> one row per T (``delay`` [s],
        ``status``, ``verdict`` with its ``margin`` and ``amplification``
        (:mod:`acm_design.simulation.verdict`), ``unstable_at`` [s], ``max_pe``
        [mm], ``growth`` = max_pe / reference_max_pe [-]; figures only for a
        stable verdict).
    claim : dict
        :func:`delay_claim` for the proposed method: ``holds_at`` (``mode``,
        ``delay`` [s], ``growth`` [-] where the growth is in [2, 3]) and
        ``statement`` (one sentence).
    """

    environment: str
    reference: str
    delays: list
    modes: list
    friction: str
    methods: dict
    claim: dict


def parse_delays(text: str | None, step: float) -> tuple[float, ...]:
    """``"0.01,0.05"`` -> delays [s], each a positive whole number of steps h (one-line errors)."""
    delays = DEFAULT_DELAYS if text is None else number_list(text, "--delays", "delays [s]")
    for T in delays:
        k = T / step
        if not 0 < T <= 1.0 or abs(k - round(k)) > 1e-9 or round(k) < 2:
            raise InputError(
                f"--delays: T = {T!r} s must be in (0, 1] s and a whole number (>= 2) of "
                f"steps h = {step:g} s" + ("" if text else " (the default delays; give --delays)")
            )
    return tuple(sorted(set(delays)))


def delay_sweep(sim, delays=DEFAULT_DELAYS, modes=MODES, methods=None) -> DelaySweep:
    """Max P_e of METHOD/LD against T for each delay mode, and the growth over METHOD/L.

    Parameters
    ----------
    sim : Simulator
        Design, experiments file (which environment pair is L/LD), settings.
    delays : sequence of float
        T [s].
    modes : sequence of str
        Delay modes.
    methods : sequence of str, optional
        Default: the proposed method and its baseline.

    Returns
    -------
    DelaySweep
        The runs per method, mode and T, and the claim for the proposed method.
    """
    suite = sim.suite
    ref_env = suite.environment(payload=True, rounded=False, delay=False).name
    env = suite.environment(payload=True, rounded=False, delay=True).name
    methods = suite.check_methods(methods or [suite.proposed, suite.baseline])
    for mode in modes:
        if mode not in MODES:
            raise InputError(f"delay mode {mode!r} unknown (known: {', '.join(MODES)})")
    per_method = {}
    for method in methods:
        ref = sim.run(f"{method}/{ref_env}")
        ref_pe = None if ref.metrics is None else ref.metrics.max_pe
        per_mode = {}
        for mode in modes:
            runs = []
            for T in delays:
                s = _with_delay(sim, T)
                res, verdict = s.judge(f"{method}/{env}", delay_mode=mode)
                runs.append(judged_row({"delay": T}, res, verdict, ref_pe, "growth"))
            per_mode[mode] = runs
        per_method[method] = {"reference_max_pe": ref_pe, "modes": per_mode}
    return DelaySweep(
        environment=env,
        reference=ref_env,
        delays=list(delays),
        modes=list(modes),
        friction=sim.settings.friction,
        methods=per_method,
        claim=delay_claim(delays, per_method, suite.proposed),
    )


def delay_sweep_jobs(sim, delays=DEFAULT_DELAYS, modes=MODES, methods=None) -> list[tuple]:
    """``(key, build)`` of the compiled Functions :func:`delay_sweep` runs (same arguments).

    For :meth:`~acm_design.simulation.codegen.ArtifactStore.prefetch`.
    """
    suite = sim.suite
    ref_env = suite.environment(payload=True, rounded=False, delay=False).name
    env = suite.environment(payload=True, rounded=False, delay=True).name
    jobs = []
    for method in suite.check_methods(methods or [suite.proposed, suite.baseline]):
        jobs += sim.jobs(f"{method}/{ref_env}")
        for mode in modes:
            for T in delays:
                jobs += _with_delay(sim, T).jobs(f"{method}/{env}", delay_mode=mode)
    return jobs


def _with_delay(sim, T: float):
    """The simulator with another delay T (same artifacts: T is a runtime input)."""

    if T == sim.suite.delay_seconds:
        return sim
    return sim.variant(suite=replace(sim.suite, delay_seconds=T))


def delay_claim(delays, methods: dict, method: str) -> dict:
    """Where ``method``'s growth is in [2, 3]: ``holds_at`` (mode, T) pairs and a sentence.

    Parameters
    ----------
    delays : sequence of float
        The delays T swept [s].
    methods : dict
        Method -> its runs, as :attr:`DelaySweep.methods`.
    method : str
        The method the claim is about.
    """
    runs = methods.get(method)
    if runs is None:
        return {"holds_at": [], "statement": f"{method} was not run"}
    at = [
        {"mode": mode, "delay": r["delay"], "growth": r["growth"]}
        for mode, rs in runs["modes"].items()
        for r in rs
        if r["growth"] is not None and CLAIM[0] <= r["growth"] <= CLAIM[1]
    ]
    largest = max(
        (
            (r["growth"], mode, r["delay"])
            for mode, rs in runs["modes"].items()
            for r in rs
            if r["growth"] is not None
        ),
        default=None,
    )
    T = ", ".join(f"{t:g}" for t in delays)
    if at:
        where = "; ".join(f"{a['mode']} at T = {a['delay']:g} s (x{a['growth']:.3g})" for a in at)
        statement = f"{method}'s max P_e grows 2-3 times under: {where}"
    else:
        big = (
            ""
            if largest is None
            else f"; the largest growth is x{largest[0]:.3g} ({largest[1]}, T = {largest[2]:g} s)"
        )
        statement = (
            f"no delay mode and no T in {{{T}}} s makes {method}'s max P_e grow 2-3 times{big}"
        )
    unstable, marginal = [], []
    for mode, rs in runs["modes"].items():
        bad = [r["delay"] for r in rs if r["verdict"] == "unstable"]
        if bad:
            tail = all(r["verdict"] == "unstable" for r in rs if r["delay"] >= min(bad))
            unstable.append(
                f"{mode} from T = {min(bad):g} s"
                if tail
                else f"{mode} at T = {', '.join(f'{t:g}' for t in bad)} s"
            )
        edge = [r["delay"] for r in rs if r["verdict"] == "marginal"]
        if edge:
            marginal.append(f"{mode} at T = {', '.join(f'{t:g}' for t in edge)} s")
    if unstable:
        statement += f"; {method} is unstable under {'; '.join(unstable)}"
    if marginal:
        statement += (
            f"; {method} is marginal (at the edge of stability) under {'; '.join(marginal)}"
        )
    return {"holds_at": at, "statement": statement}
