"""A Monte Carlo study summarised, written and read back.

* :func:`clopper_pearson` -- the exact (Clopper-Pearson) interval of a
  failure probability;
* :func:`method_summary` -- per method: failure probability with its 95 %
  interval, quantiles of max P_e and peak torque, the worst sample, the
  assumption and envelope counts;
* :func:`summary_document` -- the JSON summary (schema
  ``acm-design-montecarlo/1``, below); :func:`samples_csv` -- one row per
  sample and method;
* :func:`write_study` -- both, the figures, the study and design files and
  ``run.json`` into a folder, each file atomically; :func:`load_study_folder`
  reads such a folder back (:func:`rerun_from` re-runs one of its samples).

``montecarlo.json`` (deterministic: the same study gives the same file on any
engine, batch size and worker count)::

    schema    "acm-design-montecarlo/1"
    study     the study (the [montecarlo] table, resolved)
    design    experiments file, design set, model, trajectory
    checks    what "assumptions" and "envelope" mean (text)
    methods   per method: samples, stable, unstable, failures, tolerance_mm,
              marginal (the stable samples whose max_pe is within MARGINAL_RTOL of
              the tolerance: a failure verdict round-off may flip),
              failure_probability, failure_ci95 [low, high], quantiles
              {max_pe, peak_tau: {"5", "50", "95", "99"}; tau_max: one such
              per joint} over the stable samples (null without any), worst
              {index, reason, max_pe, unstable_at, drawn}, assumptions_held,
              envelope {checked, held, violated_with_assumptions,
              confirmed_violations: those also outside the envelope of analyze's
              guaranteed constants, the counterexamples to Theorem 2.1} (checked: the
              samples whose arm met the assumptions, possibly 0; null where the
              study does not check the envelope: a method without the Theorem
              2.1 states, or a study with delay or friction)

``run.json`` holds what differs between runs: engine, workers, batch, seconds,
runs per second.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
from scipy.stats import beta

from acm_design.errors import InputError
from acm_design.files import dumps, write_text

SCHEMA = "acm-design-montecarlo/1"
QUANTILES = (5, 50, 95, 99)
CONFIDENCE = 0.95
#: a sample whose max P_e is this close (relative) to the tolerance fails or not by
#: round-off: counted as ``marginal`` beside the failures (figures agree to ~1e-10)
MARGINAL_RTOL = 1e-6
FILES = {
    "summary": "montecarlo.json",
    "samples": "samples.csv",
    "study": "study.toml",
    "design": "design.toml",
    "run": "run.json",
    "experiments": "experiments.toml",  # a copy, when the experiments file is not a shipped one
}


def experiments_ref(source) -> str:
    """How a study folder names its experiments file: a shipped one by name, else the copy."""
    from acm_design.model.params import models_dir

    source = Path(source)
    shipped = models_dir() / source.name
    if source.resolve() == shipped.resolve():
        return source.stem  # found again on any machine (acm_design/models)
    return FILES["experiments"]  # copied into the folder by write_study


CHECKS = {
    "assumptions": (
        "Assumptions 3.1 (||D^-1 dD|| < 1) and 2.2 (Lemma 3.1) of each sample's arm against the "
        "nominal model, sampled at the study's check_points fixed (q, u) points of the design's "
        "search box: a sampled maximum, not a guaranteed one"
    ),
    "envelope": (
        "Theorem 2.1: the run is stable and ||x(t)|| <= (2.17), ||theta_hat(t) - theta|| <= "
        "(2.18) at every step, with c and theta (Lemma 3.2) from the same sampled constants; "
        "checked where both assumptions hold, for methods with states xf and theta_hat, and "
        "only without delay and friction (the theorem's model); the sampled constants are a "
        "sampled worst case, so each violation is re-checked against the envelope of the "
        "guaranteed constants analyze computes for that arm (dense sampling and IPOPT): only a "
        "confirmed violation is a counterexample"
    ),
}


def clopper_pearson(failures: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The exact two-sided interval of a binomial probability from ``failures`` of ``n``.

    ``[B(a/2; k, n-k+1), B(1-a/2; k+1, n-k)]`` with ``B`` the beta quantile and
    ``a = 1 - confidence``; 0 and 1 at the ends (k = 0, k = n).
    """
    if not 0 <= failures <= n or n < 1:
        raise InputError(f"clopper_pearson: {failures} failures of {n} samples")
    a = 1.0 - confidence
    low = 0.0 if failures == 0 else float(beta.ppf(a / 2, failures, n - failures + 1))
    high = 1.0 if failures == n else float(beta.ppf(1 - a / 2, failures + 1, n - failures))
    return low, high


