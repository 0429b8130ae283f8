"""The planner's view of a planned folder, rebuilt from its ``plan.json`` alone.

The field (area, no-fly zones, bases) in the plan's own frame (``projection``), the parameters,
the grid -- built again and compared cell by cell with ``grid.states``, so a replan works on the
grid the plan was made on or refuses -- and every sortie as a :class:`~uavmission.plan.DroneRoute`
(waypoints, pads, take-off time, transit layer), whose timeline is the one the plan wrote.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import shapely
from shapely.geometry import MultiPolygon, Polygon

from ..errors import UavMissionError
from ..field import Base, Field, NoFlyZone, localize
from ..manifest import grid_states, read_manifest
from ..params import PlanParams
from ..plan import BasePoint, CellCounts, DroneRoute, Plan, RouteMetrics, Waypoint
from ..planners.base import Context, context

GRID_TOL_M = 1e-6


class ReplanError(UavMissionError):
    """The folder cannot be replanned (not a campaign ``uavmission plan`` wrote, or no way to fly the cells)."""


@dataclass(frozen=True, kw_only=True, eq=False)
class Rebuilt:
    folder: Path
    doc: dict[str, Any]
    ctx: Context
    plan: Plan  # drones: every sortie of plan.json, in its order
    firmware: str
    photo: bool

    def entry(self, name: str) -> tuple[dict[str, Any], DroneRoute]:
        for d, r in zip(self.doc["drones"], self.plan.drones, strict=True):
            if d["name"] == name:
                return d, r
        raise ReplanError(f"{self.folder / 'plan.json'}: no sortie {name}")


def params_of(p: dict[str, Any]) -> PlanParams:
    """plan.json's ``params`` as :class:`PlanParams` (without the camera: the cell side and the capture are kept)."""
    names = {f.name for f in fields(PlanParams)} - {"model_params", "camera"}
    kw: dict[str, Any] = {k: p[k] for k in names if p.get(k) is not None}
    if p.get("battery_pct") is None:
        kw["battery_pct"] = math.inf
    overrides = p.get("flight_model_params") or {}
    kw["model_params"] = tuple(sorted((str(k), float(v)) for k, v in overrides.items()))
    return PlanParams(**kw)


def _ring(latlon: list[Any]) -> list[tuple[float, float]]:
    return [(float(lon), float(lat)) for lat, lon in latlon]


def field_of(doc: dict[str, Any]) -> Field:
    """The field the plan was made for: its area (holes back in), no-fly zones and bases, centred as planned."""
    nofly = tuple(NoFlyZone(name=str(z["name"]), polygon=Polygon(_ring(z["polygon"]))) for z in doc.get("nofly") or [])
    polys = [Polygon(_ring(r)) for r in doc["area"]]
    area: Any = polys[0] if len(polys) == 1 else MultiPolygon(polys)
    holes = [z.polygon for z in nofly if z.name.startswith("hole-")]
    if holes:
        area = area.difference(shapely.union_all(holes))
    bases = tuple(Base(name=str(b["name"]), lat_deg=float(b["lat_deg"]), lon_deg=float(b["lon_deg"]))
                  for b in doc.get("bases") or [])  # fmt: skip
    f = doc.get("field") or {}
    proj = doc["projection"]
    centre = float(proj["lat0_deg"]), float(proj["lon0_deg"])
    return Field(name=str(f.get("name", "field")), source=str(f.get("source", "")), area=area, nofly=nofly,
                 bases=bases, centre_lat_deg=centre[0], centre_lon_deg=centre[1])  # fmt: skip


def _point(name: str, d: dict[str, Any]) -> BasePoint:
    return BasePoint(name=name, x_m=float(d["x_m"]), y_m=float(d["y_m"]), lat_deg=float(d["lat_deg"]),
                     lon_deg=float(d["lon_deg"]))  # fmt: skip


