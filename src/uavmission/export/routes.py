"""``routes.geojson``: the plan for QGIS or geojson.io, in WGS84 (lon, lat).

Features, each with ``properties.role``:

* ``route``: one LineString per drone, start base -> waypoints -> end base;
  properties drone, name, group, start_base, end_base, cells, waypoints,
  distance_m, flight_s, hover_s, total_s, energy_pct, and ``stroke`` (the
  drone's colour in ``preview.png``, simplestyle);
* ``cell``: one Polygon per grid cell, properties cell [i, j] and state
  (``covered``, ``free``, ``obstacle``, ``outside``, ``unreachable``) and the
  covering drone (null when none). Grids above :data:`MAX_CELL_FEATURES`
  cells leave the cells out and say so in the top-level ``uavmission`` member;
* ``nofly``: each no-fly zone (Polygon, its name);
* ``base``: each base (Point, its name, ``used``: a drone takes off or lands there);
* ``area``: the work area.

After ``fly --replan`` (:func:`with_replans`, from plan.json's ``replanned`` records) a dropped
vehicle's route features gain ``replanned: "dropped"`` and ``flown_waypoints`` (how many of its
waypoints it reached; 0 for its later sorties), the new sorties' ``replanned: "new"`` and
``moved_from`` (the dropped sorties whose cells they fly), cells no vehicle left could fly the state
``not_flown``, and the top-level ``uavmission`` member ``replanned`` (how many records).

Coordinates carry 9 decimals (0.1 mm).
"""

from __future__ import annotations

import json
from json.encoder import encode_basestring_ascii
from typing import Any

import numpy as np
import numpy.typing as npt
from shapely.geometry import mapping

from ..grid import PAD, CellState
from ..jsonfmt import round_exact
from ..plan import Plan
from .palette import drone_colour
from .replans import Replans

MAX_CELL_FEATURES = 250_000
_COMPACT = json.JSONEncoder(allow_nan=False, separators=(",", ":"))  # json.dumps(f, allow_nan=False, separators=...)
_STATE = {
    CellState.FREE: "free",
    CellState.COVERED: "covered",
    CellState.OBSTACLE: "obstacle",
    CellState.OUTSIDE: "outside",
}


def _r(v: float, nd: int = 9) -> float:
    return float(round(float(v), nd))


def _coords(obj: Any) -> Any:
    """Round nested coordinate tuples/lists to 9 decimals, as lists."""
    if isinstance(obj, list | tuple):
        return [_coords(v) for v in obj]
    return _r(obj)


def _feature(geometry: dict[str, Any], **props: Any) -> dict[str, Any]:
    return {"type": "Feature", "properties": props, "geometry": geometry}


_CORNERS = ((0, 0), (1, 0), (1, 1), (0, 1), (0, 0))  # a cell's ring, from its south-west corner


def _cells(plan: Plan) -> tuple[list[int], list[int], list[str], list[int | None]]:
    """Every grid cell, column by column (i, then j): i, j, its state and the drone covering it (None)."""
    g = plan.grid
    owner = {w.cell: d.drone for d in plan.drones for w in d.waypoints if w.covers}
    unreachable = set(plan.unreachable)
    gi, gj = np.meshgrid(np.arange(g.m), np.arange(g.n), indexing="ij")
    codes = g.state[PAD : PAD + g.m, PAD : PAD + g.n].ravel()  # the order of gi, gj
    names = {int(c): _STATE.get(CellState(int(c)), "outside") for c in np.unique(codes).tolist()}
    covered = int(CellState.COVERED)
    i_s, j_s = gi.ravel().tolist(), gj.ravel().tolist()
    states: list[str] = []
    drones: list[int | None] = []
    for i, j, code in zip(i_s, j_s, codes.tolist(), strict=True):
        state = names[code]
        drone = owner.get((i, j))
        if drone is not None:
            state = "covered"
        elif (i, j) in unreachable:
            state = "unreachable"
        elif code == covered:
            state = "free"
        states.append(state)
        drones.append(drone)
    return i_s, j_s, states, drones


