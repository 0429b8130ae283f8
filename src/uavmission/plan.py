"""The planners' common result: :class:`Plan` and its parts.

A plan is in the local frame (metres) and in WGS84 at once: each waypoint
carries both. Times and energy are computed from the waypoints themselves
(:func:`route_metrics`), never from an abstraction of them.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

from .energy import energy_pct
from .field import LocalField
from .grid import Grid
from .params import PlanParams


@dataclass(frozen=True, kw_only=True)
class BasePoint:
    """A base as planners use it: name, local metres and WGS84."""

    name: str
    x_m: float
    y_m: float
    lat_deg: float
    lon_deg: float

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "lat_deg": self.lat_deg,
            "lon_deg": self.lon_deg,
            "x_m": round(self.x_m, 4),
            "y_m": round(self.y_m, 4),
        }


@dataclass(frozen=True, kw_only=True)
class Waypoint:
    """One route point: the centre of a cell, hovering there when ``covers``."""

    x_m: float
    y_m: float
    lat_deg: float
    lon_deg: float
    hover_s: float
    covers: bool
    cell: tuple[int, int]  # (i, j); margin cells have i in {-1, m} or j in {-1, n}


@dataclass(frozen=True, kw_only=True)
class RouteMetrics:
    distance_m: float
    flight_s: float
    hover_s: float
    total_s: float
    energy_pct: float


def route_metrics(
    start: BasePoint, waypoints: tuple[Waypoint, ...], end: BasePoint, params: PlanParams
) -> RouteMetrics:
    """Distance, times and energy of the polyline start -> waypoints -> end."""
    pts = [(start.x_m, start.y_m)] + [(w.x_m, w.y_m) for w in waypoints] + [(end.x_m, end.y_m)]
    dist = math.fsum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(pts))
    flight_s = dist / params.speed_m_s
    hover_s = math.fsum(w.hover_s for w in waypoints)
    energy = energy_pct(params, flight_s, hover_s)
    return RouteMetrics(
        distance_m=dist, flight_s=flight_s, hover_s=hover_s, total_s=flight_s + hover_s, energy_pct=energy
    )


@dataclass(frozen=True, kw_only=True)
class DroneRoute:
    """One drone's sortie: take off at ``start``, fly the waypoints, land at ``end``."""

    drone: int  # 1-based
    start: BasePoint
    end: BasePoint
    waypoints: tuple[Waypoint, ...]
    metrics: RouteMetrics
    group: str = ""  # the sub-area of the `areas` planner, else ""

    @property
    def cells(self) -> tuple[tuple[int, int], ...]:
        return tuple(w.cell for w in self.waypoints if w.covers)


@dataclass(frozen=True, kw_only=True)
class CellCounts:
    total: int
    free: int
    covered: int
    unreachable: int
    obstacle: int
    outside: int


@dataclass(frozen=True, kw_only=True, eq=False)
class Plan:
    """What every planner returns."""

    algorithm: str
    params: PlanParams
    local: LocalField
    grid: Grid
    bases: tuple[BasePoint, ...]  # every base the planner considered
    bases_used: tuple[str, ...]  # names of the bases that drones take off from or land at
    drones: tuple[DroneRoute, ...]
    counts: CellCounts
    unreachable: tuple[tuple[int, int], ...] = ()
    notes: dict[str, Any] = field(default_factory=dict)

    @property
    def makespan_s(self) -> float:
        """The latest landing: all drones take off together."""
        return max((d.metrics.total_s for d in self.drones), default=0.0)

    @property
    def max_energy_pct(self) -> float:
        return max((d.metrics.energy_pct for d in self.drones), default=0.0)
