"""The local search after ``ours``' tour split (planners/improve.py): near brute-force optima on tiny
grids, never worse than the paper's planners or than ``ours`` without it, above the bound,
deterministic, consistent in its bookkeeping, and flyable under the real flight models."""

from __future__ import annotations

import itertools
import json
import math
import time
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon

from conftest import EXAMPLE_FIELD
from plancheck import check_plan
from test_boundary import _field
from test_lower_bound import exact_makespan
from uavmission.check import check_folder
from uavmission.cli import main
from uavmission.errors import InfeasibleError
from uavmission.experiment.lower_bound import lower_bound_s
from uavmission.field import Base, Field, load_field, localize, rect_field
from uavmission.params import PlanParams
from uavmission.plan import Plan
from uavmission.planners import PlannerOptions
from uavmission.planners import improve as improve_module
from uavmission.planners import ours as ours_module
from uavmission.planners.base import context, edge_midpoint
from uavmission.planners.candidates import edge_stations
from uavmission.planners.improve import Budget, Search, _fly, build_problem, petal_orders, split_order
from uavmission.planners.ours import _maker
from uavmission.smooth import blockers
from uavmission.solve import solve
from uavmission.tour import Side

NO_SEARCH = PlannerOptions(time_limit_s=0)


def _with_bases(fld: Field, sides: tuple[Side, ...], params: PlanParams) -> Field:
    """``fld`` with field bases half a cell outside the middle of the given sides of its grid."""
    ctx = context(localize(fld), params)
    g = ctx.grid
    bases = []
    for side in sides:
        x, y = edge_midpoint(g, side, 0, g.m, 0, g.n)
        lon, lat = ctx.lf.frame.to_geodetic([x], [y])
        bases.append(Base(name=side.value, lat_deg=float(lat[0]), lon_deg=float(lon[0])))
    return replace(fld, bases=tuple(bases))


def _bound(plan: Plan) -> float:
    g, p = plan.grid, plan.params
    cells = g.centres([g.flat(*c) for d in plan.drones for c in d.cells])
    bases = [(b.x_m, b.y_m) for b in plan.bases]
    return lower_bound_s(cells, bases, drones=p.drones, speed_m_s=p.speed_m_s, hover_s=p.hover_s, cell_m=g.cell_m)


TINY = [((2, 2), 1), ((3, 2), 2), ((3, 3), 2), ((3, 3), 3), ((2, 4), 2)]


@pytest.mark.parametrize("sides", [(Side.SOUTH,), (Side.SOUTH, Side.NORTH, Side.WEST, Side.EAST)])
@pytest.mark.parametrize(("shape", "drones"), TINY)
def test_tiny_grids_are_within_two_percent_of_the_brute_force_optimum(
    shape: tuple[int, int], drones: int, sides: tuple[Side, ...]
) -> None:
    """On 2x2..3x3 grids of 50 m cells without obstacles, ours' makespan is at least the exact optimum
    (Held-Karp over every split, straight legs) and at most 2 % above it; ours without the search
    is often far above it (the test would not notice a search that does nothing)."""
    m, n = shape
    params = PlanParams(drones=drones, flight_model="paper")
    fld = _with_bases(rect_field(length_m=50.0 * m, width_m=50.0 * n, origin_lat_deg=45.0, origin_lon_deg=7.0),
                      sides, params)  # fmt: skip
    plan = solve(fld, params, "ours")
    check_plan(plan)
    g = plan.grid
    cells = [tuple(xy) for xy in g.centres(g.free_flats()).tolist()]
    opt = exact_makespan(cells, [(b.x_m, b.y_m) for b in plan.bases], drones, params.speed_m_s, params.hover_s)
    assert opt - 1e-6 <= plan.makespan_s <= 1.02 * opt, (plan.makespan_s, opt)


def test_the_search_closes_most_of_the_gap_on_a_tiny_grid() -> None:
    """3x3 cells, one base below the south edge, 2 drones: the tour split is > 5 % above the optimum,
    the search reaches it (to 0.1 %)."""
    params = PlanParams(drones=2, flight_model="paper")
    fld = _with_bases(rect_field(length_m=150.0, width_m=150.0, origin_lat_deg=45.0, origin_lon_deg=7.0),
                      (Side.SOUTH,), params)  # fmt: skip
    before = solve(fld, params, "ours", NO_SEARCH)
    after = solve(fld, params, "ours")
    g = after.grid
    cells = [tuple(xy) for xy in g.centres(g.free_flats()).tolist()]
    opt = exact_makespan(cells, [(b.x_m, b.y_m) for b in after.bases], 2, params.speed_m_s, params.hover_s)
    assert before.makespan_s > 1.05 * opt
    assert after.makespan_s <= 1.001 * opt


