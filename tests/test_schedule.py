"""The fleet schedule: own pads, take-off delays and waits keep every pair apart, checked from the files."""

from __future__ import annotations

import contextlib
import math
import tempfile
from dataclasses import replace
from itertools import combinations, pairwise
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import PENNOVATION_FIELD
from uavmission.check import check_folder
from uavmission.errors import InfeasibleError
from uavmission.export import write_outputs
from uavmission.field import Base, load_field, rect_field
from uavmission.geo import offset_deg
from uavmission.params import PlanParams
from uavmission.schedule import schedule
from uavmission.schedule.pads import PAD_MARGIN_M, lattice
from uavmission.solve import solve

LAT0, LON0 = 37.61, 126.99


def _check_written(plan_params: PlanParams, field: object, algorithm: str) -> None:
    plan = schedule(solve(field, plan_params, algorithm))  # type: ignore[arg-type]
    spacing = plan_params.separation_m + PAD_MARGIN_M
    pads = {(d.drone, k): (p.x_m, p.y_m) for d in plan.drones for k, p in enumerate((d.launch, d.touchdown))}
    for (a, pa), (b, pb) in combinations(pads.items(), 2):
        if a[0] != b[0]:
            assert math.dist(pa, pb) >= spacing - 1e-6, (a, b)  # no two drones share a spot on the ground
    with tempfile.TemporaryDirectory() as tmp:
        write_outputs(plan, Path(tmp) / "m")
        rep = check_folder(Path(tmp) / "m")
    assert rep.ok, rep.failures
    if rep.closest is not None:
        assert rep.closest.horizontal_m >= plan_params.separation_m
    assert plan.makespan_s == pytest.approx(max(d.takeoff_s + d.metrics.total_s for d in plan.drones))


@settings(max_examples=12)
@given(
    st.integers(3, 8),  # cells east
    st.integers(2, 6),  # cells north
    st.integers(2, 8),  # drones
    st.integers(1, 3),  # bases, all below the south edge: many drones per base
    st.integers(0, 3),  # obstacle cells
    st.sampled_from(["ardupilot", "px4", "paper"]),
    st.integers(0, 99),
)
def test_random_fleets_keep_their_separation_from_the_files(
    m: int, n: int, drones: int, n_bases: int, obstacles: int, model: str, seed: int
) -> None:
    """On random fields with shared bases, check (from the written files) finds no pair within 10 m / 5 m."""
    r = 20.0
    field = rect_field(length_m=m * 2 * r, width_m=n * 2 * r, origin_lat_deg=LAT0, origin_lon_deg=LON0,
                       obstacles=min(obstacles, m * n - 2), seed=seed, cell_m=2 * r)  # fmt: skip
    bases = []
    for k in range(n_bases):
        lat, lon = offset_deg(LAT0, LON0, (k + 0.5) * m * 2 * r / n_bases, -15.0)
        bases.append(Base(name=f"b{k}", lat_deg=lat, lon_deg=lon))
    field = replace(field, bases=tuple(bases))
    params = PlanParams(drones=drones, radius_m=r, flight_model=model, reserve_pct=0.0 if model == "paper" else 20.0)
    with contextlib.suppress(InfeasibleError):  # too few drones for the battery: nothing to schedule
        _check_written(params, field, "ours")


def test_pennovation_eight_drones_from_one_base() -> None:
    """All eight drones of Pennovation share one base and four no-fly zones: apart at every moment."""
    params = PlanParams(drones=8, radius_m=10.0, flight_model="ardupilot", reserve_pct=20.0)
    _check_written(params, load_field(PENNOVATION_FIELD), "ours")


def test_lattice_spots_are_a_spacing_apart_nearest_first() -> None:
    """The pad lattice: its spots are at least the spacing apart, sorted by distance from the base."""
    spots = lattice(15.0, 19)
    assert spots[0] == (0.0, 0.0) and len(spots) >= 19
    assert all(math.dist(a, b) >= 15.0 - 1e-9 for a, b in combinations(spots, 2))
    d = [math.hypot(*p) for p in spots]
    assert all(b >= a - 1e-6 for a, b in pairwise(d))


def test_without_separation_nothing_is_delayed() -> None:
    """--separation 0 turns the schedule off: every drone takes off at once, with no waits."""
    params = PlanParams(drones=8, radius_m=10.0, flight_model="ardupilot", reserve_pct=20.0, separation_m=0.0)
    plan = schedule(solve(load_field(PENNOVATION_FIELD), params, "ours"))
    assert all(d.takeoff_s == 0 and all(w.wait_s == 0 for w in d.waypoints) for d in plan.drones)