def quantiles(values) -> dict | None:
    """``{"5": q5, "50": ..., "95": ..., "99": ...}`` (linear), None without values."""
    arr = np.asarray([v for v in values if v is not None], dtype=float)
    if arr.size == 0:
        return None
    return {str(p): float(np.quantile(arr, p / 100)) for p in QUANTILES}


def worst_sample(results) -> dict | None:
    """The earliest divergence if any sample diverged, else the largest max P_e."""
    if not results:
        return None
    unstable = [s for s in results if not s.stable]
    if unstable:
        w = min(unstable, key=lambda s: (s.unstable_at, s.index))
        reason = "earliest divergence"
    else:
        w = max(results, key=lambda s: (s.max_pe, -s.index))
        reason = "largest max P_e"
    return {
        "index": w.index,
        "reason": reason,
        "max_pe": w.max_pe,
        "unstable_at": w.unstable_at,
        "drawn": dict(w.drawn),
    }


def method_summary(results, tolerance_mm: float, envelope_checked: bool = False) -> dict:
    """The summary of one method's samples (module doc).

    ``envelope_checked``: whether the study checks this method's Theorem 2.1
    envelope (:func:`~acm_design.outputs.montecarlo_checks.envelope_applies`);
    then ``envelope`` is a count even when no sample met the assumptions.
    """
    n = len(results)
    stable = [s for s in results if s.stable]
    failures = sum(s.failed for s in results)
    checked = [s for s in results if s.envelope_held is not None]
    n_joints = len(stable[0].tau_max) if stable else 0
    envelope = None
    if envelope_checked or checked:
        envelope = {
            "checked": len(checked),
            "held": sum(bool(s.envelope_held) for s in checked),
            "violated_with_assumptions": sum(
                s.envelope_held is False and s.assumptions_hold for s in checked
            ),
            # of those, the runs that also leave the envelope of analyze's guaranteed constants
            "confirmed_violations": sum(s.envelope_confirmed is True for s in checked),
        }
    return {
        "samples": n,
        "stable": len(stable),
        "unstable": n - len(stable),
        "failures": int(failures),
        "tolerance_mm": tolerance_mm,
        "marginal": sum(
            abs(s.max_pe - tolerance_mm) <= MARGINAL_RTOL * tolerance_mm for s in stable
        ),
        "failure_probability": failures / n if n else None,
        "failure_ci95": list(clopper_pearson(int(failures), n)) if n else None,
        "quantiles": {
            "max_pe": quantiles(s.max_pe for s in stable),
            "peak_tau": quantiles(s.peak_tau for s in stable),
            "tau_max": [quantiles(s.tau_max[j] for s in stable) for j in range(n_joints)],
        },
        "worst": worst_sample(results),
        "assumptions_held": sum(s.assumptions_hold for s in results),
        "envelope": envelope,
    }


def _checks_envelope(ctx, method: str) -> bool:
    from acm_design.controllers import make_controller
    from acm_design.outputs.montecarlo_checks import envelope_applies

    arm = (ctx.model.arm.geometry_key(), ctx.model.arm.n_params)
    return envelope_applies(ctx.study, make_controller(method, ctx.suite.methods[method], arm))


