"""The start of the campaign search (:mod:`.campaign`): a sweep of each base's cells into sorties.

The sweep is Gillett and Miller's for vehicle routing: a base's cells in
order of angle around it, each sortie taking as many as fit the battery,
routed as the shorter of a *wedge* (out along its lower-angle half, nearest
first, back along the other) and farthest insertion. The sorties are shared
among the base's drones longest first, and drones go to the bases in
proportion to their work.

Under a real flight model (every hover a stop, a cell costs far more than
flying over it) two more things, measured on the 5 x 5 km bench at 10 m/s
(start estimate 1.584 -> 1.472 of the campaign bound, 336 -> 316 sorties):

* a second start, the *ring sweep*: far from the base a battery covers few
  cells after the transit, and a plain sweep's thin wedges reach the edge of
  the base's cells every time, flying over cells nearer in without covering
  them. Here the cells are first cut into :func:`rings` following that
  edge, each as deep as half the cells a *lane pair* reaching its outer
  side covers (:func:`lane_pair_cells`: out along one lane, back along the
  next), and each ring is swept on its own, the outer first: its slices are
  lane pairs about two cells wide, and every metre a sortie flies inside its
  ring covers cells. It is kept when its estimate (sorties plus swaps) is
  within :data:`KEEP_WITHIN` of the plain sweep's;
* each swept sortie is polished (:func:`polish`: 2-opt and or-opt on the
  sortie's own legs) and then grown by the next cells in angle order while
  they fit. Under the paper model neither paid (2 x 2 km 1.233 -> 1.240,
  the ring start 2-5 % worse on 5 x 5 km, and slower), so it sweeps as before;
* a last ring smaller than :data:`CORE_SORTIES` batteries' cells (the core
  round the base, where the outer rings are thin: along the field's edge and
  towards its centre) is swept with the ring around it, not in thin strips of
  its own (5 x 5 km: base 0's 138 core cells took 4 sorties, half of one
  empty; the start 317 -> 315 sorties).

Under a real model each start also comes with its leftovers handed over (:mod:`.territories`):
a base whose last sortie is small gives border cells to a neighbouring base
with room, kept as another start when the two fly fewer sorties. When the
drones fly at least :data:`BALANCE_MIN_SORTIES` sorties each, each kept start
is then replaced by its bases' landings evened (``territories.balance``: on
5 x 5 km the latest base's drones 33,604 -> 33,197 s at best); in place,
since another start would halve each one's share of the search.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import partial

import numpy as np
import numpy.typing as npt

from ..search import Station
from .improve import Problem
from .territories import Sweep, balance, rebalance

SPARE_SLOTS = 2  # empty sorties each drone keeps beyond the most any start gives it (new batteries)
SWEEPS = (False,)  # the sweep starts: anticlockwise (a clockwise one as well was no better, and took budget)
LANES_REACH_BASE = 1 << 30  # lane_pair_cells: the lanes reach the base
POLISH_PASSES = 3  # rounds of 2-opt and or-opt on each swept sortie ...
GROW_ROUNDS = 1  # ... then grown, and again at most this often (twice was no better on the benches)
BALANCE_MIN_SORTIES = 10  # even the bases' landings (territories.balance) when a drone flies this many sorties
CORE_SORTIES = 3  # rings: a last ring (the core) of fewer cells than this many batteries joins the one before
KEEP_WITHIN = 1.02  # a second start (the ring sweep) is kept when its estimate is within this of the best


@dataclass(frozen=True, kw_only=True)
class Layout:
    """Which drone flies each sortie slot, each drone's home base (a station of the problem)."""

    drone_of: tuple[int, ...]  # per slot
    home: tuple[int, ...]  # per drone
    swap_s: float
    batteries: int = 0  # sorties in all at most (0: no limit)
    ends: tuple[tuple[int, int], ...] = ()  # per slot: the bases it takes off from and lands at (): the home's

    def slots(self, drone: int) -> list[int]:
        return [r for r, d in enumerate(self.drone_of) if d == drone]

    def bases(self, slot: int) -> tuple[int, int]:
        """The bases slot ``slot`` takes off from and lands at."""
        if self.ends:
            return self.ends[slot]
        h = self.home[self.drone_of[slot]]
        return h, h


