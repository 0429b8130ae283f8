"""A local search on the min–max objective over the drones' cell sequences (after ``ours``).

``ours`` splits one tour into contiguous stretches; a drone that covers a
stretch far from every base flies out and back over cells it does not cover.
Here each drone's sortie is only an ordered list of the cells it covers: it
takes off at the base nearest its first cell, flies from cell to cell (a
straight leg where no no-fly zone, grown by R/2, is in the way, else the
shortest 4-connected detour), and lands at the base nearest its last cell.
Its time is the sum of its legs' times plus its stops under the plan's flight
model (the paper's: length / V + hovers; ArduPilot / PX4: an S-curve run
between every two stops, a settle at every stop, climb and landing), so a
move's effect on a sortie is a few additions and subtractions.

The search:

* **starts** from the plan ``ours`` found and from *wedges* (planners/wedges.py:
  the cells around each base cut by angle into one balanced wedge per drone,
  flown out along one half and back along the other, so a drone covers cells
  both ways); with sparse tables, from *petal* orders instead (cells around
  each base in angular spokes, out along one and back along the next, split
  optimally into stretches by bisection on the budget, as ``assign`` does for
  tours);
* **moves** (granular: only between a cell and its nearest cells): relocate
  a run of 1–3 cells next to a neighbour in another sortie or in its own
  (or-opt), swap two cells, exchange the tails of two sorties (2-opt*, four
  ways), reverse a run inside a sortie (2-opt, which also re-chooses the
  bases at its ends). A move between two sorties is taken when it lowers the
  sum of their times to the power :data:`POWER` (each time over a fixed
  scale, the start's makespan), so that sum over all sorties falls with
  every move and the search cannot cycle. The longest sorties weigh most, but
  a move may lengthen the longer of two a little to shorten the other more:
  the sorties below the makespan give up flying time to each other, where a
  rule that never lengthens the longer of two keeps every sortie as long as
  the makespan allows (950 x 950 m, one base: every sortie within 1 % of
  the makespan and 3.5 % more time in all than PyVRP's plan, two of whose
  sorties were 7-11 % shorter than its makespan; from PyVRP's plan the same
  search ended 1.8 % shorter than from its own);
* **perturbs** (ruin and recreate): removes the cells nearest a random cell
  of the sortie that lands last and puts each back where it costs least
  without making any sortie the longest, then searches again; a result no
  worse by the same sum of powers is kept, and the best by (makespan, then
  total time) is the result;
* **stops** at a work budget of move evaluations (deterministic for a seed;
  also after :data:`DEFAULT_STALL` rounds without a shorter makespan), at the
  time limit, or as soon as the makespan is within 1 % of a lower bound (the
  experiment's ``lb_s`` under the paper's model; the same argument with the
  model's run and stop times otherwise).

Under a real model the moves count a quarter turn at every stop; the
acceptance of a round (and the choice of start) times each stop's turn from
the cell centres. Fields of more than :data:`DENSE_MAX` cells are left as
``ours`` planned them; multi-sortie plans (battery swaps) go to
:mod:`.campaign`, whose search is this one with the drones' loads as the
objective (the hooks: ``campaign``, ``_better``, ``_ends_ok``, ``_trim``,
``_critical``).

Leg lengths between nearby cells are checked against the grown no-fly zones
up front; a far pair is assumed straight until a move would fly it, and
checked then. The result is rebuilt into waypoints with the planners' own
stages (fly-in down the base's distance field, A* detours, taut legs) and
timed exactly (``plan.route_metrics``); it replaces the plan only when its
exact makespan is smaller and every sortie fits its battery.
"""

from __future__ import annotations

import itertools
import math
import random
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import shapely

from ..flight import turn_rad
from ..grid import Grid
from ..plan import DroneRoute
from ..search import Station, astar
from ..smooth import taut_route
from .base import Context, make_route
from .bisect import least_budget
from .wedges import wedge_routes

NEAR_CELLS = 2.3  # pairs within this many cell sides are checked against the no-fly zones up front
NEIGHBOURS = 8  # granular neighbourhood: each cell's nearest cells the moves look at
DENSE_MAX = 1200  # cells: up to this a dense table of leg times, above it a sparse one ...
SPARSE_MAX = 20_000  # ... up to this; above it the search is skipped
MAX_SEGMENT = 3  # runs of up to this many cells are relocated
RUIN_MIN, RUIN_MAX = 8, 20  # cells removed by one ruin and recreate
STOP_RATIO = 1.01  # stop when the makespan is within 1 % of the bound
# The search's objective: the sum of the sorties' times to this power (see the module docstring). Measured, ours
# alone on bench_quality's 32 one-base instances at a load of 5-7 (its default budget; the (longer of two, then
# sum) rule before it: median makespan / lb_s 1.127, mean 1.118): 16 -> 1.123 / 1.116, 24 -> 1.119 / 1.112,
# 32 -> 1.114 / 1.112, 64 -> 1.118 / 1.113; with seed 1, 1.124 / 1.123 -> 1.117 / 1.110 (32).
POWER = 32.0
POWER_EPS = 1e-12  # a move must lower the sum of powers (about 1 at the makespan) by more than this
EPS = 1e-9
DEFAULT_WORK = 120_000  # move evaluations of the default budget (0.5-0.8 s on a paper instance) ...
DEFAULT_WORK_PER_CELL = 400  # ... or this many per cell, if fewer
DEFAULT_CAP_S = 0.75  # the default budget's cap in CPU seconds of this process, from the planner's start
DEFAULT_STALL = 150  # the default budget ends after this many rounds without a better plan


@dataclass(frozen=True, kw_only=True)
class Budget:
    """When the search stops: a deadline on ``clock``, a number of move evaluations.

    The default budgets count this process's CPU seconds (``time.process_time``): on a busy machine the search
    takes longer but does the same moves and returns the same plan (where the cap, not the work, ends it, a CPU
    slowed by its neighbours' use of the caches does a few moves fewer). ``--time-limit S`` counts wall-clock
    seconds (``time.perf_counter``), the time a user waits."""

    deadline: float
    work: int
    stall: int | None = None  # stop after this many rounds of ruin and recreate without a better plan
    clock: Callable[[], float] = time.perf_counter