def summary_document(result) -> dict:
    """``montecarlo.json`` of a :class:`~acm_design.outputs.montecarlo.StudyResult`."""
    ctx = result.context
    d = ctx.design
    return {
        "schema": SCHEMA,
        "study": ctx.study.as_dict(),
        "design": {
            "experiments": experiments_ref(d.source),
            "design_set": d.adaptive.name,
            "model": d.model,
            "trajectory": d.trajectory,
        },
        "checks": dict(CHECKS),
        "methods": {
            m: method_summary(result.of(m), ctx.study.tolerance_mm, _checks_envelope(ctx, m))
            for m in ctx.study.methods
        },
    }


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def samples_csv(result) -> str:
    """One row per method and sample (the :class:`SampleResult` fields and the drawn values)."""
    rows = list(result.samples)
    n = max((len(s.tau_max) for s in rows if s.tau_max), default=result.context.model.n)
    drawn = list(rows[0].drawn) if rows else []
    head = ["sample", "method", "status", "unstable_at_s", "max_pe_mm", "pe_1_mm", "pe_2_mm"]
    head += [f"tau_max{j + 1}_Nm" for j in range(n)] + [f"tau_rms{j + 1}_Nm" for j in range(n)]
    head += ["failed", "c_sampled", "assumption_3_1", "assumption_2_2", "envelope_held"]
    head += ["envelope_ratio", "envelope_confirmed", *drawn]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(head)
    for s in rows:
        taus = (list(s.tau_max) if s.tau_max else [None] * n) + (
            list(s.tau_rms) if s.tau_rms else [None] * n
        )
        line = [s.index, s.method, "stable" if s.stable else "unstable", s.unstable_at]
        line += [s.max_pe, s.pe_1, s.pe_2, *taus, s.failed, s.c, s.assumption_3_1]
        line += [s.assumption_2_2, s.envelope_held, s.envelope_ratio, s.envelope_confirmed]
        line += [s.drawn[k] for k in drawn]
        w.writerow([_cell(v) for v in line])
    return buf.getvalue()


def study_file_names() -> set[str]:
    """Every file name a study folder can hold (:data:`FILES` and the figures)."""
    from acm_design.outputs.montecarlo_plots import METRICS

    figures = {f"{k}-{m.replace('_', '-')}.png" for m in METRICS for k in ("ecdf", "hist")}
    return set(FILES.values()) | figures


def write_study(result, out, figures: bool = True) -> dict:
    """Write a study's files into folder ``out``, everything computed and drawn first.

    The files are written into a temporary folder first -- beside ``out`` when
    it does not exist yet (that folder then becomes ``out`` by one rename),
    inside ``out`` otherwise.  Then each file replaces its namesake in ``out``
    atomically (:func:`~acm_design.files.write_bytes`: a link is followed),
    and the files of an earlier study the new one does not have (its figures,
    an experiments copy) are removed; other files stay.  An error or an
    interrupt before that leaves ``out`` as it was; an error while installing
    is one line.

    Returns
    -------
    dict
        What was written: ``summary``, ``samples``, ``study``, ``design``,
        ``run`` and, with ``figures``, one ECDF and one histogram per metric
        (``ecdf-max-pe.png`` ...), by name.
    """
    import errno
    import os
    import shutil
    import tempfile

    from acm_design.files import write_bytes
    from acm_design.outputs.report_install import signals_held

    given = str(out)
    out = Path(os.path.realpath(out))  # a link to a folder: write where it points
    fresh = not out.exists()
    taken = sorted(n for n in study_file_names() if (out / n).is_dir())
    if taken:
        raise InputError(f"--out = {given!r}: {taken[0]!r} in it is a folder, not a file")
    try:
        home = out.parent if fresh else out
        home.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=home))
    except OSError as exc:
        raise InputError(f"--out = {given!r}: cannot write into it ({exc.strerror})") from None
    try:
        names = _write_files(result, stage, figures)
        with signals_held():
            if fresh:
                mask = os.umask(0)
                os.umask(mask)
                os.chmod(stage, 0o777 & ~mask)  # as mkdir would have made it (mkdtemp: 0o700)
                try:
                    os.rename(stage, out)
                    stage = None
                except OSError as exc:  # created meanwhile (another run): install file by file
                    if exc.errno not in (errno.EEXIST, errno.ENOTEMPTY, errno.EISDIR):
                        raise InputError(f"--out = {given!r}: {exc.strerror}") from None
            if stage is not None:
                for name in names.values():
                    write_bytes(out / name, (stage / name).read_bytes())
                for old in study_file_names() - set(names.values()):
                    if (out / old).is_file():
                        (out / old).unlink()
    except OSError as exc:
        raise InputError(f"--out = {given!r}: {exc.strerror or exc}") from None
    finally:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
    return {key: out / name for key, name in names.items()}


