"""The `ours` planner never does worse than the paper's planners, and its taut legs stay clear."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import box

from plancheck import check_ours_against_the_paper, legs_crossing, polyline_length
from uavmission.field import rect_field
from uavmission.params import PlanParams
from uavmission.smooth import blockers, taut_indices


@given(m=st.integers(2, 12), n=st.integers(2, 12), obstacles=st.integers(0, 15), seed=st.integers(0, 999),
       drones=st.integers(1, 8))  # fmt: skip
def test_ours_is_at_least_as_good_as_every_paper_planner(
    m: int, n: int, obstacles: int, seed: int, drones: int
) -> None:
    """On random rectangles `ours` is feasible whenever a paper planner is, and never lands its last drone later
    (with the paper's freedom to detour one ring of cells outside the area)."""
    fld = rect_field(length_m=50 * m, width_m=50 * n, origin_lat_deg=45.0, origin_lon_deg=7.0,
                     obstacles=min(obstacles, m * n - 1), seed=seed)  # fmt: skip
    params = PlanParams(drones=drones, allow_partial=True, boundary_margin_m=50.0)
    check_ours_against_the_paper(fld, params)


def test_taut_legs_skip_corners_but_never_cross_a_zone() -> None:
    """Pulling a staircase taut shortens it, keeps the must-keep points and crosses no blocker."""
    stairs = [(0.0, 0.0), (50.0, 0.0), (50.0, 50.0), (100.0, 50.0), (100.0, 100.0), (150.0, 100.0), (150.0, 150.0)]
    keep = [True, False, False, False, True, False, True]
    zone = box(60, 0, 90, 40)
    block = blockers([zone], 5.0)
    idx = taut_indices(stairs, keep, block)
    assert idx[0] == 0 and idx[-1] == len(stairs) - 1 and 4 in idx
    pulled = [stairs[k] for k in idx]
    assert polyline_length(pulled) < polyline_length(stairs)
    assert not legs_crossing(pulled, [zone.buffer(5.0)])
    free = taut_indices(stairs, keep, None)
    assert free == [0, 4, 6] and math.isclose(
        polyline_length([stairs[k] for k in free]), math.hypot(100, 100) + math.hypot(50, 50)
    )
