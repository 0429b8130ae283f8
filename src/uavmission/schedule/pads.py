"""Pads: every drone takes off from and lands on a spot of its own.

A base is a launch site, not a point. Around each base we lay pads on a
hexagonal lattice whose spacing is the horizontal separation plus
:data:`PAD_MARGIN_M` (the vehicles land within a metre of their point, and
the scheduler's checks sample time), nearest to the base first, skipping
spots in or near a no-fly zone and spots from which the way to the base
would cross one; a base gets exactly as many pads as drones use it, the
nearest ones, and no pad is nearer than the spacing to a pad of another
base. Each drone gets one pad at every base it uses (the same
pad when it takes off and lands at the same base), so no two drones ever
share a spot on the ground, whatever the order of take-offs and landings.

Drones are matched to a base's pads by the length of the legs they add
(pad -> first waypoint for a take-off, last waypoint -> pad for a landing):
the matching of least total length (:func:`min_sum_matching`). Matched
greedily instead, cheapest pair first, a drone whose near pad another took
was sent to a far one, across its neighbours' pads: on the example field
(8 drones, px4, heading 105.6°) drone 8 got 160 m of pad legs at the south
base where the least-length matching gives it 115 m (all bases: 1,228 m
against 1,166 m). Where each
drone has one leg at a base, no two legs of a least-length matching cross
(uncrossing them would shorten it). Which
pads cost least in separation is only known once the fleet is scheduled,
so for a fleet flying up to :data:`SMALL_FLEET` sorties of a few hours in
all the schedule tries the few matchings of :func:`pad_choices` (least
length, the greedy one, the one that lands the slowest drone first) and
keeps the one that schedules best (``schedule/__init__``; on a campaign's or
a large fleet's many sorties, each try would cost a whole schedule, so there
the least length alone).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LineString

from ..pad_lattice import blocked_by, pad_spots
from ..params import PlanParams
from ..plan import BasePoint, DroneRoute, Plan, Waypoint

Pads = dict[int, dict[str, tuple[float, float]]]  # drone -> base name -> its pad there, frame metres

SMALL_FLEET = 8  # sorties; in a fleet flying this few every pad choice is scheduled and the best one kept ...
SMALL_FLIGHT_S = 4 * 3600.0  # ... if they fly this long at most in all (a schedule's cost grows with it)
SHUNNED_M = 1e7  # added to a leg a matching must not take: longer than any sum of real legs


@dataclass(frozen=True, kw_only=True)
class PadSite:
    base: BasePoint
    pads: list[tuple[float, float]]  # frame metres, nearest the base first


def pad_sites(plan: Plan, spacing_m: float) -> dict[str, PadSite]:
    """Per base name, its pads: as many as drones take off or land there (``pad_lattice.pad_spots``)."""
    blocked = blocked_by([p for _, p in plan.local.nofly])
    users: dict[str, set[int]] = {}
    bases: dict[str, BasePoint] = {}
    for d in plan.drones:
        for b in (d.start, d.end):
            users.setdefault(b.name, set()).add(d.drone)
            bases[b.name] = b
    return {
        name: PadSite(base=b, pads=pad_spots(b.x_m, b.y_m, len(users[name]), spacing_m, blocked))
        for name, b in bases.items()
    }


def leg_costs_m(plan: Plan, name: str, site: PadSite) -> tuple[list[int], np.ndarray]:
    """The drones using base ``name`` and, per drone (row) and pad (column), the metres of the legs that pad
    gives it: its take-off leg where a sortie starts there, its landing leg where one ends there."""
    drones = sorted({d.drone for d in plan.drones if name in (d.start.name, d.end.name)})
    row = {u: i for i, u in enumerate(drones)}
    cost = np.zeros((len(drones), len(site.pads)))
    for d in plan.drones:
        if name not in (d.start.name, d.end.name):
            continue
        first = (d.waypoints[0].x_m, d.waypoints[0].y_m) if d.waypoints else (d.end.x_m, d.end.y_m)
        last = (d.waypoints[-1].x_m, d.waypoints[-1].y_m) if d.waypoints else (d.start.x_m, d.start.y_m)
        for k, (x, y) in enumerate(site.pads):
            c = 0.0
            if d.start.name == name:
                c += math.hypot(x - first[0], y - first[1])
            if d.end.name == name:
                c += math.hypot(x - last[0], y - last[1])
            cost[row[d.drone], k] += c  # a drone's sorties add up
    return drones, cost


def greedy_matching(cost: np.ndarray) -> list[int]:
    """Per row its column, the cheapest pair first, then the cheapest of the rows and columns left
    (-1: a row left without one, where there are fewer columns than rows)."""
    out = [-1] * cost.shape[0]
    taken: set[int] = set()
    for _, i, k in sorted((float(c), i, k) for (i, k), c in np.ndenumerate(cost)):
        if out[i] < 0 and k not in taken:
            out[i] = k
            taken.add(k)
    return out


def min_sum_matching(cost: np.ndarray) -> list[int]:
    """Per row its column, distinct, of the least total cost (rows <= columns): the Hungarian method with
    potentials, one shortest augmenting path per row (O(rows^2 columns), the inner loop over columns in
    numpy)."""
    n, m = cost.shape
    if n > m:
        raise ValueError(f"expected rows <= columns, got {n} x {m}")
    u = np.zeros(n + 1)
    v = np.zeros(m + 1)
    owner = np.zeros(m + 1, dtype=np.int64)  # column j's row, 1-based (0: none); column 0 is the root
    way = np.zeros(m + 1, dtype=np.int64)
    for i in range(1, n + 1):
        owner[0] = i
        j0 = 0
        min_v = np.full(m + 1, np.inf)
        used = np.zeros(m + 1, dtype=bool)
        while True:
            used[j0] = True
            i0 = owner[j0]
            reduced = cost[i0 - 1] - u[i0] - v[1:]
            free = ~used[1:]
            better = free & (reduced < min_v[1:])
            min_v[1:][better] = reduced[better]
            way[1:][better] = j0
            j1 = int(np.argmin(np.where(free, min_v[1:], np.inf))) + 1
            delta = min_v[j1]
            u[owner[used]] += delta
            v[used] -= delta
            min_v[1:][free] -= delta
            j0 = j1
            if owner[j0] == 0:
                break
        while j0:
            j1 = int(way[j0])
            owner[j0] = owner[j1]
            j0 = j1
    out = [-1] * n
    for j in range(1, m + 1):
        if owner[j]:
            out[int(owner[j]) - 1] = j - 1
    return out


def _matched(plan: Plan, spacing_m: float, match: Callable[[np.ndarray], list[int]]) -> Pads:
    """Every base's pads matched to its drones by ``match(cost) -> column per row`` (greedy where the zones
    left a base fewer pads than drones)."""
    out: Pads = {d.drone: {} for d in plan.drones}
    for name, site in pad_sites(plan, spacing_m).items():
        drones, cost = leg_costs_m(plan, name, site)
        cols = match(cost) if len(drones) <= len(site.pads) else greedy_matching(cost)
        for u, k in zip(drones, cols, strict=True):
            if k >= 0:
                out[u][name] = site.pads[k]
    return out


def assign_pads(plan: Plan, spacing_m: float) -> Pads:
    """drone -> base name -> its pad there, in frame metres (one per base, whatever the sortie): the
    matching of least total leg length at every base."""
    return _matched(plan, spacing_m, min_sum_matching)


def greedy_pads(plan: Plan, spacing_m: float) -> Pads:
    """:func:`assign_pads` matched greedily, the cheapest drone-pad pair first (the schedule's pads before
    the least-length matching)."""
    return _matched(plan, spacing_m, greedy_matching)


def slowest_first_pads(plan: Plan, spacing_m: float) -> Pads:
    """Pads that land the fleet's slowest drone first: per base in turn, the least-length matching among
    those whose drones' flights (all sorties and swaps, as flown from the pads, the other bases' pads as
    chosen so far) all end by the earliest time some matching allows. A flight-time model per drone and pad
    (a timeline each), so for small fleets only."""
    out = assign_pads(plan, spacing_m)
    blocked = nofly_interiors(plan)
    p = plan.params
    for name, site in pad_sites(plan, spacing_m).items():
        drones, cost = leg_costs_m(plan, name, site)
        if len(drones) > len(site.pads):
            continue
        flown = np.array([[_flown_s(plan, u, {**out[u], name: xy}, blocked, p) for xy in site.pads] for u in drones])
        best = bottleneck_matching(cost, flown)
        for u, k in zip(drones, best, strict=True):
            out[u][name] = site.pads[k]
    return out


def bottleneck_matching(cost: np.ndarray, slow: np.ndarray) -> list[int]:
    """Per row its column, distinct (rows <= columns): among the matchings whose largest ``slow`` is least,
    the one of least total ``cost`` (:func:`min_sum_matching` with the slower pairs shunned, the level found
    by bisection over the values of ``slow``)."""

    def within(level: float) -> list[int]:
        return min_sum_matching(np.where(slow <= level + 1e-9, cost, cost + SHUNNED_M))

    levels = np.unique(slow)
    lo, hi = 0, len(levels) - 1
    best = within(float(levels[hi]))  # every pair allowed: the least-cost matching
    while lo < hi:  # best: a matching within levels[hi]
        mid = (lo + hi) // 2
        cols = within(float(levels[mid]))
        if all(slow[i, k] <= levels[mid] + 1e-9 for i, k in enumerate(cols)):
            hi, best = mid, cols
        else:
            lo = mid + 1
    return best


def _flown_s(plan: Plan, drone: int, pads: dict[str, tuple[float, float]], blocked: Any, p: PlanParams) -> float:
    """Seconds ``drone``'s sorties take from ``pads``, flown one after the other with swaps between."""
    sorties = [d for d in plan.drones if d.drone == drone]
    total = p.swap_s * (len(sorties) - 1)
    for d in sorties:
        start, end = _pad_point(d.start, pads[d.start.name]), _pad_point(d.end, pads[d.end.name])
        total += on_pads(d, start, end, blocked).flown_metrics(p).total_s
    return total