@settings(max_examples=12)
@given(m=st.integers(2, 9), n=st.integers(2, 9), obstacles=st.integers(0, 8), seed=st.integers(0, 999),
       drones=st.integers(1, 8), one_base=st.booleans())  # fmt: skip
def test_never_worse_than_the_paper_planners_or_ours_without_search(
    m: int, n: int, obstacles: int, seed: int, drones: int, one_base: bool
) -> None:
    """Random rectangles, obstacles, fleets and bases: with the search, ours is a valid plan, lands its
    last drone no later than ours without it and than each of the paper's four, and never below the
    bound (lb_s of its bases) or below the bound the search stops at."""
    params = PlanParams(drones=drones, allow_partial=True, flight_model="paper", boundary_margin_m=50.0)  # paper
    fld = rect_field(length_m=50 * m, width_m=50 * n, origin_lat_deg=45.0, origin_lon_deg=7.0,
                     obstacles=min(obstacles, m * n - 1), seed=seed)  # fmt: skip
    if one_base:
        fld = _with_bases(fld, (Side.SOUTH,), params)
    try:
        plain = solve(fld, params, "ours", NO_SEARCH)
    except InfeasibleError:
        return
    ours = solve(fld, params, "ours")
    check_plan(ours)
    assert ours.makespan_s <= plain.makespan_s + 1e-6
    assert _bound(ours) <= ours.makespan_s + 1e-6
    search = ours.notes.get("local_search")
    if isinstance(search, dict):
        assert search["bound_s"] <= ours.makespan_s + 1e-6 and search["after_s"] < search["before_s"]
    for other in ("scan", "single", "mbs", "areas"):
        try:
            theirs = solve(fld, params, other).makespan_s
        except InfeasibleError:
            continue
        assert ours.makespan_s <= theirs + 1e-6, (other, ours.makespan_s, theirs)


@pytest.fixture
def no_cap(monkeypatch: pytest.MonkeyPatch) -> None:
    """The default budget without its CPU-time cap (a slow machine would end the search early)."""
    monkeypatch.setattr(ours_module, "DEFAULT_CAP_S", 1e9)


@pytest.mark.usefixtures("no_cap")
def test_the_same_seed_gives_the_same_plan() -> None:
    """Twice the same field (400x350 m, 6 obstacle cells, one base, 5 drones): the same waypoints
    (the default budget counts move evaluations, not seconds)."""
    params = PlanParams(flight_model="paper", drones=5)
    fld = _with_bases(rect_field(length_m=400, width_m=350, origin_lat_deg=37.61, origin_lon_deg=126.99,
                                 obstacles=6, seed=1), (Side.SOUTH,), params)  # fmt: skip
    a, b = solve(fld, params, "ours"), solve(fld, params, "ours")
    assert "local search" in str(a.notes["tour"])
    assert [[(w.x_m, w.y_m, w.covers) for w in d.waypoints] for d in a.drones] == [
        [(w.x_m, w.y_m, w.covers) for w in d.waypoints] for d in b.drones
    ]


def test_a_busy_machine_gets_the_same_plan(monkeypatch: pytest.MonkeyPatch) -> None:
    """The default budget's cap counts this process's CPU seconds: with a wall clock that races (each reading
    10 s after the last, as on a machine busy with other work), the same field (600x600 m, 10 obstacle cells,
    one base, 8 drones: the search shortens it by about 10 %) gives the same waypoints. The suite plans without
    the caps (conftest); here one of 30 s, which the search's CPU seconds never reach and the racing clock would
    after three readings."""
    monkeypatch.setattr(ours_module, "DEFAULT_CAP_S", 30.0)
    params = PlanParams(flight_model="paper")
    fld = _with_bases(rect_field(length_m=600, width_m=600, origin_lat_deg=37.61, origin_lon_deg=126.99,
                                 obstacles=10, seed=1), (Side.SOUTH,), params)  # fmt: skip
    calm = solve(fld, params, "ours")
    real, readings = time.perf_counter, itertools.count()
    monkeypatch.setattr(time, "perf_counter", lambda: real() + 10.0 * next(readings))
    busy = solve(fld, params, "ours")
    assert "local search" in str(busy.notes["tour"])
    assert [[(w.x_m, w.y_m, w.covers) for w in d.waypoints] for d in busy.drones] == [
        [(w.x_m, w.y_m, w.covers) for w in d.waypoints] for d in calm.drones
    ]


