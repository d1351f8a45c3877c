"""Shared fixtures: the roboticstoolbox-python reference arm built independently."""

from __future__ import annotations

import contextlib
from dataclasses import replace

import numpy as np
import pytest


def rtb_round(x: float, digits: int) -> float:
    """Independent significant-digit rounding (printf-style) for the reference."""
    return 0.0 if x == 0 else float(f"{x:.{digits - 1}e}")


def rtb_puma(payload: float = 0.0, digits: int | None = None, armature: bool = True):
    """roboticstoolbox-python's Puma560 with friction removed, rebuilt link by link.

    The payload is lumped into link 6 here by hand (about the frame origin, then
    shifted to the new centre of mass); rounding uses printf-style formatting.
    A fresh DHRobot is built because roboticstoolbox caches its dynamics
    parameters after the first call (changing a link afterwards has no effect).
    """
    rtb = pytest.importorskip("roboticstoolbox")
    ref = rtb.models.DH.Puma560()
    links = []
    for i, lk in enumerate(ref.links):
        m, r, inertia, jm = float(lk.m), np.array(lk.r, float), np.array(lk.I, float), lk.Jm
        if digits is not None:
            m = rtb_round(m, digits)
            r = np.array([rtb_round(x, digits) for x in r])
            inertia = np.array([[rtb_round(x, digits) for x in row] for row in inertia])
            jm = rtb_round(jm, digits)
        if i == 5 and payload:
            # inertia of link and point mass (at the frame-6 origin) about the frame origin
            about_origin = inertia + m * (r @ r * np.eye(3) - np.outer(r, r))
            m_new = m + payload
            r_new = m * r / m_new
            inertia = about_origin - m_new * (r_new @ r_new * np.eye(3) - np.outer(r_new, r_new))
            m, r = m_new, r_new
        links.append(frictionless_like(lk, m, r, inertia, jm if armature else 0.0))
    return rtb.DHRobot(links, name="reference")


def frictionless_like(link, m, r, inertia, jm):
    """A roboticstoolbox RevoluteDH with ``link``'s geometry and gear, these inertial
    parameters, and no friction (the paper's model (3.1) has none)."""
    rtb = pytest.importorskip("roboticstoolbox")
    return rtb.RevoluteDH(
        d=link.d,
        a=link.a,
        alpha=link.alpha,
        m=m,
        r=r,
        I=inertia,
        Jm=jm,
        G=link.G,
        B=0.0,
        Tc=[0.0, 0.0],
    )


@pytest.fixture(scope="session", autouse=True)
def private_cache(tmp_path_factory):
    """Compiled libraries go to a cache of this test session (hermetic, built once).

    Under pytest-xdist the workers share one (the session's common temporary
    folder): a library one worker built is loaded by the others, and builders
    of the same library at once are safe (each renames its own build in).
    """
    import os

    old = os.environ.get("ACM_DESIGN_CACHE")
    if os.environ.get("PYTEST_XDIST_WORKER"):
        folder = tmp_path_factory.getbasetemp().parent / "acm-cache"
        folder.mkdir(exist_ok=True)
    else:
        folder = tmp_path_factory.mktemp("acm-cache")
    os.environ["ACM_DESIGN_CACHE"] = str(folder)
    yield
    if old is None:
        os.environ.pop("ACM_DESIGN_CACHE", None)
    else:
        os.environ["ACM_DESIGN_CACHE"] = old


@pytest.fixture(scope="session")
def rng():
    return np.random.default_rng(20261214)


#: relative size of the perturbation that stands in for another machine's round-off
OTHER_MACHINE = 1e-12


@contextlib.contextmanager
def another_machine():
    """Compute as another machine would: its floating point deliberately perturbed.

    * every model variant's inertial parameters scaled by 1 +- 1e-12 (alternating signs,
      after rounding: the last bits another BLAS or libm gives),
    * every run's initial joint angles scaled by 1 + 1e-12,
    * P of the Lyapunov equation (2.5) scaled by 1 +- 1e-12 (another LAPACK),
    * the C built with ACM_DESIGN_MARCH=native (FMA contraction: a*b+c rounded once),

    for the code run inside the ``with`` (in this process).  A figure or verdict that
    such a change moves beyond its tolerance is a knife edge (issue: trust).
    """
    import acm_design.simulation.simulate as simulate_mod
    from acm_design.model.robot import RobotModel

    plain = RobotModel.__dict__["_parameters"].func

    def perturbed(self):  # a data descriptor: wins over a value cached before the context
        cache = self.__dict__
        if "_another_machine" not in cache:
            p = plain(self)
            signs = np.where(np.arange(p.size) % 2 == 0, 1.0, -1.0)
            cache["_another_machine"] = p * (1.0 + OTHER_MACHINE * signs)
        return cache["_another_machine"]

    shifted = property(perturbed)
    build = simulate_mod.build_run_spec

    def build_shifted(*args, **kwargs):
        spec = build(*args, **kwargs)
        q = spec.initial_state["q"] * (1.0 + OTHER_MACHINE)
        return replace(spec, initial_state={**spec.initial_state, "q": q})

    from acm_design.analysis import error_system

    lyapunov = error_system.lyapunov_p

    def lyapunov_shifted(a, q):  # another LAPACK's last bits in P of (2.5), kept symmetric
        P = np.asarray(lyapunov(a, q))
        i, j = np.indices(P.shape)
        return P * (1.0 + OTHER_MACHINE * np.where((i + j) % 2 == 0, 1.0, -1.0))

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(RobotModel, "_parameters", shifted)
        mp.setattr(error_system, "lyapunov_p", lyapunov_shifted)
        mp.setattr(simulate_mod, "build_run_spec", build_shifted)
        mp.setenv("ACM_DESIGN_MARCH", "native")
        yield


