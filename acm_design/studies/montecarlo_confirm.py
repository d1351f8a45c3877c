"""A sampled Theorem 2.1 violation re-checked with the guaranteed constants of ``analyze``.

The envelope of a Monte Carlo sample uses *sampled* uncertainty constants
(:mod:`acm_design.studies.montecarlo_checks`): maxima over fixed points, so
they can fall below the true worst case (b3 of the paper's arm with its 5 kg
payload against the rounded model: 1.10 sampled at 256 points, 1.35 from
``analyze``), which makes theta and the envelope (2.17)-(2.18) too tight.
A run leaving such an envelope is therefore only a candidate.
:func:`confirm_violations` recomputes, for each candidate, the constants of
its arm as ``analyze`` does (:func:`~acm_design.analysis.uncertainty.uncertainty_constants`:
dense sampling of the design's search box and IPOPT refinement, about a second
per arm; the looser of those and the sampled constants, entry by entry:
:func:`guaranteed`) and runs the candidates again against that envelope, in
one compiled batch: the violation is
*confirmed* (a counterexample to Theorem 2.1, to be reported) only if the run
leaves it too.  Candidates are rare (none in the shipped studies), so this
costs nothing in a study without them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from acm_design.analysis.environments import UncertaintyStore
from acm_design.studies.montecarlo_checks import SampledConstants
from acm_design.studies.montecarlo_draws import sample_arm
from acm_design.studies.montecarlo_evaluate import StudyEvaluator


def is_candidate(sample) -> bool:
    """A sampled violation: the envelope failed while both sampled assumptions held."""
    return sample.envelope_held is False and sample.assumptions_hold


class GuaranteedConstants(SampledConstants):
    """The re-check's constants (:func:`guaranteed`): the fields of :class:`SampledConstants`."""


def guaranteed(refined, sampled: SampledConstants) -> GuaranteedConstants:
    """The looser of ``analyze``'s constants and the sampled ones, entry by entry.

    ``analyze``'s search is a dense sampling plus local (IPOPT) refinement of
    other points, so it is normally the looser one; taking c = min and
    b2-b4 = max of the two makes sure the re-check's envelope is never tighter
    than the one that failed.
    """
    c = min(refined.c, sampled.c)
    b2, b3, b4 = (max(getattr(refined, k), getattr(sampled, k)) for k in ("b2", "b3", "b4"))
    theta = np.array([b2 * b3 / c, (1 - c) / c, b2 * b4 / c]) if c > 0 else np.full(3, np.inf)
    low = min(refined.lemma_3_1_min, sampled.lemma_3_1_min)
    return GuaranteedConstants(c, b2, b3, b4, theta, low)


def confirm_violations(ctx, samples, threads: int = 1, say=None) -> list:
    """``samples`` with ``envelope_confirmed`` set on every candidate (module doc).

    The constants come from ``analyze``'s own code path with the design's
    ``[analysis]`` settings (samples, refine_starts, seed, box); the candidates
    are then run again in one compiled batch.

    Parameters
    ----------
    ctx : StudyContext
        The study.
    samples : sequence of SampleResult
        Its results (any order; returned in the same order).
    threads : int
        Threads of the re-check's compiled batch.
    say : callable, optional
        ``say(text)`` before the re-check starts (it takes ~0.35 s a candidate).
    """
    samples = list(samples)
    todo = [k for k, s in enumerate(samples) if is_candidate(s)]
    if not todo:
        return samples

    if say:
        say(f"re-checking {len(todo)} sampled envelope violation(s) with analyze's constants")

    ev = StudyEvaluator(ctx, threads, len(todo))
    store, settings = UncertaintyStore(), ctx.design.settings
    specs, envs, applies = [], [], []
    for k in todo:
        s = samples[k]
        arm = sample_arm(ctx.study, ev.base, s.index)
        refined = store.constants(arm.model, ev.nominal, settings, ev.sim.trajectory)
        sampled = ev.constants([arm])[0]
        const = guaranteed(refined, sampled)
        spec = ev.spec(s.method, arm)
        specs.append(spec)
        envs.append(ev.envelope(spec, const))
        applies.append(const.assumption_3_1 and const.assumption_2_2)
    for k, res, ok in zip(todo, ev.runner.run(specs, envs), applies, strict=True):
        left = res.metrics is None or res.envelope["violations"] > 0
        samples[k] = replace(samples[k], envelope_confirmed=bool(ok and left))
    return samples