@dataclass(eq=False, kw_only=True)
class Problem:
    """What the search needs: leg and stop times between the target cells, under the plan's model."""

    cells: list[int]  # flat indices of the cells to cover
    xy: npt.NDArray[np.float64]
    xy_list: list[tuple[float, float]]
    w: list[Any]  # w[a][b]: moving seconds of the leg between two cells (a stop at each end); -1: the base
    w_np: npt.NDArray[np.float64] | None  # the same, as an array (dense tables only; for the split)
    e: list[float]  # moving seconds between a cell and its nearest base (from the base, when e_out is set)
    base_of: list[int]  # station index of that base
    hover_s: float  # stationary seconds per covered cell
    fixed_fly_s: float  # moving seconds every sortie spends anyway (climb, descent)
    fixed_stop_s: float  # stationary seconds every sortie spends anyway (spool-up, landing)
    flight_drain: float
    hover_drain: float
    usable_pct: float
    neighbours: list[list[int]]
    checked: set[int]  # a * K + b: legs whose time is exact
    clear: set[int]  # a * K + b (a < b): checked legs flown straight
    bound_s: float
    ctx: Context
    block: Any
    leg_s: Any  # seconds of a leg of so many metres (vectorised)
    turn_s_per_rad: float = 0.0  # a real model yaws at every stop: ``hover_s`` holds a quarter turn of it
    base_xy: list[tuple[float, float]] | None = None  # per cell: its nearest base (where the sortie turns)
    e_out: list[float] | None = None  # per cell: to its base, when that differs from e (planners/ends.py)
    detour_s: Any = None  # seconds of a detour (its grid path of cells), when not leg_s of its length

    def time_s(self, fly_s: float, n: int) -> float:
        return fly_s + self.hover_s * n + self.fixed_stop_s if n else 0.0

    def energy_ok(self, fly_s: float, n: int) -> bool:
        if n == 0 or math.isinf(self.usable_pct):
            return True
        return self.flight_drain * fly_s + self.hover_drain * (self.hover_s * n + self.fixed_stop_s) <= (
            self.usable_pct + 1e-9
        )

    def verify(self, a: int, b: int) -> bool:
        """Make the leg a-b exact (a detour when a straight leg meets a zone); True if its time changed."""
        k = len(self.cells)
        lo, hi = (a, b) if a < b else (b, a)
        key = lo * k + hi
        if key in self.checked:
            return False
        self.checked.add(key)
        self.checked.add(hi * k + lo)
        a_xy, b_xy = tuple(self.xy[lo].tolist()), tuple(self.xy[hi].tolist())
        region = self.ctx.grid.flight
        inside = region is None or region.covers_leg(a_xy, b_xy)  # the leg stays in the area (+ margin)
        if inside and (self.block is None or not self.block.intersects(shapely.LineString([a_xy, b_xy]))):
            self.clear.add(key)
            return False
        t = detour_leg_s(self.ctx.grid, self.cells[lo], self.cells[hi], self.leg_s, self.detour_s)
        self.w[lo][hi] = self.w[hi][lo] = t
        if self.w_np is not None:
            self.w_np[lo, hi] = self.w_np[hi, lo] = t
        return True

    def far(self, a: int, b: int) -> float:
        """A leg not in a sparse table yet: the straight line's time (checked against the zones when flown)."""
        x0, y0 = self.xy_list[a]
        x1, y1 = self.xy_list[b]
        t = float(self.leg_s(math.hypot(x1 - x0, y1 - y0)))
        self.w[a][b] = t
        self.w[b][a] = t
        return t


class _Row(dict[int, float]):
    """One cell's leg times in a sparse table: its near cells and the base (-1) up front, the rest on first use."""

    __slots__ = ("a", "p")

    def __init__(self, a: int, p: Problem) -> None:
        super().__init__()
        self.a = a
        self.p = p

    def __missing__(self, b: int) -> float:
        return self.p.far(self.a, b)


def _leg_model(ctx: Context) -> tuple[Any, float, float, float]:
    """(leg seconds of a distance, stationary s per covered cell, fixed moving s, fixed stationary s)."""
    p = ctx.params
    model = p.flight()
    if model.is_paper:
        return (lambda d: np.asarray(d, dtype=np.float64) / p.speed_m_s), p.hover_s, 0.0, 0.0
    up, down = model.takeoff(p.altitude_m), model.landing(p.altitude_m)
    stop = model.stop_s(p.hover_s, math.pi / 4)  # a quarter turn on average: the exact time comes afterwards
    return model.move_s, stop, up.moving_s + down.moving_s, up.stationary_s + down.stationary_s


def detour_leg_s(g: Grid, a: int, b: int, leg_s: Any, detour_s: Any) -> float:
    """The seconds of the leg between cells ``a`` and ``b`` (flat indices) round the zones: its A* grid path timed
    by ``detour_s`` (planners/ends.py) or, without one, as one run of the path's length; no path: a leg no sortie
    takes."""
    path = astar(g, a, b)
    if path is not None and detour_s is not None:
        return float(detour_s(path))
    return float(leg_s((len(path) - 1 if path is not None else 10**6) * g.cell_m))


