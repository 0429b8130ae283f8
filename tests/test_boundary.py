"""Routes stay inside the area: fly points, containment, corridors, and a property test on random fields."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon, box

from plancheck import check_plan, containment, legs_crossing
from uavmission.boundary import corridors, flight_region, fly_points, nofly_clearance_m, thin
from uavmission.errors import FieldError, InfeasibleError, PlanningError
from uavmission.field import Base, Field, NoFlyZone
from uavmission.geo import LocalFrame
from uavmission.params import PlanParams
from uavmission.planners import PLANNERS
from uavmission.solve import solve

FRAME = LocalFrame(lat0_deg=48.2, lon0_deg=11.6)


def _deg(poly: Polygon) -> Polygon:
    xy = np.asarray(poly.exterior.coords)
    lon, lat = FRAME.to_geodetic(xy[:, 0], xy[:, 1])
    return Polygon(np.column_stack([lon, lat]))


def _field(area: Polygon, zones: list[Polygon], bases: list[tuple[float, float]]) -> Field:
    bs = []
    for k, (x, y) in enumerate(bases):
        lon, lat = FRAME.to_geodetic([x], [y])
        bs.append(Base(name=f"b{k + 1}", lat_deg=float(lat[0]), lon_deg=float(lon[0])))
    return Field(
        name="t",
        source="t",
        area=_deg(area),
        nofly=tuple(NoFlyZone(name=f"z{k + 1}", polygon=_deg(z)) for k, z in enumerate(zones)),
        bases=tuple(bs),
        centre_lat_deg=FRAME.lat0_deg,
        centre_lon_deg=FRAME.lon0_deg,
    )


@st.composite
def fields(draw: st.DrawFn) -> tuple[Polygon, list[Polygon], list[tuple[float, float]]]:
    """A star-shaped area (5-11 vertices, 150-420 m from its centre), 0-3 no-fly zones (holes inside the area
    or zones across its edge), 0-2 bases inside or outside the area but clear of the zones."""
    k = draw(st.integers(5, 11))
    jitter = draw(st.lists(st.floats(-0.4, 0.4), min_size=k, max_size=k))
    angles = [2 * math.pi * (i + j) / k for i, j in enumerate(jitter)]  # increasing: a simple star polygon
    radii = draw(st.lists(st.floats(150, 420), min_size=k, max_size=k))
    area = Polygon([(r * math.cos(a), r * math.sin(a)) for a, r in zip(angles, radii, strict=True)])
    zones = []
    for _ in range(draw(st.integers(0, 3))):
        cx, cy = draw(st.floats(-300, 300)), draw(st.floats(-300, 300))
        w, h = draw(st.floats(15, 90)), draw(st.floats(15, 90))
        zone = box(cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
        if zone.intersects(area) and not zone.covers(area) and all(not zone.intersects(z) for z in zones):
            zones.append(zone)
    bases = []
    for _ in range(draw(st.integers(0, 2))):
        x, y = draw(st.floats(-480, 480)), draw(st.floats(-480, 480))
        if all(z.buffer(1.0).disjoint(Point(x, y)) for z in zones):
            bases.append((x, y))
    return area, zones, bases


@given(
    geom=fields(),
    algorithm=st.sampled_from(sorted(PLANNERS)),
    margin=st.sampled_from([0.0, 15.0]),
    drones=st.integers(4, 8),
)
def test_no_route_point_or_leg_leaves_the_area_on_random_fields_with_holes(
    geom: tuple[Polygon, list[Polygon], list[tuple[float, float]]], algorithm: str, margin: float, drones: int
) -> None:
    """On random star-shaped areas with no-fly holes and zones across the edge, every waypoint and every leg
    between waypoints lies inside the area grown by the margin, no leg enters a zone, and a base inside the area
    joins its route inside it (plancheck); a plan the containment makes impossible is refused naming the margin."""
    area, zones, bases = geom
    params = PlanParams(drones=drones, radius_m=25.0, allow_partial=True, boundary_margin_m=margin)
    try:
        plan = solve(_field(area, zones, bases), params, algorithm)
    except InfeasibleError:
        return
    except (PlanningError, FieldError) as exc:
        assert "--boundary-margin" in str(exc) or "move the base" in str(exc), exc
        return
    check_plan(plan)
    inside = containment(plan)
    polys = [p for _, p in plan.local.nofly]
    for d in plan.drones:
        for end, wp in ((d.start, d.waypoints[0]), (d.end, d.waypoints[-1])):
            here = Point(end.x_m, end.y_m)
            leg = LineString([(end.x_m, end.y_m), (wp.x_m, wp.y_m)])
            if plan.grid.flight.inside.covers(here) and plan.grid.flight.inside.buffer(-1.0).covers(here):
                assert inside.covers(leg) or not _contained_access(plan, here), (d.drone, end.name)
            assert not legs_crossing([leg.coords[0], leg.coords[1]], polys)


def _contained_access(plan: object, here: Point) -> bool:
    """Whether some cell's fly point is joined to ``here`` by a leg inside the area (else the base falls back)."""
    g = plan.grid  # type: ignore[attr-defined]
    pts = g.points_xy[np.isfinite(g.points_xy[:, 0])]
    legs = shapely.linestrings([[(here.x, here.y), tuple(p)] for p in pts])
    return bool(np.any(shapely.covered_by(legs, g.flight.inside)))


