"""A lower bound on the makespan of any plan for a field and a set of bases.

With K free cells, ``r_(1) >= ... >= r_(K)`` the straight-line distances
from each free cell centre to its nearest base (sorted descending), N
drones, speed V, hover HT and cell side D, the *pigeonhole* bound is::

    LB_1 = max over k of  (HT + D/V) * ceil(k / N) + (2 * r_(k) - D) / V

Why: some drone covers at least ``c = ceil(k/N)`` of the k farthest cells
(pigeonhole). Each of them is at least ``r_(k)`` from every base, so that
drone flies at least ``r_(k)`` out and ``r_(k)`` home, at least D between two
of its cells (distinct cell centres are at least D apart), and hovers HT at
each: ``c*HT + (2*r_(k) + (c-1)*D) / V``. Obstacles, detours and the battery
only make plans longer, so the bound holds for every planner flying from
these bases; the tests check it against brute-force optima on tiny grids.

``lower_bound_s`` is the larger of ``LB_1`` and the *crossing* bound ``LB_2``
(:func:`crossing_bound_s`): LB_1 lets every drone that flies far cover cells
on its whole way out and back, LB_2 counts that there are too few cells near
one base for eight drones to do so, and that a drone which flies far has no
time left to hover at many cells. With several bases it seldom rises above
LB_1; with one base on a small field it does by up to 5 %.

``default_bases`` gives the bases the paper's planners place on a field
without bases of its own, for rows where the planner found no plan.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ..grid import Grid
from ..planners.areas import OUTER_SIDES, quadrant_blocks
from ..planners.base import edge_midpoint
from ..tour import Side

XY = tuple[float, float]


def nearest_base_m(centres: npt.ArrayLike, bases: Sequence[XY]) -> npt.NDArray[np.float64]:
    """Each cell centre's straight distance to its nearest base (metres), in the centres' order."""
    xy = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    if xy.shape[0] == 0:
        return np.zeros(0)
    if not bases:
        raise ValueError("expected at least one base, got none")
    b = np.asarray(bases, dtype=np.float64).reshape(-1, 2)
    r: npt.NDArray[np.float64] = np.hypot(xy[:, None, 0] - b[None, :, 0], xy[:, None, 1] - b[None, :, 1]).min(axis=1)
    return r


def nearest_base_desc_m(centres: npt.ArrayLike, bases: Sequence[XY]) -> npt.NDArray[np.float64]:
    """Each cell centre's straight distance to its nearest base, farthest first (metres)."""
    out: npt.NDArray[np.float64] = np.sort(nearest_base_m(centres, bases))[::-1]
    return out


def lower_bound_s(
    centres: npt.ArrayLike, bases: Sequence[XY], *, drones: int, speed_m_s: float, hover_s: float, cell_m: float
) -> float:
    """LB (seconds) for covering the cells at ``centres`` (K x 2, metres) from ``bases``."""
    r = nearest_base_desc_m(centres, bases)
    first = pigeonhole_bound_s(r, drones=drones, speed_m_s=speed_m_s, hover_s=hover_s, cell_m=cell_m)
    return crossing_bound_s(r, drones=drones, speed_m_s=speed_m_s, hover_s=hover_s, cell_m=cell_m, start_s=first)


