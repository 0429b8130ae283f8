"""Base tours: the square-wave tour (paper Fig. 4) and the lawnmower baseline.

Both are built in a canonical frame and then turned to the base's side.
Canonical frame: ``mc`` columns along the base's side, ``nc`` rows away from
it; row 0 is the row along the base's side, the base sits below column
``entry`` (the cell nearest to it).

Square wave, our reading of Fig. 4 (the text lacks the figure's detail):

* even ``mc``: enter row 0 at ``entry``, cover row 0 leftwards to column 0,
  then columns 0 .. mc-1 over rows 1 .. nc-1 as a square wave (up column 0,
  down column 1, ...; the last column goes down because mc is even), then
  row 0 from column mc-1 back to ``entry + 1``. The tour ends next to the
  entry, so the last drone lands close to the base.
* odd ``mc``: the same up to column mc-3 (which goes up), then the last two
  columns are swept as a horizontal square wave row by row from the top down
  to row 1, which brings the tour back next to row 0. With ``nc`` odd too,
  row 1 ends in column mc-2, one step off the corner: the tour passes
  (mc-1, 1) a second time (no hover) to reach row 0. No closed tour of an
  odd x odd grid visits each cell once, so one repeat is the minimum.
* one row (``nc == 1``) or one column (``mc == 1``): a straight sweep from
  the end nearer the base.

The lawnmower (boustrophedon) tour of the MUSCPP baseline sweeps rows
parallel to the base's side: row 0 from column 0 rightwards, row 1 back,
and so on, as in the paper's Fig. 1(a).
"""

from __future__ import annotations

from collections.abc import Callable
from enum import StrEnum

Cell = tuple[int, int]


class Side(StrEnum):
    SOUTH = "S"
    NORTH = "N"
    WEST = "W"
    EAST = "E"


def square_wave(mc: int, nc: int, entry: int) -> list[Cell]:
    """The canonical square-wave tour as (column, row) cells; see the module doc."""
    if mc < 1 or nc < 1:
        return []
    entry = min(max(entry, 0), mc - 1)
    if nc == 1:
        return [(u, 0) for u in range(mc)] if entry < mc / 2 else [(u, 0) for u in reversed(range(mc))]
    if mc == 1:
        return [(0, v) for v in range(nc)]
    tour: list[Cell] = [(u, 0) for u in range(entry, -1, -1)]
    wave_cols = mc if mc % 2 == 0 else mc - 2
    for u in range(wave_cols):
        rows = range(1, nc) if u % 2 == 0 else range(nc - 1, 0, -1)
        tour.extend((u, v) for v in rows)
    if mc % 2 == 1:
        a, b = mc - 2, mc - 1
        for k, v in enumerate(range(nc - 1, 0, -1)):
            tour.extend([(a, v), (b, v)] if k % 2 == 0 else [(b, v), (a, v)])
        if tour[-1] != (b, 1):
            tour.append((b, 1))  # odd x odd: the one repeated cell
    tour.extend((u, 0) for u in range(mc - 1, entry, -1))
    return tour


def lawnmower(mc: int, nc: int, entry: int) -> list[Cell]:
    """Boustrophedon rows parallel to the base's side, starting at column 0 of row 0."""
    del entry  # the baseline always starts in the corner
    tour: list[Cell] = []
    for v in range(nc):
        cols = range(mc) if v % 2 == 0 else range(mc - 1, -1, -1)
        tour.extend((u, v) for u in cols)
    return tour


TourBuilder = Callable[[int, int, int], list[Cell]]


def canonical_dims(side: Side, m: int, n: int) -> tuple[int, int]:
    """(columns along the side, rows away from it) of an m x n grid."""
    return (m, n) if side in (Side.SOUTH, Side.NORTH) else (n, m)


def to_grid(side: Side, m: int, n: int, u: int, v: int) -> Cell:
    """Canonical (u, v) -> grid (i, j) for a base on ``side`` of an m x n grid.

    Each map is a rotation, so the square wave keeps its shape: SOUTH is the
    identity, NORTH a half turn, WEST and EAST quarter turns.
    """
    if side is Side.SOUTH:
        return u, v
    if side is Side.NORTH:
        return m - 1 - u, n - 1 - v
    if side is Side.WEST:
        return v, n - 1 - u
    return m - 1 - v, u


def entry_index(side: Side, m: int, n: int, i: int, j: int) -> int:
    """The canonical column of grid cell (i, j) along ``side``."""
    if side is Side.SOUTH:
        return i
    if side is Side.NORTH:
        return m - 1 - i
    if side is Side.WEST:
        return n - 1 - j
    return j


def oriented_tour(builder: TourBuilder, side: Side, m: int, n: int, entry: int) -> list[Cell]:
    """A tour of an m x n grid (cells (i, j)) for a base on ``side``, entering at ``entry``."""
    mc, nc = canonical_dims(side, m, n)
    return [to_grid(side, m, n, u, v) for u, v in builder(mc, nc, entry)]


def nearest_side(x: float, y: float, x0: float, y0: float, x1: float, y1: float) -> Side:
    """The side of the box [x0, x1] x [y0, y1] nearest to (x, y); ties go S, N, W, E."""
    gaps = {
        Side.SOUTH: abs(y - y0),
        Side.NORTH: abs(y1 - y),
        Side.WEST: abs(x - x0),
        Side.EAST: abs(x1 - x),
    }
    return min(gaps, key=lambda s: gaps[s])
