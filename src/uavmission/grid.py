"""Cell decomposition (paper eq. 1-3) with a flyable margin ring.

Cells of side ``D = 2R`` cover the bounding box of the area in the local
frame: ``m`` columns (x, east), ``n`` rows (y, north), cell ``(i, j)`` with
centre ``(x0 + i*D + R, y0 + j*D + R)``. Around them lies one ring of
margin cells (``i = -1`` or ``m``, ``j = -1`` or ``n``) that detours may use,
and beyond it a ring of walls, so neighbour look-ups need no bounds checks.

States: FREE (0, to cover), COVERED (1, used while planning), OBSTACLE (2,
the square meets a no-fly polygon), OUTSIDE (3, the square does not meet the
area: flyable, never covered), WALL (4, the sentinel ring).

Internally cells are flat indices into the padded ``(m + 4) x (n + 4)``
array: ``flat = (i + 2) * (n + 4) + (j + 2)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import numpy.typing as npt
import shapely
from shapely import STRtree

from .errors import ParameterError
from .field import LocalField, grid_count

PAD = 2
_AREA_EPS = 1e-9  # fraction of a cell's area below which an overlap is rounding noise


class CellState(IntEnum):
    FREE = 0
    COVERED = 1
    OBSTACLE = 2
    OUTSIDE = 3
    WALL = 4


@dataclass(frozen=True, kw_only=True, eq=False)
class Grid:
    """The cells of a field and their states."""

    m: int
    n: int
    cell_m: float
    x0_m: float
    y0_m: float
    state: npt.NDArray[np.int8]  # padded, shape (m + 4, n + 4)
    nofly_of: dict[int, str]  # flat index of an obstacle cell -> first no-fly zone it meets

    @property
    def radius_m(self) -> float:
        return self.cell_m / 2

    @property
    def stride(self) -> int:
        return self.n + 2 * PAD

    def flat(self, i: int, j: int) -> int:
        return (i + PAD) * self.stride + (j + PAD)

    def ij(self, flat: int) -> tuple[int, int]:
        a, b = divmod(int(flat), self.stride)
        return a - PAD, b - PAD

    def centre(self, flat: int) -> tuple[float, float]:
        i, j = self.ij(flat)
        return self.x0_m + (i + 0.5) * self.cell_m, self.y0_m + (j + 0.5) * self.cell_m

    def centres(self, flats: npt.ArrayLike) -> npt.NDArray[np.float64]:
        f = np.asarray(flats, dtype=np.int64)
        a, b = np.divmod(f, self.stride)
        x = self.x0_m + (a - PAD + 0.5) * self.cell_m
        y = self.y0_m + (b - PAD + 0.5) * self.cell_m
        return np.column_stack([x, y])

    def flyable(self) -> npt.NDArray[np.bool_]:
        s = self.state
        out: npt.NDArray[np.bool_] = (s != CellState.OBSTACLE) & (s != CellState.WALL)
        return out

    def free_flats(self) -> npt.NDArray[np.int64]:
        """Flat indices of the cells to cover (state FREE), column-major order."""
        return np.flatnonzero(self.state.ravel() == CellState.FREE).astype(np.int64)

    def count(self, st: CellState) -> int:
        return int(np.count_nonzero(self.state == st))

    def to_json(self) -> dict[str, object]:
        return {
            "m": self.m,
            "n": self.n,
            "cell_m": self.cell_m,
            "origin_x_m": self.x0_m,
            "origin_y_m": self.y0_m,
        }


def build_grid(lf: LocalField, cell_m: float, *, max_cells: int) -> Grid:
    """Decompose the local field into cells and classify each one."""
    minx, miny, maxx, maxy = lf.area.bounds
    m = grid_count(maxx - minx, cell_m)
    n = grid_count(maxy - miny, cell_m)
    if m * n > max_cells:
        raise ParameterError(
            "max_cells",
            f"the field needs {m} x {n} = {m * n:,} cells of {cell_m:g} m, more than --max-cells "
            f"{max_cells:,}; use a larger --radius or raise --max-cells",
        )
    M, N = m + 2 * PAD, n + 2 * PAD
    ii, jj = np.meshgrid(np.arange(M) - PAD, np.arange(N) - PAD, indexing="ij")
    x = minx + ii.ravel() * cell_m
    y = miny + jj.ravel() * cell_m
    boxes = shapely.box(x, y, x + cell_m, y + cell_m)
    eps_area = _AREA_EPS * cell_m * cell_m

    state = np.full(M * N, CellState.OUTSIDE, dtype=np.int8)
    walls = state.reshape(M, N)
    walls[0, :] = walls[-1, :] = CellState.WALL
    walls[:, 0] = walls[:, -1] = CellState.WALL
    inner = ((ii >= 0) & (ii < m) & (jj >= 0) & (jj < n)).ravel()
    idx = np.flatnonzero(inner)
    area = lf.area
    shapely.prepare(area)
    within = shapely.contains(area, boxes[idx])
    state[idx[within]] = CellState.FREE
    edge = idx[~within]
    hit = edge[shapely.intersects(area, boxes[edge])]
    if hit.size:
        ov = shapely.area(shapely.intersection(boxes[hit], area))
        state[hit[ov > eps_area]] = CellState.FREE

    nofly_of: dict[int, str] = {}
    if lf.nofly:
        tree = STRtree(boxes)
        for name, poly in lf.nofly:
            cand = tree.query(poly, predicate="intersects")
            cand = cand[state[cand] != CellState.WALL]
            if cand.size == 0:
                continue
            ov = shapely.area(shapely.intersection(boxes[cand], poly))
            for c in cand[ov > eps_area]:
                if state[c] != CellState.OBSTACLE:
                    state[c] = CellState.OBSTACLE
                    nofly_of[int(c)] = name

    return Grid(m=m, n=n, cell_m=cell_m, x0_m=minx, y0_m=miny, state=state.reshape(M, N), nofly_of=nofly_of)
