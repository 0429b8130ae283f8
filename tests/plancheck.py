"""A reusable plan checker, used by every planner's tests and the exporters' tests.

It recomputes everything from the waypoints with its own code (shapely for
geometry, plain math for lengths) instead of trusting the planner:

* every reachable free cell is covered exactly once, with a hover, and only
  free cells are covered;
* every waypoint lies in its cell's square and inside the area grown by the
  boundary margin, no waypoint inside a no-fly polygon, and every leg
  between two waypoints inside the area + margin (legs to a base outside
  the area are exempt);
* consecutive waypoints are distinct cells, and no leg (base, waypoints,
  base) enters a no-fly polygon;
* per-drone energy <= battery, times add up from the polyline, the makespan
  is the latest landing.
"""

from __future__ import annotations

import itertools
import math
from collections import Counter
from collections.abc import Sequence

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon

from uavmission.errors import InfeasibleError
from uavmission.field import Field
from uavmission.grid import CellState
from uavmission.params import PlanParams
from uavmission.plan import Plan
from uavmission.solve import solve

TOL = 1e-6


def legs_crossing(points: Sequence[tuple[float, float]], polygons: Sequence[Polygon]) -> list[int]:
    """Indices k of legs points[k] -> points[k+1] that enter a polygon's interior."""
    shrunk = [p.buffer(-1e-6) for p in polygons]  # the interior, minus rounding noise on the boundary
    bad = []
    for k, (a, b) in enumerate(itertools.pairwise(points)):
        geom = Point(a) if a == b else LineString([a, b])
        if any(not s.is_empty and shapely.intersects(geom, s) for s in shrunk):
            bad.append(k)
    return bad


def polyline_length(points: Sequence[tuple[float, float]]) -> float:
    return math.fsum(math.dist(a, b) for a, b in itertools.pairwise(points))


def route_points(plan: Plan, drone_index: int) -> list[tuple[float, float]]:
    d = plan.drones[drone_index]
    return [(d.start.x_m, d.start.y_m), *[(w.x_m, w.y_m) for w in d.waypoints], (d.end.x_m, d.end.y_m)]


def containment(plan: Plan) -> Polygon:
    """The area grown by the boundary margin, computed here (within 1 mm, and 10 cm more for the polygonal
    arcs of a margin); for an area in several parts, the planner's containment (its parts joined by corridors)."""
    area = plan.local.area
    m = plan.params.boundary_margin_m
    grown = area.buffer(m + 0.1, quad_segs=32) if m > 0 else area
    return grown.buffer(1e-3) if grown.geom_type == "Polygon" else plan.grid.flight.inside.buffer(1e-3)


def check_plan(plan: Plan, *, expect_full: bool = True) -> None:
    """Assert every property in the module docstring; the message names the drone and the point."""
    g = plan.grid
    p = plan.params
    polys = [poly for _, poly in plan.local.nofly]
    state = g.state
    free = {(i, j) for i in range(g.m) for j in range(g.n) if state[i + 2, j + 2] == CellState.FREE}
    unreachable = set(plan.unreachable)
    covered: Counter[tuple[int, int]] = Counter()
    base_names = {b.name for b in plan.bases}
    inside = containment(plan)
    for k, d in enumerate(plan.drones):
        who = f"drone {d.drone}"
        assert d.start.name in base_names and d.end.name in base_names, f"{who}: base not in plan.bases"
        assert d.waypoints, f"{who}: a drone with no waypoints was kept"
        for w in d.waypoints:
            i, j = w.cell
            cx, cy = g.x0_m + (i + 0.5) * g.cell_m, g.y0_m + (j + 0.5) * g.cell_m
            off = max(abs(w.x_m - cx), abs(w.y_m - cy))
            assert off <= g.cell_m / 2 + TOL, f"{who}: waypoint outside its cell {w}"
            assert state[i + 2, j + 2] != CellState.WALL, f"{who}: waypoint in a wall cell {w.cell}"
            assert inside.covers(Point(w.x_m, w.y_m)), f"{who}: waypoint outside the area + margin {w}"
            assert not any(poly.contains(Point(w.x_m, w.y_m)) for poly in polys), f"{who}: waypoint in a no-fly zone"
            if w.covers:
                covered[w.cell] += 1
                assert w.hover_s == p.hover_s, f"{who}: covering point without the hover {w}"
            else:
                assert w.hover_s == 0.0, f"{who}: transit point with a hover {w}"
        pts = route_points(plan, k)
        for (a, b), (wa, wb) in zip(itertools.pairwise(pts[1:-1]), itertools.pairwise(d.waypoints), strict=True):
            assert wa.cell != wb.cell, f"{who}: consecutive waypoints {a} {b} in the same cell"
            assert inside.covers(LineString([a, b])), f"{who}: leg {a} -> {b} leaves the area + margin"
        bad = legs_crossing(pts, polys)
        assert not bad, f"{who}: legs {bad} cross a no-fly zone"
        length = polyline_length(pts)
        m = d.metrics
        assert math.isclose(m.distance_m, length, rel_tol=1e-9, abs_tol=1e-6), (
            f"{who}: distance {m.distance_m} != {length}"
        )
        assert math.isclose(m.flight_s, length / p.speed_m_s, rel_tol=1e-9, abs_tol=1e-6), f"{who}: flight time"
        hover = sum(w.hover_s for w in d.waypoints)
        assert math.isclose(m.hover_s, hover, abs_tol=1e-9), f"{who}: hover time"
        assert math.isclose(m.total_s, m.flight_s + m.hover_s, abs_tol=1e-9), f"{who}: total time"
        energy = p.flight_drain_pct_s * m.flight_s + p.hover_drain_pct_s * m.hover_s
        assert math.isclose(m.energy_pct, energy, rel_tol=1e-9, abs_tol=1e-9), f"{who}: energy"
        assert m.energy_pct <= p.battery_pct + 1e-9, f"{who}: energy {m.energy_pct:.2f} % > battery"
    twice = [c for c, n in covered.items() if n > 1]
    assert not twice, f"cells covered more than once: {twice[:5]}"
    assert set(covered) <= free, f"covered cells that are not free: {sorted(set(covered) - free)[:5]}"
    assert not (set(covered) & unreachable), "an unreachable cell was covered"
    if expect_full:
        missing = free - unreachable - set(covered)
        assert not missing, f"{len(missing)} reachable free cells not covered, e.g. {sorted(missing)[:5]}"
    assert plan.counts.covered == sum(covered.values())
    assert plan.counts.free == len(free)
    assert len(plan.drones) <= p.drones, "more sorties than drones"
    ends = [d.metrics.total_s for d in plan.drones]
    assert math.isclose(plan.makespan_s, max(ends, default=0.0)), "makespan is not the latest landing"
    assert np.isfinite(plan.makespan_s)


PAPER_PLANNERS = ("scan", "single", "mbs", "areas")


def check_ours_against_the_paper(fld: Field, params: PlanParams) -> None:
    """`ours` on ``fld`` is feasible whenever one of the paper's four is, passes :func:`check_plan`, and lands
    its last drone no later than any of them that finds a plan."""
    try:
        ours = solve(fld, params, "ours")
    except InfeasibleError:
        for other in PAPER_PLANNERS:
            try:
                solve(fld, params, other)
            except InfeasibleError:
                continue
            raise AssertionError(f"{other} is feasible where ours is not") from None
        return
    check_plan(ours)
    for other in PAPER_PLANNERS:
        try:
            theirs = solve(fld, params, other).makespan_s
        except InfeasibleError:
            continue
        assert ours.makespan_s <= theirs + 1e-6, (other, ours.makespan_s, theirs)
