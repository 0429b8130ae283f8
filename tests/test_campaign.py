"""The campaign search (planners/campaign.py): on random multi-sortie instances never worse than the
campaign it starts from, every sortie within the battery less reserve and the schedule's margin, every
free cell covered once, sorties from and to their drone's base, consistent loads, deterministic."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmission.assign import spare_pct
from uavmission.check import check_folder
from uavmission.errors import ParameterError
from uavmission.export import write_outputs
from uavmission.field import localize, rect_field
from uavmission.pad_lattice import pad_spacing_m
from uavmission.params import PlanParams
from uavmission.plan import Plan
from uavmission.planners import PlannerOptions
from uavmission.planners import campaign as campaign_module
from uavmission.planners.base import context
from uavmission.planners.campaign import CampaignSearch
from uavmission.planners.campaign_tours import tour_starts
from uavmission.planners.candidates import edge_stations
from uavmission.planners.improve import Budget, Problem, build_problem
from uavmission.planners.ours import _maker
from uavmission.planners.sweep import Layout, campaign_starts
from uavmission.schedule import schedule
from uavmission.schedule.pads import pad_sites
from uavmission.search import Station
from uavmission.smooth import blockers
from uavmission.solve import solve

NO_SEARCH = PlannerOptions(time_limit_s=0)


@pytest.fixture(autouse=True)
def uncapped() -> Iterator[None]:
    """The campaign budget without its wall-clock cap: the same input gives the same plan on a busy machine."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(campaign_module, "CAMPAIGN_CAP_S", (1e9, 1e9))
        yield


def _field(size: tuple[float, float], obstacles: int, seed: int) -> object:
    return rect_field(length_m=size[0], width_m=size[1], origin_lat_deg=52.0, origin_lon_deg=5.0,
                      obstacles=obstacles, seed=seed, cell_m=50.0)  # fmt: skip


def _search_problem(f: object, p: PlanParams, pick: Any = None) -> tuple[Problem, list[Station]]:
    """The campaign search's problem on ``f``: every free cell, the edge-centre stations (or ``pick(stations,
    cells)`` of them), the battery less the schedule's spare; and those stations."""
    ctx = context(localize(f), p)
    g = ctx.grid
    block = blockers(ctx.nofly, g.radius_m / 2)
    stations = edge_stations(ctx, _maker(block))
    cells = g.free_flats().tolist()
    homes = stations if pick is None else pick(stations, cells)
    prob = build_problem(ctx, homes, block, cells)
    assert prob is not None
    prob.usable_pct = p.usable_pct - spare_pct(p)
    return prob, homes


def _pad_spare_pct(plan: Plan, p: PlanParams) -> float:
    """The battery the legs to the farthest pad the schedule lays at ``plan``'s bases take (pads.pad_sites):
    the least a sortie must leave for the schedule."""
    sites = pad_sites(plan, pad_spacing_m(p.separation_m)).values()
    reach = max(math.hypot(x - s.base.x_m, y - s.base.y_m) for s in sites for x, y in s.pads)
    return spare_pct(p, reach_m=reach, wait_s=0.0)


def _check_campaign(plan: Plan, p: PlanParams) -> None:
    """Coverage once, each sortie within the battery less reserve and the legs to its pads, and still within
    the battery less reserve as the fleet schedule flies it; chained sorties with swaps."""
    cells = [c for d in plan.drones for c in d.cells]
    assert len(cells) == len(set(cells)) == plan.counts.free - plan.counts.unreachable
    limit = p.usable_pct - _pad_spare_pct(plan, p)
    assert max(d.metrics.energy_pct for d in plan.drones) <= limit + 1e-6
    assert max(d.metrics.energy_pct for d in schedule(plan).drones) <= p.usable_pct + 1e-6
    assert plan.fleet <= p.drones
    for v in {d.drone for d in plan.drones}:
        mine = plan.sorties_of(v)
        assert [d.sortie for d in mine] == list(range(1, len(mine) + 1)) and all(d.sorties == len(mine) for d in mine)
        for a, b in itertools.pairwise(mine):
            assert b.start.name == a.end.name and b.takeoff_s >= a.land_s + p.swap_s - 1e-9


