"""New sorties for the cells a dropped vehicle left, on the vehicles still flying.

The cells left are the dropped vehicle's own routes from where it was: the rest of the sortie it
was flying (from the first waypoint it had not reached) and every sortie it had not started, each
cut to its first and last covering waypoint. Their legs are the planned ones (4-adjacent moves or
straight legs the planner checked clear of the no-fly zones), so a piece of them is as safe as the
whole; the way out and home comes from the planner's route machinery
(:func:`~uavmission.planners.base.make_route`, down the base's distance field).

Greedy, one piece at a time, in the order the dropped vehicle would have flown them: for every
vehicle left, the longest piece from the start of what is left that it can fly from the pad where
its last sortie lands within battery minus reserve (the flight model the plan was
timed with; :data:`READING_PCT` less, as ``fly`` starts a sortie on a battery reading of a whole percent),
landing at whichever base costs the least -- on its own pad there, or on a free spot of the pad lattice
(``schedule/pads.py``) the pad spacing from every pad in use, clear of the no-fly zones, with every
leg inside the inclusion fence -- taking off ``swap_s`` after that landing (and not before ``not_before_s``);
the vehicle that covers the most cells per second of the campaign from ``not_before_s`` gets it
(the earliest landing on a tie). Then the sortie is scheduled (:func:`~uavmission.schedule.insert_route`):
take-off later, waits, or a transit layer, until it is apart from every other sortie's planned
trajectory -- the dropped vehicle's included, since nobody knows where it is -- and it becomes
that vehicle's next sortie (where the waits would take it over the battery, one cell fewer). A cell
no vehicle can fly from where it is now waits until the other pieces are placed (their sorties may
land nearer it); one still out of reach then (too far for one battery) is reported, not flown.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from shapely.geometry import LineString, Point, Polygon

from ..pad_lattice import blocked_by, lattice, pad_spacing_m, spot_clear
from ..params import PlanParams
from ..plan import BasePoint, DroneRoute, Waypoint, drone_name
from ..planners.base import make_route, station
from ..schedule import Flight, insert_route, placed_of
from ..schedule.pads import nofly_interiors, on_pads
from ..search import Station
from .rebuild import Rebuilt

READING_PCT = 1.0  # batteries report a whole percent: a sortie needing the last fraction would never look startable


@dataclass(frozen=True, kw_only=True)
class Piece:
    """Cells left of one dropped sortie: its waypoints from the first covering one to the last."""

    source: str
    waypoints: tuple[Waypoint, ...]

    @property
    def cells(self) -> tuple[tuple[int, int], ...]:
        return tuple(w.cell for w in self.waypoints if w.covers)


def pieces_left(rb: Rebuilt, sorties: Sequence[str], reached: int) -> list[Piece]:
    """What the dropped vehicle did not fly: ``sorties[0]`` from its waypoint ``reached`` on, the others whole."""
    out = []
    for k, name in enumerate(sorties):
        _, route = rb.entry(name)
        wps = route.waypoints[reached if k == 0 else 0 :]
        cover = [q for q, w in enumerate(wps) if w.covers]
        if cover:
            out.append(Piece(source=name, waypoints=wps[cover[0] : cover[-1] + 1]))
    return out


@dataclass(kw_only=True)
class _Vehicle:
    name: str
    drone: int
    last: DroneRoute  # its last sortie: the next takes off from its landing pad
    pads: dict[str, BasePoint]  # base name -> its pad there (one per base it uses)


@dataclass(kw_only=True)
class _Ground:
    """The bases, every pad in use, and where a vehicle may land: its own pads, or a free spot at another base."""

    rb: Rebuilt
    stations: dict[str, Station]
    bases: dict[str, BasePoint]
    taken: list[BasePoint]  # every pad of every sortie
    fence: Any  # the inclusion fence in frame metres
    blocked: Any  # no-fly zones grown by the pads' clearance, or None
    interiors: Any  # the no-fly zones' interiors (legs may run along an edge), or None
    spots: dict[str, BasePoint | None] = field(default_factory=dict)  # base -> its free spot (until one is taken)

    def landings(self, v: _Vehicle) -> list[tuple[BasePoint, Station]]:
        out = []
        for name, base in self.bases.items():
            if name not in v.pads and name not in self.spots:
                self.spots[name] = self._free_spot(base)
            pad = v.pads.get(name) or self.spots[name]
            if pad is not None:
                out.append((pad, self.stations[name]))
        return out

    def take(self, v: _Vehicle, route: DroneRoute) -> None:
        """``route`` is ``v``'s next sortie: where it lands is its pad at that base from now on."""
        if route.end.name not in v.pads:
            v.pads[route.end.name] = route.touchdown
            self.taken.append(route.touchdown)
            self.spots.clear()

    def _free_spot(self, base: BasePoint) -> BasePoint | None:
        """The lattice spot nearest ``base`` the pad spacing from every pad in use, clear of the no-fly zones and
        inside the fence (``schedule/pads.py``'s lattice), as a new pad."""
        p = self.rb.ctx.params
        spacing = pad_spacing_m(p.separation_m)
        for dx, dy in lattice(spacing, len(self.taken) + 7):
            x, y = base.x_m + dx, base.y_m + dy
            if any(math.hypot(x - t.x_m, y - t.y_m) < spacing - 1e-6 for t in self.taken):
                continue
            if not spot_clear(x, y, base.x_m, base.y_m, self.blocked):
                continue
            if not self.fence.covers(Point(x, y)):
                continue
            lon, lat = self.rb.ctx.lf.frame.to_geodetic([x], [y])
            return BasePoint(name=f"{base.name} pad", x_m=x, y_m=y, lat_deg=float(lat[0]), lon_deg=float(lon[0]))
        return None

    def inside(self, route: DroneRoute) -> bool:
        pts = [(route.launch.x_m, route.launch.y_m), *[(w.x_m, w.y_m) for w in route.waypoints],
               (route.touchdown.x_m, route.touchdown.y_m)]  # fmt: skip
        return bool(self.fence.covers(LineString(pts)))


