"""Where drones may fly: the flight region, the cells' fly points, the camera footprint.

Real users do not let drones over the neighbours' land, so routes stay inside
the work area (issue 12, "Boundary"):

* **Containment** (:attr:`FlightRegion.inside`): the area grown by
  ``--boundary-margin`` (metres, default 0). Disjoint parts of an area are
  joined by corridors :data:`CORRIDOR_CELLS` cells wide along their shortest
  connections (a minimum spanning tree), so one drone can fly from one part to
  the next. No route point and no leg between two route points leaves it; the
  legs between a base and its first or last route point are exempt when the
  base lies outside (the leg from a base outside the area to the area is
  unavoidable; the geofence holds a corridor around it, see ``fence.py``).
* **Flight region** (:attr:`FlightRegion.region`): the containment minus the
  no-fly zones grown by the clearance (:func:`nofly_clearance_m`). Fly points
  and grid moves lie in it.
* **Fly point** of a cell: where a drone hovers to cover it and where transit
  passes through it. The cell's centre when the centre lies in the flight
  region, else the point of the flight region inside the cell nearest to the
  centre (pulled :data:`INSET_M` inside), so an edge cell is flown at a point
  inside the area and a cell touching a no-fly zone at a point outside the zone.
  A cell whose square meets the flight region in no area has none: nothing
  flies through it.
* **Footprint**: what the camera sees from a hover point, the square of side
  ``D`` centred on it, aligned with the grid (the paper's model: ``D = 2R`` is
  the side of the square a camera sees; the detection circle of radius ``R``
  would leave every cell's corners unseen). From the centre it sees exactly the
  cell; from a fly point moved by ``d`` it still sees the cell's part of the
  area except strips ``d`` wide on the far side, which lie mostly outside the
  area. ``coverage.py`` measures what the footprints really see.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import Polygon

NOFLY_CLEARANCE_M = 5.0  # fly points and grid moves keep this far from no-fly zones (at most D / 4)
LEG_TOL_M = 1e-3  # a leg may graze the containment by this much (rounding at concave corners)
INSET_M = 1e-3  # a moved fly point lies this far inside the flight region (the files round to ~1 cm)
CORRIDOR_CELLS = 2.0  # width of the corridors joining disjoint parts of the area, in cells
SLIVER_FRACTION = 0.01  # a cell's part of the area thinner than this share of D, or smaller than this share of
# its square, is a sliver: not flown when a neighbour holds a real part of the area


def nofly_clearance_m(cell_m: float) -> float:
    """The clearance between fly points (and grid moves) and the no-fly zones: 5 m, at most D / 4.

    D / 4 keeps the centre of every cell next to a no-fly square (R = D / 2 away) a valid
    fly point, so the paper's grid moves around obstacle cells are unchanged.
    """
    return min(NOFLY_CLEARANCE_M, cell_m / 4.0)


@dataclass(frozen=True, kw_only=True, eq=False)
class FlightRegion:
    """The containment and the flight region of a field, in frame metres (prepared shapely geometries)."""

    inside: Any  # area grown by the margin, with corridors between its parts
    region: Any  # inside minus the no-fly zones grown by the clearance
    margin_m: float
    clearance_m: float

    def covers_leg(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """True when the straight leg a-b stays inside the containment (within :data:`LEG_TOL_M`)."""
        geom = shapely.Point(a) if a == b else shapely.LineString([a, b])
        return not bool(self.outside.intersects(geom))

    def legs_inside(self, a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        """:meth:`covers_leg` of every leg a[i]-b[i] (points as rows of x, y), vectorised; a convex containment
        holding every end holds every leg (no geometry test)."""
        if not len(a):
            return np.zeros(0, dtype=bool)
        if self.convex and bool(shapely.contains_xy(self.inside, *np.concatenate([a, b]).T).all()):
            return np.ones(len(a), dtype=bool)
        lines = shapely.linestrings(np.stack([a, b], axis=1))
        out: npt.NDArray[np.bool_] = ~np.asarray(shapely.intersects(lines, self.outside), dtype=bool)
        return out

    @property
    def convex(self) -> bool:
        """Whether the containment is convex (to rounding), so that it holds every leg between two of its points."""
        cached = self.__dict__.get("_convex")
        if cached is None:
            hull = shapely.convex_hull(self.inside)
            cached = bool(hull.area <= self.inside.area * (1 + 1e-9) + 1e-6)
            object.__setattr__(self, "_convex", cached)
        return bool(cached)

    @property
    def outside(self) -> Any:
        """Everything farther than :data:`LEG_TOL_M` outside the containment: what a leg must not meet (cached)."""
        cached = self.__dict__.get("_outside")
        if cached is None:
            minx, miny, maxx, maxy = self.inside.bounds
            pad = 10.0 * max(maxx - minx, maxy - miny, 1.0)
            big = shapely.box(minx - pad, miny - pad, maxx + pad, maxy + pad)
            cached = big.difference(self.inside.buffer(LEG_TOL_M, quad_segs=2))
            shapely.prepare(cached)
            object.__setattr__(self, "_outside", cached)
        return cached


def corridors(parts: list[Any], width_m: float) -> list[Any]:
    """Strips ``width_m`` wide along the shortest connections that join ``parts`` into one (Kruskal)."""
    if len(parts) < 2:
        return []
    pairs = sorted(
        ((float(shapely.distance(parts[a], parts[b])), a, b) for a, b in itertools.combinations(range(len(parts)), 2)),
    )
    root = list(range(len(parts)))

    def find(k: int) -> int:
        while root[k] != k:
            root[k] = root[root[k]]
            k = root[k]
        return k

    out = []
    for _, a, b in pairs:
        ra, rb = find(a), find(b)
        if ra == rb:
            continue
        root[ra] = rb
        line = shapely.shortest_line(parts[a], parts[b])
        out.append(line.buffer(width_m / 2.0, quad_segs=4))
    return out


def flight_region(
    area: Any, nofly: list[Polygon], *, margin_m: float, clearance_m: float, cell_m: float
) -> FlightRegion:
    """The containment (area + margin + corridors) and the flight region (minus no-fly + clearance)."""
    inside = area.buffer(margin_m, quad_segs=8) if margin_m > 0 else area
    parts = list(getattr(inside, "geoms", [inside]))
    if len(parts) > 1:
        inside = shapely.union_all([inside, *corridors(parts, CORRIDOR_CELLS * cell_m)])
    region = inside
    if nofly:
        region = inside.difference(shapely.union_all([p.buffer(clearance_m, quad_segs=8) for p in nofly]))
    shapely.prepare(inside)
    shapely.prepare(region)
    return FlightRegion(inside=inside, region=region, margin_m=margin_m, clearance_m=clearance_m)


def fly_points(
    boxes: npt.NDArray[np.object_], centres: npt.NDArray[np.float64], region: Any, min_area_m2: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """Each box's fly point in ``region`` (NaN: none) and whether the whole box lies in ``region``.

    The centre when it lies in the region, else the point of box ∩ region nearest to the centre,
    :data:`INSET_M` inside; none when box ∩ region has no more than ``min_area_m2`` of area.
    """
    k = len(boxes)
    pts = np.full((k, 2), np.nan)
    whole = np.asarray(shapely.contains(region, boxes), dtype=bool)
    pts[whole] = centres[whole]
    rest = np.flatnonzero(~whole)
    if rest.size == 0:
        return pts, whole
    rest = rest[np.asarray(shapely.intersects(region, boxes[rest]), dtype=bool)]
    pieces = shapely.intersection(boxes[rest], region)
    rest, pieces = rest[shapely.area(pieces) > min_area_m2], pieces[shapely.area(pieces) > min_area_m2]
    if rest.size == 0:
        return pts, whole
    inner = region.buffer(-INSET_M)
    shapely.prepare(inner)
    cx, cy = centres[rest, 0], centres[rest, 1]
    at_centre = np.asarray(shapely.contains_xy(inner, cx, cy), dtype=bool)
    pts[rest[at_centre]] = centres[rest[at_centre]]
    moved = ~at_centre
    if moved.any():
        idx = rest[moved]
        shrunk = shapely.intersection(boxes[idx], inner)
        empty = np.asarray(shapely.is_empty(shrunk), dtype=bool)
        near = np.full((idx.size, 2), np.nan)
        if (~empty).any():
            lines = shapely.shortest_line(shapely.points(centres[idx[~empty]]), shrunk[~empty])
            near[~empty] = shapely.get_coordinates(shapely.get_point(lines, 1))
        if empty.any():  # the part is thinner than the inset: any point of it
            near[empty] = shapely.get_coordinates(shapely.point_on_surface(pieces[moved][empty]))
        pts[idx] = near
    return pts, whole


def footprints(points: npt.ArrayLike, width_m: float, height_m: float) -> npt.NDArray[np.object_]:
    """The camera footprints (grid-aligned rectangles) centred on ``points``."""
    xy = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    hw, hh = width_m / 2.0, height_m / 2.0
    out: npt.NDArray[np.object_] = shapely.box(xy[:, 0] - hw, xy[:, 1] - hh, xy[:, 0] + hw, xy[:, 1] + hh)
    return out


def thin(parts: npt.NDArray[np.object_], cell_m: float) -> npt.NDArray[np.bool_]:
    """Parts of cells that are slivers: under :data:`SLIVER_FRACTION` of a cell's area, or thinner than
    that share of its side everywhere (a negative buffer of half that width leaves nothing)."""
    small = shapely.area(parts) < SLIVER_FRACTION * cell_m * cell_m
    eroded = shapely.buffer(parts, -SLIVER_FRACTION * cell_m / 2.0, quad_segs=2)
    out: npt.NDArray[np.bool_] = np.asarray(small | shapely.is_empty(eroded), dtype=bool)
    return out