@settings(max_examples=12)
@given(
    size=st.sampled_from([(400.0, 300.0), (500.0, 500.0), (700.0, 400.0)]),
    drones=st.integers(1, 4),
    battery=st.sampled_from([25.0, 40.0, 60.0]),
    swap_s=st.sampled_from([0.0, 120.0]),
    model=st.sampled_from(["paper", "ardupilot"]),
    obstacles=st.integers(0, 4),
    seed=st.integers(0, 3),
)
def test_the_search_is_never_worse_than_its_start_and_keeps_every_sortie_within_battery(
    tmp_path_factory: pytest.TempPathFactory,
    size: tuple[float, float],
    drones: int,
    battery: float,
    swap_s: float,
    model: str,
    obstacles: int,
    seed: int,
) -> None:
    """On random fields too big for one battery per drone, ours with the campaign search covers every free
    cell once, every sortie within battery less reserve and the schedule's margin, each drone's sorties
    chained with the swap, lands no later than ours without the search (the campaign it starts from), and
    its scheduled folder passes ``uavmission check`` (coverage, no-fly, energy per sortie, swap order)."""
    f = _field(size, obstacles, seed)
    p = PlanParams(drones=drones, battery_pct=battery, swap_s=swap_s, max_sorties=0, flight_model=model,
                   reserve_pct=0.0 if model == "paper" else 10.0)  # fmt: skip
    start = solve(f, p, "ours", NO_SEARCH)
    plan = solve(f, p, "ours")
    _check_campaign(plan, p)
    assert plan.makespan_s <= start.makespan_s + 1e-6
    if any(d.sorties > 1 for d in start.drones) and "campaign_search" in plan.notes:
        assert plan.makespan_s < start.makespan_s
    out = tmp_path_factory.mktemp("campaign") / "m"
    write_outputs(schedule(plan), out, firmware="ardupilot")
    assert check_folder(out).ok


def test_the_search_shortens_a_real_campaign_and_its_folder_passes_the_checker(tmp_path: Path) -> None:
    """A 1 x 1 km square with 4 drones at 50 % battery (several sorties each): the search lands at least 5 %
    sooner than the campaign it starts from, and the written folder passes ``uavmission check``."""
    f = _field((1000.0, 1000.0), 6, 0)
    p = PlanParams(drones=4, battery_pct=50.0, max_sorties=0)
    start = solve(f, p, "ours", NO_SEARCH)
    plan = solve(f, p, "ours")
    assert max(d.sorties for d in start.drones) > 1
    _check_campaign(plan, p)
    assert "campaign search" in plan.notes["tour"]
    assert plan.makespan_s <= 0.95 * start.makespan_s, (plan.makespan_s, start.makespan_s)
    write_outputs(schedule(plan), tmp_path / "m", firmware="ardupilot")
    assert check_folder(tmp_path / "m").ok


def test_drones_sharing_a_base_leave_battery_for_the_legs_to_their_pads() -> None:
    """8 drones from the four edge bases (two share each) on a 800 m square, several full sorties each: the
    search leaves each sortie the battery the legs to the farthest pad of its base take (the schedule gives a
    base as many pads as drones use it), so the scheduled sorties, flown from and to the pads, keep the
    battery less reserve (a search leaving no room for the pads goes over: 30.3 % of 30 %)."""
    f = _field((800.0, 800.0), 4, 0)
    p = PlanParams(drones=8, battery_pct=40.0, max_sorties=0, flight_model="ardupilot", reserve_pct=10.0)
    plan = solve(f, p, "ours")
    assert "campaign_search" in plan.notes and max(d.sorties for d in plan.drones) > 1
    assert _pad_spare_pct(plan, p) > 0.0  # some base has two drones: a pad away from the base
    _check_campaign(plan, p)