def _rings(plan: Plan) -> npt.NDArray[np.float64]:
    """(cells, 5, 2): every cell's ring, (lon, lat) rounded to 9 decimals, in the order of :func:`_cells`."""
    g = plan.grid
    gi, gj = np.meshgrid(np.arange(g.m), np.arange(g.n), indexing="ij")
    ii, jj = gi.ravel(), gj.ravel()
    xs = np.stack([g.x0_m + (ii + dx) * g.cell_m for dx, _ in _CORNERS], axis=1)
    ys = np.stack([g.y0_m + (jj + dy) * g.cell_m for _, dy in _CORNERS], axis=1)
    lon, lat = plan.local.frame.to_geodetic(xs.ravel(), ys.ravel())
    out: npt.NDArray[np.float64] = np.stack([round_exact(lon, 9), round_exact(lat, 9)], axis=1).reshape(*xs.shape, 2)
    return out


def _cell_features(plan: Plan) -> list[dict[str, Any]]:
    i_s, j_s, states, drones = _cells(plan)
    feats = []
    for i, j, state, drone, ring in zip(i_s, j_s, states, drones, _rings(plan).tolist(), strict=True):
        feats.append(
            _feature(
                {"type": "Polygon", "coordinates": [ring]},
                role="cell",
                cell=[i, j],
                state=state,
                drone=drone,
            )
        )
    return feats


_CELL_LINE = (  # a cell feature as _COMPACT writes it, its corners' text filled in
    '{"type":"Feature","properties":{"role":"cell","cell":[%d,%d],"state":%s,"drone":%s},'
    '"geometry":{"type":"Polygon","coordinates":[[%s,%s,%s,%s,%s]]}}'
)


def _cell_lines(plan: Plan) -> list[str]:
    """``_COMPACT.encode(f)`` of every feature of :func:`_cell_features`, without a dict each (40,000 cells:
    1.2 -> 0.3 s): each corner of the grid is converted and written once (``[lon,lat]``, ``%r`` being a float's
    repr, as json writes it), at the very coordinates :func:`_rings` computes for every cell it is a corner of
    (``x0 + k * cell``, ``k`` a whole number); the standard encoder itself where a coordinate is not finite
    (it raises as it did)."""
    g = plan.grid
    i_s, j_s, states, drones = _cells(plan)
    ci, cj = np.meshgrid(np.arange(g.m + 1), np.arange(g.n + 1), indexing="ij")
    lon, lat = plan.local.frame.to_geodetic((g.x0_m + ci * g.cell_m).ravel(), (g.y0_m + cj * g.cell_m).ravel())
    lon, lat = round_exact(lon, 9), round_exact(lat, 9)
    if not (np.isfinite(lon).all() and np.isfinite(lat).all()):
        return [_COMPACT.encode(f) for f in _cell_features(plan)]
    corner = list(map("[%r,%r]".__mod__, zip(lon.tolist(), lat.tolist(), strict=True)))  # corner (I, J): I (n+1) + J
    ii, jj = np.asarray(i_s, dtype=np.int64), np.asarray(j_s, dtype=np.int64)
    ring = [map(corner.__getitem__, ((ii + dx) * (g.n + 1) + jj + dy).tolist()) for dx, dy in _CORNERS]
    state_texts = {s: encode_basestring_ascii(s) for s in set(states)}
    drone_texts = ["null" if d is None else int.__repr__(d) for d in drones]
    rows = zip(i_s, j_s, map(state_texts.__getitem__, states), drone_texts, *ring, strict=True)
    return list(map(_CELL_LINE.__mod__, rows))


def routes_geojson(plan: Plan) -> dict[str, Any]:
    """The FeatureCollection described in the module docstring."""
    head, before, cells, after = _parts(plan)
    return {**head, "features": before + (_cell_features(plan) if cells else []) + after}


def routes_text(plan: Plan) -> str:
    """``dumps(routes_geojson(plan))``, the same text, the cells written without a dict each."""
    head, before, cells, after = _parts(plan)
    lines = [_COMPACT.encode(f) for f in before] + (_cell_lines(plan) if cells else [])
    return _text(head, lines + [_COMPACT.encode(f) for f in after])


