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

Flights with the same ground track (under the paper's flight model a route on
a transit layer is sampled at the same x, y as on the survey altitude, to
1e-11 m; only its altitude differs) share their cells (:class:`_Ground`), and
which samples are near horizontally is found once per pair of ground tracks,
with :data:`GROUND_SLACK_M` to spare, then filtered by the very test on each
pair of flights: the same pairs, found once for every layer tried.
"""

from __future__ import annotations

import hashlib
import itertools
import weakref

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


GROUND_EPS_M = 1e-7  # flights whose samples are this near in x and y share a ground track
GROUND_SLACK_M = 1e-6  # horizontal pairs of ground tracks found this much wider (> 2 sqrt 2 GROUND_EPS_M)


def index_cell_m(horizontal_m: float) -> float:
    """The cells to index flights on for look-ups within ``horizontal_m``: a little wider, so that ground
    tracks' pairs can be found with :data:`GROUND_SLACK_M` to spare."""
    return max(horizontal_m, 1.0) + 1e-3


class _Ground:
    """What a sampled flight's index depends on: its x, y on cells of ``cell_m``, and which samples are
    horizontally near which of another ground track's (within a distance plus :data:`GROUND_SLACK_M`)."""

    def __init__(self, xy: FloatArray, cell_m: float) -> None:
        self.uid = next(_uid)
        self.xy = xy
        self.cell_m = cell_m
        coarse = _keys(xy, cell_m * COARSE)
        self.order: IntArray = np.argsort(coarse, kind="stable")
        self.cells, self.starts, self.counts = np.unique(coarse[self.order], return_index=True, return_counts=True)
        self.around: IntArray = np.unique((self.cells[:, None] + _NEIGHBOURS[None, :]).ravel())
        self.pairs: dict[tuple[int, float], tuple[IntArray, IntArray]] = {}
        self.cell_set: set[int] | None = None  # the coarse cells, for a quick "nowhere near"
        self.fine: tuple[IntArray, IntArray] | None = None  # fine cell keys sorted, and the samples in that order
        self.xy_3d = np.zeros((len(xy), 3))  # at altitude 0, for the horizontal look-ups
        self.xy_3d[:, :2] = xy


_GROUNDS: weakref.WeakValueDictionary[tuple[float, int, bytes], _Ground] = weakref.WeakValueDictionary()