def test_wait_room_keeps_battery_for_the_schedules_waits() -> None:
    """``wait_room_s`` (``--wait-room-s``): the campaign's sorties then also keep the battery 10 s of waiting takes
    (the limit below), where by default they fill it up to the pads' legs: on the same field some default
    sortie goes past that limit; a negative room is refused naming the parameter."""
    f = _field((800.0, 800.0), 4, 0)
    p = PlanParams(drones=8, battery_pct=40.0, max_sorties=0, flight_model="ardupilot", reserve_pct=10.0)
    roomy = replace(p, wait_room_s=10.0)
    full, kept = solve(f, p, "ours"), solve(f, roomy, "ours")
    assert "campaign_search" in full.notes and "campaign_search" in kept.notes
    limit = p.usable_pct - spare_pct(p, reach_m=0.0, wait_s=10.0) - _pad_spare_pct(kept, p)
    assert max(d.metrics.energy_pct for d in kept.drones) <= limit + 1e-6
    assert max(d.metrics.energy_pct for d in full.drones) > limit
    _check_campaign(kept, roomy)
    with pytest.raises(ParameterError, match="wait_room_s"):
        replace(p, wait_room_s=-1.0)


def test_a_campaign_plan_is_the_same_every_time() -> None:
    """Deterministic for a seed: two plans of one campaign (ArduCopter, 4 drones) have the same sorties."""
    f = _field((1000.0, 1000.0), 4, 1)
    p = PlanParams(drones=4, battery_pct=50.0, max_sorties=0, flight_model="ardupilot", reserve_pct=10.0)
    a, b = (solve(f, p, "ours") for _ in range(2))
    assert "campaign_search" in a.notes
    assert [(d.drone, d.sortie, d.cells) for d in a.drones] == [(d.drone, d.sortie, d.cells) for d in b.drones]


@pytest.mark.parametrize("model", ["paper", "ardupilot"])
def test_loads_and_ends_stay_consistent_through_the_search(model: str) -> None:
    """After descents and rounds of ruin and recreate, each drone's load is the sum of its sorties' times plus
    the swaps between them (recomputed from the routes), every sortie starts and ends at cells nearest its
    drone's base, every cell is in exactly one sortie, and the descent did not raise the makespan."""
    f = _field((800.0, 600.0), 4, 1)
    p = PlanParams(drones=4, battery_pct=40.0, max_sorties=0, flight_model=model,
                   reserve_pct=0.0 if model == "paper" else 10.0)  # fmt: skip
    prob, homes = _search_problem(f, p)
    got = campaign_starts(prob, homes, p.drones, p.swap_s, 0)
    assert got is not None
    layout, starts = got
    s = CampaignSearch(prob, starts[0], 0, layout)
    first = s.key()
    s.descend(Budget(deadline=math.inf, work=5000))
    assert s.key()[0] <= first[0] + 1e-6
    for _ in range(20):
        s.ruin_recreate(10)
        s.descend(Budget(deadline=math.inf, work=10**6), final_pass=False)
    assert sorted(c for r in s.routes for c in r) == list(range(len(prob.cells)))
    for d in range(len(layout.home)):
        busy = [q for q in layout.slots(d) if s.routes[q]]
        want = sum(s.t[q] for q in busy) + p.swap_s * max(0, len(busy) - 1)
        assert s.load[d] == pytest.approx(want, abs=1e-6)
        for q in busy:
            r = s.routes[q]
            assert prob.base_of[r[0]] == prob.base_of[r[-1]] == layout.home[d]


def test_a_layout_keeps_a_drones_sorties_together() -> None:
    """Layout.slots lists each drone's sortie slots in flying order."""
    lay = Layout(drone_of=(0, 0, 1, 1, 1), home=(0, 1), swap_s=120.0)
    assert lay.slots(0) == [0, 1] and lay.slots(1) == [2, 3, 4]


@pytest.mark.parametrize("limit", ["max_sorties", "batteries"])
def test_the_search_keeps_the_sortie_limits(limit: str) -> None:
    """With --max-sorties (each drone's) or --batteries (in all) at what the campaign without the search
    needs, the searched campaign stays within them (and still passes the campaign checks)."""
    f = _field((1000.0, 1000.0), 6, 0)
    free = PlanParams(drones=4, battery_pct=50.0, max_sorties=0)
    start = solve(f, free, "ours", NO_SEARCH)
    most = max(d.sorties for d in start.drones)
    p = PlanParams(drones=4, battery_pct=50.0, max_sorties=most if limit == "max_sorties" else 0,
                   batteries=len(start.drones) if limit == "batteries" else 0)  # fmt: skip
    plan = solve(f, p, "ours")
    _check_campaign(plan, p)
    assert "campaign search" in plan.notes["tour"]
    if limit == "max_sorties":
        assert max(d.sorties for d in plan.drones) <= most
    else:
        assert len(plan.drones) <= len(start.drones)