def _parts(plan: Plan) -> tuple[dict[str, Any], list[dict[str, Any]], bool, list[dict[str, Any]]]:
    """The collection's members but its features; the features before the cells; whether the cells are in; the
    features after them."""
    g = plan.grid
    extra: dict[str, Any] = {"algorithm": plan.algorithm, "makespan_s": _r(plan.makespan_s, 3)}
    cells = g.m * g.n <= MAX_CELL_FEATURES
    if not cells:
        extra["cells_omitted"] = g.m * g.n
    after: list[dict[str, Any]] = []
    for zone in plan.local.field.nofly:
        after.append(_feature(_coords_of(zone.polygon), role="nofly", name=zone.name))
    used = set(plan.bases_used)
    for b in plan.bases:
        after.append(
            _feature(
                {"type": "Point", "coordinates": [_r(b.lon_deg), _r(b.lat_deg)]},
                role="base",
                name=b.name,
                used=b.name in used,
            )
        )
    after.append(_feature(_coords_of(plan.local.field.area), role="area", name=plan.local.field.name))
    head = {"type": "FeatureCollection", "name": plan.local.field.name, "uavmission": extra}
    return head, _route_features(plan), cells, after


def _route_features(plan: Plan) -> list[dict[str, Any]]:
    feats: list[dict[str, Any]] = []
    for d in plan.drones:
        pts = [
            (d.launch.lon_deg, d.launch.lat_deg),
            *((w.lon_deg, w.lat_deg) for w in d.waypoints),
            (d.touchdown.lon_deg, d.touchdown.lat_deg),
        ]
        m = d.metrics
        feats.append(
            _feature(
                {"type": "LineString", "coordinates": round_exact(pts, 9).tolist()},  # as _coords(pts)
                role="route",
                drone=d.drone,
                name=d.name,
                sortie=d.sortie,
                group=d.group,
                start_base=d.start.name,
                end_base=d.end.name,
                cells=len(d.cells),
                waypoints=len(d.waypoints),
                distance_m=_r(m.distance_m, 3),
                flight_s=_r(m.flight_s, 3),
                hover_s=_r(m.hover_s, 3),
                total_s=_r(m.total_s, 3),
                energy_pct=_r(m.energy_pct, 4),
                stroke=drone_colour(d.drone),
            )
        )
    return feats


def with_replans(doc: dict[str, Any], replanned: list[dict[str, Any]]) -> dict[str, Any]:
    """``doc`` (a :func:`routes_geojson`) marked with plan.json's ``replanned`` records (module docstring)."""
    if not replanned:
        return doc
    marks = Replans.of(replanned)
    dropped, new, lost = marks.reached, marks.moved_from, set(marks.uncovered)
    feats = []
    for f in doc["features"]:
        props = f["properties"]
        if props.get("role") == "route" and props.get("name") in dropped:
            props = {**props, "replanned": "dropped", "flown_waypoints": dropped[props["name"]]}
        elif props.get("role") == "route" and props.get("name") in new:
            props = {**props, "replanned": "new", "moved_from": new[props["name"]]}
        elif props.get("role") == "cell" and tuple(props.get("cell", ())) in lost:
            props = {**props, "state": "not_flown", "drone": None}
        feats.append({**f, "properties": props})
    return {**doc, "uavmission": {**doc["uavmission"], "replanned": len(replanned)}, "features": feats}


def _coords_of(geom: Any) -> dict[str, Any]:
    gj = mapping(geom)
    return {"type": gj["type"], "coordinates": _coords(gj["coordinates"])}


def dumps(doc: dict[str, Any]) -> str:
    """Compact JSON (no NaN/Infinity), one feature a line for readable diffs."""
    head = {k: v for k, v in doc.items() if k != "features"}
    return _text(head, [_COMPACT.encode(f) for f in doc["features"]])


def _text(head: dict[str, Any], lines: list[str]) -> str:
    body = json.dumps(head, allow_nan=False)[:-1]
    return body + ', "features": [\n' + ",\n".join(lines) + "\n]}\n"