@pytest.mark.usefixtures("no_cap")
def test_the_search_pays_on_a_paper_field() -> None:
    """600x600 m, 10 obstacle cells, one base below the south edge, 8 drones: at least 5 % shorter than
    ours without the search (measured: 9.7 %), and within 15 % of the bound."""
    params = PlanParams(flight_model="paper")
    fld = _with_bases(rect_field(length_m=600, width_m=600, origin_lat_deg=37.61, origin_lon_deg=126.99,
                                 obstacles=10, seed=1), (Side.SOUTH,), params)  # fmt: skip
    ours, plain = solve(fld, params, "ours"), solve(fld, params, "ours", NO_SEARCH)
    assert ours.makespan_s < 0.95 * plain.makespan_s
    assert ours.makespan_s < 1.15 * _bound(ours)


def test_the_moves_keep_the_bookkeeping_exact() -> None:
    """After descents and rounds of ruin and recreate from a petal start, every cell is in one sortie
    once, each sortie's running time equals its recomputed time, and the tables' legs are the grid's
    (a leg through a grown no-fly zone is a detour at least as long as the straight line)."""
    params = PlanParams(drones=5, flight_model="paper")
    fld = rect_field(length_m=500, width_m=450, origin_lat_deg=37.61, origin_lon_deg=126.99, obstacles=12, seed=7)
    ctx = context(localize(fld), params)
    block = blockers(ctx.nofly, ctx.grid.radius_m / 2)
    stations = edge_stations(ctx, _maker(block))
    cells = ctx.grid.free_flats().tolist()
    prob = build_problem(ctx, stations, block, cells)
    assert prob is not None
    start = split_order(prob, petal_orders(prob, stations)[0], params.drones)
    assert start is not None
    s = Search(prob, start, seed=3)
    budget = Budget(deadline=math.inf, work=10**9)
    s.descend(budget)
    for _ in range(30):
        s.ruin_recreate(12)
        s.descend(budget)
    flat = sorted(c for r in s.routes for c in r)
    assert flat == list(range(len(cells)))
    for r, route in enumerate(s.routes):
        assert s.fly[r] == pytest.approx(_fly(prob, route), abs=1e-6)
        assert [s.pos[c] for c in route] == list(range(len(route))) and all(s.rid[c] == r for c in route)
    d = ctx.grid.cell_m
    for route in s.routes:
        for a, b in itertools.pairwise(route):
            straight = math.dist(prob.xy[a], prob.xy[b])
            assert prob.w[a][b] >= straight / params.speed_m_s - 1e-9 and straight >= d - 1e-6


def test_a_leg_the_tables_call_straight_stays_in_the_area() -> None:
    """On an L-shaped area every leg build_problem marks clear (flown straight by the rebuild) stays inside the
    containment, and a near leg across the notch is a detour at least as long as the straight line; some near
    legs there do cross the notch, so the check is not empty. (It once counted only the no-fly zones: the
    search's straight legs left the area, the rebuild's check threw the whole search away, and the example
    field's 8 drones at heading 0 kept the tour split's 263.8 s.)"""
    area = Polygon([(0, 0), (400, 0), (400, 150), (150, 150), (150, 400), (0, 400)])
    fld = _field(area, [], [(-30.0, -30.0)])
    params = PlanParams(drones=3, flight_model="paper")
    ctx = context(localize(fld), params)
    g = ctx.grid
    assert g.flight is not None
    stations = edge_stations(ctx, _maker(None))
    cells = g.free_flats().tolist()
    prob = build_problem(ctx, stations, None, cells)
    assert prob is not None
    k = len(cells)
    crossing = 0
    for key in prob.checked:
        a, b = divmod(key, k)
        if a >= b:
            continue
        inside = g.flight.covers_leg(tuple(prob.xy[a]), tuple(prob.xy[b]))
        if key in prob.clear:
            assert inside, (prob.xy[a], prob.xy[b])
        elif not inside:
            crossing += 1
            assert prob.w[a][b] >= math.dist(prob.xy[a], prob.xy[b]) / params.speed_m_s - 1e-9
    assert crossing > 0


@pytest.mark.usefixtures("no_cap")
def test_the_search_keeps_its_plan_on_the_example_field_north_up() -> None:
    """ours on the example field (8 drones, px4 model, heading 0): the local search's plan is kept (its legs
    stay in the area) and lands at least 5 % before the tour split's."""
    fld = load_field(EXAMPLE_FIELD)
    plan = solve(fld, PlanParams(drones=8, flight_model="px4", reserve_pct=20.0, heading_deg=0.0), "ours")
    found = plan.notes["local_search"]
    assert isinstance(found, dict)
    assert plan.makespan_s <= 0.95 * found["before_s"]
    assert all(_legs_inside(plan, d) for d in plan.drones)


