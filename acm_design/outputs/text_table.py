"""Tables as aligned text: every column as wide as its widest cell (the header's included).

The commands' text tables (the delay sweep, the sample-rate sweep, the realism study, the
joint scaling) are made here, so that a cell wider than its neighbours' (``unstable at t =
0.3520 s``, ``1.279 (x0.9999)``) widens its column instead of pushing the row's later cells
out of line.
"""

from __future__ import annotations

#: between two columns
GAP = "  "


def aligned(header: list, rows: list, left: int = 1) -> list[str]:
    """A table as text lines: the first ``left`` columns left-aligned, the others
    right-aligned, each as wide as its widest cell; trailing blanks stripped.

    Parameters
    ----------
    header : list
        The column names (one per column).
    rows : list of list
        The cells (``str()`` of each), as many per row as the header has.
    left : int
        How many leading columns are left-aligned (names, not numbers).
    """
    cells = [[str(c) for c in header], *([str(c) for c in row] for row in rows)]
    for row in cells:
        if len(row) != len(header):
            raise ValueError(f"a row of {len(row)} cells in a table of {len(header)} columns")
    widths = [max(len(row[i]) for row in cells) for i in range(len(header))]
    return [
        GAP.join(
            f"{c:<{w}}" if i < left else f"{c:>{w}}"
            for i, (c, w) in enumerate(zip(row, widths, strict=True))
        ).rstrip()
        for row in cells
    ]
