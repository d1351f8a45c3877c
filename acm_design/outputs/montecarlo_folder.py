"""A Monte Carlo study's folder (``--out``): written whole (``montecarlo.json``, ``samples.csv``,
the study and design files, ``run.json``, the figures), read back, and one sample of it re-run
alone (``simulate --from-sample``).  The summary it holds:
:mod:`acm_design.studies.montecarlo_stats`.
"""

from __future__ import annotations

import csv
import errno
import io
import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from acm_design.analysis.design_files import design_file_text, load_design_file
from acm_design.errors import InputError
from acm_design.files import dumps, write_bytes, write_text
from acm_design.outputs.report_install import signals_held
from acm_design.simulation.experiments import load_experiments
from acm_design.studies.montecarlo import make_context, rerun_sample
from acm_design.studies.montecarlo_stats import FILES, experiments_ref, summary_document
from acm_design.studies.montecarlo_study import load_study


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
    head += ["envelope_ratio", "envelope_confirmed", "limited_share", *drawn]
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
        line += [s.limited_share]
        line += [s.drawn[k] for k in drawn]
        w.writerow([_cell(v) for v in line])
    return buf.getvalue()


def study_file_names() -> set[str]:
    """Every file name a study folder can hold (:data:`FILES` and the figures)."""
    from acm_design.outputs.montecarlo_plots import METRICS  # matplotlib: lazily, see below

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
        # matplotlib, a heavy library, only when the figures are drawn: reading a folder
        # back (simulate --from-sample) and a study without --out never import it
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

    d = study.to_json()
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

    folder, index = parse_sample_ref(text)
    return rerun_sample(load_study_folder(folder, toolchain), index, method)
