"""``--heading auto``: a few candidate headings, the planner's smallest makespan, never worse than north-up."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import EXAMPLE_FIELD, PENNOVATION_FIELD
from test_boundary import _field, fields
from uavmission import check_fork, heading
from uavmission.errors import UavMissionError
from uavmission.field import auto_heading_deg, load_field, rect_field
from uavmission.heading import MAX_CANDIDATES, SAME_DEG, best_heading, candidate_headings
from uavmission.params import PlanParams
from uavmission.schedule import schedule
from uavmission.solve import solve


def test_candidates_start_north_up_and_are_few_and_distinct() -> None:
    """0 comes first, then the long side and + 90; at most MAX_CANDIDATES, no two within SAME_DEG (mod 180)."""
    fld = load_field(EXAMPLE_FIELD)
    got = candidate_headings(fld)
    assert got[0] == 0.0 and len(got) <= MAX_CANDIDATES
    assert got[1] == pytest.approx(auto_heading_deg(fld), abs=1e-3)
    assert got[2] == pytest.approx((auto_heading_deg(fld) + 90) % 180, abs=1e-3)
    for k, a in enumerate(got):
        for b in got[k + 1 :]:
            d = abs(a - b) % 180
            assert min(d, 180 - d) >= SAME_DEG
    rect = rect_field(length_m=400, width_m=200, origin_lat_deg=10.0, origin_lon_deg=10.0)
    assert sorted(candidate_headings(rect)) == pytest.approx([0.0, 90.0], abs=1e-3)


@pytest.mark.usefixtures("no_search_cap")  # ours plans north-up twice: the same plan, also on a busy machine
@pytest.mark.parametrize(("path", "radius"), [(EXAMPLE_FIELD, 25.0), (PENNOVATION_FIELD, 10.0)])
@pytest.mark.parametrize("algorithm", ["ours", "mbs"])
def test_auto_is_never_worse_than_north_up_on_the_real_fields(path: object, radius: float, algorithm: str) -> None:
    """The chosen heading's makespan is the smallest of the candidates' and <= the plan at heading 0, which it
    reproduces exactly; plan.notes names the choice."""
    fld = load_field(path)  # type: ignore[arg-type]
    params = PlanParams(radius_m=radius)
    plan, tried = best_heading(fld, params, algorithm)
    north = solve(fld, replace(params, heading_deg=0.0), algorithm)
    assert tried["0"] == pytest.approx(north.makespan_s, abs=1e-3)
    assert plan.makespan_s <= north.makespan_s + 1e-9
    assert plan.makespan_s == pytest.approx(min(v for v in tried.values() if v is not None), abs=1e-3)
    assert plan.notes["heading"]["chosen_deg"] == plan.params.heading_deg == plan.local.frame.heading_deg


@settings(max_examples=15)
@given(geom=fields(), algorithm=st.sampled_from(["ours", "single"]))
def test_auto_is_never_worse_than_north_up_on_random_fields(geom: object, algorithm: str) -> None:
    """On random fields with no-fly zones, auto's makespan <= heading 0's whenever heading 0 plans."""
    fld = _field(*geom)  # type: ignore[misc]
    params = PlanParams(radius_m=25.0, drones=6, allow_partial=True)
    try:
        north = solve(fld, params, algorithm)
    except UavMissionError:
        return
    plan, _ = best_heading(fld, params, algorithm)
    assert plan.makespan_s <= north.makespan_s + 1e-9


def test_with_the_schedule_auto_keeps_the_heading_that_lands_first() -> None:
    """With the fleet schedule, the planned winner and north-up are both scheduled and the earlier landing is
    kept (on the 100 x 60 m golden field the 90° grid plans shorter; whichever schedules shorter is chosen)."""
    fld = rect_field(length_m=100, width_m=60, origin_lat_deg=37.61, origin_lon_deg=126.99, obstacles=2, seed=1,
                     cell_m=20.0)  # fmt: skip
    params = PlanParams(radius_m=10.0, drones=2, flight_model="px4", reserve_pct=20.0)
    plan, tried = best_heading(fld, params, "mbs", finish=schedule)
    north = schedule(solve(fld, replace(params, heading_deg=0.0), "mbs"))
    east = schedule(solve(fld, replace(params, heading_deg=90.0), "mbs"))
    assert tried["90"] is not None and tried["90"] < tried["0"]  # planned, 90° wins
    winner = min((north, east), key=lambda p: p.makespan_s)
    assert plan.makespan_s == pytest.approx(winner.makespan_s)
    assert plan.params.heading_deg == winner.params.heading_deg
    assert set(plan.notes["heading"]["scheduled_makespan_s"]) == {"0", "90"}


@pytest.mark.usefixtures("no_search_cap")  # the same plans in either process, also on a busy machine
def test_candidates_planned_by_a_child_are_the_plans_of_each_heading(monkeypatch: pytest.MonkeyPatch) -> None:
    """With fork, every other candidate is planned (and north-up scheduled) by a forked child, and a child was
    really forked: every candidate's makespan is that of its own plan made here, and the chosen plan is the
    schedule of the plan at the chosen heading, waypoints, pads and take-off times alike."""
    fld = load_field(EXAMPLE_FIELD)
    params = PlanParams(drones=4, flight_model="px4", reserve_pct=20.0)
    forks: list[int | None] = []

    class Counted(check_fork.Forked):  # type: ignore[type-arg]
        def __init__(self, work: Any) -> None:
            super().__init__(work)
            forks.append(self.pid)

    monkeypatch.setattr(heading, "Forked", Counted)
    plan, tried = best_heading(fld, params, "ours", finish=schedule)
    assert len(forks) == 2 and all(pid is not None for pid in forks)  # the candidates' and the schedules' child
    each = {h: solve(fld, replace(params, heading_deg=h), "ours") for h in candidate_headings(fld)}
    assert len(each) >= 3
    assert tried == {f"{h:g}": round(p.makespan_s, 3) for h, p in each.items()}
    chosen = schedule(each[plan.params.heading_deg])
    assert plan.makespan_s == chosen.makespan_s
    assert plan.drones == chosen.drones
    assert plan.notes["heading"]["scheduled_makespan_s"][f"{plan.params.heading_deg:g}"] == round(chosen.makespan_s, 3)