def _ground(rb: Rebuilt) -> _Ground:
    ctx = rb.ctx
    bases = {b.name: b for b in rb.plan.bases}
    for r in rb.plan.drones:
        bases.setdefault(r.start.name, r.start)
        bases.setdefault(r.end.name, r.end)
    stations = {n: station(ctx, n, b.x_m, b.y_m) for n, b in bases.items()}
    taken = [pad for r in rb.plan.drones for pad in (r.launch, r.touchdown)]
    frame = ctx.lf.frame
    ring = rb.doc["geofence"]["inclusion"]
    x, y = frame.to_local([float(b) for _, b in ring], [float(a) for a, _ in ring])
    fence = Polygon(list(zip(x.tolist(), y.tolist(), strict=True))).buffer(0.5)
    blocked = blocked_by([poly for _, poly in ctx.lf.nofly])
    return _Ground(rb=rb, stations=stations, bases=bases, taken=taken, fence=fence, blocked=blocked,
                   interiors=nofly_interiors(rb.plan))  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class Covered:
    routes: tuple[DroneRoute, ...]  # the new sorties, scheduled, numbered after their vehicle's last
    sources: tuple[tuple[str, ...], ...]  # per new sortie, the dropped sorties it flies cells of
    uncovered: tuple[tuple[int, int], ...]


def cover(rb: Rebuilt, pieces: Sequence[Piece], vehicles: Sequence[str], not_before_s: float) -> Covered:
    """New sorties for ``pieces`` on ``vehicles`` (names; see the module docstring)."""
    p = rb.ctx.params
    ground = _ground(rb)
    fleet: list[_Vehicle] = []
    for name in vehicles:
        own = sorted((r for r in rb.plan.drones if drone_name(r.drone) == name), key=lambda r: r.sortie)
        if not own:
            continue
        pads: dict[str, BasePoint] = {}
        for r in own:
            for pad, base in ((r.launch, r.start), (r.touchdown, r.end)):
                pads.setdefault(base.name, pad)
        fleet.append(_Vehicle(name=name, drone=own[-1].drone, last=own[-1], pads=pads))
    placed: list[tuple[int, Flight]] = [(r.drone, placed_of(r, p)) for r in rb.plan.drones]
    new: list[DroneRoute] = []
    sources: list[tuple[str, ...]] = []
    uncovered: list[tuple[int, int]] = []
    todo = [pc for pc in pieces if pc.cells]
    waiting: list[Piece] = []  # cells no vehicle could fly from where it was: tried again once others moved
    progressed = False  # a sortie placed since the waiting cells were last tried
    tight = replace(p, reserve_pct=p.reserve_pct + READING_PCT)  # what the waits may use too
    while todo or waiting:
        if not todo:
            if not progressed:  # out of reach from wherever the vehicles land: not flown
                uncovered += [c for pc in waiting for c in pc.cells]
                break
            todo, waiting, progressed = waiting, [], False
        piece = todo.pop(0)
        best: tuple[float, float, int, _Vehicle, DroneRoute] | None = None
        for v in fleet:
            got = _longest(rb, v, piece, ground)
            if got is None:
                continue
            n_cells, route = got
            earliest_s = max(v.last.land_s + p.swap_s, not_before_s)
            land_s = earliest_s + route.metrics.total_s
            rate = n_cells / max(land_s - not_before_s, 1e-9)  # cells per second of the campaign from now
            if best is None or (-rate, land_s) < (-best[0], best[1]):
                best = (rate, land_s, n_cells, v, route)
        if best is not None:  # scheduled: the waits may cost more than the slack; then fewer cells
            best = _scheduled(rb, best, piece, placed, tight, max(best[3].last.land_s + p.swap_s, not_before_s),
                              ground)  # fmt: skip
        if best is None:  # not even its first cell from where the vehicles are: later, go on with the rest
            first = next(q for q, w in enumerate(piece.waypoints) if w.covers)
            waiting.append(Piece(source=piece.source, waypoints=(piece.waypoints[first],)))
            rest = _after(piece, first)
            if rest is not None:
                todo.insert(0, rest)
            continue
        progressed = True
        _, _, n_cells, v, route = best
        ground.take(v, route)
        new.append(route)
        sources.append((piece.source,))
        placed.append((v.drone, placed_of(route, p)))
        v.last = route
        cover_at = [q for q, w in enumerate(piece.waypoints) if w.covers]
        rest = _after(piece, cover_at[n_cells - 1])
        if rest is not None:
            todo.insert(0, rest)
    counts = {v.drone: v.last.sortie for v in fleet}
    routes = tuple(replace(r, sorties=counts[r.drone]) for r in new)
    return Covered(routes=routes, sources=tuple(sources), uncovered=tuple(uncovered))


