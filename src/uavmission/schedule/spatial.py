"""Which samples of two flights are ever near each other, whenever they are flown.

Whether two drones conflict at a moment depends on when each flies each part
of its route; *where* each ever is does not. So the scheduler asks once per
pair of sampled flights which samples are within the separation of which
(``hypot(dx, dy) < horizontal_m`` and ``|dz| < vertical_m``, the very test
of the definition, ``separation.py``), and then, for every take-off delay and
wait it tries, only looks at those pairs in time. On a large field most
pairs of drones never come near (each covers its own region), and the rest
only where their commutes cross.

:class:`Positions` indexes a flight's samples on a grid of cells at least
the horizontal separation wide (two samples that near are in the same or
neighbouring cells), grouped in coarse cells of :data:`COARSE` cells a side:
two flights whose coarse cells never neighbour are apart without looking at
a single sample, and only the samples in coarse cells that do are compared.
"""

from __future__ import annotations

import itertools

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

COARSE = 4  # fine cells per coarse cell, a side
_ROW = np.int64(1) << 32  # a cell's key: ix * _ROW + iy
_NEIGHBOURS = np.array([dx * _ROW + dy for dx in (-1, 0, 1) for dy in (-1, 0, 1)], dtype=np.int64)
_uid = itertools.count()


def _keys(xy: FloatArray, cell_m: float) -> IntArray:
    ij = np.floor(xy / cell_m).astype(np.int64)
    out: IntArray = ij[:, 0] * _ROW + ij[:, 1]
    return out


def _ranges(starts: IntArray, counts: IntArray) -> IntArray:
    """The concatenation of ``arange(s, s + c)`` for every start s and count c."""
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    ends = np.cumsum(counts)
    out: IntArray = np.arange(total, dtype=np.int64) + np.repeat(starts - (ends - counts), counts)
    return out


class Positions:
    """A sampled flight's positions ``xyz`` ((n, 3)), indexed for :meth:`near` and :meth:`near_point`.

    ``cell_m`` must be at least the horizontal separation of every look-up. What :meth:`near` finds
    is kept (per other flight), so a pair of flights is compared once however often it is asked."""

    def __init__(self, xyz: FloatArray, cell_m: float) -> None:
        if cell_m <= 0:
            raise ValueError(f"expected cell_m > 0, got {cell_m}")
        self.uid = next(_uid)
        self.xyz = np.ascontiguousarray(xyz, dtype=np.float64)
        self.cell_m = cell_m
        coarse = _keys(self.xyz[:, :2], cell_m * COARSE)
        self.order: IntArray = np.argsort(coarse, kind="stable")
        self.cells, self.starts, self.counts = np.unique(coarse[self.order], return_index=True, return_counts=True)
        self.around: IntArray = np.unique((self.cells[:, None] + _NEIGHBOURS[None, :]).ravel())
        self._pairs: dict[tuple[int, float, float], tuple[IntArray, IntArray]] = {}
        self._points: dict[tuple[bytes, float, float], IntArray] = {}
        self._cell_set: set[int] | None = None  # the coarse cells, for a quick "nowhere near"
        self._fine: tuple[IntArray, IntArray] | None = None  # fine cell keys sorted, and the samples in that order

    def __len__(self) -> int:
        return len(self.xyz)

    def _in_cells(self, cells: IntArray) -> IntArray:
        """Indices of the samples in those coarse cells (sorted cell keys; absent ones are skipped)."""
        k = np.searchsorted(self.cells, cells)
        inside = k < self.cells.size
        k, cells = k[inside], cells[inside]
        k = k[self.cells[k] == cells]
        out: IntArray = self.order[_ranges(self.starts[k], self.counts[k])]
        return out

    def near(self, other: Positions, horizontal_m: float, vertical_m: float) -> tuple[IntArray, IntArray]:
        """Every pair (i, j) of a sample i of this flight and j of ``other`` within ``horizontal_m``
        horizontally and ``vertical_m`` vertically (strictly), sorted by i then j."""
        key = (other.uid, horizontal_m, vertical_m)
        if key not in self._pairs:
            self._pairs[key] = self._near(other, horizontal_m, vertical_m)
        return self._pairs[key]

    def _near(self, other: Positions, horizontal_m: float, vertical_m: float) -> tuple[IntArray, IntArray]:
        self._check(other, horizontal_m)
        shared = np.intersect1d(self.cells, other.around, assume_unique=True)
        if shared.size == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        mine = np.sort(self._in_cells(shared))
        i, j = other._close_to(self.xyz[mine], horizontal_m, vertical_m)
        i = mine[i]
        order = np.lexsort((j, i))
        return i[order], j[order]

    def _close_to(self, a: FloatArray, horizontal_m: float, vertical_m: float) -> tuple[IntArray, IntArray]:
        """Pairs (i, j) of a point a[i] and a sample j of this flight within the separation: each point's cell
        looked up with its eight neighbours among this flight's samples sorted by cell."""
        if a.size == 0 or len(self) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        if self._fine is None:
            keys = _keys(self.xyz[:, :2], self.cell_m)
            order = np.argsort(keys, kind="stable")
            self._fine = (keys[order], order)
        sorted_keys, order = self._fine
        cells, inverse = np.unique(_keys(a[:, :2], self.cell_m), return_inverse=True)
        want = (cells[:, None] + _NEIGHBOURS[None, :]).ravel()  # each cell's neighbourhood, 9 per cell
        lo = np.searchsorted(sorted_keys, want, side="left").reshape(cells.size, 9)
        n = np.searchsorted(sorted_keys, want, side="right").reshape(cells.size, 9) - lo
        i = np.repeat(np.arange(a.shape[0], dtype=np.int64), n.sum(axis=1)[inverse])
        j = order[_ranges(lo[inverse].ravel(), n[inverse].ravel())]
        pa, pb = a[i], self.xyz[j]
        h = np.hypot(pa[:, 0] - pb[:, 0], pa[:, 1] - pb[:, 1])
        hit = (h < horizontal_m) & (np.abs(pa[:, 2] - pb[:, 2]) < vertical_m)
        return i[hit], j[hit]

    def near_point(self, point: FloatArray, horizontal_m: float, vertical_m: float) -> IntArray:
        """The samples (sorted) within ``horizontal_m`` horizontally and ``vertical_m`` vertically of ``point``."""
        p = np.asarray(point, dtype=np.float64).reshape(3)
        key = (p.tobytes(), horizontal_m, vertical_m)
        if key not in self._points:
            self._check(self, horizontal_m)
            cells = np.unique(_keys(p[None, :2], self.cell_m * COARSE)[0] + _NEIGHBOURS)
            if self._cell_set is None:
                self._cell_set = set(self.cells.tolist())
            if self._cell_set.isdisjoint(cells.tolist()):  # nowhere near: no look-up
                self._points[key] = np.zeros(0, dtype=np.int64)
                return self._points[key]
            idx = np.sort(self._in_cells(cells))
            q = self.xyz[idx]
            hit = (np.hypot(p[0] - q[:, 0], p[1] - q[:, 1]) < horizontal_m) & (np.abs(p[2] - q[:, 2]) < vertical_m)
            self._points[key] = idx[hit]
        return self._points[key]

    def _check(self, other: Positions, horizontal_m: float) -> None:
        if other.cell_m != self.cell_m or horizontal_m > self.cell_m:
            raise ValueError(
                f"expected both flights indexed on cells of at least {horizontal_m} m, "
                f"got {self.cell_m} and {other.cell_m}"
            )
