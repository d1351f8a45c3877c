"""The paper's claim measured: "a relatively small number of parameters to be estimated,
which is independent of the number of joints" (Section 1) -- ``acm-design joint-scaling``.

For each design (default: the experiments file's own, the 3-joint PUMA 560, and every
shipped design file: the 6-joint PUMA 560, UR5, Panda), the arm's driven joints n and
rigid bodies, and for each method of the experiments file what its controller declares
(:attr:`~acm_design.controllers.base.Controller.estimates`): how many parameters it
estimates (its adaptive states) and how many states it has in all.  Beside Slotine and
Li's count, ``10 n`` (ten inertial parameters per link) and the column count and
numerical rank of the regressor Y of the arm
(:func:`acm_design.model.dynamics.regressor_functions`: the identifiable parameter
combinations).  With the runs (not ``counts_only``): the maximum hand error of every
method on the environment with a payload and rounded parameters and no delay (the
paper's LP; each design's own payload and rounding), a diverged run as its status.

:func:`joint_scaling` computes (data); :func:`findings` draws the conclusions from the
numbers; the text, table and figure are :mod:`acm_design.outputs.joint_scaling`'s.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from acm_design.analysis.design import load_design
from acm_design.analysis.design_files import load_design_file, shipped_designs
from acm_design.errors import InputError
from acm_design.files import JsonDocument
from acm_design.model.dynamics import regressor_functions
from acm_design.model.params import PARAMS_PER_LINK
from acm_design.simulation.codegen import STORE
from acm_design.simulation.simulate import Simulator

#: the name of the experiments file's own design (the paper's: its arm and reference)
PAPERS = "paper"
#: states of a random draw of the regressor per parameter (rows = n x draws > columns)
RANK_DRAWS_PER_PARAMETER = 2
#: a singular value of the stacked regressor below this fraction of the largest is zero
RANK_TOLERANCE = 1e-9
RANK_SEED = 0


@dataclass(frozen=True)
class JointScaling(JsonDocument):
    """:func:`joint_scaling`'s result (the ``--json`` document).

    Attributes
    ----------
    environment : str
        The environment every run uses (payload and rounded parameters, no delay).
    proposed : str
        The experiments file's proposed method (the ACM).
    methods : list of str
        Every method of the experiments file, in its order.
    errors_measured : bool
        Whether the runs were made (False: counts only; every ``max_pe`` None).
    arms : list of dict
        One per design, by n: ``design`` (as named), ``arm`` (model name),
        ``description``, ``n`` (driven joints), ``bodies`` (rigid bodies of the chain),
        ``payload_kg``, ``digits``, ``ten_per_link`` (10 n), ``ten_per_body`` (10 per
        rigid body), ``regressor_columns`` and
        ``regressor_rank`` (of Slotine and Li's Y; None for counts only), ``methods``:
        method -> ``controller``, ``estimates`` (the names of its adaptive states),
        ``estimated`` (how many parameters they hold), ``states`` (all its states),
        ``status`` (``stable``, ``unstable at t = ...``; None for counts only),
        ``max_pe`` [mm] (None unless stable).
    findings : dict
        :func:`findings` of the above.
    """

    environment: str
    proposed: str
    methods: list
    errors_measured: bool
    arms: list
    findings: dict


def default_designs() -> list[str]:
    """:data:`PAPERS` and every shipped design file (``models/*_design.toml``)."""
    return [PAPERS, *shipped_designs()]


def parse_designs(text: str | None) -> list[str]:
    """``"paper,ur5_design"`` -> names (default: :func:`default_designs`; one-line errors)."""
    if text is None:
        return default_designs()
    names = [x.strip() for x in text.split(",")]
    if not all(names):
        raise InputError(f"--designs = {text!r}: an empty entry")
    if len(set(names)) != len(names):
        raise InputError(f"--designs = {text!r}: a design named twice")
    shipped = shipped_designs()
    for name in names:
        path = Path(name)
        if name not in (PAPERS, *shipped) and not (path.suffix == ".toml" and path.is_file()):
            raise InputError(
                f"--designs = {text!r}: {name!r} is not {PAPERS}, an existing .toml file or a "
                f"shipped design ({', '.join(shipped)})"
            )
    return names


def load_named(name: str):
    """The Design of :data:`PAPERS` or of a design file (a path or a shipped name)."""
    return load_design() if name == PAPERS else load_design_file(name)


def simulators(names, settings=None, compile: bool = True, progress=None, toolchain=None):
    """``(name, Simulator)`` of each design (the designs checked, nothing compiled)."""
    return [
        (
            name,
            Simulator(
                design=load_named(name),
                settings=settings,
                compile=compile,
                progress=progress,
                toolchain=toolchain,
            ),
        )
        for name in names
    ]


def scaling_environment(sim) -> str:
    """The environment with a payload and rounded parameters and no delay (the paper's LP)."""
    return sim.suite.environment(payload=True, rounded=True, delay=False).name


def joint_scaling_jobs(sims) -> list[tuple]:
    """``(key, build)`` of the compiled Functions :func:`joint_scaling` runs, for
    :meth:`~acm_design.simulation.codegen.ArtifactStore.prefetch`."""
    jobs = []
    for _name, sim in sims:
        env = scaling_environment(sim)
        jobs += [job for m in sim.suite.methods for job in sim.jobs(f"{m}/{env}")]
    return jobs


def regressor_size(model) -> tuple[int, int]:
    """Column count and numerical rank of Slotine and Li's regressor Y of ``model``.

    Y (n x columns) is stacked at random (q, qdot, qdot_r, qddot_r) until it has
    :data:`RANK_DRAWS_PER_PARAMETER` rows per column; the rank counts the singular
    values above :data:`RANK_TOLERANCE` times the largest (the identifiable
    combinations of the parameters: what a minimal regressor would estimate).
    """
    arm = model.arm
    Y = regressor_functions(arm.geometry_key(), arm.n_params)["regressor"]
    columns = Y.size2_out(0)
    rng = np.random.default_rng(RANK_SEED)
    draws = -(-RANK_DRAWS_PER_PARAMETER * columns // model.n)  # ceil
    stacked = np.vstack(
        [np.asarray(Y(*rng.uniform(-np.pi, np.pi, (4, model.n)))) for _ in range(draws)]
    )
    s = np.linalg.svd(stacked, compute_uv=False)
    return columns, int(np.sum(s > RANK_TOLERANCE * s[0]))


def arm_row(name: str, sim, environment: str, counts_only: bool) -> dict:
    """One design's counts and (unless ``counts_only``) its runs on ``environment``."""
    model = sim.model
    columns, rank = (None, None) if counts_only else regressor_size(model)
    methods = {}
    for method in sim.suite.methods:
        c = sim.controller(method)
        row = {
            "controller": c.key,
            "estimates": list(c.estimates),
            "estimated": c.n_estimated,
            "states": c.states.size,
            "status": None,
            "max_pe": None,
        }
        if not counts_only:
            res = sim.run(f"{method}/{environment}")
            row["status"] = res.status
            row["max_pe"] = None if res.metrics is None else float(res.metrics.max_pe)
        methods[method] = row
    settings = sim.design.settings
    return {
        "design": name,
        "arm": sim.design.model,
        "description": model.arm.description,
        "n": model.n,
        "bodies": model.arm.n_links,
        "payload_kg": float(settings.payload),
        "digits": settings.digits,
        "ten_per_link": PARAMS_PER_LINK * model.n,
        "ten_per_body": PARAMS_PER_LINK * model.arm.n_links,
        "regressor_columns": columns,
        "regressor_rank": rank,
        "methods": methods,
    }


def joint_scaling(
    names=None,
    counts_only: bool = False,
    settings=None,
    compile: bool = True,
    progress=None,
    toolchain=None,
) -> JointScaling:
    """Parameter and state counts of every method on each design's arm, and its runs.

    Parameters
    ----------
    names : sequence of str, optional
        Designs: :data:`PAPERS` or design files (default: :func:`default_designs`).
    counts_only : bool
        Only what the controllers declare (no regressor, no simulation).
    settings : SimSettings, optional
        Step, horizon (default: the simulator's).
    compile : bool
        Compiled closed loops (default) or CasADi's VM.
    progress : callable, optional
        ``progress(message)`` before each design's runs.
    toolchain : Toolchain, optional
        Compiler, flags, cache (default: from the environment variables).

    Returns
    -------
    JointScaling
        One row per design, ordered by n (then as named), and the :func:`findings`.
    """
    say = progress or (lambda _m: None)
    sims = simulators(
        names or default_designs(), settings, compile and not counts_only, progress, toolchain
    )
    proposed = sims[0][1].suite.proposed
    methods = list(sims[0][1].suite.methods)
    for name, sim in sims[1:]:
        if (sim.suite.proposed, list(sim.suite.methods)) != (proposed, methods):
            raise InputError(
                f"{name}: its experiments file has other methods than {sims[0][0]}'s "
                f"({', '.join(sim.suite.methods)} against {', '.join(methods)})"
            )
    env = scaling_environment(sims[0][1])
    if not counts_only:  # the compilers beside the runs, one per CPU (none on the VM)
        STORE.prefetch(joint_scaling_jobs(sims), sims[0][1].toolchain, progress)
    arms = []
    for name, sim in sims:
        if not counts_only:
            say(f"joint scaling: {name} ({sim.model.n} joints) on {env}")
        arms.append(arm_row(name, sim, scaling_environment(sim), counts_only))
    arms.sort(key=lambda row: row["n"])  # stable: designs of one n as named
    return JointScaling(
        environment=env,
        proposed=proposed,
        methods=methods,
        errors_measured=not counts_only,
        arms=arms,
        findings=findings(arms, proposed, methods),
    )


def grows(ns: list, values: list) -> bool:
    """Whether ``values`` grow with ``ns``: never smaller on an arm of more joints than on
    one of fewer, and larger on the arms of the most joints than on those of the fewest
    (arms of the same n are not compared with each other)."""
    by_n = {}
    for n, value in zip(ns, values, strict=True):
        by_n.setdefault(n, []).append(value)
    ordered = [by_n[n] for n in sorted(by_n)]
    never_smaller = all(
        min(hi) >= max(lo) for i, lo in enumerate(ordered) for hi in ordered[i + 1 :]
    )
    return len(ordered) > 1 and never_smaller and min(ordered[-1]) > max(ordered[0])


def findings(arms: list, proposed: str, methods: list) -> dict:
    """What the numbers show (for the verdict).

    Returns
    -------
    dict
        ``n`` (per arm, by n); ``estimated``: method -> per arm; ``independent``:
        method -> whether its count is one number on every arm (only the methods that
        estimate anything); ``grows``: method -> whether its count grows with n;
        ``per_body_and_joint``: method -> whether it is 10 per rigid body plus one per
        joint (a motor inertia) on every arm; ``states``
        and ``states_grow`` likewise for all of a controller's states; with the runs,
        ``max_pe`` (method -> per arm, None where a run diverged), ``diverged`` (the
        ``design/method`` runs that did), ``smallest`` (per arm: the method of the
        smallest max P_e, None when none is stable), ``relative`` (method -> per arm, its
        max P_e over the proposed method's) and ``proposed_error_grows`` (None when a run
        of the proposed method diverged).
    """
    ns = [a["n"] for a in arms]
    per = {m: [a["methods"][m] for a in arms] for m in methods}
    estimated = {m: [r["estimated"] for r in rows] for m, rows in per.items()}
    states = {m: [r["states"] for r in rows] for m, rows in per.items()}
    adaptive = [m for m in methods if any(estimated[m])]
    out = {
        "n": ns,
        "estimated": estimated,
        "independent": {m: len(set(estimated[m])) == 1 for m in adaptive},
        "grows": {m: grows(ns, estimated[m]) for m in adaptive},
        "per_body_and_joint": {
            m: all(e == a["ten_per_body"] + a["n"] for e, a in zip(estimated[m], arms, strict=True))
            for m in adaptive
        },
        "states": states,
        "states_grow": {m: grows(ns, states[m]) for m in methods if any(states[m])},
    }
    if not arms or arms[0]["methods"][proposed]["status"] is None:
        return out  # counts only
    max_pe = {m: [r["max_pe"] for r in rows] for m, rows in per.items()}
    ref = max_pe[proposed]
    out["max_pe"] = max_pe
    out["diverged"] = [
        f"{a['design']}/{m}" for a in arms for m in methods if a["methods"][m]["max_pe"] is None
    ]
    out["smallest"] = [
        min(
            (m for m in methods if a["methods"][m]["max_pe"] is not None),
            key=lambda m: a["methods"][m]["max_pe"],
            default=None,
        )
        for a in arms
    ]
    out["relative"] = {
        m: [None if x is None or r is None else x / r for x, r in zip(max_pe[m], ref, strict=True)]
        for m in methods
        if m != proposed
    }
    out["proposed_error_grows"] = None if None in ref else grows(ns, ref)
    return out