def build_problem(
    ctx: Context, stations: list[Station], block: Any, cells: list[int], detour_s: Any = None
) -> Problem | None:
    """The search's tables for ``cells``: dense up to :data:`DENSE_MAX` cells, sparse (near legs up front,
    the rest on first use) up to :data:`SPARSE_MAX`; None above that. ``detour_s``: the seconds of a
    detour round a zone from its grid path (default: one run of the path's length)."""
    k = len(cells)
    if k == 0 or k > SPARSE_MAX:
        return None
    g, p = ctx.grid, ctx.params
    leg_s, hover_s, fixed_fly, fixed_stop = _leg_model(ctx)
    xy = g.points(cells)  # the fly points (a cell's centre, or a point inside the area)
    if k <= DENSE_MAX:
        dist = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        near = dist <= NEAR_CELLS * g.cell_m + 1e-6
        np.fill_diagonal(near, False)
        lo, hi = np.nonzero(np.triu(near))
        nn = min(NEIGHBOURS, k - 1)
        np.fill_diagonal(dist, np.inf)
        part = np.argpartition(dist, nn - 1, axis=1)[:, :nn] if nn > 0 else np.zeros((k, 0), dtype=np.int64)
        order = np.take_along_axis(part, np.argsort(np.take_along_axis(dist, part, axis=1), axis=1, kind="stable"), 1)
        neighbours: list[list[int]] = order.tolist()
    else:
        lo, hi, neighbours = _near_pairs(ctx, cells)
    seg_m = np.hypot(xy[hi, 0] - xy[lo, 0], xy[hi, 1] - xy[lo, 1])
    leg = np.asarray(leg_s(seg_m), dtype=np.float64)
    checked: set[int] = set()
    clear: set[int] = set()
    ok = np.ones(lo.size, dtype=bool)
    if lo.size and (block is not None or g.flight is not None):
        # as Problem.verify: a leg meeting a zone or leaving the area (+ margin) is flown as a detour on the grid
        hit = np.zeros(lo.size, dtype=bool)
        if block is not None:
            hit |= shapely.intersects(shapely.linestrings(np.stack([xy[lo], xy[hi]], axis=1)), block)
        if g.flight is not None:
            hit |= ~g.flight.legs_inside(xy[lo], xy[hi])
        for q in np.flatnonzero(hit).tolist():
            leg[q] = detour_leg_s(g, cells[int(lo[q])], cells[int(hi[q])], leg_s, detour_s)
        ok = ~hit
    keys = (lo * k + hi).tolist()
    checked.update(keys)
    checked.update((hi * k + lo).tolist())
    clear.update(np.asarray(keys, dtype=np.int64)[ok].tolist() if lo.size else [])
    dist_st = np.stack([s.dist_m[cells] for s in stations])
    base_of = dist_st.argmin(axis=0)
    e = np.asarray(leg_s(dist_st.min(axis=0)), dtype=np.float64)
    prob = Problem(
        cells=list(cells),
        xy=xy,
        xy_list=[(float(x), float(y)) for x, y in xy.tolist()],
        w=[],
        w_np=None,
        e=e.tolist(),
        base_of=base_of.tolist(),
        hover_s=hover_s,
        fixed_fly_s=fixed_fly,
        fixed_stop_s=fixed_stop,
        flight_drain=p.flight_drain_pct_s,
        hover_drain=p.hover_drain_pct_s,
        usable_pct=p.usable_pct,
        neighbours=neighbours,
        checked=checked,
        clear=clear,
        bound_s=_bound_s(ctx, stations, xy, leg_s, hover_s, fixed_fly + fixed_stop),
        ctx=ctx,
        block=block,
        leg_s=leg_s,
        turn_s_per_rad=0.0 if p.flight().is_paper else p.flight().turn_s_per_rad,
        base_xy=[(stations[b].x_m, stations[b].y_m) for b in base_of.tolist()],
        detour_s=detour_s,
    )
    if k <= DENSE_MAX:
        w = np.asarray(leg_s(np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])))
        w[lo, hi] = w[hi, lo] = leg
        w = np.pad(w, ((0, 1), (0, 1)))
        w[-1, :-1] = w[:-1, -1] = e  # index -1: the nearest base
        prob.w, prob.w_np = w.tolist(), w
    else:
        rows: list[Any] = [_Row(a, prob) for a in range(k)]
        for a, b, t in zip(lo.tolist(), hi.tolist(), leg.tolist(), strict=True):
            rows[a][b] = rows[b][a] = t
        for a, t in enumerate(prob.e):
            rows[a][-1] = t
        rows.append([*prob.e, 0.0])  # the base's row
        prob.w = rows
    return prob


def _near_pairs(ctx: Context, cells: list[int]) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], list[list[int]]]:
    """The pairs (a < b) of cells within :data:`NEAR_CELLS` sides, and each cell's nearest ones (on the grid)."""
    g = ctx.grid
    k = len(cells)
    flats = np.asarray(cells, dtype=np.int64)
    index = np.full(g.state.size, -1, dtype=np.int64)
    index[flats] = np.arange(k)
    reach = int(NEAR_CELLS)
    offsets = sorted(
        ((di, dj) for di in range(-reach, reach + 1) for dj in range(-reach, reach + 1)
         if 0 < di * di + dj * dj <= NEAR_CELLS * NEAR_CELLS),
        key=lambda o: (o[0] * o[0] + o[1] * o[1], o),
    )  # fmt: skip
    neighbours: list[list[int]] = [[] for _ in range(k)]
    lo_parts, hi_parts = [], []
    for di, dj in offsets:
        other = index[flats + di * g.stride + dj]
        have = np.flatnonzero(other >= 0)
        for a, b in zip(have.tolist(), other[have].tolist(), strict=True):
            if len(neighbours[a]) < NEIGHBOURS:
                neighbours[a].append(b)
        mine = have[have < other[have]]
        lo_parts.append(mine)
        hi_parts.append(other[mine])
    lo = np.concatenate(lo_parts) if lo_parts else np.zeros(0, dtype=np.int64)
    hi = np.concatenate(hi_parts) if hi_parts else np.zeros(0, dtype=np.int64)
    return lo, hi, neighbours