@pytest.mark.parametrize(
    ("size_m", "drones", "battery", "model"),
    [(1000.0, 1, 40.0, "paper"), (1500.0, 2, 40.0, "paper"), (1000.0, 1, 45.0, "ardupilot")],
)
def test_fewer_drones_than_bases_tour_the_bases_and_get_the_search(
    tmp_path: Path, size_m: float, drones: int, battery: float, model: str
) -> None:
    """With fewer drones than the four edge bases and some cell out of range from every choice of one home
    base per drone (the sweep from those homes does not fit the battery), the campaign search still runs:
    a drone flies sorties from two or more bases (a transfer sortie takes off at one and lands at the next),
    every free cell is covered once, every sortie keeps the battery less reserve and margin, each sortie
    takes off where its drone's previous one landed, the plan lands sooner than ours without the search and
    its folder passes ``uavmission check``."""
    f = _field((size_m, size_m), 4, 0)
    p = PlanParams(drones=drones, battery_pct=battery, max_sorties=0, flight_model=model,
                   reserve_pct=0.0 if model == "paper" else 10.0)  # fmt: skip
    prob, homes = _search_problem(
        f, p, pick=lambda stations, cells: campaign_module._home_stations(stations, cells, drones)
    )
    assert campaign_starts(prob, homes, drones, p.swap_s, 0) is None  # one home per drone leaves a cell out
    start = solve(f, p, "ours", NO_SEARCH)
    plan = solve(f, p, "ours")
    assert "campaign_search" in plan.notes
    _check_campaign(plan, p)
    assert plan.makespan_s < start.makespan_s
    assert any(len({d.start.name for d in plan.sorties_of(v)}) > 1 for v in {d.drone for d in plan.drones})
    write_outputs(schedule(plan), tmp_path / "m", firmware="ardupilot")
    assert check_folder(tmp_path / "m").ok


def test_a_transfer_sortie_is_never_emptied() -> None:
    """A layout's transfer slot (taking off at one base, landing at another) makes the search's key infinite
    when it is empty (the drone would take off where it did not land), and ``_ends_ok`` refuses to empty it."""
    f = _field((1000.0, 1000.0), 4, 0)
    p = PlanParams(drones=1, battery_pct=40.0, max_sorties=0)
    prob, stations = _search_problem(f, p)
    got = tour_starts(prob, stations, 1, p.swap_s, 0)
    assert got is not None
    layout, starts = got
    s = CampaignSearch(prob, starts[0], 0, layout)
    moves = [q for q in range(len(starts[0])) if layout.bases(q)[0] != layout.bases(q)[1]]
    assert len(moves) == len(set(prob.base_of)) - 1 and math.isfinite(s.key()[0])
    assert not s._ends_ok(moves[0], [])
    s.routes[moves[0]] = []
    assert s.key()[0] == math.inf


def test_a_tour_keeps_the_sortie_limit() -> None:
    """With ``--max-sorties`` a tour's layout has no empty slots beyond the limit (the search cannot open
    a battery past it): at the count the unlimited tour flies it has exactly that many slots, one fewer
    and there is no tour start."""
    f = _field((1000.0, 1000.0), 4, 0)
    p = PlanParams(drones=1, battery_pct=40.0, max_sorties=0)
    prob, stations = _search_problem(f, p)
    got = tour_starts(prob, stations, 1, p.swap_s, 0)
    assert got is not None
    flown = sum(1 for r in got[1][0] if r)
    assert len(got[0].slots(0)) > flown  # unlimited: empty slots for new batteries
    limited = tour_starts(prob, stations, 1, p.swap_s, flown)
    assert limited is not None and len(limited[0].slots(0)) == flown
    assert tour_starts(prob, stations, 1, p.swap_s, flown - 1) is None