def _wedge(cells: list[int], ang: dict[int, float], r: dict[int, float]) -> list[int]:
    """A wedge's sortie: out along its lower-angle half (nearest first), back along the other."""
    by_angle = sorted(cells, key=lambda c: (ang[c], r[c], c))
    half = len(by_angle) // 2
    return sorted(by_angle[:half], key=lambda c: (r[c], c)) + sorted(by_angle[half:], key=lambda c: (-r[c], c))


def _insertion(p: Problem, cells: list[int], r: dict[int, float]) -> list[int]:
    """A sortie through ``cells`` by farthest insertion: farthest cell first, each next one (by distance
    from the base, farthest first) where it lengthens the round trip least."""
    w = p.w
    order = sorted(cells, key=lambda c: (-r[c], c))
    route = [order[0]]
    for c in order[1:]:
        wc = w[c]
        best_t, best_d = 0, wc[-1] + wc[route[0]] - w[-1][route[0]]
        for t in range(1, len(route)):
            a, b = route[t - 1], route[t]
            d = w[a][c] + wc[b] - w[a][b]
            if d < best_d:
                best_t, best_d = t, d
        if wc[route[-1]] + wc[-1] - w[route[-1]][-1] < best_d:
            best_t = len(route)
        route.insert(best_t, c)
    return route


def local_legs(p: Problem, cells: list[int]) -> npt.NDArray[np.float64]:
    """The leg times between ``cells`` (and, last row and column, their base) as one array: from the dense
    table, or the straight legs with the sparse table's known legs (detours round the zones) written over."""
    n = len(cells)
    if p.w_np is not None:
        idx = np.asarray([*cells, p.w_np.shape[0] - 1])
        dense: npt.NDArray[np.float64] = p.w_np[np.ix_(idx, idx)]
        return dense
    xy = p.xy[cells]
    out = np.empty((n + 1, n + 1))
    out[:n, :n] = np.asarray(p.leg_s(np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])))
    out[n, :n] = np.asarray(p.e)[cells]
    out[:n, n] = np.asarray(p.e if p.e_out is None else p.e_out)[cells]
    out[n, n] = 0.0
    at = {c: k for k, c in enumerate(cells)}
    for k, c in enumerate(cells):
        for b in p.neighbours[c]:
            q = at.get(b)
            if q is not None:
                out[k, q] = p.w[c][b]
    return out


def polish(p: Problem, route: list[int], passes: int = POLISH_PASSES) -> list[int]:
    """``route`` shortened by 2-opt (the run whose reversal saves most, again and again) and or-opt (each
    cell moved to where it lengthens the route least), between its two base legs, for ``passes`` rounds."""
    n = len(route)
    if n < 3:
        return route
    m = local_legs(p, route)
    r = np.asarray([n, *range(n), n])  # local indices; n: the base
    for _ in range(passes):
        better = False
        for _ in range(4 * n):  # 2-opt: reverse r[i..j] (1 <= i < j <= n)
            a, b = r[:-1], r[1:]
            cut = m[a, b]  # cut[i - 1]: the leg into r[i]
            gain = m[a[:, None], a[None, :]] + m[b[:, None], b[None, :]] - cut[:, None] - cut[None, :]
            gain = np.triu(gain, 1)
            k = int(np.argmin(gain))
            i, j = divmod(k, gain.shape[1])
            if gain[i, j] >= -1e-9:
                break
            r[i + 1 : j + 1] = r[i + 1 : j + 1][::-1]  # legs i and j: r[i]-r[i+1] and r[j]-r[j+1]
            better = True
        for t in range(1, n + 1):  # or-opt: one cell elsewhere
            x = r[t]
            rest = np.delete(r, t)
            gain = m[r[t - 1], x] + m[x, r[t + 1]] - m[r[t - 1], r[t + 1]]
            cost = m[rest[:-1], x] + m[x, rest[1:]] - m[rest[:-1], rest[1:]]
            q = int(np.argmin(cost))
            if cost[q] < gain - 1e-9:
                r = np.insert(rest, q + 1, x)
                better = True
        if not better:
            break
    return [route[int(k)] for k in r[1:-1]]


