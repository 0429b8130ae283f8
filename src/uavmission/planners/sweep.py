"""The start of the campaign search (:mod:`.campaign`): a sweep of each base's cells into sorties.

The sweep is Gillett and Miller's for vehicle routing: a base's cells in
order of angle around it, each sortie taking as many as fit the battery,
routed as the shorter of a *wedge* (out along its lower-angle half, nearest
first, back along the other) and farthest insertion. The sorties are shared
among the base's drones longest first, and drones go to the bases in
proportion to their work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..search import Station
from .improve import Problem

SPARE_SLOTS = 2  # empty sorties each drone keeps beyond the most any start gives it (new batteries)
SWEEPS = (False,)  # the sweep starts: anticlockwise (a clockwise one as well was no better, and took budget)


@dataclass(frozen=True, kw_only=True)
class Layout:
    """Which drone flies each sortie slot, each drone's home base (a station of the problem)."""

    drone_of: tuple[int, ...]  # per slot
    home: tuple[int, ...]  # per drone
    swap_s: float
    batteries: int = 0  # sorties in all at most (0: no limit)

    def slots(self, drone: int) -> list[int]:
        return [r for r, d in enumerate(self.drone_of) if d == drone]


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


def _fly_s(p: Problem, route: list[int]) -> float:
    w = p.w
    legs = math.fsum(w[route[t - 1]][route[t]] for t in range(1, len(route)))
    return float(w[-1][route[0]] + legs + w[route[-1]][-1] + p.fixed_fly_s)


def sweep_sorties(p: Problem, station: Station, cells: list[int], clockwise: bool) -> list[list[int]] | None:
    """The sweep (Gillett and Miller's, for vehicle routing) of one base's cells: in order of angle around
    the base, each sortie takes the most cells whose wedge (:func:`_wedge`) fits the battery."""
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
    order = sorted(cells, key=lambda c: (ang[c], r[c], c))

    def route_of(i: int, j: int) -> list[int]:
        wedge = _wedge(order[i:j], ang, r)
        if j - i < 3:
            return wedge
        inserted = _insertion(p, order[i:j], r)
        return inserted if _fly_s(p, inserted) < _fly_s(p, wedge) else wedge

    def fits(i: int, j: int) -> bool:
        route = route_of(i, j)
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
        out.append(route_of(i, lo))
        i = lo
    return out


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


def campaign_starts(
    p: Problem, stations: list[Station], drones: int, swap_s: float, max_sorties: int
) -> tuple[Layout, list[list[list[int]]]] | None:
    """Sweep starts (the module docstring) and their layout; None when no start fits the battery."""
    splits: list[dict[int, list[list[int]]]] = []
    for clockwise in SWEEPS:
        per: dict[int, list[list[int]]] = {}
        for b in sorted(set(p.base_of)):
            got = sweep_sorties(p, stations[b], [c for c in range(len(p.cells)) if p.base_of[c] == b], clockwise)
            if got is None:
                return None
            per[b] = got
        splits.append(per)
    first = splits[0]
    work = {b: sum(_time(p, r) + swap_s for r in rs) for b, rs in first.items()}
    if drones < len(work):
        return None  # fewer drones than bases with cells: the bases' territories would need merging
    count = _allocate(work, drones)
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
