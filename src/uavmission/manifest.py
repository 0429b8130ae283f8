"""``plan.json``: the manifest of a planned mission folder.

Its keys are a public contract (documented in the README, section "plan.json"):
add keys, never rename or drop them. ``schema`` counts breaking changes.

    tool, version, schema         who wrote it
    algorithm, field{name,source} what was planned
    params{...}                   every parameter (PlanParams + firmware, photo)
    projection{kind, lat0_deg, lon0_deg, heading_deg, proj4}
    grid{m, n, cell_m, origin_x_m, origin_y_m, states}
                                  states: n strings of m digits, row 0 (south) first,
                                  0 free, 2 obstacle, 3 outside (or a sliver of the area)
    bases[{name, lat_deg, lon_deg, x_m, y_m}], bases_used[name]
    drones[{drone, name, vehicle, sortie, sorties, group, files{plan, waypoints},
            start_base, end_base,
            waypoints[{x_m, y_m, lat_deg, lon_deg, hover_s, covers, cell[i, j],
                       alt_m, t_s, wait_s}],
            cells, distance_m, flight_s, hover_s, total_s, energy_pct,
            takeoff_s, land_s, pads{takeoff, land}{lat_deg, lon_deg, x_m, y_m},
            takeoff_alt_m (NAV_TAKEOFF's altitude: above the survey altitude
            when the schedule gave the drone a transit layer; its waypoints
            before its first and after its last covering one are flown there),
            trajectory[[t_s, lat_deg, lon_deg, alt_m], ...]}]
                                  t_s / takeoff_s / land_s: seconds after the common
                                  start; trajectory: every change of motion; a
                                  waypoint's x_m, y_m is its cell's fly point (the
                                  centre, or the nearest point inside the area and
                                  clear of the no-fly zones, grid.py)
                                  one entry per sortie: name is the file stem
                                  (drone-03, or drone-03-s2 for sortie 2 of a drone
                                  flying several), vehicle the drone (drone-03),
                                  sortie 1-based, sorties that drone's count; a
                                  sortie takes off from the pad where the drone's
                                  previous one landed, >= swap_s after its land_s
    makespan_s, max_energy_pct
    campaign{vehicles, sorties, swaps, swap_s, by_vehicle[{drone, name, sorties[name]}]}
    replanned[{from_sha256, at_s, vehicle, reason, sorties[{name, reached_waypoints, cells}],
               new[{name, vehicle, sortie, cells, from, takeoff_s, land_s, energy_pct}], uncovered}]
                                  only after ``fly --replan`` moved a dropped vehicle's cells onto
                                  new sorties (appended to drones[]); see ``replan/write.py``
    cells{total, free, covered, unreachable, obstacle, outside}
    unreachable[{cell[i, j], x_m, y_m}]
    nofly[{name, polygon[[lat, lon], ...]}]
    area[[[lat, lon], ...], ...]  the work area: one exterior ring per polygon
    notes{...}                    planner-specific facts (e.g. main base chosen); ours:
                                  local_search{before_s, after_s, estimate_s, bound_s,
                                  starts_s[], rounds, evaluations} when its search
                                  shortened the plan (planners/improve.py)
    camera{name, sensor{width_mm, height_mm}, focal_mm, image{width_px, height_px},
           altitude_m, orientation, footprint_m{across, along}, gsd_cm_px,
           line_spacing_m, photo_spacing_m, overlaps{front_pct, side_pct}}
                                  the --camera survey (camera.py), null without one;
                                  params.capture (hover | distance) and
                                  params.trigger_distance_m (null with hover) say how it flies
    notes.heading{chosen_deg, makespan_by_heading_s, scheduled_makespan_s}
                                  with --heading auto (heading.py)
    coverage{seen_fraction, seen_m2, flyable_m2, footprint_w_m, footprint_h_m}
                                  what the camera footprints (w x h, grid-aligned,
                                  centred on each covering waypoint) see of the area
                                  less the no-fly zones (coverage.py)
    geofence{inclusion[[lat, lon], ...], buffer_m, corridor_m}
                                  the inclusion polygon every .plan carries (open
                                  ring): the area + margin + buffer_m, corridors
                                  to the bases and pads (fence.py)
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .coverage import plan_coverage
from .errors import MissionFileError
from .fence import BUFFER_M, CORRIDOR_M, fence_ring
from .grid import PAD, CellState
from .jsonfmt import dumps_indented, round_exact
from .plan import BasePoint, DroneRoute, Plan, drone_name
from .planners import display_name
from .schedule import route_timeline

SCHEMA = 1
MANIFEST = "plan.json"


def grid_states(plan: Plan) -> list[str]:
    """The inner grid's states as ``n`` strings of ``m`` digits, row 0 first (COVERED shows as 0)."""
    g = plan.grid
    inner = g.state[PAD : PAD + g.m, PAD : PAD + g.n].copy()
    inner[inner == CellState.COVERED] = CellState.FREE
    return ["".join(str(int(v)) for v in inner[:, j]) for j in range(g.n)]


