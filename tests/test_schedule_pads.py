"""Which drone gets which pad (schedule/pads.py), and the schedule keeping the pad choice that lands first."""

from __future__ import annotations

import math
import tempfile
from itertools import permutations
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import uavmission.schedule as schedule_package
from conftest import EXAMPLE_FIELD
from uavmission.check import check_folder
from uavmission.export import write_outputs
from uavmission.field import load_field
from uavmission.flight import Timeline
from uavmission.pad_lattice import pad_spacing_m
from uavmission.params import PlanParams
from uavmission.plan import Plan
from uavmission.schedule import Slot, schedule, with_waits
from uavmission.schedule import pads as pads_module
from uavmission.schedule.pads import (
    assign_pads,
    bottleneck_matching,
    leg_costs_m,
    min_sum_matching,
    pad_choices,
    pad_sites,
)
from uavmission.schedule.stagger import stagger
from uavmission.schedule.tracks import route_timeline
from uavmission.solve import solve

_matrices = st.integers(1, 5).flatmap(
    lambda n: st.integers(n, n + 2).flatmap(
        lambda m: st.lists(st.lists(st.integers(0, 6), min_size=m, max_size=m), min_size=n, max_size=n)
    )
)


def _all_matchings(n: int, m: int) -> list[tuple[int, ...]]:
    return list(permutations(range(m), n))


@given(_matrices)
def test_the_least_sum_matching_is_the_brute_force_one(rows: list[list[int]]) -> None:
    """min_sum_matching gives each row a distinct column, of the least total cost of all matchings (ties in
    integer costs included)."""
    cost = np.asarray(rows, dtype=np.float64)
    n, m = cost.shape
    cols = min_sum_matching(cost)
    assert len(set(cols)) == n and all(0 <= k < m for k in cols)
    least = min(sum(cost[i, p[i]] for i in range(n)) for p in _all_matchings(n, m))
    assert sum(cost[i, k] for i, k in enumerate(cols)) == pytest.approx(least)


@given(_matrices, st.integers(0, 99))
def test_the_bottleneck_matching_is_the_brute_force_one(rows: list[list[int]], seed: int) -> None:
    """bottleneck_matching: no matching has a smaller largest ``slow``, and none with that largest one a smaller
    total cost."""
    cost = np.asarray(rows, dtype=np.float64)
    n, m = cost.shape
    slow = np.random.default_rng(seed).integers(0, 4, size=(n, m)).astype(np.float64)
    cols = bottleneck_matching(cost, slow)
    assert len(set(cols)) == n
    worst = min(max(slow[i, p[i]] for i in range(n)) for p in _all_matchings(n, m))
    assert max(slow[i, k] for i, k in enumerate(cols)) == worst
    least = min(
        sum(cost[i, p[i]] for i in range(n))
        for p in _all_matchings(n, m)
        if max(slow[i, p[i]] for i in range(n)) == worst
    )
    assert sum(cost[i, k] for i, k in enumerate(cols)) == pytest.approx(least)


def _mbs_plan(drones: int) -> Plan:
    """The example field planned by mbs (deterministic): three drones share a base, where a greedy matching,
    cheapest pair first, gave 211.6 m of legs and the least is 197.9 m (4 drones)."""
    params = PlanParams(drones=drones, flight_model="px4", reserve_pct=20.0)
    return solve(load_field(EXAMPLE_FIELD), params, "mbs")


@pytest.mark.parametrize("drones", [4, 8])
def test_every_base_matches_its_pads_with_the_least_leg_length(drones: int) -> None:
    """At every base, the pads assign_pads gives its drones add the least total length of take-off and landing
    legs of any matching of those drones to those pads (brute force), each drone its own pad."""
    plan = _mbs_plan(drones)
    spacing = pad_spacing_m(plan.params.separation_m)
    pads = assign_pads(plan, spacing)
    for name, site in pad_sites(plan, spacing).items():
        users, cost = leg_costs_m(plan, name, site)
        got = [site.pads.index(pads[u][name]) for u in users]
        assert len(set(got)) == len(users)
        least = min(sum(cost[i, p[i]] for i in range(len(users))) for p in _all_matchings(len(users), len(site.pads)))
        assert sum(cost[i, k] for i, k in enumerate(got)) == pytest.approx(least), name


def test_the_schedule_keeps_the_pad_choice_that_lands_first(monkeypatch: pytest.MonkeyPatch) -> None:
    """schedule() lands the fleet as early as the best of its pad choices scheduled alone (several are tried
    on this small fleet), its note counts the chosen pads' legs, and `check` passes the folder it writes."""
    plan = _mbs_plan(4)
    choices = pad_choices(plan, pad_spacing_m(plan.params.separation_m))
    assert len(choices) > 1
    chosen = schedule(plan)
    alone = []
    for pads in choices:
        monkeypatch.setattr(schedule_package, "pad_choices", lambda plan, spacing_m, pads=pads: [pads])
        alone.append(schedule(plan).makespan_s)
    assert len({round(a, 6) for a in alone}) > 1  # the choices differ here, so the one kept matters
    assert chosen.makespan_s == pytest.approx(min(alone))
    with tempfile.TemporaryDirectory() as tmp:
        write_outputs(chosen, Path(tmp) / "m")
        rep = check_folder(Path(tmp) / "m")
    assert rep.ok, rep.failures


def test_an_order_that_cannot_land_before_the_give_up_time_is_abandoned() -> None:
    """stagger(give_up_s=...) returns the same slots as without it when the fleet lands earlier, and None when
    it cannot land before it (so a pad choice that cannot beat the best so far costs no full schedule)."""
    plan = _mbs_plan(8)
    p = plan.params
    routes = pads_module.with_pads(plan, pad_spacing_m(p.separation_m))

    def timeline_of(k: int, waits: tuple[float, ...], layer: int) -> Timeline:
        return route_timeline(with_waits(routes[k], waits), p)

    def run(give_up_s: float = math.inf) -> list[Slot] | None:
        return stagger(
            [len(r.waypoints) for r in routes], timeline_of, drones=[r.drone for r in routes],
            horizontal_m=p.separation_m, vertical_m=p.vertical_separation_m, give_up_s=give_up_s,
        )  # fmt: skip

    free = run()
    assert free is not None
    land = max(s.takeoff_s + timeline_of(k, s.waits_s, 0).total_s for k, s in enumerate(free))
    assert run(land + 1.0) == free
    assert run(land) is None