def test_an_l_shaped_field_is_flown_round_its_corner_inside() -> None:
    """An L-shaped field with a no-fly hole and a base outside: every planner covers it, all its edge cells are
    flown inside the L, and no leg between waypoints cuts across the missing quadrant."""
    area = box(0, 0, 400, 400).difference(box(200, 200, 400, 400))
    hole = box(80, 80, 120, 130)
    fld = _field(area, [hole], [(100.0, -30.0)])
    for name in sorted(PLANNERS):
        plan = solve(fld, PlanParams(radius_m=25.0, drones=4), name)
        check_plan(plan)
        notch = plan.local.area.envelope.difference(plan.local.area.buffer(1e-3))
        for d in plan.drones:
            pts = [(w.x_m, w.y_m) for w in d.waypoints]
            assert not any(LineString([a, b]).intersects(notch) for a, b in itertools.pairwise(pts)), name


def test_fly_points_are_the_centre_or_the_nearest_point_inside() -> None:
    """A square half outside the region is flown at the nearest point of the region (1 mm in); one wholly inside
    at its centre; one outside at none."""
    region = box(0, 0, 100, 100)
    boxes = np.array([box(80, 0, 130, 50), box(10, 10, 60, 60), box(200, 0, 250, 50)], dtype=object)
    centres = np.array([[105.0, 25.0], [35.0, 35.0], [225.0, 25.0]])
    pts, whole = fly_points(boxes, centres, region, 1e-9)
    assert pts[0] == pytest.approx([100.0 - 1e-3, 25.0], abs=1e-6) and not whole[0]
    assert tuple(pts[1]) == (35.0, 35.0) and whole[1]
    assert np.isnan(pts[2]).all()


def test_the_flight_region_keeps_the_clearance_and_joins_parts_by_corridors() -> None:
    """The region is the area + margin less the zones + clearance (5 m, at most D/4), and two parts of an area
    are joined by a corridor along their shortest gap."""
    area = box(0, 0, 100, 100)
    zone = box(40, 40, 60, 60)
    fr = flight_region(area, [zone], margin_m=10.0, clearance_m=nofly_clearance_m(50.0), cell_m=50.0)
    assert fr.region.covers(Point(-9.9, 50)) and not fr.region.covers(Point(-10.5, 50))
    assert not fr.region.covers(Point(36, 50)) and fr.region.covers(Point(34.9, 50))
    assert nofly_clearance_m(10.0) == 2.5
    parts = [box(0, 0, 100, 100), box(300, 0, 400, 100)]
    bridge = corridors(parts, 100.0)
    assert len(bridge) == 1 and bridge[0].covers(LineString([(100, 50), (300, 50)]))
    two = flight_region(shapely.union_all(parts), [], margin_m=0.0, clearance_m=5.0, cell_m=50.0)
    assert two.inside.geom_type == "Polygon" and two.covers_leg((50.0, 50.0), (350.0, 50.0))


def test_a_strip_under_one_percent_of_d_is_thin_a_real_part_is_not() -> None:
    """thin(): a 0.4 m wide strip of a 50 m cell is a sliver, so is a 20 m² corner; half a cell is not."""
    parts = np.array([box(0, 0, 0.4, 50), box(0, 0, 4, 5), box(0, 0, 25, 50)], dtype=object)
    assert thin(parts, 50.0).tolist() == [True, True, False]


@pytest.mark.parametrize(
    "area",
    [box(0, 0, 400, 300), Polygon([(0, 0), (400, 0), (400, 150), (150, 150), (150, 400), (0, 400)])],
    ids=["convex", "L-shaped"],
)
def test_legs_inside_is_covers_leg_for_every_leg(area: Polygon) -> None:
    """The vectorised leg test gives covers_leg's answer leg by leg, on a convex containment (its shortcut:
    both ends inside) and an L-shaped one, for legs with ends inside and outside the area."""
    fr = flight_region(area, [], margin_m=0.0, clearance_m=5.0, cell_m=50.0)
    rng = np.random.default_rng(5)
    a, b = rng.uniform(-50, 450, (400, 2)), rng.uniform(-50, 450, (400, 2))
    inner = np.asarray([p for p in rng.uniform(0, 400, (800, 2)) if area.contains(Point(p))][:400])
    a, b = (
        np.concatenate([a, inner[: len(inner) // 2]]),
        np.concatenate([b, inner[len(inner) // 2 : 2 * (len(inner) // 2)]]),
    )
    got = fr.legs_inside(a, b)
    want = [fr.covers_leg(tuple(p), tuple(q)) for p, q in zip(a.tolist(), b.tolist(), strict=True)]
    assert got.tolist() == want
    assert fr.convex == (area.convex_hull.area == area.area)
    assert 0 < sum(want) < len(want)
    assert fr.legs_inside(np.zeros((0, 2)), np.zeros((0, 2))).shape == (0,)