def route_of(d: dict[str, Any], bases: dict[str, BasePoint], params: PlanParams) -> DroneRoute:
    """One ``drones[]`` entry as the :class:`DroneRoute` it was written from."""
    alt = params.altitude_m
    wps = tuple(
        Waypoint(
            x_m=float(w["x_m"]),
            y_m=float(w["y_m"]),
            lat_deg=float(w["lat_deg"]),
            lon_deg=float(w["lon_deg"]),
            hover_s=float(w["hover_s"]),
            covers=bool(w["covers"]),
            cell=(int(w["cell"][0]), int(w["cell"][1])),
            wait_s=float(w.get("wait_s") or 0.0),
            alt_m=None if w.get("alt_m") is None or abs(float(w["alt_m"]) - alt) < 1e-9 else float(w["alt_m"]),
        )
        for w in d["waypoints"]
    )
    start, end = bases[str(d["start_base"])], bases[str(d["end_base"])]
    pads = d["pads"]
    up = float(d.get("takeoff_alt_m", alt))
    return DroneRoute(
        drone=int(d["drone"]), start=start, end=end, waypoints=wps,
        metrics=RouteMetrics(distance_m=float(d["distance_m"]), flight_s=float(d["flight_s"]),
                             hover_s=float(d["hover_s"]), total_s=float(d["total_s"]),
                             energy_pct=float(d["energy_pct"])),
        group=str(d.get("group", "")), takeoff_s=float(d["takeoff_s"]),
        start_pad=_point(f"{start.name} pad", pads["takeoff"]), end_pad=_point(f"{end.name} pad", pads["land"]),
        sortie=int(d["sortie"]), sorties=int(d["sorties"]), cruise_alt_m=None if abs(up - alt) < 1e-9 else up,
    )  # fmt: skip


def rebuild(folder: Path) -> Rebuilt:
    """The folder as the planner had it; :class:`ReplanError` (one line) if it is not a campaign we can replan."""
    doc = read_manifest(folder)
    where = folder / "plan.json"
    if not isinstance(doc.get("campaign"), dict):
        raise ReplanError(f"{where}: no campaign (an older or hand-written plan.json); plan the folder again "
                          "with `uavmission plan` to fly it with --replan")  # fmt: skip
    try:
        params = params_of(doc["params"])
        lf = localize(field_of(doc), float(doc["projection"].get("heading_deg", 0.0)))
        bases = {str(b["name"]): _point(str(b["name"]), b) for b in doc["bases"]}
        routes = tuple(route_of(d, bases, params) for d in doc["drones"])
        g = doc["grid"]
        ctx = context(lf, params)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        raise ReplanError(f"{where}: cannot rebuild the plan for --replan (missing or malformed {exc})") from None
    except UavMissionError as exc:
        raise ReplanError(f"{where}: cannot rebuild the plan for --replan ({exc})") from None
    grid = ctx.grid
    same = (
        (grid.m, grid.n) == (int(g["m"]), int(g["n"]))
        and abs(grid.x0_m - float(g["origin_x_m"])) < GRID_TOL_M
        and abs(grid.y0_m - float(g["origin_y_m"])) < GRID_TOL_M
    )
    trigger = doc["params"].get("trigger_distance_m")
    if trigger is not None and (params.trigger_distance_m is None or abs(params.trigger_distance_m - trigger) > 1e-9):
        raise ReplanError(f"{where}: --replan does not support a camera survey flown with capture distance yet")
    plan = Plan(
        algorithm=str(doc.get("algorithm", "")), params=params, local=lf, grid=grid, bases=tuple(bases.values()),
        bases_used=tuple(doc.get("bases_used") or ()), drones=routes,
        counts=CellCounts(**{k: int(v) for k, v in doc["cells"].items()}),
        unreachable=tuple((int(u["cell"][0]), int(u["cell"][1])) for u in doc.get("unreachable") or []),
    )  # fmt: skip
    if not same or grid_states(plan) != list(g["states"]):
        raise ReplanError(f"{where}: the grid rebuilt from plan.json differs from the one it lists; "
                               "cannot replan this folder (plan it again)")  # fmt: skip
    p = doc["params"]
    return Rebuilt(folder=folder, doc=doc, ctx=ctx, plan=plan, firmware=str(p.get("firmware", "px4")),
                   photo=bool(p.get("photo", False)))  # fmt: skip
