"""Geodesy of the written files: positions read back from them are where the plan's metres say.

* Re-projected into the plan's local frame, every position in a ``.plan``
  (JSON floats) and a ``.waypoints`` file (read by pymavlink) lies within
  1 cm of the planned metres.
* On a 10 km field, every waypoint is where pyproj's ``Geod`` (an
  independent geodesic on WGS84) puts the planned offset from the frame's
  centre, within 0.1 % of its distance; and every leg's geodesic length
  matches its planned length within 0.1 %, so the flight times hold on the
  ellipsoid.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavwp
from pyproj import Geod

from conftest import EXAMPLE_FIELD, PENNOVATION_FIELD
from uavmission.export import write_outputs
from uavmission.field import Field, load_field, rect_field
from uavmission.params import PlanParams
from uavmission.plan import Plan
from uavmission.solve import solve

GEOD = Geod(ellps="WGS84")
POSITION_COMMANDS = {16, 21, 22}


def _ten_km(lat: float) -> Field:
    return rect_field(
        length_m=10_000, width_m=10_000, origin_lat_deg=lat, origin_lon_deg=10.0, obstacles=5, seed=2, cell_m=500.0
    )


CASES = {
    "pennovation": (lambda: load_field(PENNOVATION_FIELD), PlanParams(drones=4)),
    "example-R10": (lambda: load_field(EXAMPLE_FIELD), PlanParams(drones=8, radius_m=10.0)),
}
TEN_KM = {"10km-37N": 37.61, "10km-60N": 60.0}
TEN_KM_PARAMS = PlanParams(drones=4, radius_m=250.0, battery_pct=math.inf)

Written = tuple[Plan, Path]


def _write(plan: Plan, tmp_path_factory: pytest.TempPathFactory, name: str) -> Written:
    out = tmp_path_factory.mktemp(name)
    write_outputs(plan, out)
    return plan, out


@pytest.fixture(scope="module", params=list(TEN_KM))
def ten_km(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Written:
    return _write(solve(_ten_km(TEN_KM[request.param]), TEN_KM_PARAMS, "mbs"), tmp_path_factory, request.param)


@pytest.fixture(scope="module", params=[*CASES, *TEN_KM])
def written(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Written:
    if request.param in TEN_KM:
        plan = solve(_ten_km(TEN_KM[request.param]), TEN_KM_PARAMS, "mbs")
    else:
        make, params = CASES[request.param]
        plan = solve(make(), params, "mbs")
    return _write(plan, tmp_path_factory, request.param)


def _planned_xy(plan: Plan, k: int) -> np.ndarray:
    d = plan.drones[k]
    return np.array([(d.start.x_m, d.start.y_m), *((w.x_m, w.y_m) for w in d.waypoints), (d.end.x_m, d.end.y_m)])


def _plan_file_latlon(path: Path) -> np.ndarray:
    items = json.loads(path.read_text())["mission"]["items"]
    return np.array([(it["params"][4], it["params"][5]) for it in items if it["command"] in POSITION_COMMANDS])


def _wpl_latlon(path: Path) -> np.ndarray:
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(path))
    rows = [loader.wp(i) for i in range(1, n)]  # row 0 is home
    return np.array([(w.x, w.y) for w in rows if w.command in POSITION_COMMANDS])


def test_positions_reprojected_from_the_files_land_within_1cm(written: Written) -> None:
    """Every take-off, waypoint and landing position of the .plan and .waypoints files is < 1 cm from the plan."""
    plan, out = written
    frame = plan.local.frame
    for k, d in enumerate(plan.drones):
        want = _planned_xy(plan, k)
        stem = out / f"drone-{d.drone:02d}"
        for path, latlon in (
            (stem.with_suffix(".plan"), _plan_file_latlon(stem.with_suffix(".plan"))),
            (stem.with_suffix(".waypoints"), _wpl_latlon(stem.with_suffix(".waypoints"))),
        ):
            assert latlon.shape == want.shape, f"{path.name}: {len(latlon)} positions, expected {len(want)}"
            x, y = frame.to_local(latlon[:, 1], latlon[:, 0])
            err = np.hypot(x - want[:, 0], y - want[:, 1])
            assert err.max() < 0.01, f"{path.name}: a position is {err.max() * 100:.2f} cm off"


def test_ten_km_waypoints_are_where_an_independent_geodesic_puts_them(ten_km: Written) -> None:
    """10 km field: Geod.fwd from the frame centre by the planned offset hits each file waypoint within 0.1 %."""
    plan, out = ten_km
    lat0, lon0 = plan.local.frame.lat0_deg, plan.local.frame.lon0_deg
    far = 0.0
    for k, d in enumerate(plan.drones):
        want = _planned_xy(plan, k)
        got = _wpl_latlon(out / f"drone-{d.drone:02d}.waypoints")
        dist = np.hypot(want[:, 0], want[:, 1])
        az = np.degrees(np.arctan2(want[:, 0], want[:, 1]))
        lon, lat, _ = GEOD.fwd(np.full(len(dist), lon0), np.full(len(dist), lat0), az, dist)
        _, _, miss = GEOD.inv(lon, lat, got[:, 1], got[:, 0])
        assert np.all(np.asarray(miss) <= 1e-3 * np.maximum(dist, 1.0)), f"drone {d.drone}: {np.max(miss):.3f} m off"
        far = max(far, float(dist.max()))
    assert far > 6000, "the test should reach the field's corners"


def test_ten_km_legs_have_their_planned_length_on_the_ellipsoid(ten_km: Written) -> None:
    """10 km field: each leg's geodesic length between the file's positions is its planned length within 0.1 %."""
    plan, out = ten_km
    for k, d in enumerate(plan.drones):
        xy = _planned_xy(plan, k)
        got = _wpl_latlon(out / f"drone-{d.drone:02d}.waypoints")
        planned = np.hypot(*np.diff(xy, axis=0).T)
        _, _, geodesic = GEOD.inv(got[:-1, 1], got[:-1, 0], got[1:, 1], got[1:, 0])
        moving = planned > 0
        rel = np.abs(np.asarray(geodesic)[moving] - planned[moving]) / planned[moving]
        assert rel.max() < 1e-3, f"drone {d.drone}: a leg is {rel.max() * 100:.3f} % off"
        assert math.isclose(float(np.sum(geodesic)), d.metrics.distance_m, rel_tol=1e-3)