def pigeonhole_bound_s(
    r_desc_m: npt.NDArray[np.float64], *, drones: int, speed_m_s: float, hover_s: float, cell_m: float
) -> float:
    """LB_1 (seconds) of the cells at these nearest-base distances (farthest first)."""
    if r_desc_m.size == 0:
        return 0.0
    k = np.arange(1, r_desc_m.size + 1)
    per_drone = -(-k // drones)  # ceil(k / N)
    terms = (hover_s + cell_m / speed_m_s) * per_drone + (2.0 * r_desc_m - cell_m) / speed_m_s
    return max(0.0, float(terms.max()))


def crossing_bound_s(
    r_desc_m: npt.NDArray[np.float64],
    *,
    drones: int,
    speed_m_s: float,
    hover_s: float,
    cell_m: float,
    start_s: float,
    rel: float = 1e-4,
) -> float:
    """LB_2 (seconds), at least ``start_s`` (a proven bound, LB_1): the least makespan T that the
    argument below cannot rule out, by bisection (the value returned is one it ruled out, or
    ``start_s``).

    Let ``r(p)`` be the distance from p to the nearest base: it is 0 at every base and changes by
    at most 1 m per metre flown. Drone i's sorties, end to end, are a path of length L_i from a base
    to a base; it hovers at the centres of the c_i cells it covers, the farthest at ``r = x_i``.
    Let ``h = min(D/2, r_min)`` (r_min: the nearest cell's distance) and ``m = 2h``.

    1. *Crossing:* on its way to that cell and back, r passes every level below x_i twice, so the
       path spends at least 2|I| metres at levels in any interval I of [0, x_i).
    2. *Windows:* the stretch of path within h of a hover point lies inside the path (the point is
       at least r_j >= h from both ends), is disjoint from the other cells' stretches (their centres
       are at least D >= 2h apart), and stays at levels within h of the cell's r_j.

    Cut the levels into bins. In each bin the path spends at least the crossing's share and at least
    the windows' share, so at least their sum less their minimum: ``L_i >= 2 x_i + m c_i - f_i``,
    with ``f_i`` the sum over bins of min(crossing, windows), the metres in which covering and
    crossing coincide. With ``T >= HT c_i + L_i / V`` and ``b = HT V + m``::

        T V >= b c_i + 2 x_i - f_i                                            (1)

    Take a level rho. The K_rho cells with r >= rho ("far") are covered by the drones with
    x_i >= rho ("members"). In (1) a nearer cell costs ``b`` and fills at most its own window m,
    so leaving it out keeps (1) true with ``c_i`` and ``f_i`` of the far cells alone. Their fill
    is at most (a) the crossing in the bins their windows meet, about ``2 (x_i - rho) + m``
    (the windows lie above rho - h); (b) ``m (T V - 2 x_i) / (HT V)``, since (1) gives
    ``HT V c_i <= T V - 2 x_i``: a drone that flies far has no time left to hover at many
    cells; and (c) summed over the members, ``F_rho``: the most of the members' crossing, bin by
    bin, that windows of the far cells can fill when each window's mass m may be split over the
    bins it meets at will (a maximum flow; filling the bins outwards, each from the windows that
    end soonest, finds it). Summing (1) over the members::

        sum (T V - 2 x_i) + min(F_rho, sum cap_i) >= b K_rho                    (G_rho)

    and each member alone meets LB_1's argument for the far cells: at most
    ``c_max = floor((T V - 2 rho + D) / (HT V + D))`` of them each, so at least ceil(K_rho / c_max)
    members. A longer reach never helps G_rho (a metre more costs 2 in the first sum and adds at
    most 2 to F_rho and to cap_i), a larger T always does. So, going down the levels, the greedy
    that adds members (reaching exactly the current level) only while a condition fails needs no
    more drones than any plan landing by T: if it needs more than N, none lands by T.
    """
    k = r_desc_m.size
    if k == 0 or drones < 1:
        return start_s
    v, ht, d = speed_m_s, hover_s, cell_m
    h = min(d / 2, float(r_desc_m[-1]))
    if h <= 0:
        return start_s  # a cell at a base: no windows
    m = 2 * h
    step = h / 2  # bin width
    nbins = math.ceil((float(r_desc_m[0]) + m) / step) + 2
    lo_edge = np.arange(nbins, dtype=np.float64) * step
    first = np.floor((r_desc_m - h) / step - 1e-9).astype(np.int64).clip(0, nbins - 1)
    last = (np.ceil((r_desc_m + h) / step + 1e-9).astype(np.int64) - 1).clip(0, nbins - 1)
    # levels, farthest first: the distinct distances, one per bin (fewer conditions: still a bound)
    keys = np.floor(r_desc_m / step).astype(np.int64)
    levels = np.flatnonzero(np.r_[True, keys[1:] != keys[:-1]])  # index of the first cell of each bin
    ends = np.r_[levels[1:], k]  # a level's far cells: all cells before its end
    fl, ls, es = first.tolist(), last.tolist(), ends.tolist()

    def fits(t_s: float) -> bool:
        return _fits(t_s, drones, v, ht, d, r_desc_m, fl, ls, es, lo_edge, step, m)

    if fits(start_s):
        return start_s
    lo, hi = start_s, max(start_s, 1.0) * 1.25
    while not fits(hi):
        lo, hi = hi, hi * 2
    while hi - lo > rel * hi:
        mid = 0.5 * (lo + hi)
        if fits(mid):
            hi = mid
        else:
            lo = mid
    return lo


def _fits(
    t_s: float,
    drones: int,
    v: float,
    ht: float,
    d: float,
    r: npt.NDArray[np.float64],
    first: list[int],
    last: list[int],
    ends: list[int],
    lo_edge: npt.NDArray[np.float64],
    step: float,
    m: float,
) -> bool:
    """Whether the greedy of :func:`crossing_bound_s` fits N drones for a makespan ``t_s``."""
    tv = t_s * v
    b = ht * v + m
    nbins = lo_edge.size
    demand = np.zeros(nbins)  # the members' crossing, metres per bin
    supply: dict[tuple[int, int], float] = {}  # far windows' mass by (first bin, last bin)
    reach: list[float] = []
    added = 0
    for end in ends:
        rho = float(r[end - 1])  # the far cells: every cell up to this level's nearest
        for j in range(added, end):
            key = (first[j], last[j])
            supply[key] = supply.get(key, 0.0) + m
        added = end
        k_far = end
        c_max = math.floor((tv - 2 * rho + d) / (ht * v + d) + 1e-9)
        if c_max <= 0:
            return False
        need = -(-k_far // c_max)
        while True:
            while len(reach) < need:
                reach.append(rho)
                demand += 2 * np.clip(np.minimum(lo_edge + step, rho) - lo_edge, 0.0, None)
            if len(reach) > drones:
                return False
            q0 = math.floor((rho - m / 2) / step - 1e-9)  # the first bin a far window meets
            fill = _max_fill(demand, supply, q0)
            x = np.asarray(reach)
            a = tv - 2 * x
            cap = 2 * (x - q0 * step)  # the crossing in the bins the far windows meet
            if ht > 0:
                cap = np.minimum(cap, m * a / (ht * v))
            if float(a.sum()) + min(fill, float(cap.sum())) >= b * k_far - 1e-9 * b * k_far:
                break
            need = len(reach) + 1
    return True


def _max_fill(demand: npt.NDArray[np.float64], supply: dict[tuple[int, int], float], q0: int) -> float:
    """The most of ``demand`` (per bin, from bin ``q0`` up) that the windows can fill, each window's
    mass split at will over its bins [first, last]: bins in order, each from the windows that end
    soonest (earliest deadline first, optimal on intervals)."""
    starts: dict[int, list[tuple[int, float]]] = {}
    for (f, end), mass in supply.items():
        starts.setdefault(max(f, q0), []).append((end, mass))
    pool: dict[int, float] = {}  # mass left by last bin
    total = 0.0
    lo_q = max(q0, 0)
    top = max((end for _, end in supply), default=-1)
    for q in range(lo_q, min(top, demand.size - 1) + 1):
        for end, mass in starts.get(q, ()):
            pool[end] = pool.get(end, 0.0) + mass
        want = float(demand[q])
        if want <= 0 or not pool:
            continue
        for end in sorted(pool):
            if end < q:
                del pool[end]
                continue
            got = min(want, pool[end])
            total += got
            want -= got
            if pool[end] - got <= 0:
                del pool[end]
            else:
                pool[end] -= got
            if want <= 0:
                break
    return total


def default_bases(grid: Grid, algorithm: str) -> list[XY] | None:
    """The bases a paper planner places on a field without bases (None: unknown planner)."""
    m, n = grid.m, grid.n
    if algorithm in ("scan", "single"):
        return [edge_midpoint(grid, Side.SOUTH, 0, m, 0, n)]
    edges = [edge_midpoint(grid, s, 0, m, 0, n) for s in (Side.SOUTH, Side.NORTH, Side.WEST, Side.EAST)]
    blocks = quadrant_blocks(m, n)
    quadrants = [edge_midpoint(grid, side, *blocks[q]) for q, sides in OUTER_SIDES.items() for side in sides]
    if algorithm == "mbs":
        return edges
    if algorithm == "areas":
        return quadrants
    if algorithm == "ours":  # it tries both base sets
        return edges + quadrants
    return None


def grid_lower_bound_s(grid: Grid, bases: Sequence[XY], *, drones: int, speed_m_s: float, hover_s: float) -> float:
    """LB for the free cells of ``grid``."""
    return lower_bound_s(
        grid.points(grid.free_flats()), bases, drones=drones, speed_m_s=speed_m_s, hover_s=hover_s, cell_m=grid.cell_m
    )
