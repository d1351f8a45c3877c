"""The explorer's update latency, for ``acm-design bench``.

A slider move recomputes the analysis (poles of A (3.17), P of (2.5), the
Theorem 2.1 constants, every check) and re-simulates the compared methods
("update"), then redraws the six panels and the canvas ("redraw").  The canvas
here is Agg with the idle draw deferred to the end of the event, as an
interactive backend does (TkAgg, QtAgg and ipympl draw with Agg too).

It times a renderer of ``outputs/``, so it lives here; the command passes
:func:`explorer_latency` to :func:`acm_design.studies.bench.run_bench` (a study
never imports ``outputs/``).
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg

from acm_design.outputs.explorer import Explorer
from acm_design.outputs.explorer_window import SIZE, ExplorerWindow
from acm_design.outputs.plots import new_figure

#: the slider moves timed: (slider, value as the slider holds it: log10 for log sliders)
MOVES = (
    tuple(("gamma", g) for g in (60.0, 80.0, 120.0, 140.0))
    + tuple(("Lambda", np.log10(v)) for v in (12.0, 16.0, 24.0, 28.0))
    + tuple(("eps", np.log10(v)) for v in (0.005, 0.02))
)


class _IdleCanvas(FigureCanvasAgg):
    """Agg whose ``draw_idle`` only marks the figure stale (drawn once per event)."""

    pending = False

    def draw_idle(self, *args, **kwargs):
        self.pending = True


def explorer_latency(sim, say=lambda _m: None, moves: int | None = None) -> dict:
    """Median update, redraw and total [s] of :data:`MOVES` (the first ``moves``), and a
    payload move's cost."""
    say("timing the explorer's slider moves")
    explorer = Explorer(sim)
    fig = new_figure(SIZE)
    canvas = _IdleCanvas(fig)
    window = ExplorerWindow(explorer, fig)
    canvas.draw()
    update, redraw, total = [], [], []
    timed = MOVES if moves is None else MOVES[: max(1, moves)]
    for name, value in timed:
        start = time.perf_counter()
        window.sliders[name].set_val(value)
        canvas.draw()  # the deferred idle draw
        total.append(time.perf_counter() - start)
        update.append(explorer.state.seconds)
        redraw.append(total[-1] - update[-1])
    start = time.perf_counter()
    window.sliders["payload"].set_val(3.0)
    canvas.draw()
    payload = time.perf_counter() - start
    return {
        "moves": len(timed),
        "update_median_s": statistics.median(update),
        "redraw_median_s": statistics.median(redraw),
        "total_median_s": statistics.median(total),
        "payload_move_s": payload,
        "methods": list(explorer.methods),
    }