def _pad_point(b: BasePoint, xy: tuple[float, float]) -> BasePoint:
    """A pad of base ``b`` as a point in the frame (its geodetic degrees those of the base: for timing only)."""
    return BasePoint(name=f"{b.name} pad", x_m=xy[0], y_m=xy[1], lat_deg=b.lat_deg, lon_deg=b.lon_deg)


def pad_choices(plan: Plan, spacing_m: float) -> list[Pads]:
    """The pads the schedule tries, distinct, the least-length matching first; that one alone for more than
    :data:`SMALL_FLEET` sorties or :data:`SMALL_FLIGHT_S` of them (8 drones on 40,000 cells with an endless
    battery, 15 hours each: three schedules took 4.3 s instead of 2 s, for 3 s of 55,585)."""
    out = [assign_pads(plan, spacing_m)]
    if len(plan.drones) <= SMALL_FLEET and sum(d.metrics.total_s for d in plan.drones) <= SMALL_FLIGHT_S:
        for other in (greedy_pads(plan, spacing_m), slowest_first_pads(plan, spacing_m)):
            if all(other != seen for seen in out):
                out.append(other)
    return out


def with_pads(plan: Plan, spacing_m: float, pads: Pads | None = None) -> list[DroneRoute]:
    """The plan's routes flying from and to their own pads (``pads``, else :func:`assign_pads`; metrics not yet
    recomputed).

    Where the straight leg between a pad and the route would cross a no-fly zone, the route
    goes through its base (the planner made base -> route safe; the pad -> base leg is kept
    clear by :func:`pad_sites`).
    """
    pads = assign_pads(plan, spacing_m) if pads is None else pads
    blocked = nofly_interiors(plan)
    frame = plan.local.frame
    out = []
    for d in plan.drones:
        (sx, sy), (ex, ey) = pads[d.drone][d.start.name], pads[d.drone][d.end.name]
        lon, lat = frame.to_geodetic([sx, ex], [sy, ey])
        start_pad = BasePoint(name=f"{d.start.name} pad", x_m=sx, y_m=sy, lat_deg=float(lat[0]), lon_deg=float(lon[0]))
        end_pad = BasePoint(name=f"{d.end.name} pad", x_m=ex, y_m=ey, lat_deg=float(lat[1]), lon_deg=float(lon[1]))
        out.append(on_pads(d, start_pad, end_pad, blocked))
    return out


