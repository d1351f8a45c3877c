"""Labels beside points that do not overlap: the pole maps' (the report's, the explorer's).

:func:`pole_groups` groups the poles of A (3.17) the way a reader names them (a real
pole, or a complex pair ``re ± im j``, with its multiplicity); :func:`place_labels`
puts one text per point above or below it, on the first row where its box -- estimated
from the font size, the text's length and the axes' size, without drawing -- clears
every label placed before it and stays inside the axes.  Data in, artists out; nothing
here saves a figure.
"""

from __future__ import annotations

import numpy as np

#: width of a character as a fraction of the font size (DejaVu Sans: digits 0.64, the
#: minus and the parentheses less; a little wide, so that estimated boxes are not short)
CHAR_WIDTH = 0.66
#: height of a line of text as a fraction of the font size
LINE_HEIGHT = 1.3
#: gap [pt] between a point and its label, and between two labels
GAP = 6.0
PAD = 3.0


def pole_groups(poles, digits: int = 4) -> list[tuple[float, float, str]]:
    """``(re, im, text)`` of each distinct pole, a complex pair once (at its ``+im`` pole).

    Poles equal to ``digits`` significant digits are one group, ``(×k)`` when ``k > 1``;
    a complex pair reads ``-29.9 ± 1.21j``.
    """
    poles = np.asarray(poles, dtype=complex).ravel()
    keys = {}
    for p in poles:
        if p.imag < -1e-12 * max(1.0, abs(p)):  # the conjugate of a pole counted at +im
            continue
        key = (float(f"{p.real:.{digits}g}"), float(f"{abs(p.imag):.{digits}g}"))
        keys[key] = keys.get(key, 0) + 1
    groups = []
    for (re, im), count in sorted(keys.items()):
        text = f"{re:.{digits}g}" + (f" ± {im:.{digits - 1}g}j" if im > 0 else "")
        groups.append((re, im, text + (f" (×{count})" if count > 1 else "")))
    return groups


def _axes_points(ax) -> tuple[float, float]:
    """Width and height of the axes [pt] on its figure (before any layout pass)."""
    fig = ax.get_figure()
    w, h = fig.get_size_inches()
    box = ax.get_position()
    return box.width * w * 72.0, box.height * h * 72.0


def text_size(text: str, fontsize: float) -> tuple[float, float]:
    """Estimated width and height [pt] of one line of ``text`` at ``fontsize``."""
    return CHAR_WIDTH * fontsize * len(text), LINE_HEIGHT * fontsize


def _overlaps(a, b, pad: float = PAD) -> bool:
    return not (
        a[2] + pad <= b[0] or b[2] + pad <= a[0] or a[3] + pad <= b[1] or b[3] + pad <= a[1]
    )


def place_labels(ax, points, texts, fontsize: float = 8.0, rows: int = 8, markers=()) -> list:
    """One annotation per point, placed where it overlaps no other (module doc).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        With its limits set (the placement is in points of those limits).
    points : sequence of (x, y)
        Data coordinates of each labelled point.
    texts : sequence of str
        The labels.
    fontsize : float
    rows : int
        How many rows above and below a point are tried before the least crowded is taken.
    markers : sequence of (x, y), optional
        Further points (data coordinates) no label may cover; the labelled points are
        always among them.

    Returns
    -------
    list of matplotlib.text.Annotation
    """
    width, height = _axes_points(ax)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()

    def to_points(x, y):
        return (x - x0) / (x1 - x0) * width, (y - y0) / (y1 - y0) * height

    anchors = [to_points(x, y) for x, y in points]
    marks = anchors + [to_points(x, y) for x, y in markers]
    placed, artists = [], []
    for (x, y), (px, py), text in zip(points, anchors, texts, strict=True):
        w, h = text_size(text, fontsize)
        dx = min(max(px - w / 2, PAD), width - PAD - w) - (px - w / 2)  # inside, left-right
        best = None
        for k in range(2 * rows):
            level = k // 2
            up = k % 2 == 0
            bottom = py + GAP + level * (h + PAD) if up else py - GAP - h - level * (h + PAD)
            box = (px + dx - w / 2, bottom, px + dx + w / 2, bottom + h)
            inside = box[1] >= PAD and box[3] <= height - PAD
            clashes = sum(_overlaps(box, b) for b in placed)
            clashes += sum(  # nor over a marker
                _overlaps(box, (mx - 4, my - 4, mx + 4, my + 4), 0.0) for mx, my in marks
            )
            score = (0 if inside else 1, clashes, k)
            if best is None or score < best[0]:
                best = (score, box)
            if inside and clashes == 0:
                break
        box = best[1]
        placed.append(box)
        artists.append(
            ax.annotate(
                text,
                (x, y),
                textcoords="offset points",
                xytext=(box[0] + w / 2 - px, box[1] - py),
                ha="center",
                va="bottom",
                fontsize=fontsize,
                arrowprops={"arrowstyle": "-", "color": "0.6", "lw": 0.6, "shrinkA": 0},
            )
        )
    return artists


def label_poles(ax, poles, fontsize: float = 8.0) -> list:
    """:func:`place_labels` of :func:`pole_groups`: each distinct pole (pair) named once."""
    groups = pole_groups(poles)
    poles = np.asarray(poles, dtype=complex).ravel()
    return place_labels(
        ax,
        [(re, im) for re, im, _ in groups],
        [t for *_, t in groups],
        fontsize,
        markers=list(zip(poles.real, poles.imag, strict=True)),
    )
