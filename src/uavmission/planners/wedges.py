"""Wedge starts for the local search: each drone a loop around its base, out along one side, back the other.

A drone that covers a contiguous stretch of one tour far from its base flies out and back over cells
it does not cover. Here the cells around each base are ordered by angle and cut into consecutive
*wedges*, one per drone; inside its wedge a drone flies out along one half (a serpentine over rings
one cell side wide, nearest ring first) and back along the other (farthest ring first), so it covers
cells on the way out and on the way back, and takes off and lands next to the base.

The wedges are balanced by bisection on the budget: a greedy cut in angle order gives every wedge as
many cells as fit the budget (its exact time under the search's tables, ``Problem``), and the
smallest budget for which the fleet suffices wins. With several bases, each cell belongs to its
nearest base and the greedy counts the wedges of all bases together. ``halves`` > 2 cuts a wide
wedge into that many spokes instead, out and back in turn (an even number ends near the base).
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..search import Station
from .bisect import least_budget

if TYPE_CHECKING:
    from .improve import Problem

Order = npt.NDArray[np.int64]
Floats = npt.NDArray[np.float64]


def _around(p: Problem, stations: list[Station]) -> list[tuple[Order, Floats, Floats]]:
    """Per base with cells: its cells in angle order (from the widest empty gap), their angles and radii."""
    xy = p.xy
    base = np.asarray(p.base_of)
    out = []
    for b in np.unique(base).tolist():
        idx = np.flatnonzero(base == b)
        dx, dy = xy[idx, 0] - stations[b].x_m, xy[idx, 1] - stations[b].y_m
        ang = np.arctan2(dy, dx)
        r = np.hypot(dx, dy)
        order = np.lexsort((r, ang))
        a = ang[order]
        gaps = np.diff(np.concatenate([a, [a[0] + 2 * math.pi]]))
        cut = (int(np.argmax(gaps)) + 1) % a.size  # start just after the widest gap, so no wedge straddles it
        order = np.roll(order, -cut)
        a = np.unwrap(ang[order])
        out.append((idx[order], a, r[order]))
    return out


def _wedge(cells: Order, ang: Floats, r: Floats, ring_m: float, halves: int) -> Order:
    """The cells of one wedge in flying order: ``halves`` spokes by angle, out and back in turn."""
    n = cells.size
    if n <= 2:
        return cells
    parts = np.array_split(np.arange(n), min(halves, n))  # the cells come in angle order
    ring = np.floor(r / ring_m).astype(np.int64)
    out = []
    for k, part in enumerate(parts):
        if part.size == 0:
            continue
        rk = ring[part]
        outward = k % 2 == 0
        far = int(rk.max())
        # the ring farthest out is flown towards the next spoke (outward) or from the previous one (back)
        flip = (far - rk) % 2 == 1
        theta = np.where(flip, -ang[part], ang[part])
        key = np.lexsort((theta, rk if outward else -rk))
        out.append(part[key])
    return cells[np.concatenate(out)]


def _time_s(p: Problem, route: Order) -> tuple[float, bool]:
    """A sortie's seconds under the search's tables, and whether it fits the battery."""
    assert p.w_np is not None
    w = p.w_np
    n = route.size
    fly = float(w[-1, route[0]] + w[route[:-1], route[1:]].sum() + w[route[-1], -1]) + p.fixed_fly_s
    return p.time_s(fly, n), p.energy_ok(fly, n)


def wedge_routes(p: Problem, stations: list[Station], drones: int, halves: int = 2) -> list[list[int]] | None:
    """The balanced wedges around the bases (None: dense tables only, or no cut fits the fleet)."""
    if p.w_np is None or not p.cells:
        return None
    groups = _around(p, stations)
    ring_m = p.ctx.grid.cell_m
    cache: dict[tuple[int, int, int], tuple[float, bool, Order]] = {}

    def cost(g: int, a: int, b: int) -> tuple[float, bool, Order]:
        key = (g, a, b)
        if key not in cache:
            cells, ang, r = groups[g]
            route = _wedge(cells[a:b], ang[a:b], r[a:b], ring_m, halves)
            t, ok = _time_s(p, route)
            cache[key] = (t, ok, route)
        return cache[key]

    def greedy(budget_s: float) -> list[list[int]] | None:
        """Per base, the cuts [0, b1, ..., m] of its cells into wedges within ``budget_s`` (None: too many)."""
        cuts: list[list[int]] = []
        count = 0
        for g, (cells, _, _) in enumerate(groups):
            a, m = 0, cells.size
            mine = [0]
            while a < m:
                if count == drones:
                    return None
                lo, hi = a + 1, m  # the largest b in [a + 1, m] whose wedge fits (time grows with b, nearly)
                t, ok, _ = cost(g, a, lo)
                if t > budget_s or not ok:
                    return None
                while lo < hi:
                    mid = (lo + hi + 1) // 2
                    t, ok, _ = cost(g, a, mid)
                    if t <= budget_s and ok:
                        lo = mid
                    else:
                        hi = mid - 1
                count += 1
                mine.append(lo)
                a = lo
            cuts.append(mine)
        return cuts

    whole = [cost(g, 0, cells.size) for g, (cells, _, _) in enumerate(groups)]
    hi = max(t for t, _, _ in whole) * (1 + 1e-9) + 1e-6
    best = greedy(hi) if all(ok for _, ok, _ in whole) else None
    lo = 0.0
    if best is None:  # one wedge per base does not fit the battery: find a budget that does
        hi = max(1.0, hi)
        for _ in range(30):
            hi *= 2
            if (best := greedy(hi)) is not None:
                break
        else:
            return None
    assert best is not None
    best = least_budget(greedy, lo, hi, best, rel=1e-4, floor=0.0, rounds=30)
    routes = [cost(g, a, b)[2].tolist() for g, mine in enumerate(best) for a, b in itertools.pairwise(mine)]
    return routes + [[] for _ in range(drones - len(routes))]
