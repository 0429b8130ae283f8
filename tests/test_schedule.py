"""The fleet schedule: own pads, take-off delays and waits keep every pair apart, checked from the files."""

from __future__ import annotations

import contextlib
import importlib
import math
import tempfile
from dataclasses import replace
from itertools import combinations, pairwise
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import PENNOVATION_FIELD
from uavmission.check import check_folder
from uavmission.cli.plan import schedule_line
from uavmission.errors import InfeasibleError
from uavmission.export import write_outputs
from uavmission.field import Base, load_field, rect_field
from uavmission.flight import model_for, sortie_timeline
from uavmission.geo import offset_deg
from uavmission.pad_lattice import PAD_MARGIN_M, lattice
from uavmission.params import PlanParams
from uavmission.schedule import schedule
from uavmission.schedule.layers import layer_alts_m
from uavmission.schedule.tracks import sample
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


def test_drones_sharing_corridors_fly_their_commute_on_transit_layers() -> None:
    """Pennovation, 8 drones from one base, scan at heading 0: the routes share the corridors between the no-fly
    zones and the boundary, out and home at once. Transit layers keep them apart at a makespan within 10 % of
    the one without separation (waits alone: 987 s against 331 s); every covering waypoint stays at the survey
    altitude, each layered drone climbs to its layer, the layers are 9 m apart up to 100 m, and check passes."""
    params = PlanParams(drones=8, radius_m=25.0, flight_model="px4", reserve_pct=20.0, heading_deg=0.0)
    plan = schedule(solve(load_field(PENNOVATION_FIELD), params, "scan"))
    notes = plan.notes["schedule"]
    assert notes["layer_alts_m"] == [39.0, 48.0, 57.0, 66.0]
    layered = [d for d in plan.drones if d.cruise_alt_m is not None]
    assert layered and notes["transit_layers"] == len(layered)
    assert plan.makespan_s <= 1.10 * notes["unscheduled_makespan_s"]
    for d in plan.drones:
        assert all(w.alt_m is None for w in d.waypoints if w.covers)
        if d.cruise_alt_m is not None:
            assert d.cruise_alt_m in notes["layer_alts_m"]
            assert d.takeoff_alt_m(params) == d.cruise_alt_m
    with tempfile.TemporaryDirectory() as tmp:
        write_outputs(plan, Path(tmp) / "m")
        rep = check_folder(Path(tmp) / "m")
    assert rep.ok, rep.failures
    line = schedule_line(plan)  # what `plan` prints
    assert f"{len(layered)} sorties on transit layers (" in line or (len(layered) == 1 and "1 sortie on" in line)
    assert f"makespan {plan.makespan_s:.1f} s (without separation {notes['unscheduled_makespan_s']:.1f} s)" in line


def test_no_transit_layer_above_the_altitude_fence() -> None:
    """At 95 m there is no room for a layer under 100 m (ArduPilot's default FENCE_ALT_MAX): none is used."""
    assert layer_alts_m(PlanParams(altitude_m=95.0), 2.0) == []
    assert layer_alts_m(PlanParams(altitude_m=80.0), 2.0) == [89.0, 98.0]
    assert layer_alts_m(PlanParams(vertical_separation_m=0.0), 2.0) == []


@settings(max_examples=25)
@given(
    holds=st.lists(st.sampled_from([0.0, 1.0, 3.0]), min_size=4, max_size=4),
    alts=st.lists(st.sampled_from([30.0, 39.0]), min_size=4, max_size=4),
    waits=st.lists(st.integers(0, 3), min_size=1, max_size=6),
    model=st.sampled_from(["paper", "ardupilot", "px4"]),
)
def test_a_wait_moves_the_sampled_track_as_a_rebuilt_timeline_does(
    holds: list[float], alts: list[float], waits: list[int], model: str
) -> None:
    """The scheduler holds a track at a stop by inserting held samples instead of rebuilding the timeline: after
    any waits (at stops and at pass-through waypoints) its samples, stop times and duration equal the rebuilt
    ones, and the stop it would wait at before any moment is the one the definition names."""
    stagger_mod = importlib.import_module("uavmission.schedule.stagger")  # the module, not the function
    pts = [(0.0, 0.0), (60.0, 0.0), (60.0, 40.0), (0.0, 45.0), (-20.0, 80.0), (5.0, 5.0)]
    fm = model_for(model, 5.0)

    def timeline_of(k: int, w: tuple[float, ...], layer: int) -> object:
        return sortie_timeline(fm, pts, [h + x for h, x in zip(holds, w, strict=True)], alts[0], alts)

    def plain(k: int, layer: int) -> object:
        tl = timeline_of(k, (0.0,) * 4, layer)
        return stagger_mod._Sampled.of(tl, sample(tl, 1, stagger_mod.DT_S), 12.0)  # type: ignore[arg-type]

    ctx = stagger_mod._Context(
        n_waypoints=[4], timeline_of=timeline_of, drones=[1], horizontal_m=10.0, vertical_m=5.0, chain=[None],
        plain=plain, caps=lambda k, layer: math.inf, layers=0, cell_m=12.0,
    )  # fmt: skip
    fl = stagger_mod._Waited(0, 0, ctx)
    for stop in waits:
        fl.wait(stop, stagger_mod.STEP_S)
    tl = timeline_of(0, tuple(fl.waits), 0)
    ref = sample(tl, 1, stagger_mod.DT_S)  # type: ignore[arg-type]
    got = fl.flight.xyz()
    assert got.shape == ref.xyz.shape
    assert abs(got - ref.xyz).max() < 1e-6
    assert fl.total_s == pytest.approx(tl.total_s)  # type: ignore[attr-defined]
    assert list(fl.departures_s) == pytest.approx(list(tl.departures_s))  # type: ignore[attr-defined]
    for t_s in np.linspace(-1.0, tl.total_s + 1.0, 41):  # type: ignore[attr-defined]
        assert fl.last_stop_before(float(t_s)) == _last_stop_before(fl.departures_s, tl.stops, float(t_s))  # type: ignore[attr-defined]


def _last_stop_before(departures_s: object, stops: tuple[bool, ...], t_s: float) -> int | None:
    """By definition: the last waypoint it stops at and leaves before t_s, else the last it leaves before t_s."""
    left = [k for k, dep in enumerate(departures_s) if dep < t_s]  # type: ignore[attr-defined]
    stopped = [k for k in left if stops[k]]
    return stopped[-1] if stopped else left[-1] if left else None