#: a design that is not the paper's -- other gains (Theorem 3.1's Lambda), another gamma,
#: another epsilon of (2.9), a Q of its own for (2.5) -- for the tests that check that every
#: output shows the design it was given
CUSTOM_DESIGN = {
    "Lambda": [12.0, 10.0, 10.0],
    "gamma": 40.0,
    "eps": 0.2,
    "Q": [2.0, 2.0, 2.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
}


def custom_design_file(folder, **more):
    """:data:`CUSTOM_DESIGN` (and ``more`` fields) written as a design file in ``folder``."""
    from pathlib import Path

    fields = {**CUSTOM_DESIGN, **more}
    text = "".join(f"{k} = {v!r}\n" for k, v in fields.items())
    path = Path(folder) / "custom.toml"
    path.write_text(text)
    return path


# ------------------------------------------------------------------ figure checks


def drawn_texts(fig) -> list:
    """Every non-empty Text artist ``fig`` draws, rendered with the Agg canvas: titles,
    axis labels, legends, annotations, figure texts and the tick labels inside each axis'
    view (a Tick outside it exists but is not drawn)."""
    import math

    import matplotlib.text
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if not hasattr(fig.canvas, "get_renderer"):
        FigureCanvasAgg(fig)
    fig.canvas.draw()
    ticks, shown = set(), []
    for ax in fig.axes:
        for axis in ax._axis_map.values():
            lo, hi = sorted(axis.get_view_interval())
            span = hi - lo
            for tick in (*axis.get_major_ticks(), *axis.get_minor_ticks()):
                labels = (tick.label1, tick.label2)
                ticks.update(id(t) for t in labels)
                loc = tick.get_loc()
                if loc is None or not math.isfinite(loc):
                    continue
                if lo - 1e-9 * span <= loc <= hi + 1e-9 * span:
                    shown += [t for t in labels if t.get_visible()]
    others = [
        t
        for t in fig.findobj(matplotlib.text.Text)
        if id(t) not in ticks and t.get_visible() and t.get_figure() is not None
    ]
    return [t for t in [*others, *shown] if t.get_text().strip()]


def text_overlaps(fig, tolerance: float = 1.0) -> list[tuple[str, str]]:
    """Pairs of drawn texts (:func:`drawn_texts`) whose boxes overlap by more than
    ``tolerance`` pixels each way."""
    texts = drawn_texts(fig)
    renderer = fig.canvas.get_renderer()
    import matplotlib.text

    # the text's own box (an Annotation's would include its connecting line)
    boxes = [matplotlib.text.Text.get_window_extent(t, renderer) for t in texts]
    pairs = []
    for i in range(len(texts)):
        for j in range(i + 1, len(texts)):
            a, b = boxes[i], boxes[j]
            dx = min(a.x1, b.x1) - max(a.x0, b.x0)
            dy = min(a.y1, b.y1) - max(a.y0, b.y0)
            if dx > tolerance and dy > tolerance:
                pairs.append((texts[i].get_text(), texts[j].get_text()))
    return pairs


def texts_outside(fig) -> list[str]:
    """Drawn texts (:func:`drawn_texts`) that reach past the figure's edge (cut off)."""
    import matplotlib.text

    texts = drawn_texts(fig)
    renderer = fig.canvas.get_renderer()
    W, H = fig.bbox.width, fig.bbox.height
    out = []
    for t in texts:
        b = matplotlib.text.Text.get_window_extent(t, renderer)
        if b.x0 < -1 or b.y0 < -1 or b.x1 > W + 1 or b.y1 > H + 1:
            out.append(t.get_text())
    return out


def unaligned_rows(lines: list[str], left: int = 1) -> list[str]:
    """Rows of a text table whose columns do not line up with the header's (``lines[0]``): a
    left-aligned column (the first ``left``, names) must start where its header starts, from
    the second on, a right-aligned one (numbers) end where its header ends; cells are runs
    of text separated by two or more blanks, and a row with another number of cells (a
    group's title row, a status across the row) is not compared."""
    import re

    def cells(line):
        return [(m.start(), m.end()) for m in re.finditer(r"\S+(?: \S+)*", line)]

    def key(spans):
        return [s if i < left else e for i, (s, e) in enumerate(spans)][1:]

    head = cells(lines[0])
    return [
        line
        for line in lines[1:]
        if len(cells(line)) == len(head) and key(cells(line)) != key(head)
    ]
