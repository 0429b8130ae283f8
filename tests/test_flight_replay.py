"""The flight models against real flights of our own plans (../shared/sitl/*/flights): within 5 % of each.

Each flown mission is read back with pymavlink's ``mavwp`` (the real
reader), its points projected on a tangent plane at its take-off point, and
timed by the firmware's model; ``flown_s`` in ``flown.csv`` is what the real
autopilot took (ArduCopter: MISSION_START to disarm; PX4: take-off to
landed). Skipped where the shared folder is not beside the repository.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest
from pymavlink import mavwp

from uavmission.flight import model_for, sortie_timeline
from uavmission.sim.model import distance_m

SHARED = Path(__file__).resolve().parents[2] / "shared" / "sitl"


def _cases() -> list[tuple[str, Path, dict[str, str]]]:
    out = []
    for fw in ("ardupilot", "px4"):
        for case in sorted((SHARED / fw / "flights").glob("*/flown.csv")):
            with case.open(newline="") as f:
                out += [(fw, case, row) for row in csv.DictReader(f)]
    return out


CASES = _cases()


def _local(lat0: float, lon0: float, lat: float, lon: float) -> tuple[float, float]:
    east = math.copysign(distance_m(lat0, lon0, lat0, lon), lon - lon0)
    north = math.copysign(distance_m(lat0, lon0, lat, lon0), lat - lat0)
    return east, north


def mission_points(path: Path) -> tuple[list[tuple[float, float]], list[float], float, float]:
    """(pad, waypoints, land point) in metres, holds, altitude and speed of a .waypoints file."""
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(path))
    rows = [loader.wp(i) for i in range(1, n)]  # row 0 is home
    take = next(r for r in rows if r.command == 22)
    speed = next(r.param2 for r in rows if r.command == 178)
    land = next(r for r in rows if r.command == 21)
    wps = [r for r in rows if r.command == 16]
    pts = [(0.0, 0.0), *[_local(take.x, take.y, w.x, w.y) for w in wps], _local(take.x, take.y, land.x, land.y)]
    return pts, [w.param1 for w in wps], take.z, speed


@pytest.mark.skipif(not CASES, reason=f"no real flights at {SHARED} (the shared folder is not beside the repo)")
@pytest.mark.parametrize(("firmware", "case", "row"), CASES, ids=[f"{c.parent.name}-{r['file']}" for _, c, r in CASES])
def test_model_times_each_real_flight_within_5_percent(firmware: str, case: Path, row: dict[str, str]) -> None:
    """The firmware's model times the flown mission within 5 % of the real autopilot's flight."""
    pts, holds, alt, speed = mission_points(case.parent / row["file"].replace(".plan", ".waypoints"))
    tl = sortie_timeline(model_for(firmware, speed), pts, holds, alt)
    flown = float(row["flown_s"])
    assert tl.total_s == pytest.approx(flown, rel=0.05), f"model {tl.total_s:.1f} s, flown {flown:.1f} s"


@pytest.mark.skipif(not CASES, reason=f"no real flights at {SHARED}")
def test_paper_model_is_what_the_real_flights_beat() -> None:
    """The paper's model (length / V + hovers) is 35-175 % short of every real flight: the reason for the others."""
    for firmware, case, row in CASES:
        pts, holds, alt, speed = mission_points(case.parent / row["file"].replace(".plan", ".waypoints"))
        paper = sortie_timeline(model_for("paper", speed), pts, holds, alt).total_s
        assert paper == pytest.approx(float(row["planned_total_s"]), rel=1e-3)  # what plan.json said then
        assert 1.35 < float(row["flown_s"]) / paper < 3.7, (firmware, case.parent.name, row["file"])
