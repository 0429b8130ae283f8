"""The local frame (pyproj) and the cell decomposition (eq. 1-3)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

from uavmission.errors import ParameterError
from uavmission.field import Field, LocalField, localize
from uavmission.geo import LocalFrame, geodesic_distance_m
from uavmission.grid import CellState, build_grid


@given(
    lat=st.floats(-80, 80),
    lon=st.floats(-179, 179),
    heading=st.floats(-180, 180),
    x=st.floats(-5000, 5000),
    y=st.floats(-5000, 5000),
)
def test_metres_degrees_metres_round_trip_within_a_millimetre(lat, lon, heading, x, y) -> None:  # type: ignore[no-untyped-def]
    """Local metres -> WGS84 -> local metres comes back within 1 mm, at any place and heading."""
    f = LocalFrame(lat0_deg=lat, lon0_deg=lon, heading_deg=heading)
    lo, la = f.to_geodetic([x], [y])
    x2, y2 = f.to_local(lo, la)
    assert abs(x2[0] - x) < 1e-3 and abs(y2[0] - y) < 1e-3


def test_frame_axes_point_east_and_true_north() -> None:
    """+y is true north and +x east: a point 1 km north has the frame centre's longitude."""
    f = LocalFrame(lat0_deg=64.0, lon0_deg=-21.0)
    lon, lat = f.to_geodetic([0.0, 1000.0], [1000.0, 0.0])
    assert abs(lon[0] - -21.0) < 1e-12 and lat[0] > 64.0
    assert abs(lat[1] - 64.0) < 1e-3 and lon[1] > -21.0
    assert abs(geodesic_distance_m(64.0, -21.0, lat[0], lon[0]) - 1000.0) < 1e-3


def test_heading_turns_the_frame_clockwise() -> None:
    """With heading 90 the frame's +y axis points east."""
    f = LocalFrame(lat0_deg=10.0, lon0_deg=10.0, heading_deg=90.0)
    lon, lat = f.to_geodetic([0.0], [500.0])
    assert lon[0] > 10.0 and abs(lat[0] - 10.0) < 1e-6


def _local(area: Polygon, nofly: tuple[tuple[str, Polygon], ...] = ()) -> LocalField:
    fld = Field(name="t", source="t", area=box(0, 0, 0.01, 0.01))
    lf = localize(fld)
    return LocalField(field=fld, frame=lf.frame, area=area, nofly=nofly, bases=())


@pytest.mark.parametrize(("length", "width", "m", "n"), [(950, 950, 19, 19), (951, 900, 20, 18), (50, 49.9, 1, 1)])
def test_cell_counts_follow_eq_1(length: float, width: float, m: int, n: int) -> None:
    """m = ceil(L / D) and n = ceil(W / D) with D = 2R = 50 m."""
    g = build_grid(_local(box(0, 0, length, width)), 50.0, max_cells=10**6)
    assert (g.m, g.n) == (m, n)
    assert g.centre(g.flat(0, 0)) == (25.0, 25.0)
    assert g.centre(g.flat(m - 1, n - 1)) == ((m - 1) * 50 + 25.0, (n - 1) * 50 + 25.0)


def test_cells_meeting_a_nofly_polygon_are_obstacles_touching_ones_are_not() -> None:
    """A cell whose square overlaps a no-fly polygon is an obstacle; one that only shares an edge is free."""
    nofly = (("tower", box(100, 100, 150, 150)), ("sliver", box(0, 0, 200, 0.5)))
    g = build_grid(_local(box(0, 0, 200, 200), nofly), 50.0, max_cells=10**6)
    s = g.state
    assert s[2 + 2, 2 + 2] == CellState.OBSTACLE  # cell (2, 2) is the tower
    assert s[1 + 2, 2 + 2] == CellState.FREE and s[3 + 2, 2 + 2] == CellState.FREE  # neighbours touch only
    assert all(s[i + 2, 0 + 2] == CellState.OBSTACLE for i in range(4))  # the sliver meets row 0
    assert g.nofly_of[g.flat(2, 2)] == "tower"


def test_cells_off_a_triangle_are_outside_and_the_ring_is_flyable() -> None:
    """For a triangle, cells that miss the area are OUTSIDE, and the margin ring is flyable."""
    g = build_grid(_local(Polygon([(0, 0), (200, 0), (0, 200)])), 50.0, max_cells=10**6)
    assert g.state[3 + 2, 3 + 2] == CellState.OUTSIDE
    assert g.state[0 + 2, 0 + 2] == CellState.FREE
    assert g.state[-1 + 2, 0 + 2] == CellState.OUTSIDE  # margin
    assert g.state[0, 0] == CellState.WALL
    fly = g.flyable()
    assert fly[1, 1:-1].all() and not fly[0].any()
    assert g.count(CellState.FREE) == int(np.count_nonzero(g.state == CellState.FREE))


def test_too_many_cells_is_refused_with_the_numbers() -> None:
    """A grid over --max-cells is refused, naming the cell count and what to change."""
    with pytest.raises(ParameterError, match=r"400 .*--radius"):
        build_grid(_local(box(0, 0, 1000, 1000)), 50.0, max_cells=399)
