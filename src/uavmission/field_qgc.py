"""A QGroundControl ``.plan`` as field input.

Teams that already drew their area in QGroundControl can plan from that
file: the inclusion geofence polygons are the work area, the exclusion
polygons (and circles, as 64-gons) the no-fly zones, and the rally points
the bases. Without rally points, the first TAKEOFF item's position is the
base, else the planned home position.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from shapely.geometry import Point, Polygon

from .errors import FieldError
from .geo import offset_deg
from .mission import MavCmd


def _ring(src: str, feat: str, raw: dict[str, Any]) -> Polygon:
    pts = raw.get("polygon")
    if not isinstance(pts, list) or len(pts) < 3:
        raise FieldError(src, "a geofence polygon needs at least 3 [lat, lon] points", feature=feat)
    try:
        coords = [(float(p[1]), float(p[0])) for p in pts]
    except (TypeError, ValueError, IndexError):
        raise FieldError(src, "geofence points must be [lat, lon] numbers", feature=feat) from None
    return Polygon(coords)


def _circle(src: str, feat: str, circle: dict[str, Any]) -> Polygon:
    try:
        lat, lon = (float(v) for v in circle["circle"]["center"])
        radius = float(circle["circle"]["radius"])
    except (KeyError, TypeError, ValueError):
        raise FieldError(
            src, "a geofence circle needs circle.center [lat, lon] and circle.radius", feature=feat
        ) from None
    pts = []
    for k in range(64):
        a = 2 * math.pi * k / 64
        la, lo = offset_deg(lat, lon, radius * math.sin(a), radius * math.cos(a))
        pts.append((lo, la))
    return Polygon(pts)


def features_from_plan(doc: Any, *, source: str) -> list[dict[str, Any]]:
    """GeoJSON features (role area / nofly / base) equivalent to a QGC plan document."""
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise FieldError(source, "not a QGroundControl plan (fileType 'Plan')")
    fence = doc.get("geoFence") or {}
    feats: list[dict[str, Any]] = []

    def add(role: str, name: str, geom: Any) -> None:
        feats.append(
            {"type": "Feature", "properties": {"role": role, "name": name}, "geometry": geom.__geo_interface__}
        )

    shapes: list[tuple[str, Any, Callable[[str, str, Any], Polygon]]]
    shapes = [(f"geoFence.polygons[{k}]", p, _ring) for k, p in enumerate(fence.get("polygons") or [])]
    shapes += [(f"geoFence.circles[{k}]", c, _circle) for k, c in enumerate(fence.get("circles") or [])]
    n_in = n_out = 0
    for feat, raw, build in shapes:
        if not isinstance(raw, dict):
            raise FieldError(source, "expected a geofence object", feature=feat)
        geom = build(source, feat, raw)
        if raw.get("inclusion", True):
            n_in += 1
            add("area", f"inclusion-{n_in}", geom)
        else:
            n_out += 1
            add("nofly", f"exclusion-{n_out}", geom)
    if n_in == 0:
        raise FieldError(source, "the plan has no inclusion geofence; draw the work area as an inclusion polygon")
    rally = (doc.get("rallyPoints") or {}).get("points") or []
    bases = [(float(p[0]), float(p[1])) for p in rally if isinstance(p, list) and len(p) >= 2]
    names = [f"rally-{k + 1}" for k in range(len(bases))]
    mission = doc.get("mission") or {}
    if not bases:
        for item in mission.get("items") or []:
            if isinstance(item, dict) and item.get("command") == MavCmd.NAV_TAKEOFF:
                params = item.get("params") or []
                if len(params) == 7 and params[4] is not None and params[5] is not None:
                    bases, names = [(float(params[4]), float(params[5]))], ["takeoff"]
                    break
    home = mission.get("plannedHomePosition")
    if not bases and isinstance(home, list) and len(home) >= 2:
        bases, names = [(float(home[0]), float(home[1]))], ["home"]
    for name, (lat, lon) in zip(names, bases, strict=True):
        add("base", name, Point(lon, lat))
    return feats