def _scheduled(
    rb: Rebuilt,
    best: tuple[float, float, int, _Vehicle, DroneRoute],
    piece: Piece,
    placed: list[tuple[int, Flight]],
    tight: PlanParams,
    earliest_s: float,
    ground: _Ground,
) -> tuple[float, float, int, _Vehicle, DroneRoute] | None:
    """The chosen sortie placed clear of the others (:func:`insert_route`, its waits within battery minus reserve
    minus :data:`READING_PCT`); where the waits and layers cost more than that, the piece one cell shorter."""
    rate, _, n_cells, v, route = best
    others = [pl for d, pl in placed if d != v.drone]
    usable = rb.ctx.params.usable_pct - READING_PCT
    cover = [q for q, w in enumerate(piece.waypoints) if w.covers]
    while n_cells > 0:
        got = insert_route(route, tight, others, earliest_s)
        if got.metrics.energy_pct <= usable:
            return rate, got.land_s, n_cells, v, got
        n_cells -= 1
        shorter = _route(rb, v, piece.waypoints[: cover[n_cells - 1] + 1], ground) if n_cells else None
        if shorter is None:
            return None
        route = shorter
    return None


def _after(piece: Piece, q: int) -> Piece | None:
    """The piece after its waypoint ``q``, from the next covering waypoint on (None: nothing left to cover)."""
    wps = piece.waypoints[q + 1 :]
    cover = [k for k, w in enumerate(wps) if w.covers]
    return Piece(source=piece.source, waypoints=wps[cover[0] :]) if cover else None


def _route(rb: Rebuilt, v: _Vehicle, wps: Sequence[Waypoint], ground: _Ground) -> DroneRoute | None:
    """Vehicle ``v``'s next sortie over ``wps``, timed as flown: from the pad where its last sortie lands to
    whichever landing (its own pad at a base, else a free spot there) costs it the least battery with every leg
    inside the fence (None: none is)."""
    g = rb.ctx.grid
    flats = [g.flat(*w.cell) for w in wps]
    covers = [w.covers for w in wps]
    up = ground.stations[v.last.end.name]
    best: DroneRoute | None = None
    for pad, down in ground.landings(v):
        r = make_route(rb.ctx, up, down, flats, covers, drone=v.drone, sortie=v.last.sortie + 1,
                       sorties=v.last.sortie + 1)  # fmt: skip
        r = on_pads(r, v.last.touchdown, pad, ground.interiors)
        r = replace(r, metrics=r.flown_metrics(rb.ctx.params))
        if ground.inside(r) and (best is None or r.metrics.energy_pct < best.metrics.energy_pct):
            best = r
    return best


def _longest(rb: Rebuilt, v: _Vehicle, piece: Piece, ground: _Ground) -> tuple[int, DroneRoute] | None:
    """The most covering waypoints from the piece's start that ``v`` can fly in one battery, and that sortie."""
    usable = rb.ctx.params.usable_pct - READING_PCT
    cover = [q for q, w in enumerate(piece.waypoints) if w.covers]

    def fits(n: int) -> DroneRoute | None:
        r = _route(rb, v, piece.waypoints[: cover[n - 1] + 1], ground)
        return r if r is not None and r.metrics.energy_pct <= usable else None

    lo, hi = 0, len(cover)  # fits(lo) holds (0: nothing), fits(hi + 1) does not
    best = None
    whole = fits(hi)
    if whole is not None:
        return hi, whole
    hi -= 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        r = fits(mid)
        if r is not None:
            lo, best = mid, r
        else:
            hi = mid - 1
    return (lo, best) if lo > 0 and best is not None else None