def _write_files(result, folder: Path, figures: bool) -> dict:
    """The study's files in ``folder``; returns their names by key."""
    from acm_design.analysis.design_files import design_file_text

    ctx = result.context
    names = dict(FILES)
    write_text(folder / names["summary"], dumps(summary_document(result), indent=2) + "\n")
    write_text(folder / names["samples"], samples_csv(result))
    write_text(folder / names["study"], study_toml(ctx.study))
    write_text(folder / names["design"], design_file_text(ctx.design))
    write_text(folder / names["run"], dumps(result.run, indent=2) + "\n")
    if experiments_ref(ctx.design.source) == FILES["experiments"]:
        text = Path(ctx.design.source).read_text(encoding="utf-8")
        write_text(folder / names["experiments"], text)
    else:
        names.pop("experiments")
    if figures:
        from acm_design.outputs.montecarlo_plots import METRICS, study_figure
        from acm_design.outputs.plots import save_figure

        for metric in METRICS:
            for kind in ("ecdf", "hist"):
                name = f"{kind}-{metric.replace('_', '-')}.png"
                save_figure(study_figure(result, metric, kind), folder / name)
                names[f"{kind}_{metric}"] = name
    return names


def study_toml(study) -> str:
    """A study as a TOML file that ``load_study`` reads back to the same study."""

    def value(v):
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, bool):
            return str(v).lower()
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        return repr(v)

    d = study.as_dict()
    lines = ["# acm-design Monte Carlo study (acm-design montecarlo --study FILE)", "[montecarlo]"]
    tables = {}
    for key, v in d.items():
        if isinstance(v, dict):
            tables[key] = v
        else:
            lines.append(f"{key} = {value(v)}")
    for key, table in tables.items():
        lines.append("")
        lines.append(f"[montecarlo.{key}]")
        lines.extend(f"{_key(k)} = {value(v)}" for k, v in table.items())
    return "\n".join(lines) + "\n"


def _key(k: str) -> str:
    return k if k.replace("_", "").isalnum() else f'"{k}"'


def load_study_folder(folder, toolchain="environment"):
    """The ``StudyContext`` of a folder that :func:`write_study` wrote (to re-run its samples)."""
    import json

    from acm_design.analysis.design_files import load_design_file
    from acm_design.outputs.montecarlo import make_context
    from acm_design.outputs.montecarlo_study import load_study
    from acm_design.simulation.experiments import load_experiments

    folder = Path(folder)
    for key in ("summary", "study", "design"):
        if not (folder / FILES[key]).is_file():
            raise InputError(
                f"{str(folder)!r}: no {FILES[key]} (not a folder written by acm-design montecarlo)"
            )
    try:
        summary = json.loads((folder / FILES["summary"]).read_text(encoding="utf-8"))
        experiments = summary["design"]["experiments"]
    except (OSError, ValueError, KeyError, TypeError):
        raise InputError(f"{folder / FILES['summary']}: not a Monte Carlo summary") from None
    if experiments == FILES["experiments"]:  # the copy beside the study
        experiments = folder / FILES["experiments"]
    design = load_design_file(folder / FILES["design"], experiments=experiments)
    study = load_study(folder / FILES["study"])
    return make_context(study, design, load_experiments(experiments), toolchain=toolchain)


def parse_sample_ref(text: str) -> tuple[Path, int]:
    """``"DIR:INDEX"`` -> (folder, index), one-line errors."""
    folder, sep, index = str(text).rpartition(":")
    if not sep or not folder or not index.strip().isdigit():
        raise InputError(f"--from-sample = {text!r}: expected DIR:INDEX (a study folder, a sample)")
    return Path(folder), int(index)


def rerun_from(text: str, method: str | None = None, toolchain="environment"):
    """``--from-sample DIR:INDEX``: that sample run alone with its signals (a SimResult)."""
    from acm_design.outputs.montecarlo import rerun_sample

    folder, index = parse_sample_ref(text)
    return rerun_sample(load_study_folder(folder, toolchain), index, method)