def _legs_inside(plan: Plan, route: object) -> bool:
    """Every leg between two waypoints of ``route`` stays in the plan's containment."""
    assert plan.grid.flight is not None
    pts = [(w.x_m, w.y_m) for w in route.waypoints]  # type: ignore[attr-defined]
    return all(plan.grid.flight.covers_leg(a, b) for a, b in itertools.pairwise(pts))


@pytest.mark.parametrize("model", ["ardupilot", "px4"])
def test_real_flight_models_plan_shorter_and_pass_the_check(model: str, tmp_path: Path) -> None:
    """Under ArduPilot's and PX4's models (stops, S-curves, climb, landing, 20 % reserve) the search
    times sorties with the model: the written plan passes `uavmission check` (coverage, no-fly,
    energy, separation) and its unscheduled makespan is below ours without the search."""
    args = ["plan", "--rect", "400x350", "--origin", "37.61,126.99", "--obstacles", "6", "--seed", "2",
            "--boundary-margin", "50",
            "--drones", "4", "--flight-model", model]  # fmt: skip
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert main([*args, "--time-limit", "0", "--out", str(tmp_path / "b")]) == 0
    assert check_folder(tmp_path / "a").ok
    a = json.loads((tmp_path / "a" / "plan.json").read_text())
    b = json.loads((tmp_path / "b" / "plan.json").read_text())
    search = a["notes"]["local_search"]
    assert search["after_s"] < search["before_s"] and "local_search" not in b["notes"]
    assert a["notes"]["schedule"]["unscheduled_makespan_s"] < b["notes"]["schedule"]["unscheduled_makespan_s"]


def test_a_time_limit_of_zero_is_ours_without_search_and_a_bad_one_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--time-limit 0 plans without the search; a negative or infinite limit is one line, exit 2, no folder."""
    for bad in ("-1", "inf"):
        assert main(["plan", "--rect", "300x300", "--origin", "37.61,126.99", "--time-limit", bad,
                     "--out", str(tmp_path / bad)]) == 2  # fmt: skip
        err = capsys.readouterr().err
        assert "--time-limit" in err and len(err.strip().splitlines()) == 1 and not (tmp_path / bad).exists()
    params = PlanParams(flight_model="paper", drones=3)
    fld = rect_field(length_m=300, width_m=300, origin_lat_deg=37.61, origin_lon_deg=126.99, obstacles=3, seed=5)
    plain = solve(fld, params, "ours", NO_SEARCH)
    assert "local_search" not in plain.notes and "local search" not in str(plain.notes["tour"])


def test_sparse_tables_time_every_leg_as_the_dense_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fields above DENSE_MAX cells get a sparse table (near legs up front, the rest on first use): on
    one field, every leg and base leg is timed as in the dense table, the nearest cells are the same
    (within 2.3 sides), and a plan searched with it is valid and no worse than ours without search."""
    params = PlanParams(drones=6, flight_model="paper")
    fld = rect_field(length_m=500, width_m=450, origin_lat_deg=37.61, origin_lon_deg=126.99, obstacles=12, seed=7)
    ctx = context(localize(fld), params)
    block = blockers(ctx.nofly, ctx.grid.radius_m / 2)
    stations = edge_stations(ctx, _maker(block))
    cells = ctx.grid.free_flats().tolist()
    dense = build_problem(ctx, stations, block, cells)
    monkeypatch.setattr(improve_module, "DENSE_MAX", 10)
    sparse = build_problem(ctx, stations, block, cells)
    assert dense is not None and sparse is not None and sparse.w_np is None and dense.w_np is not None
    k = len(cells)
    for a in [*range(k), -1]:
        for b in [*range(k), -1]:
            if a != b:
                assert sparse.w[a][b] == pytest.approx(dense.w[a][b], abs=1e-9), (a, b)
    for a in range(k):  # the same distances (ties may come in another order)
        mine = sorted(math.dist(sparse.xy[a], sparse.xy[b]) for b in sparse.neighbours[a])
        theirs = sorted(math.dist(dense.xy[a], dense.xy[b]) for b in dense.neighbours[a])[: len(mine)]
        assert mine == pytest.approx(theirs) and all(d <= 2.3 * ctx.grid.cell_m + 1e-6 for d in mine)
    plan = solve(fld, params, "ours")
    check_plan(plan)
    assert plan.makespan_s <= solve(fld, params, "ours", NO_SEARCH).makespan_s + 1e-6
