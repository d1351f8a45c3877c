"""A stability verdict with its margin: a run judged beside a perturbed twin.

Whether a run "leaves the divergence limits" (:mod:`acm_design.simulation.metrics`)
is a knife edge near the edge of stability: a sampled-data ACM at T = 4 ms
chatters from 0.75 s on, and whether the chatter escapes depends on the last
bit of the arithmetic (another BLAS kernel, an FMA build).  A verdict that a
study commits is therefore judged with its margin:

* the run is repeated with the true arm's parameters scaled by
  ``1 + PERTURBATION`` (1e-9: seven orders above round-off, far below any
  physical difference -- 5 ug of a 5 kg payload), its *twin*;
* the *amplification* is how much the twin's tracking error (e, e_dot) moved,
  relative to the perturbation and to the run's own error::

      amplification = max_t |x_twin(t) - x(t)| / (PERTURBATION max_t |x(t)|, |x_twin(t)|)

  over the samples both runs have.  A loop that contracts, or diverges by
  itself (exponential growth of the error, which the twin's grows with), gives
  1-1e3 (measured over Table 1 and every study of the report: at most 730); a
  chattering, chaotic one 6e7 and more (the ACM sampled at T = 3-5 ms, at
  200 Hz);
* **stable**: neither run diverges and amplification <= ``AMPLIFICATION_LIMIT``
  (1e6: round-off, 1e-16 relative, then moves the error by at most 1e-10 of
  itself -- far inside every tolerance, so no machine can see it diverge);
* **unstable**: both runs diverge, at times within ``TIME_TOLERANCE``, and
  amplification <= ``AMPLIFICATION_LIMIT`` (the divergence is the loop's,
  not the perturbation's);
* **marginal** otherwise (one run diverges and the other not, divergence
  times that differ, or an error that round-off can move).  A marginal
  verdict's figures are not a property of the design: another machine may
  find the run stable or unstable (the ACM sampled at T = 4 ms: stable on one
  kernel, diverging at 0.9685 s on another; on a third both runs diverge
  0.8 % apart, but only after 0.2 s of chaotic chatter).

:func:`judge` computes a :class:`Verdict`; nothing here draws or writes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

__all__ = [
    "AMPLIFICATION_LIMIT",
    "PERTURBATION",
    "TIME_TOLERANCE",
    "Verdict",
    "judge",
    "judged_row",
]

#: relative perturbation of the true arm's parameters in the twin run
PERTURBATION = 1e-9
#: a stable run whose twin moved by more than this (x PERTURBATION, relative) is marginal
AMPLIFICATION_LIMIT = 1e6
#: both runs diverge within this relative time of each other: unstable
TIME_TOLERANCE = 0.02

VERDICTS = ("stable", "unstable", "marginal")


@dataclass(frozen=True)
class Verdict:
    """Stability of a run with its margin (module doc).

    Attributes
    ----------
    verdict : {"stable", "unstable", "marginal"}
    unstable_at, twin_unstable_at : float or None
        When the run and its twin diverged [s] (None: they did not).
    amplification : float
        max |x_twin - x| / (PERTURBATION max(|x|, |x_twin|)) over the common samples.
    """

    verdict: str
    unstable_at: float | None
    twin_unstable_at: float | None
    amplification: float

    @property
    def margin(self) -> str:
        """The margin in words: the amplification against its limit, and what made a
        marginal verdict marginal."""
        amp = f"amplification {self.amplification:.2g}, limit {AMPLIFICATION_LIMIT:.0e}"
        if self.verdict == "stable":
            return amp
        if self.verdict == "unstable":
            return f"its perturbed twin diverges too, at t = {self.twin_unstable_at:.4f} s; {amp}"
        if (self.unstable_at is None) != (self.twin_unstable_at is None):
            which = "the run" if self.unstable_at is not None else "its perturbed twin"
            t = self.unstable_at if self.unstable_at is not None else self.twin_unstable_at
            return f"{which} alone diverges (t = {t:.4f} s); {amp}"
        if self.unstable_at is not None:
            return (
                f"the run diverges at t = {self.unstable_at:.4f} s, its perturbed twin at "
                f"{self.twin_unstable_at:.4f} s; {amp}"
            )
        return amp

    @property
    def status(self) -> str:
        """``stable``, ``unstable at t = ... s`` or ``marginal (...)``."""
        if self.verdict == "stable":
            return "stable"
        if self.verdict == "unstable":
            return f"unstable at t = {self.unstable_at:.4f} s"
        return f"marginal ({self.margin})"

    def to_json(self) -> dict:
        """JSON-ready form (``verdict``, ``margin`` text, ``amplification``)."""
        return {
            "verdict": self.verdict,
            "margin": self.margin,
            "amplification": float(self.amplification),
        }


def _amplification(a, b) -> float:
    n = min(a.signals["t"].shape[1], b.signals["t"].shape[1])
    x = np.vstack([a.signals["e"][:, :n], a.signals["edot"][:, :n]])
    y = np.vstack([b.signals["e"][:, :n], b.signals["edot"][:, :n]])
    scale = max(float(np.abs(x).max()), float(np.abs(y).max())) if n else 0.0
    if scale == 0.0:
        return 0.0
    return float(np.abs(y - x).max() / (PERTURBATION * scale))


def judge(run, spec):
    """Run ``spec`` and its twin; the nominal result and its :class:`Verdict`.

    Parameters
    ----------
    run : callable
        ``run(spec) -> SimResult`` (e.g. ``lambda s: sim.run(s, sample_rate=500)``).
    spec : RunSpec
        The run; its twin has ``p_true * (1 + PERTURBATION)``.

    Returns
    -------
    (SimResult, Verdict)
    """
    result = run(spec)
    twin = run(replace(spec, p_true=np.asarray(spec.p_true, float) * (1.0 + PERTURBATION)))
    amp = _amplification(result, twin)
    t1, t2 = result.unstable_at, twin.unstable_at
    if amp > AMPLIFICATION_LIMIT or (t1 is None) != (t2 is None):
        verdict = "marginal"
    elif t1 is None:
        verdict = "stable"
    else:
        verdict = "unstable" if abs(t1 - t2) <= TIME_TOLERANCE * max(t1, t2) else "marginal"
    return result, Verdict(verdict, t1, t2, amp)


def judged_row(row: dict, result, verdict: Verdict, reference: float | None, ratio: str) -> dict:
    """A study's row of a judged run: ``row`` plus ``status``, ``verdict``, ``margin``,
    ``amplification``, ``unstable_at``, ``max_pe`` and ``ratio`` (max P_e / ``reference``).

    Only a stable verdict has figures and only an unstable one a divergence time:
    a marginal run's are not a property of the design (module doc).
    """
    pe = result.metrics.max_pe if verdict.verdict == "stable" and result.metrics else None
    return {
        **row,
        "status": verdict.status,
        **verdict.to_json(),
        "unstable_at": verdict.unstable_at if verdict.verdict == "unstable" else None,
        "max_pe": pe,
        ratio: None if pe is None or not reference else pe / reference,
    }