def _ground(xy: FloatArray, cell_m: float) -> _Ground:
    """The ground track of ``xy`` shared with an earlier flight's within :data:`GROUND_EPS_M`, or a new one."""
    key = (cell_m, len(xy), hashlib.blake2b((np.round(xy, 3) + 0.0).tobytes(), digest_size=16).digest())
    found = _GROUNDS.get(key)
    if found is not None and np.abs(found.xy - xy).max(initial=0.0) <= GROUND_EPS_M:
        return found
    made = _Ground(xy, cell_m)
    if found is None:
        _GROUNDS[key] = made
    return made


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
        self.ground = _ground(np.ascontiguousarray(self.xyz[:, :2]), cell_m)
        g = self.ground
        self.order, self.cells, self.starts, self.counts, self.around = g.order, g.cells, g.starts, g.counts, g.around
        self._pairs: dict[tuple[int, float, float], tuple[IntArray, IntArray]] = {}
        self._points: dict[tuple[bytes, float, float], IntArray] = {}
        self._own_fine: tuple[IntArray, IntArray] | None = None  # as the ground's, on this flight's own x, y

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
        if horizontal_m + GROUND_SLACK_M > self.cell_m:  # no room for the slack: these flights alone
            return self._near_xy(other, horizontal_m, vertical_m, self.xyz, other.xyz)
        key = (other.ground.uid, horizontal_m)
        if key not in self.ground.pairs:
            far = np.inf  # horizontally only, on the ground tracks
            wide = horizontal_m + GROUND_SLACK_M
            self.ground.pairs[key] = self._near_xy(other, wide, far, self.ground.xy_3d, other.ground.xy_3d)
        i, j = self.ground.pairs[key]
        pa, pb = self.xyz[i], other.xyz[j]
        hit = (np.hypot(pa[:, 0] - pb[:, 0], pa[:, 1] - pb[:, 1]) < horizontal_m) & (
            np.abs(pa[:, 2] - pb[:, 2]) < vertical_m
        )
        return i[hit], j[hit]

    def _near_xy(
        self, other: Positions, horizontal_m: float, vertical_m: float, mine_xyz: FloatArray, other_xyz: FloatArray
    ) -> tuple[IntArray, IntArray]:
        """The pairs of :meth:`near` with the samples at ``mine_xyz`` and ``other_xyz`` (on the cells of both)."""
        shared = np.intersect1d(self.cells, other.around, assume_unique=True)
        if shared.size == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        mine = np.sort(self._in_cells(shared))
        i, j = other._close_to(mine_xyz[mine], horizontal_m, vertical_m, other_xyz)
        i = mine[i]
        order = np.lexsort((j, i))
        return i[order], j[order]

    def _close_to(
        self, a: FloatArray, horizontal_m: float, vertical_m: float, xyz: FloatArray
    ) -> tuple[IntArray, IntArray]:
        """Pairs (i, j) of a point a[i] and a sample j of this flight (at ``xyz``) within the separation: each
        point's cell looked up with its eight neighbours among this flight's samples sorted by cell."""
        if a.size == 0 or len(self) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        sorted_keys, order = self._fine_of(xyz)
        cells, inverse = np.unique(_keys(a[:, :2], self.cell_m), return_inverse=True)
        want = (cells[:, None] + _NEIGHBOURS[None, :]).ravel()  # each cell's neighbourhood, 9 per cell
        lo = np.searchsorted(sorted_keys, want, side="left").reshape(cells.size, 9)
        n = np.searchsorted(sorted_keys, want, side="right").reshape(cells.size, 9) - lo
        i = np.repeat(np.arange(a.shape[0], dtype=np.int64), n.sum(axis=1)[inverse])
        j = order[_ranges(lo[inverse].ravel(), n[inverse].ravel())]
        pa, pb = a[i], xyz[j]
        h = np.hypot(pa[:, 0] - pb[:, 0], pa[:, 1] - pb[:, 1])
        hit = (h < horizontal_m) & (np.abs(pa[:, 2] - pb[:, 2]) < vertical_m)
        return i[hit], j[hit]

    def _fine_of(self, xyz: FloatArray) -> tuple[IntArray, IntArray]:
        """The fine cell keys of ``xyz`` (the ground track's, or this flight's own) sorted, and the samples in
        that order."""
        mine = xyz is not self.ground.xy_3d
        if (self._own_fine if mine else self.ground.fine) is None:
            keys = _keys(xyz[:, :2], self.cell_m)
            order = np.argsort(keys, kind="stable")
            if mine:
                self._own_fine = (keys[order], order)
            else:
                self.ground.fine = (keys[order], order)
        out = self._own_fine if mine else self.ground.fine
        assert out is not None
        return out

    def near_point(self, point: FloatArray, horizontal_m: float, vertical_m: float) -> IntArray:
        """The samples (sorted) within ``horizontal_m`` horizontally and ``vertical_m`` vertically of ``point``."""
        p = np.asarray(point, dtype=np.float64).reshape(3)
        key = (p.tobytes(), horizontal_m, vertical_m)
        if key not in self._points:
            self._check(self, horizontal_m)
            cells = np.unique(_keys(p[None, :2], self.cell_m * COARSE)[0] + _NEIGHBOURS)
            if self.ground.cell_set is None:
                self.ground.cell_set = set(self.cells.tolist())
            if self.ground.cell_set.isdisjoint(cells.tolist()):  # nowhere near: no look-up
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
