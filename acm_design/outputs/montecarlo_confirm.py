"""A sampled Theorem 2.1 violation re-checked with the guaranteed constants of ``analyze``.

The envelope of a Monte Carlo sample uses *sampled* uncertainty constants
(:mod:`acm_design.outputs.montecarlo_checks`): maxima over fixed points, so
they can fall below the true worst case (b3 of the paper's arm with its 5 kg
payload against the rounded model: 1.10 sampled at 256 points, 1.35 from
``analyze``), which makes theta and the envelope (2.17)-(2.18) too tight.
A run leaving such an envelope is therefore only a candidate.
:func:`confirm_violations` recomputes, for each candidate, the constants of
its arm as ``analyze`` does (:func:`~acm_design.analysis.uncertainty.uncertainty_constants`:
dense sampling of the design's search box and IPOPT refinement, about a second
per arm) and runs the sample again against that envelope: the violation is
*confirmed* (a counterexample to Theorem 2.1, to be reported) only if the run
leaves it too.  Candidates are rare (none in the shipped studies), so this
costs nothing in a study without them.
"""

from __future__ import annotations

from dataclasses import replace

from acm_design.analysis.uncertainty import uncertainty_constants
from acm_design.outputs.montecarlo_draws import sample_arm


def is_candidate(sample) -> bool:
    """A sampled violation: the envelope failed while both sampled assumptions held."""
    return sample.envelope_held is False and sample.assumptions_hold


def confirm_violations(ctx, samples) -> list:
    """``samples`` with ``envelope_confirmed`` set on every candidate (module doc).

    Parameters
    ----------
    ctx : StudyContext
        The study.
    samples : sequence of SampleResult
        Its results (any order; returned in the same order).
    """
    samples = list(samples)
    todo = [k for k, s in enumerate(samples) if is_candidate(s)]
    if not todo:
        return samples
    from acm_design.outputs.montecarlo_evaluate import StudyEvaluator

    ev = StudyEvaluator(ctx, 1, 1)
    for k in todo:
        s = samples[k]
        arm = sample_arm(ctx.study, ev.base, s.index)
        refined = uncertainty_constants(arm.model, ev.nominal, ev.box, strict=False)
        spec = ev.spec(s.method, arm)
        env = ev.envelope(spec, refined)
        res = ev.runner.run([spec], [env])[0]
        applies = refined.assumption_3_1 and refined.assumption_2_2
        left = res.metrics is None or res.envelope["violations"] > 0
        samples[k] = replace(s, envelope_confirmed=bool(applies and left))
    return samples