def _grow(p: Problem, route: list[int], more: list[int]) -> list[int]:
    """``route`` with as many of ``more`` (in turn) as fit the battery, each where it lengthens it least."""
    w = p.w
    fly = _fly_s(p, route)
    out = [-1, *route, -1]
    for c in more:
        wc = w[c]
        best_t, best_d = 1, math.inf
        for t in range(1, len(out)):
            d = w[out[t - 1]][c] + wc[out[t]] - w[out[t - 1]][out[t]]
            if d < best_d:
                best_t, best_d = t, d
        if not p.energy_ok(fly + best_d, len(out) - 1):
            break
        out.insert(best_t, c)
        fly += best_d
    return out[1:-1]


def _fly_s(p: Problem, route: list[int]) -> float:
    w = p.w
    legs = math.fsum(w[route[t - 1]][route[t]] for t in range(1, len(route)))
    return float(w[-1][route[0]] + legs + w[route[-1]][-1] + p.fixed_fly_s)


def lane_pair_cells(p: Problem, far_m: float) -> int:
    """The most cells a *lane pair* reaching ``far_m`` from its base covers within the battery: out along one
    lane of adjacent cells ending ``far_m`` from the base, back along the neighbouring one, in straight runs
    from and to the base (0: not even two)."""
    if math.isinf(p.usable_pct):
        return LANES_REACH_BASE
    cell_m = p.ctx.grid.cell_m
    n = np.arange(2, 2 * int(far_m / cell_m) + 4, 2)
    in_m = np.maximum(far_m - (n // 2 - 1) * cell_m, 0.0)
    fly_s = 2.0 * np.asarray(p.leg_s(in_m), dtype=np.float64) + (n - 1) * float(p.leg_s(cell_m)) + p.fixed_fly_s
    pct = p.flight_drain * fly_s + p.hover_drain * (p.hover_s * n + p.fixed_stop_s)
    ok = pct <= p.usable_pct + 1e-9
    if ok.all():
        return LANES_REACH_BASE  # the lanes reach the base: no ring inside this one
    first_over = int(np.argmin(ok))
    return int(n[first_over - 1]) if first_over else 0


def rings(p: Problem, r_m: dict[int, float], ang: dict[int, float], cells: list[int]) -> list[list[int]]:
    """``cells`` in rings around their base, the outer first. A ring follows the outer edge of the base's
    cells: in each direction from the base (bins of about a cell's width at the farthest cell) the outer
    ring reaches from the farthest cell in that direction (or its neighbour bins') inwards as deep as half
    the cells a lane pair reaching that far covers; the next ring as deep again from there, and so on, the
    last one down to the base. So a ring's battery-sized slices are about two cells wide, and a sortie to a
    ring flies over no cell of its own ring without covering it."""
    if not cells:
        return []
    cell_m = p.ctx.grid.cell_m
    r = np.array([r_m[c] for c in cells])
    a = np.array([ang[c] for c in cells])
    width_rad = cell_m / max(float(r.max()), cell_m)
    bins = np.floor((a - a.min()) / width_rad).astype(np.int64)
    far = np.zeros(int(bins.max()) + 3)
    np.maximum.at(far, bins + 1, r)
    outer = np.maximum(np.maximum(far[:-2], far[1:-1]), far[2:])[bins]  # the farthest in this bin or its neighbours
    depth_memo: dict[float, float] = {}

    def depth_m(edge_m: float) -> float:
        key = round(edge_m / cell_m * 4) / 4 * cell_m  # a quarter cell is close enough
        got = depth_memo.get(key)
        if got is None:
            n = lane_pair_cells(p, key)
            got = depth_memo[key] = math.inf if n >= LANES_REACH_BASE or n < 2 else (n // 2) * cell_m
        return got

    ring = np.zeros(len(cells), dtype=np.int64)
    for edge in np.unique(outer).tolist():
        sel = np.flatnonzero(outer == edge)
        bounds = [edge]
        while True:
            d = depth_m(bounds[-1])
            if math.isinf(d) or bounds[-1] - d <= 0.0:
                break
            bounds.append(bounds[-1] - d)
        # ring k: between bounds[k + 1] and bounds[k]; the last one down to the base
        ring[sel] = np.searchsorted(-np.asarray(bounds[1:]), -r[sel], side="right")
    out: list[list[int]] = [[] for _ in range(int(ring.max()) + 1)]
    for c, k in zip(cells, ring.tolist(), strict=True):
        out[k].append(c)
    return [x for x in out if x]


def _cells_per_battery(p: Problem) -> int:
    """The most cells a battery covers when it only hops between neighbours (no fly-in)."""
    per_cell = p.flight_drain * float(p.leg_s(p.ctx.grid.cell_m)) + p.hover_drain * p.hover_s
    return int(p.usable_pct / per_cell) if per_cell > 0 and math.isfinite(p.usable_pct) else 0


def sweep_sorties(
    p: Problem, station: Station, cells: list[int], clockwise: bool, ringed: bool = False
) -> list[list[int]] | None:
    """The sweep (Gillett and Miller's, for vehicle routing) of one base's cells: in order of angle around
    the base, each sortie takes the most cells whose wedge (:func:`_wedge`) fits the battery. ``ringed``:
    the base's :func:`rings` each swept on its own, the farthest first."""
    if not cells:
        return []
    xy = p.xy[cells]
    dx, dy = xy[:, 0] - station.x_m, xy[:, 1] - station.y_m
    ref = math.atan2(float(dy.mean()), float(dx.mean()))
    a = (np.arctan2(dy, dx) - ref + math.pi) % (2 * math.pi) - math.pi
    if clockwise:
        a = -a
    ang = dict(zip(cells, a.tolist(), strict=True))
    r = dict(zip(cells, np.hypot(dx, dy).tolist(), strict=True))
    if ringed:
        out: list[list[int]] = []
        around = rings(p, r, ang, cells)
        if len(around) > 1 and len(around[-1]) < CORE_SORTIES * _cells_per_battery(p):
            around[-2:] = [around[-2] + around[-1]]  # a small core: swept with the ring around it
        for ring in around:
            got = _sweep(p, ring, ang, r)
            if got is None:
                return None
            out += got
        return out
    return _sweep(p, cells, ang, r)


def _sweep(p: Problem, cells: list[int], ang: dict[int, float], r: dict[int, float]) -> list[list[int]] | None:
    order = sorted(cells, key=lambda c: (ang[c], r[c], c))
    polished = _real(p) and POLISH_PASSES > 0

    def route_of(i: int, j: int) -> list[int]:
        wedge = _wedge(order[i:j], ang, r)
        if j - i < 3:
            return wedge
        inserted = _insertion(p, order[i:j], r)
        return inserted if _fly_s(p, inserted) < _fly_s(p, wedge) else wedge

    def fits(i: int, j: int) -> bool:
        route = _wedge(order[i:j], ang, r) if polished else route_of(i, j)
        return p.energy_ok(_fly_s(p, route), len(route))

    out: list[list[int]] = []
    i, n = 0, len(order)
    step = 8
    while i < n:
        if not fits(i, i + 1):
            return None
        lo, hi = i + 1, i + 1  # fits(i, lo); grow hi until it does not fit, then bisect
        while hi < n and fits(i, min(n, hi + step)):
            lo = hi = min(n, hi + step)
        hi = min(n, hi + step)
        if lo < n and hi > lo:
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if fits(i, mid):
                    lo = mid
                else:
                    hi = mid
        route = route_of(i, lo)
        if polished:  # a shorter route has room for the next cells
            for _ in range(GROW_ROUNDS):
                got = _grow(p, polish(p, route), order[i + len(route) : n])
                if len(got) == len(route):
                    break
                route = got
        out.append(route)
        i += len(route)
    return out


def _real(p: Problem) -> bool:
    """Whether ``p`` times sorties under a real flight model (every hover a stop) rather than the paper's."""
    return not p.ctx.params.flight().is_paper


def _time(p: Problem, route: list[int]) -> float:
    w = p.w
    fly = w[-1][route[0]] + sum(w[route[t - 1]][route[t]] for t in range(1, len(route))) + w[route[-1]][-1]
    return p.time_s(float(fly) + p.fixed_fly_s, len(route))


def _allocate(work: dict[int, float], drones: int) -> dict[int, int]:
    """Drones per base in proportion to the bases' work (each base with work gets one first)."""
    count = {b: 0 for b in work}
    for _ in range(drones):
        b = max(work, key=lambda b: (work[b] / count[b] if count[b] else math.inf, -b))
        count[b] += 1
    return count


def _share(times: list[float], drones: int, swap_s: float) -> list[list[int]]:
    """Sorties (by their times) onto ``drones`` drones, longest first onto the least loaded."""
    loads = [0.0] * drones
    out: list[list[int]] = [[] for _ in range(drones)]
    for k in sorted(range(len(times)), key=lambda k: (-times[k], k)):
        d = min(range(drones), key=lambda d: (loads[d] + (swap_s if out[d] else 0.0), d))
        loads[d] += times[k] + (swap_s if out[d] else 0.0)
        out[d].append(k)
    return out


def _sweep_of(
    p: Problem, stations: list[Station], clockwise: bool, ringed: bool, b: int, cells: list[int]
) -> list[list[int]] | None:
    return sweep_sorties(p, stations[b], cells, clockwise, ringed)


def campaign_starts(
    p: Problem, stations: list[Station], drones: int, swap_s: float, max_sorties: int
) -> tuple[Layout, list[list[list[int]]]] | None:
    """Sweep starts (the module docstring) and their layout; None when no start fits the battery."""
    splits: list[dict[int, list[list[int]]]] = []
    sweeps: list[Sweep] = []  # per split: the sweep that made it
    for clockwise, ringed in itertools.product(SWEEPS, (False, True) if _real(p) else (False,)):
        per: dict[int, list[list[int]]] = {}
        for b in sorted(set(p.base_of)):
            mine = [c for c in range(len(p.cells)) if p.base_of[c] == b]
            got = sweep_sorties(p, stations[b], mine, clockwise, ringed)
            if got is None:
                break
            per[b] = got
        else:
            again = partial(_sweep_of, p, stations, clockwise, ringed)
            if per not in splits:
                splits.append(per)
                sweeps.append(again)
            fewer = None  # paper model: better without (uncapped 2 km 1.070 -> 1.064, 5 km 1.109 -> 1.101)
            if _real(p):
                fewer = rebalance(p.base_of, p.cells, stations, per, again)
            if fewer is not None and fewer not in splits:
                splits.append(fewer)
                sweeps.append(again)
    if not splits:
        return None
    est = [sum(_time(p, r) + swap_s for rs in per.values() for r in rs) for per in splits]
    kept = [k for k, e in enumerate(est) if e <= KEEP_WITHIN * min(est)]
    splits, sweeps = [splits[k] for k in kept], [sweeps[k] for k in kept]
    first = splits[0]
    work = {b: sum(_time(p, r) + swap_s for r in rs) for b, rs in first.items()}
    if drones < len(work):
        return None  # fewer drones than bases with cells: the bases' territories would need merging
    count = _allocate(work, drones)
    if _real(p) and sum(len(rs) for rs in first.values()) >= BALANCE_MIN_SORTIES * drones:
        for k, (per, resweep) in enumerate(zip(splits, sweeps, strict=True)):  # in place: more starts split the budget
            even = balance(p.base_of, p.cells, stations, per, resweep, partial(_time, p), swap_s, count)
            if even is not None and even not in splits:
                splits[k] = even
    home = [b for b in sorted(count) for _ in range(count[b])]
    shared: list[list[list[list[int]]]] = []  # per start, per drone, its sorties
    for per in splits:
        by_drone: list[list[list[int]]] = [[] for _ in home]
        for b, rs in per.items():
            ds = [d for d, h in enumerate(home) if h == b]
            for k, picks in enumerate(_share([_time(p, r) for r in rs], len(ds), swap_s)):
                by_drone[ds[k]] = [rs[q] for q in picks]
        if max_sorties and max(len(x) for x in by_drone) > max_sorties:
            continue
        shared.append(by_drone)
    if not shared:
        return None
    most = max(len(x) for s in shared for x in s)
    slots = max_sorties if max_sorties else most + SPARE_SLOTS
    layout_drone = tuple(d for d in range(len(home)) for _ in range(slots))
    starts = [[r for x in s for r in x + [[] for _ in range(slots - len(x))]] for s in shared]
    return Layout(drone_of=layout_drone, home=tuple(home), swap_s=swap_s), starts