def _r(v: float, nd: int = 3) -> float:
    return float(round(v, nd))


def _rounded(values: list[Any], nd: int) -> list[float]:
    """``[_r(v, nd) for v in values]``; for a list of floats (the usual case) in one step (:func:`round_exact`)."""
    if all(type(v) is float for v in values):
        out: list[float] = round_exact(values, nd).tolist()
        return out
    return [_r(v, nd) for v in values]


def _waypoints(d: DroneRoute, arrivals_s: Sequence[float], alt_m: float) -> list[dict[str, Any]]:
    """plan.json's ``waypoints`` of one sortie (``arrivals_s``: from its take-off; ``alt_m``: the plan's altitude,
    for the waypoints that keep it)."""
    wps = d.waypoints
    if len(wps) != len(arrivals_s):
        raise ValueError(f"{d.name}: {len(wps)} waypoints, {len(arrivals_s)} arrival times")
    xs, ys = _rounded([w.x_m for w in wps], 4), _rounded([w.y_m for w in wps], 4)
    ts = _rounded([d.takeoff_s + t for t in arrivals_s], 3)
    waits = _rounded([w.wait_s for w in wps], 3)
    return [
        {
            "x_m": x,
            "y_m": y,
            "lat_deg": w.lat_deg,
            "lon_deg": w.lon_deg,
            "hover_s": w.hover_s,
            "covers": w.covers,
            "cell": [w.cell[0], w.cell[1]],
            "alt_m": alt_m if w.alt_m is None else w.alt_m,
            "t_s": t,
            "wait_s": wait,
        }
        for w, x, y, t, wait in zip(wps, xs, ys, ts, waits, strict=True)
    ]


def _point(b: BasePoint) -> dict[str, float]:
    return {"lat_deg": b.lat_deg, "lon_deg": b.lon_deg, "x_m": _r(b.x_m, 4), "y_m": _r(b.y_m, 4)}


def drone_entry(plan: Plan, d: DroneRoute) -> dict[str, Any]:
    """plan.json's ``drones[]`` entry of one sortie of ``plan``."""
    frame = plan.local.frame
    alt = plan.params.altitude_m
    name = d.name
    mt = d.metrics
    tl = route_timeline(d, plan.params)
    ev = tl.event_table  # the events as arrays (the same numbers as tl.events, without an object each)
    ev_lon, ev_lat = frame.to_geodetic(np.ascontiguousarray(ev.xyz[:, 0]), np.ascontiguousarray(ev.xyz[:, 1]))
    return {
        "drone": d.drone,
        "name": name,
        "vehicle": drone_name(d.drone),
        "sortie": d.sortie,
        "sorties": d.sorties,
        "group": d.group,
        "files": {"plan": f"{name}.plan", "waypoints": f"{name}.waypoints"},
        "start_base": d.start.name,
        "end_base": d.end.name,
        "waypoints": _waypoints(d, tl.arrivals_s, alt),
        "cells": sum(1 for w in d.waypoints if w.covers),
        "distance_m": _r(mt.distance_m),
        "flight_s": _r(mt.flight_s),
        "hover_s": _r(mt.hover_s),
        "total_s": _r(mt.total_s),
        "energy_pct": _r(mt.energy_pct, 4),
        "takeoff_s": _r(d.takeoff_s),
        "land_s": _r(d.land_s),
        "pads": {"takeoff": _point(d.launch), "land": _point(d.touchdown)},
        "takeoff_alt_m": d.takeoff_alt_m(plan.params),
        "trajectory": [
            [t, la, lo, a]
            for t, la, lo, a in zip(
                _rounded((d.takeoff_s + ev.t_s).tolist(), 3),
                ev_lat.tolist(),
                ev_lon.tolist(),
                _rounded(ev.xyz[:, 2].tolist(), 2),
                strict=True,
            )
        ],
    }


