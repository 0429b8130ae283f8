"""The wedge starts of the local search (planners/wedges.py): a partition of the cells into loops that
leave and reach the base near it, a better start than the petals with one base, and ``ours`` with
them a valid plan never worse than the paper's planners with one base or four."""

from __future__ import annotations

import math
import statistics

from hypothesis import assume, given, settings
from hypothesis import strategies as st

from plancheck import check_ours_against_the_paper
from test_improve import _with_bases
from uavmission.errors import FieldError
from uavmission.field import localize, rect_field
from uavmission.params import PlanParams
from uavmission.planners.base import context
from uavmission.planners.candidates import edge_stations
from uavmission.planners.improve import Budget, Problem, build_problem, petal_orders, search_routes, split_order
from uavmission.planners.ours import _maker
from uavmission.planners.wedges import wedge_routes
from uavmission.search import Station
from uavmission.smooth import blockers
from uavmission.tour import Side

SOUTH = (Side.SOUTH,)
EDGES = (Side.SOUTH, Side.NORTH, Side.WEST, Side.EAST)


def _problem(
    m: int, n: int, obstacles: int, seed: int, sides: tuple[Side, ...], params: PlanParams
) -> tuple[Problem, list[Station]]:
    """The search's tables for a random rectangle of 50 m cells with bases outside the given sides."""
    fld = _with_bases(rect_field(length_m=50 * m, width_m=50 * n, origin_lat_deg=37.61, origin_lon_deg=126.99,
                                 obstacles=obstacles, seed=seed), sides, params)  # fmt: skip
    ctx = context(localize(fld), params)
    block = blockers(ctx.nofly, ctx.grid.radius_m / 2)
    stations = edge_stations(ctx, _maker(block))
    cells = [c for c in ctx.grid.free_flats().tolist() if any(math.isfinite(s.dist_m[c]) for s in stations)]
    prob = build_problem(ctx, stations, block, cells)
    if prob is None:  # every free cell walled in
        raise FieldError("--rect", "no reachable free cell")
    return prob, stations


@settings(max_examples=60, deadline=None)
@given(m=st.integers(1, 12), n=st.integers(1, 12), obstacles=st.integers(0, 15), seed=st.integers(0, 999),
       drones=st.integers(1, 9), edges=st.booleans())  # fmt: skip
def test_wedges_cover_every_cell_once_with_at_most_one_loop_per_drone(
    m: int, n: int, obstacles: int, seed: int, drones: int, edges: bool
) -> None:
    """On random rectangles with one base or four (no battery limit), the wedges are exactly ``drones``
    sorties, together holding every free cell once."""
    params = PlanParams(drones=drones, flight_model="paper", battery_pct=math.inf)
    try:
        prob, stations = _problem(m, n, min(obstacles, m * n - 1), seed, EDGES if edges else SOUTH, params)
    except FieldError:  # a base walled in by obstacle cells
        assume(False)
        return
    stations_used = len(set(prob.base_of))
    routes = wedge_routes(prob, stations, drones)
    if stations_used > drones:  # every base with cells needs a wedge of its own
        assert routes is None
        return
    assert routes is not None and len(routes) == drones
    assert sorted(c for r in routes for c in r) == list(range(len(prob.cells)))


def test_wedge_loops_start_and_end_near_the_base() -> None:
    """With one base below a 700 x 700 m field and 8 drones, every wedge's first and last cells are
    in the inner half of its reach (it covers cells on the way out and on the way back)."""
    params = PlanParams(drones=8, flight_model="paper")
    prob, stations = _problem(14, 14, 10, 3, SOUTH, params)
    routes = wedge_routes(prob, stations, 8)
    st = stations[0]
    assert routes is not None
    for route in routes:
        r = [math.dist(prob.xy_list[c], (st.x_m, st.y_m)) for c in route]
        assert max(r[0], r[-1]) <= 0.5 * max(r) + prob.ctx.grid.cell_m, r


def test_with_one_base_the_wedges_search_to_shorter_plans_than_the_petals() -> None:
    """With one base below four fields of 12x13 to 18x17 cells (8 drones, 10 obstacle cells), the
    search (descent, then ruin and recreate; 10,000 move evaluations, no clock) from the wedges ends
    closer to the bound on average than from the petals of any one width (about 1 % on these)."""
    params = PlanParams(drones=8, flight_model="paper")
    budget = Budget(deadline=math.inf, work=10_000)
    wedge, petal = [], []
    for m, n, seed in [(16, 16, 0), (14, 14, 3), (12, 13, 1), (18, 17, 2)]:
        prob, stations = _problem(m, n, 10, seed, SOUTH, params)
        wedges = wedge_routes(prob, stations, 8)
        assert wedges is not None
        wedge.append(search_routes(prob, [wedges], budget, 0)[1][0] / prob.bound_s)
        starts = [split_order(prob, o, 8) for o in petal_orders(prob, stations)]
        petal.append([search_routes(prob, [r], budget, 0)[1][0] / prob.bound_s for r in starts if r is not None])
    for width in range(3):
        assert statistics.fmean(wedge) < statistics.fmean(p[width] for p in petal), (wedge, petal)


@settings(max_examples=40, deadline=None)
@given(m=st.integers(2, 12), n=st.integers(2, 12), obstacles=st.integers(0, 15), seed=st.integers(0, 999),
       drones=st.integers(1, 8))  # fmt: skip
def test_ours_with_one_base_is_valid_and_never_worse_than_the_paper_planners(
    m: int, n: int, obstacles: int, seed: int, drones: int
) -> None:
    """With one field base below the middle of the south edge, `ours` (wedge start and search) covers
    every free cell once, keeps out of the no-fly zones (plancheck), and lands its last drone no later
    than the best of the paper's four that find a plan."""
    params = PlanParams(drones=drones, flight_model="paper", allow_partial=True, boundary_margin_m=50.0)
    fld = _with_bases(rect_field(length_m=50 * m, width_m=50 * n, origin_lat_deg=45.0, origin_lon_deg=7.0,
                                 obstacles=min(obstacles, m * n - 1), seed=seed), SOUTH, params)  # fmt: skip
    check_ours_against_the_paper(fld, params)
