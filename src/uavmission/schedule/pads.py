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

Drones are matched to a base's pads greedily, cheapest first, by the
length of the legs they add: pad -> first waypoint for a take-off, last
waypoint -> pad for a landing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import shapely
from shapely.geometry import LineString

from ..pad_lattice import blocked_by, pad_spots
from ..plan import BasePoint, DroneRoute, Plan, Waypoint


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


def assign_pads(plan: Plan, spacing_m: float) -> dict[int, dict[str, tuple[float, float]]]:
    """drone -> base name -> its pad there, in frame metres (one per base, whatever the sortie)."""
    sites = pad_sites(plan, spacing_m)
    out: dict[int, dict[str, tuple[float, float]]] = {d.drone: {} for d in plan.drones}
    for name, site in sites.items():
        costs: list[tuple[float, int, int]] = []
        users = [d for d in plan.drones if name in (d.start.name, d.end.name)]  # a drone's sorties add up
        for d in users:
            first = (d.waypoints[0].x_m, d.waypoints[0].y_m) if d.waypoints else (d.end.x_m, d.end.y_m)
            last = (d.waypoints[-1].x_m, d.waypoints[-1].y_m) if d.waypoints else (d.start.x_m, d.start.y_m)
            for k, (x, y) in enumerate(site.pads):
                c = 0.0
                if d.start.name == name:
                    c += math.hypot(x - first[0], y - first[1])
                if d.end.name == name:
                    c += math.hypot(x - last[0], y - last[1])
                costs.append((c, d.drone, k))
        total: dict[tuple[int, int], float] = {}
        for c, drone, k in costs:
            total[drone, k] = total.get((drone, k), 0.0) + c
        costs = sorted((c, drone, k) for (drone, k), c in total.items())
        taken: set[int] = set()
        for _, drone, k in costs:
            if name in out[drone] or k in taken:
                continue
            out[drone][name] = site.pads[k]
            taken.add(k)
    return out


def with_pads(plan: Plan, spacing_m: float) -> list[DroneRoute]:
    """The plan's routes flying from and to their own pads (metrics not yet recomputed).

    Where the straight leg between a pad and the route would cross a no-fly zone, the route
    goes through its base (the planner made base -> route safe; the pad -> base leg is kept
    clear by :func:`pad_sites`).
    """
    pads = assign_pads(plan, spacing_m)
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