def to_manifest(plan: Plan, *, firmware: str = "px4", photo: bool = False) -> dict[str, Any]:
    """The manifest dict for ``plan`` (plain JSON types, no NaN)."""
    g = plan.grid
    frame = plan.local.frame
    ox, oy = g.x0_m, g.y0_m
    olon, olat = frame.to_geodetic([ox], [oy])
    drones = [drone_entry(plan, d) for d in plan.drones]
    c = plan.counts
    nofly = []
    for name, poly in plan.local.nofly:
        xy = np.asarray(poly.exterior.coords)
        lon, lat = frame.to_geodetic(xy[:, 0], xy[:, 1])
        nofly.append({"name": name, "polygon": [[float(a), float(b)] for a, b in zip(lat, lon, strict=True)]})
    area = []
    geoms = getattr(plan.local.area, "geoms", [plan.local.area])
    for poly in geoms:
        xy = np.asarray(poly.exterior.coords)
        lon, lat = frame.to_geodetic(xy[:, 0], xy[:, 1])
        area.append([[float(a), float(b)] for a, b in zip(lat, lon, strict=True)])
    params = plan.params.to_json()
    params.update({"firmware": firmware, "photo": photo})
    return {
        "tool": "uavmission",
        "version": __version__,
        "schema": SCHEMA,
        "algorithm": plan.algorithm,
        "field": {"name": plan.local.field.name, "source": plan.local.field.source},
        "params": params,
        "projection": frame.to_json(),
        "grid": {
            **g.to_json(),
            "origin_lat_deg": float(olat[0]),
            "origin_lon_deg": float(olon[0]),
            "heading_deg": frame.heading_deg,
            "states": grid_states(plan),
        },
        "bases": [b.to_json() for b in plan.bases],
        "bases_used": list(plan.bases_used),
        "drones": drones,
        "makespan_s": _r(plan.makespan_s),
        "campaign": campaign(plan),
        "max_energy_pct": _r(plan.max_energy_pct, 4),
        "cells": {
            "total": c.total,
            "free": c.free,
            "covered": c.covered,
            "unreachable": c.unreachable,
            "obstacle": c.obstacle,
            "outside": c.outside,
        },
        "unreachable": [
            {"cell": [i, j], "x_m": _r(g.x0_m + (i + 0.5) * g.cell_m), "y_m": _r(g.y0_m + (j + 0.5) * g.cell_m)}
            for i, j in plan.unreachable
        ],
        "nofly": nofly,
        "area": area,
        "notes": plan.notes,
        "camera": plan.params.camera.to_json() if plan.params.camera is not None else None,
        "coverage": plan_coverage(plan).to_json(),
        "geofence": {
            "inclusion": [[a, b] for a, b in fence_ring(plan)],
            "buffer_m": BUFFER_M,
            "corridor_m": CORRIDOR_M,
        },
    }


def campaign(plan: Plan) -> dict[str, Any]:
    """The fleet's day: vehicles, sorties, swaps, and each vehicle's sorties in order."""
    vehicles = sorted({d.drone for d in plan.drones})
    return {
        "vehicles": len(vehicles),
        "sorties": len(plan.drones),
        "swaps": len(plan.drones) - len(vehicles),
        "swap_s": plan.params.swap_s,
        "by_vehicle": [
            {"drone": v, "name": drone_name(v), "sorties": [d.name for d in plan.sorties_of(v)]} for v in vehicles
        ],
    }


def dumps(manifest: dict[str, Any]) -> str:
    """``json.dumps(manifest, indent=1, allow_nan=False)`` and a newline (:mod:`.jsonfmt`: the same text, faster)."""
    return dumps_indented(manifest, 1) + "\n"


def read_manifest(folder: str | Path) -> dict[str, Any]:
    """Load ``plan.json`` from a mission folder (or the file itself)."""
    p = Path(folder)
    path = p / MANIFEST if p.is_dir() else p
    if not path.is_file():
        raise MissionFileError(f"{path}: no plan.json here; run `uavmission plan` first or give the mission folder")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MissionFileError(f"{path}: not a valid plan.json ({exc})") from None
    if not isinstance(doc, dict) or doc.get("tool") != "uavmission" or "drones" not in doc:
        raise MissionFileError(f"{path}: not a uavmission plan.json")
    return doc


def title_of(manifest: dict[str, Any]) -> str:
    """A plan.json dict's one-line title: the planner (with its paper name) and the makespan."""
    name = display_name(str(manifest["algorithm"]))
    return f"{name} — makespan {float(manifest['makespan_s']):.0f} s"