def _bound_s(
    ctx: Context, stations: list[Station], xy: npt.NDArray[np.float64], leg_s: Any, hover_s: float, fixed_s: float
) -> float:
    """A lower bound on the makespan (``experiment.lower_bound`` with the model's leg and stop times).

    Some drone covers ceil(k / N) of the k cells farthest (straight line) from every base; each
    stop holds at least ``hover_s`` less the turn allowance, two stops are at least D apart and the
    first and last are at least r_(k) from a base.
    """
    p, g = ctx.params, ctx.grid
    b = np.array([(s.x_m, s.y_m) for s in stations])
    r = np.hypot(xy[:, None, 0] - b[None, :, 0], xy[:, None, 1] - b[None, :, 1]).min(axis=1)
    r = np.sort(r)[::-1]
    kk = np.arange(1, r.size + 1)
    c = -(-kk // p.drones)
    model = p.flight()
    stop = p.hover_s if model.is_paper else model.stop_s(p.hover_s, 0.0)
    step = float(leg_s(g.cell_m))
    terms = c * stop + (c - 1) * step + 2 * leg_s(r) + fixed_s
    return max(0.0, float(terms.max()))


class Search:
    """The sorties (lists of cell indices) and the moves on them.

    ``w`` has one more row and column than there are cells: index -1 is "the nearest base", so
    a leg to or from a sortie's end is ``w[c][-1]`` and no move needs a special case for it.
    """

    campaign = False  # several sorties per drone (planners/campaign.py): moves are judged by the drones' loads

    def __init__(self, prob: Problem, routes: list[list[int]], seed: int) -> None:
        self.p = prob
        self.rng = random.Random(seed)
        k = len(prob.cells)
        self.rid = [-1] * k
        self.pos = [-1] * k
        self.routes = [list(r) for r in routes]
        self._legs_exact(*self.routes)
        self.cum: list[list[float]] = [[] for _ in self.routes]
        self.fly = [0.0] * len(self.routes)
        self.t = [0.0] * len(self.routes)
        for r in range(len(self.routes)):
            self._refresh(r)
        self.scale = max(self.t) or 1.0  # the powers' scale: fixed, so a move's test compares the same sums
        self.work = 0
        self.queue: deque[int] = deque()
        self.queued = bytearray(k)

    # -- bookkeeping --------------------------------------------------------------------------
    def _refresh(self, r: int) -> None:
        route = self.routes[r]
        w = self.p.w
        cum = [0.0] * len(route)
        s = 0.0
        prev = -1
        for t, c in enumerate(route):
            if t:
                s += w[prev][c]
                cum[t] = s
            prev = c
        self.cum[r] = cum
        rid, pos = self.rid, self.pos
        for t, c in enumerate(route):
            rid[c] = r
            pos[c] = t
        p = self.p
        self.fly[r] = w[-1][route[0]] + s + w[route[-1]][-1] + p.fixed_fly_s if route else 0.0
        self.t[r] = self.fly[r] + p.hover_s * len(route) + p.fixed_stop_s if route else 0.0

    def times(self) -> list[float]:
        return list(self.t)

    def level(self) -> tuple[float, float]:
        """What the search lowers: the sum of the sorties' times to :data:`POWER` (a campaign: its ``key``)."""
        if self.campaign:
            return self.key()
        sc = self.scale
        return math.fsum((t / sc) ** POWER for t in self.t), 0.0

    def key(self) -> tuple[float, float]:
        """(makespan, total) of the sorties, with the turns at the stops timed exactly (real models)."""
        t = self.t if not self.p.turn_s_per_rad else [self.turned_s(r) for r in range(len(self.routes))]
        return max(t), math.fsum(t)

    def turned_s(self, r: int) -> float:
        """Sortie r's time with each stop's turn (base or cell, cell, cell or base) instead of a quarter turn."""
        route, p = self.routes[r], self.p
        if not route:
            return 0.0
        xy, bxy = p.xy_list, p.base_xy
        assert bxy is not None
        pts = [bxy[route[0]], *(xy[c] for c in route), bxy[route[-1]]]
        turns = 0.0
        for k in range(1, len(pts) - 1):
            turns += turn_rad(*pts[k - 1], *pts[k], *pts[k + 1])
        return self.t[r] + p.turn_s_per_rad * (turns - len(route) * math.pi / 4)

    def snapshot(self) -> list[list[int]]:
        return [r[:] for r in self.routes]

    def restore(self, routes: list[list[int]]) -> None:
        self.routes = [r[:] for r in routes]
        for r in range(len(self.routes)):
            self._refresh(r)

    def _push(self, *cells: int) -> None:
        q, flag = self.queue, self.queued
        for c in cells:
            if c >= 0 and not flag[c]:
                flag[c] = 1
                q.append(c)

    def _legs_exact(self, *routes: list[int]) -> bool:
        """Check every leg of ``routes``; True when none changed (the move's estimate holds)."""
        same = True
        p = self.p
        checked, k = p.checked, len(p.cells)
        for route in routes:
            prev = -1
            for c in route:
                if prev >= 0 and prev * k + c not in checked and p.verify(prev, c):
                    same = False
                prev = c
        return same

    def _pair_better(self, a: int, fa: float, na: int, b: int, fb: float, nb: int) -> bool:
        p = self.p
        ta = fa + p.hover_s * na + p.fixed_stop_s if na else 0.0
        tb = fb + p.hover_s * nb + p.fixed_stop_s if nb else 0.0
        old_a, old_b = self.t[a], self.t[b]
        sc = self.scale
        if (ta / sc) ** POWER + (tb / sc) ** POWER < (old_a / sc) ** POWER + (old_b / sc) ** POWER - POWER_EPS:
            return p.energy_ok(fa, na) and p.energy_ok(fb, nb)
        return False

    def _better(self, a: int, b: int) -> tuple[Callable[[float, int, float, int], bool], float]:
        """A campaign's test of a move between sorties a and b, and how much longer a's side is than b's."""
        raise NotImplementedError

    def _ends_ok(self, r: int, route: list[int]) -> bool:
        """Whether sortie r may fly ``route`` (a campaign ties a sortie's ends to its drone's base)."""
        return True

    def _apply2(self, a: int, ra: list[int], b: int, rb: list[int], touched: tuple[int, ...]) -> bool:
        if self.campaign and not (self._ends_ok(a, ra) and self._ends_ok(b, rb)):
            return False
        if not self._legs_exact(ra, rb) and not self._pair_better(  # a far leg was not straight: ask again
            a, _fly(self.p, ra), len(ra), b, _fly(self.p, rb), len(rb)
        ):
            return False
        self.routes[a], self.routes[b] = ra, rb
        self._refresh(a)
        self._refresh(b)
        self._push(*touched)
        return True

    def _apply1(self, r: int, route: list[int], touched: tuple[int, ...]) -> bool:
        if self.campaign and not self._ends_ok(r, route):
            return False
        if not self._legs_exact(route) and _fly(self.p, route) >= self.fly[r] - EPS:
            return False
        self.routes[r] = route
        self._refresh(r)
        self._push(*touched)
        return True

    # -- moves between two sorties -------------------------------------------------------------
    def inter(self, u: int, v: int) -> bool:
        """Moves that make u and v (in different sorties) consecutive; True when one was applied."""
        p = self.p
        w = p.w
        a, b = self.rid[u], self.rid[v]
        A, B = self.routes[a], self.routes[b]
        i, j = self.pos[u], self.pos[v]
        n_a, n_b = len(A), len(B)
        pu = A[i - 1] if i > 0 else -1
        su = A[i + 1] if i + 1 < n_a else -1
        pv = B[j - 1] if j > 0 else -1
        sv = B[j + 1] if j + 1 < n_b else -1
        f_a, f_b = self.fly[a], self.fly[b]
        cum_a, cum_b = self.cum[a], self.cum[b]
        h, ff, fs = p.hover_s, p.fixed_fly_s, p.fixed_stop_s
        self.work += 1
        wu, wv = w[u], w[v]
        if self.campaign:
            better, gap = self._better(a, b)
        else:
            old_a, old_b = self.t[a], self.t[b]
            sc = self.scale
            old_level = (old_a / sc) ** POWER + (old_b / sc) ** POWER - POWER_EPS
            limited = not math.isinf(p.usable_pct)
            gap = old_a - old_b

            def better(fa: float, na: int, fb: float, nb: int) -> bool:
                ta = fa + h * na + fs if na else 0.0
                tb = fb + h * nb + fs if nb else 0.0
                if (ta / sc) ** POWER + (tb / sc) ** POWER < old_level:
                    return not limited or (p.energy_ok(fa, na) and p.energy_ok(fb, nb))
                return False

        # relocate a run of A with u at one end next to v (after v, or before it): only from the longer
        if gap > h:
            w_pv_v = w[pv][v]
            w_v_sv = wv[sv]
            for k in range(1, MAX_SEGMENT + 1):
                if gap <= h * k:
                    break
                for fwd in (True, False):
                    if fwd:
                        s0, s1 = i, i + k - 1
                        if s1 >= n_a:
                            continue
                        far = A[s1]
                    else:
                        if k == 1:
                            continue
                        s0, s1 = i - k + 1, i
                        if s0 < 0:
                            continue
                        far = A[s0]
                    inner = cum_a[s1] - cum_a[s0]
                    before = A[s0 - 1] if s0 > 0 else -1
                    after = A[s1 + 1] if s1 + 1 < n_a else -1
                    n_a2 = n_a - k
                    f_a2 = f_a - w[before][A[s0]] - inner - w[A[s1]][after] + w[before][after] if n_a2 else 0.0
                    for side in (0, 1):
                        d = wv[u] + inner + w[far][sv] - w_v_sv if side == 0 else w[pv][far] + inner + wu[v] - w_pv_v
                        if better(f_a2, n_a2, f_b + d, n_b + k):
                            seg = A[s0 : s1 + 1]
                            if seg[0] != u:
                                seg.reverse()  # u first
                            ra = A[:s0] + A[s1 + 1 :]
                            if side == 0:
                                rb = B[: j + 1] + seg + B[j + 1 :]
                            else:
                                seg.reverse()
                                rb = B[:j] + seg + B[j:]
                            if self._apply2(a, ra, b, rb, (u, v, far, before, after, pv, sv)):
                                return True
        # swap u and v
        f_a2 = f_a - w[pu][u] - wu[su] + w[pu][v] + wv[su]
        f_b2 = f_b - w[pv][v] - wv[sv] + w[pv][u] + wu[sv]
        if better(f_a2, n_a, f_b2, n_b):
            ra, rb = A[:], B[:]
            ra[i], rb[j] = v, u
            if self._apply2(a, ra, b, rb, (u, v, pu, su, pv, sv)):
                return True
        # 2-opt*: A = A1 u | su A2, B = B1 v | sv B2, recombined four ways with a leg u-v
        last_a, last_b = cum_a[-1], cum_b[-1]
        e_a0, e_al, e_b0, e_bl = w[-1][A[0]], w[A[-1]][-1], w[-1][B[0]], w[B[-1]][-1]
        head_a = e_a0 + cum_a[i]  # base .. u
        head_b = e_b0 + cum_b[j]
        tail_a = last_a - cum_a[i + 1] + e_al if su >= 0 else 0.0  # su .. base
        tail_b = last_b - cum_b[j + 1] + e_bl if sv >= 0 else 0.0
        head_pu = e_a0 + cum_a[i - 1] if i > 0 else 0.0  # base .. pu
        head_pv = e_b0 + cum_b[j - 1] if j > 0 else 0.0
        tail_u = last_a - cum_a[i] + e_al  # u .. base
        tail_v = last_b - cum_b[j] + e_bl
        w_uv = wu[v]

        def joined(x_part: float, x: int, y: int, y_part: float) -> float:
            """Moving seconds of (part ending at x) + leg x-y + (part starting at y); -1: no part."""
            if x >= 0 and y >= 0:
                return float(x_part + w[x][y] + y_part + ff)
            if x >= 0:
                return float(x_part + w[x][-1] + ff)
            if y >= 0:
                return float(y_part + w[-1][y] + ff)
            return 0.0

        # (1) X = A[..u] + rev(B[..v]), Y = rev(A[su..]) + B[sv..]
        if better(
            head_a + w_uv + head_b + ff, i + j + 2, joined(tail_a, su, sv, tail_b), n_a + n_b - i - j - 2
        ) and self._apply2(a, A[: i + 1] + B[j::-1], b, A[:i:-1] + B[j + 1 :], (u, v, su, sv)):
            return True
        # (2) X = A[..u] + B[v..], Y = B[..pv] + A[su..]
        if better(
            head_a + w_uv + tail_v + ff, i + 1 + n_b - j, joined(head_pv, pv, su, tail_a), j + n_a - i - 1
        ) and self._apply2(a, A[: i + 1] + B[j:], b, B[:j] + A[i + 1 :], (u, v, pv, su)):
            return True
        # (3) X = B[..v] + A[u..], Y = A[..pu] + B[sv..]
        if better(
            head_b + w_uv + tail_u + ff, j + 1 + n_a - i, joined(head_pu, pu, sv, tail_b), i + n_b - j - 1
        ) and self._apply2(a, B[: j + 1] + A[i:], b, A[:i] + B[j + 1 :], (u, v, pu, sv)):
            return True
        # (4) X = rev(A[u..]) + B[v..], Y = A[..pu] + rev(B[..pv])
        f_x, f_y = tail_u + w_uv + tail_v + ff, joined(head_pu, pu, pv, head_pv)
        return better(f_x, n_a - i + n_b - j, f_y, i + j) and self._apply2(
            a, A[i:][::-1] + B[j:], b, A[:i] + B[:j][::-1], (u, v, pu, pv)
        )

    # -- moves inside one sortie ---------------------------------------------------------------
    def intra(self, u: int, v: int) -> bool:
        """2-opt and or-opt inside one sortie that make u and v consecutive."""
        r = self.rid[u]
        route = self.routes[r]
        n = len(route)
        i, j = self.pos[u], self.pos[v]
        w = self.p.w
        self.work += 1
        # 2-opt: reverse route[lo..hi] so that u and v become consecutive; with lo = 0 or hi = n - 1
        # the reversed run's far end goes to the base (which re-chooses the base at that end)
        for lo, hi in ((i + 1, j), (j, i - 1), (j + 1, i), (i, j - 1), (0, i), (i, n - 1)):
            if hi - lo < 1 or (lo == 0 and hi == n - 1):
                continue
            bef = route[lo - 1] if lo > 0 else -1
            aft = route[hi + 1] if hi + 1 < n else -1
            x, y = route[lo], route[hi]
            if w[bef][y] + w[x][aft] - w[bef][x] - w[y][aft] < -EPS:
                new = route[:lo] + route[lo : hi + 1][::-1] + route[hi + 1 :]
                if self._apply1(r, new, (u, v, bef, aft, x, y)):
                    return True
        # or-opt: move a run with u at one end next to v
        cum = self.cum[r]
        for k in range(1, MAX_SEGMENT + 1):
            for fwd in (True, False):
                s0, s1 = (i, i + k - 1) if fwd else (i - k + 1, i)
                if s0 < 0 or s1 >= n or (not fwd and k == 1) or s0 - 1 <= j <= s1 + 1:
                    continue
                far = route[s1] if fwd else route[s0]
                bef = route[s0 - 1] if s0 > 0 else -1
                aft = route[s1 + 1] if s1 + 1 < n else -1
                removed = w[bef][aft] - w[bef][route[s0]] - w[route[s1]][aft] - (cum[s1] - cum[s0])
                nxt = route[j + 1] if j + 1 < n else -1
                prv = route[j - 1] if j > 0 else -1
                inner = cum[s1] - cum[s0]
                for side in (0, 1):  # 0: v, u .. far, nxt ; 1: prv, far .. u, v
                    if side == 0:
                        d = w[v][u] + inner + w[far][nxt] - w[v][nxt]
                    else:
                        d = w[prv][far] + inner + w[u][v] - w[prv][v]
                    if removed + d < -EPS:
                        seg = route[s0 : s1 + 1]
                        if seg[0] != u:
                            seg.reverse()
                        rest = route[:s0] + route[s1 + 1 :]
                        jj = rest.index(v)
                        if side == 0:
                            new = rest[: jj + 1] + seg + rest[jj + 1 :]
                        else:
                            seg.reverse()
                            new = rest[:jj] + seg + rest[jj:]
                        if self._apply1(r, new, (u, v, far, bef, aft, prv, nxt)):
                            return True
        return False

    # -- the search ----------------------------------------------------------------------------
    def descend(self, budget: Budget, cells: list[int] | None = None, final_pass: bool = True) -> bool:
        """Apply improving moves until none is left (or the budget ends); False when it ran out.

        Starts from ``cells`` (default: all); with ``final_pass``, once the queue is empty every
        cell is looked at once more (a sortie that got shorter may open moves elsewhere).
        """
        nb, rid = self.p.neighbours, self.rid
        if cells is None:
            cells = list(range(len(self.p.cells)))
            self.rng.shuffle(cells)
        self._push(*cells)
        full_pass_done = not final_pass
        pops = 0
        while True:
            while self.queue:
                pops += 1
                if self.work >= budget.work or (pops & 63 == 0 and budget.clock() > budget.deadline):
                    return False
                u = self.queue.popleft()
                self.queued[u] = 0
                for v in nb[u]:
                    moved = self.intra(u, v) if rid[u] == rid[v] else self.inter(u, v)
                    if moved:
                        self._push(u)
                        break
            if full_pass_done:
                return True
            full_pass_done = True  # one last pass over every cell: a sortie that got shorter opens moves
            every = list(range(len(self.p.cells)))
            self.rng.shuffle(every)
            self._push(*every)

    def ruin_recreate(self, size: int) -> list[int]:
        """Remove the ``size`` cells nearest a random cell of the latest sortie, insert them back."""
        p, rng = self.p, self.rng
        crit = self._critical()
        if not self.routes[crit]:
            return []
        seed_cell = self.routes[crit][rng.randrange(len(self.routes[crit]))]
        removed = [seed_cell]
        seen = {seed_cell}
        k = 0
        while len(removed) < size and k < len(removed):
            for v in p.neighbours[removed[k]]:
                if v not in seen:
                    seen.add(v)
                    removed.append(v)
                    if len(removed) >= size:
                        break
            k += 1
        touched = {self.rid[c] for c in removed}
        for r in touched:
            self.routes[r] = [c for c in self.routes[r] if c not in seen]
        if self.campaign:
            self._trim(touched, removed, seen)
        for c in removed:
            self.rid[c] = -1
        for r in touched:
            self._refresh(r)
        rng.shuffle(removed)
        for c in removed:
            self._insert(c)
        return removed

    def _trim(self, touched: set[int], removed: list[int], seen: set[int]) -> None:
        """A campaign's: after a ruin, take off the ends of ``touched`` sorties that left their base."""
        raise NotImplementedError

    def _critical(self) -> int:
        """The sortie a ruin starts from: the one that lands last."""
        return max(range(len(self.t)), key=lambda r: self.t[r])

    def _insert(self, c: int) -> None:
        """Put ``c`` where it costs least without making its sortie the longest (else where it ends soonest)."""
        p = self.p
        w = p.w
        span = max(self.t)
        best: tuple[tuple[int, float], int, int] | None = None
        places: set[tuple[int, int]] = set()
        for v in p.neighbours[c]:
            r = self.rid[v]
            if r >= 0:
                places.add((r, self.pos[v]))
                places.add((r, self.pos[v] + 1))
        for r, route in enumerate(self.routes):
            if not route:
                places.add((r, 0))
        if not places:
            places = {(r, t) for r, route in enumerate(self.routes) for t in range(len(route) + 1)}
        for r, t in sorted(places):
            route = self.routes[r]
            n = len(route)
            prv = route[t - 1] if t > 0 else -1
            nxt = route[t] if t < n else -1
            d = w[prv][c] + w[c][nxt] - w[prv][nxt] + (p.fixed_fly_s if n == 0 else 0.0)
            f = self.fly[r] + d
            new_t = p.time_s(f, n + 1)
            score = (0 if new_t <= span + EPS else 1, d if new_t <= span + EPS else new_t)
            if not p.energy_ok(f, n + 1):
                score = (2, new_t)
            if best is None or score < best[0]:
                best = (score, r, t)
        assert best is not None
        _, r, t = best
        self.routes[r].insert(t, c)
        self._legs_exact(self.routes[r])
        self._refresh(r)


def _fly(p: Problem, route: list[int]) -> float:
    if not route:
        return 0.0
    w = p.w
    return float(
        w[-1][route[0]]
        + sum(w[route[t - 1]][route[t]] for t in range(1, len(route)))
        + w[route[-1]][-1]
        + p.fixed_fly_s
    )


def split_order(p: Problem, order: list[int], drones: int) -> list[list[int]] | None:
    """The min–max split of a cell order into at most ``drones`` stretches within the battery
    (bisection on the budget, as ``assign`` does for tours); None when no split fits the battery."""
    n = len(order)
    if n == 0:
        return [[] for _ in range(drones)]
    o = np.asarray(order)
    if p.w_np is not None:
        steps = p.w_np[o[:-1], o[1:]] if n > 1 else np.zeros(0)
    else:
        steps = np.array([p.w[order[t - 1]][order[t]] for t in range(1, n)], dtype=np.float64)
    cum = np.concatenate([[0.0], np.cumsum(steps)])
    e = np.asarray(p.e)[o]
    idx = np.arange(n)
    # a stretch a..b costs start[a] + end[b] seconds (flying: fly_*, stationary: the rest)
    fly_end = np.maximum.accumulate(cum + e)  # made non-decreasing, against rounding
    fly_start = e - cum + p.fixed_fly_s
    stop_end = p.hover_s * idx
    stop_start = p.hover_s * (1 - idx) + p.fixed_stop_s
    end = np.maximum.accumulate(fly_end + stop_end)
    start = fly_start + stop_start
    limited = not math.isinf(p.usable_pct)
    e_end = np.maximum.accumulate(p.flight_drain * fly_end + p.hover_drain * stop_end)
    e_start = p.flight_drain * fly_start + p.hover_drain * stop_start

    def greedy(budget_s: float) -> list[tuple[int, int]] | None:
        out: list[tuple[int, int]] = []
        a = 0
        while a < n:
            if len(out) == drones:
                return None
            b = int(np.searchsorted(end, budget_s - start[a], side="right")) - 1
            if limited:
                b = min(b, int(np.searchsorted(e_end, p.usable_pct + 1e-9 - e_start[a], side="right")) - 1)
            if b < a:
                return None
            out.append((a, b))
            a = b + 1
        return out

    lo, hi = 0.0, float(start[0] + end[-1]) * (1 + 1e-9) + 1e-6
    best = greedy(hi)
    if best is None:
        return None
    best = least_budget(greedy, lo, hi, best, rel=1e-6, floor=1.0, rounds=50)
    routes = [order[a : b + 1] for a, b in best]
    return routes + [[] for _ in range(drones - len(routes))]


def petal_orders(p: Problem, stations: list[Station]) -> list[list[int]]:
    """Cell orders made of petals: around each base, spokes by angle, out along one and back the next.

    Cells go to their nearest base; bases are taken in order of angle around the cells' centre, and
    each base's cells in spokes about ``width`` cells wide at their median distance.
    """
    xy = p.xy
    base = np.asarray(p.base_of)
    bx = np.array([s.x_m for s in stations])[base]
    by = np.array([s.y_m for s in stations])[base]
    dx, dy = xy[:, 0] - bx, xy[:, 1] - by
    r = np.hypot(dx, dy)
    cx, cy = xy[:, 0].mean(), xy[:, 1].mean()
    used = np.unique(base)
    around = {int(b): math.atan2(stations[b].y_m - cy, stations[b].x_m - cx) for b in used}
    rank = {b: k for k, b in enumerate(sorted(around, key=lambda b: around[b]))}
    group = np.array([rank[int(b)] for b in base])
    d = p.ctx.grid.cell_m
    out = []
    for width in (1.0, 1.5, 2.0):
        spoke = np.zeros(len(xy), dtype=np.int64)
        for b in used:
            sel = base == b
            # the angle around the base, measured from the direction of the field's centre, unwrapped
            ref = math.atan2(cy - stations[b].y_m, cx - stations[b].x_m)
            ang = (np.arctan2(dy[sel], dx[sel]) - ref + math.pi) % (2 * math.pi) - math.pi
            med = max(float(np.median(r[sel])), d)
            spoke[sel] = np.floor((ang - ang.min()) * med / (width * d)).astype(np.int64)
        radial = np.where(spoke % 2 == 0, r, -r)
        out.append(np.lexsort((radial, spoke, group)).tolist())
    return out


def search_routes(
    prob: Problem,
    starts: list[list[list[int]]],
    budget: Budget,
    seed: int,
    make: Callable[[Problem, list[list[int]], int], Search] = Search,
) -> tuple[list[list[int]], tuple[float, float], list[float], int, int]:
    """Descend from each start (up to half the budget in all), then ruin and recreate from the best.

    ``make`` builds the search of a start (a campaign's: planners/campaign.py). Returns the best
    routes, their (makespan, total) estimate, each start's makespan after its descent, the rounds
    of ruin and recreate and the move evaluations spent.
    """
    best: list[list[int]] = []
    best_key = (math.inf, math.inf)
    tried: list[float] = []
    used = 0
    for k, start in enumerate(starts):
        if k and budget.clock() > budget.deadline:
            break  # out of time: the starts already descended
        s = make(prob, start, seed + k)
        now = budget.clock()
        left = (budget.work // 2 - used) // (len(starts) - k)
        share = 0.5 * (budget.deadline - now) / (len(starts) - k)
        s.descend(Budget(deadline=now + share, work=max(1, left), clock=budget.clock))
        used += s.work
        key = s.key()
        tried.append(round(key[0], 3))
        if key < best_key:
            best_key, best = key, s.snapshot()
    search = make(prob, best, seed)
    rest = Budget(deadline=budget.deadline, work=max(1, budget.work - used), clock=budget.clock)
    cur = search.level()
    rounds = last_better = 0
    while search.work < rest.work and rest.clock() < rest.deadline:
        if best_key[0] <= STOP_RATIO * prob.bound_s:
            break
        if budget.stall is not None and rounds - last_better >= budget.stall:
            break
        rounds += 1
        saved = search.snapshot()
        removed = search.ruin_recreate(search.rng.randint(RUIN_MIN, RUIN_MAX))
        near = {v for c in removed for v in prob.neighbours[c]} | set(removed)
        search.descend(rest, sorted(near), final_pass=False)
        key, level = search.key(), search.level()
        if key < best_key:  # the best plan seen, whether the search goes on from it or not
            if key[0] < best_key[0] - EPS:
                last_better = rounds
            best_key, best = key, search.snapshot()
        if level <= cur:
            cur = level
        else:
            search.restore(saved)
    return best, best_key, tried, rounds, used + search.work


def improve_routes(
    ctx: Context,
    stations: list[Station],
    block: Any,
    drones: list[DroneRoute],
    *,
    budget: Budget,
    seed: int = 0,
) -> tuple[list[DroneRoute], dict[str, object]] | None:
    """Better routes than ``drones`` by the local search (None: nothing better, or nothing to do)."""
    g = ctx.grid
    if any(d.sorties > 1 for d in drones):  # multi-sortie plans (battery swaps) are left as they are
        return None
    cells: list[int] = []
    initial: list[list[int]] = []
    for d in drones:
        route = [g.flat(*c) for c in d.cells]
        initial.append(route)
        cells.extend(route)
    if len(set(cells)) != len(cells):
        return None
    prob = build_problem(ctx, stations, block, cells)
    if prob is None:
        return None
    index = {c: k for k, c in enumerate(cells)}
    n = ctx.params.drones
    starts = [[[index[c] for c in r] for r in initial] + [[] for _ in range(n - len(initial))]]
    wedges = wedge_routes(prob, stations, n)
    if wedges is not None:  # dense tables: each drone a loop out and back in a wedge around its base
        starts.append(wedges)
    else:
        starts += [r for order in petal_orders(prob, stations) if (r := split_order(prob, order, n)) is not None]
    before = max(d.land_s for d in drones)
    best, best_key, tried, rounds, work = search_routes(prob, starts, budget, seed)
    new = _rebuild(ctx, prob, stations, block, best)
    after = max(d.land_s for d in new)
    notes: dict[str, object] = {
        "before_s": round(before, 3),
        "after_s": round(after, 3),
        "estimate_s": round(best_key[0], 3),
        "bound_s": round(prob.bound_s, 3),
        "starts_s": tried,
        "rounds": rounds,
        "evaluations": work,
    }
    if after >= before - 1e-6 or any(d.metrics.energy_pct > ctx.params.usable_pct + 1e-6 for d in new):
        return None
    if not all(_inside(g, d) for d in new):  # a leg the search made straight would leave the area: keep the plan
        return None
    return new, notes


def _inside(g: Grid, route: DroneRoute) -> bool:
    """Every leg between two waypoints of ``route`` stays in the grid's containment (area + margin)."""
    pts = [(w.x_m, w.y_m) for w in route.waypoints]
    return all(g.flight.covers_leg(a, b) for a, b in itertools.pairwise(pts))


def _rebuild(
    ctx: Context, prob: Problem, stations: list[Station], block: Any, routes: list[list[int]]
) -> list[DroneRoute]:
    """Waypoints of the searched sorties, with the planners' stages (fly-in, detours, taut legs)."""
    g = ctx.grid
    k = len(prob.cells)
    out: list[DroneRoute] = []
    for route in routes:
        if not route:
            continue
        cells = [prob.cells[c] for c in route]
        flats: list[int] = [cells[0]]
        covers: list[bool] = [True]
        for t in range(1, len(route)):
            a, b = route[t - 1], route[t]
            prob.verify(a, b)
            lo, hi = (a, b) if a < b else (b, a)
            if lo * k + hi not in prob.clear:
                path = astar(g, cells[t - 1], cells[t])
                assert path is not None
                flats += path[1:-1]
                covers += [False] * (len(path) - 2)
            flats.append(cells[t])
            covers.append(True)
        st_in = stations[prob.base_of[route[0]]]
        st_out = stations[prob.base_of[route[-1]]]
        d = make_route(ctx, st_in, st_out, flats, covers, drone=len(out) + 1)
        out.append(taut_route(d, block, ctx.params, g.flight))
    return out