def nofly_interiors(plan: Plan) -> Any:
    """The no-fly zones' interiors as one geometry (a leg may run along an edge); None without zones."""
    nofly = [p.buffer(-1e-6) for _, p in plan.local.nofly]
    return shapely.union_all(nofly) if nofly else None


def on_pads(d: DroneRoute, start_pad: BasePoint, end_pad: BasePoint, blocked: Any) -> DroneRoute:
    """``d`` taking off from ``start_pad`` and landing on ``end_pad``, through its base where the straight leg
    between a pad and the route would cross ``blocked`` (:func:`nofly_interiors`); metrics not recomputed."""
    wps = list(d.waypoints)
    if blocked is not None and wps:
        if blocked.intersects(LineString([(start_pad.x_m, start_pad.y_m), (wps[0].x_m, wps[0].y_m)])):
            wps.insert(0, _via(d.start))
        if blocked.intersects(LineString([(wps[-1].x_m, wps[-1].y_m), (end_pad.x_m, end_pad.y_m)])):
            wps.append(_via(d.end))
    return replace(d, waypoints=tuple(wps), start_pad=start_pad, end_pad=end_pad)


def _via(b: BasePoint) -> Waypoint:
    """A pass-through waypoint above a base."""
    return Waypoint(x_m=b.x_m, y_m=b.y_m, lat_deg=b.lat_deg, lon_deg=b.lon_deg, hover_s=0.0, covers=False,
                    cell=(-9999, -9999))  # fmt: skip
