"""The emulator behaves as real ArduCopter / PX4 SITL do (../shared/sitl/README.md), and upload copes:
real UDP on loopback against emulated vehicles."""

from __future__ import annotations

import asyncio
import csv
import json
import re
import time
from pathlib import Path

import pytest
from mavsdk.asyncio.plugins.action import ActionError

from conftest_dispatch import FleetThread, drone_mission, free_ports, vehicle_spec, write_mission_folder
from uavmission.dispatch import Retry, StartError, VehicleLink, dispatch, port_url
from uavmission.dispatch.items import to_raw
from uavmission.mission import MavAutopilot
from uavmission.sim import FleetSettings, load_manifest, specs_from_manifest

pytestmark = pytest.mark.slow
AP, PX4 = MavAutopilot.ARDUPILOTMEGA, MavAutopilot.PX4


def _one(firmware: MavAutopilot, speedup: float = 20.0, **kw: object) -> tuple[int, FleetThread]:
    (port,) = free_ports(1)
    return port, FleetThread([vehicle_spec("drone-01", port, system_id=1, firmware=firmware, **kw)], speedup=speedup)  # type: ignore[arg-type]


def test_ardupilot_refuses_arming_with_failed_and_statustext_until_ready() -> None:
    """Pre-arm: MAV_RESULT_FAILED with "Arm: ..." STATUSTEXTs; upload retries FAILED and arms once the EKF is up
    (boot 40 s simulated = 2 s wall at speedup 20). Before: TEMPORARILY_REJECTED, and FAILED was not retried."""
    port, ft = _one(AP, boot_s=40.0)
    lines: list[str] = []

    async def go() -> float:
        link = await VehicleLink.connect(port_url(port), timeout_s=5.0)
        try:
            link.start_monitor()
            return await link.arm(Retry(arm_timeout_s=20.0, arm_interval_s=0.2), progress=lines.append)
        finally:
            await link.aclose()

    with ft:
        took = asyncio.run(go())
    assert 0.5 < took < 10.0
    assert lines and all(ln.startswith("waiting to arm: FAILED") for ln in lines), lines
    assert any(re.search(r"FAILED: Arm: (Accels inconsistent|AHRS|EKF attitude is bad)", ln) for ln in lines), lines
    assert ft.fleet.vehicles[0].state.armed
    texts = ft.fleet.vehicles[0].texts
    assert "Arm: EKF attitude is bad" in texts and all(t.startswith("Arm: ") for t in texts), texts


def test_arming_timeout_is_wall_time_and_names_the_reason() -> None:
    """A vehicle that never gets ready: refused after --arm-timeout-s of real waiting, the message says how long
    and the autopilot's last reason. Before: "arming refused: FAILED (waited 90 s)" after one attempt."""
    port, ft = _one(AP, boot_s=1e9)

    async def go() -> None:
        link = await VehicleLink.connect(port_url(port), timeout_s=5.0)
        try:
            link.start_monitor()
            await link.arm(Retry(arm_timeout_s=1.5, arm_interval_s=0.2))
        finally:
            await link.aclose()

    with ft:
        t0 = time.monotonic()
        with pytest.raises(StartError) as info:
            asyncio.run(go())
        waited = time.monotonic() - t0
    m = re.search(r"arming refused: FAILED after (\d+\.\d) s \(--arm-timeout-s 1\.5\): Arm: ", str(info.value))
    assert m, str(info.value)
    assert 1.5 <= float(m[1]) <= waited


def test_upload_during_boot_waits_and_retries_no_space() -> None:
    """ArduCopter in BOOT answers an upload with MAV_MISSION_NO_SPACE: the link sees BOOT in the heartbeat and
    retries until it booted (BOOT 40 s simulated = 4 s wall). Before: rejected at once."""
    port, ft = _one(AP, speedup=10.0, boot_status_s=40.0)
    m = drone_mission("drone-01", 51.788, 4.26)
    lines: list[str] = []

    async def go() -> bool:
        link = await VehicleLink.connect(port_url(port), timeout_s=5.0)
        try:
            link.start_monitor()
            await asyncio.sleep(1.5)  # a heartbeat or two
            booting = link.booting
            await link.upload(to_raw(m.items, home_item=m.home), Retry(), progress=lines.append)
            return booting
        finally:
            await link.aclose()

    with ft:
        assert asyncio.run(go()), "the heartbeat said BOOT"
        v = ft.fleet.vehicles[0]
    assert v.uploads == 1 and v.link.uploads_started >= 2
    assert any("MAV_MISSION_NO_SPACE while booting" in ln for ln in lines), lines


def test_upload_waits_for_boot_and_says_so() -> None:
    """dispatch waits for each vehicle to leave BOOT before uploading, with a progress line."""
    port, ft = _one(AP, speedup=10.0, boot_status_s=40.0)
    heard: list[tuple[str, str]] = []
    with ft:
        report = asyncio.run(
            dispatch([(drone_mission("drone-01", 51.788, 4.26), port_url(port))],
                     progress=lambda d, ln: heard.append((d, ln)))
        )  # fmt: skip
        assert report.ok, report
        assert ft.fleet.vehicles[0].link.uploads_started == 1  # no refused attempt: it waited
    assert ("drone-01", "waiting for the vehicle to boot (system_status BOOT)") in heard, heard
    assert any(ln.startswith("booted (system_status STANDBY)") for _, ln in heard), heard


@pytest.mark.parametrize(("firmware", "unasked"), [(AP, False), (PX4, True)], ids=["ardupilot", "px4"])
def test_position_stream_only_when_requested_on_ardupilot(firmware: MavAutopilot, unasked: bool) -> None:
    """ArduCopter sends no position or battery until set_rate_*; PX4 streams by itself."""
    port, ft = _one(firmware)

    async def go() -> tuple[bool, bool, bool]:
        link = await VehicleLink.connect(port_url(port), timeout_s=5.0)
        try:
            link.start_monitor()
            await asyncio.sleep(1.5)
            before = link.state.lat_deg is not None, link.state.battery_pct is not None
            await link.request_streams()
            end = time.monotonic() + 3.0
            while (link.state.lat_deg is None or link.state.battery_pct is None) and time.monotonic() < end:
                await asyncio.sleep(0.05)
            return before[0], before[1], link.state.has_position and link.state.battery_pct is not None
        finally:
            await link.aclose()

    with ft:
        pos_before, bat_before, after = asyncio.run(go())
    assert (pos_before, bat_before) == (unasked, unasked)
    assert after


def test_px4_refuses_a_far_first_waypoint_with_its_reason_and_nothing_stays_armed() -> None:
    """PX4 refuses MISSION when the first waypoint is > 900 m away ("First waypoint too far away"): the failure
    line carries that reason (not a bare DENIED) and the vehicle we armed is disarmed again."""
    port, ft = _one(PX4, boot_s=0.5)
    far = drone_mission("drone-01", 51.788 + 0.01, 4.26)  # 1.1 km north
    with ft:
        report = asyncio.run(dispatch([(far, port_url(port))], start=True, check=False))
        time.sleep(0.3)
        v = ft.fleet.vehicles[0]
        assert not v.started and not v.state.armed
    row = report.vehicles[0]
    assert row.verified and not row.started and not report.ok
    assert row.error is not None
    assert re.fullmatch(r"mission start refused: DENIED: First waypoint too far away: 11\d\dm, 900 max", row.error)


@pytest.mark.parametrize("firmware", [AP, PX4], ids=["ardupilot", "px4"])
def test_a_second_flight_is_accepted_after_landing(firmware: MavAutopilot) -> None:
    """upload --start, land, upload --start again: both flown (before: the second start was DENIED on PX4; on
    ArduPilot, which stays in AUTO after landing, arming was refused in BRAKE, see the next test)."""
    port, ft = _one(firmware, speedup=40.0, boot_s=0.5)
    m = drone_mission("drone-01", 51.788, 4.26, n=2)
    with ft:
        for flight in (1, 2):
            report = asyncio.run(dispatch([(m, port_url(port))], start=True))
            assert report.ok, (flight, report)
            assert ft.wait_landed(30.0)
            end = time.monotonic() + 5
            while ft.fleet.vehicles[0].state.armed and time.monotonic() < end:
                time.sleep(0.05)
        v = ft.fleet.vehicles[0]
    assert v.flights == 2 and v.uploads == 2
    assert sum(1 for p in v.track if p.phase == "climb") >= 2


def test_ardupilot_after_landing_is_in_auto_and_refuses_to_arm_in_brake() -> None:
    """As real ArduCopter SITL between two sorties: after a landed mission the heartbeat still says AUTO, and
    MAVSDK's own arm() (which switches an ArduPilot vehicle in AUTO to BRAKE first) is refused with "Arm: BRAKE
    mode not armable"; upload --start then switches to GUIDED, arms and flies the second mission."""
    port, ft = _one(AP, speedup=40.0, boot_s=0.5)
    m = drone_mission("drone-01", 51.788, 4.26, n=2)
    lines: list[str] = []

    async def plain_arm() -> tuple[int | None, str]:
        link = await VehicleLink.connect(port_url(port), timeout_s=5.0)
        try:
            link.start_monitor()
            end = time.monotonic() + 5.0
            while link.state.custom_mode is None and time.monotonic() < end:
                await asyncio.sleep(0.05)
            mode = link.state.custom_mode
            try:
                await link.action.arm()
            except ActionError as exc:
                return mode, exc.result.name
            return mode, "armed"
        finally:
            await link.aclose()

    with ft:
        assert asyncio.run(dispatch([(m, port_url(port))], start=True)).ok
        assert ft.wait_landed(30.0)
        end = time.monotonic() + 5
        while ft.fleet.vehicles[0].state.armed and time.monotonic() < end:
            time.sleep(0.05)
        mode, result = asyncio.run(plain_arm())
        report = asyncio.run(dispatch([(m, port_url(port))], start=True, progress=lambda _v, ln: lines.append(ln)))
        assert report.ok, report
        assert ft.wait_landed(30.0)
        v = ft.fleet.vehicles[0]
    assert mode == 3 and result == "FAILED", (mode, result)  # 3: ArduCopter's AUTO
    assert "Arm: BRAKE mode not armable" in v.texts, v.texts
    assert any("refuses arming: switched to GUIDED" in ln for ln in lines), lines
    assert v.flights == 2


def test_fleet_reports_near_misses_in_its_tracks(tmp_path: Path) -> None:
    """Two drones from one pad at the same second are a near-miss (within a few metres: at speedup 40 a
    loaded machine's tick is seconds of flight); one 50 m away is not."""
    lat, lon = 51.788, 4.26
    missions = [drone_mission("drone-01", lat, lon), drone_mission("drone-02", lat, lon),
                drone_mission("drone-03", lat + 50 / 111_320, lon + 0.002)]  # fmt: skip
    folder = write_mission_folder(tmp_path / "m", missions, PX4, params={"separation_m": 10.0})
    ports = free_ports(3)
    specs = specs_from_manifest(load_manifest(folder), FleetSettings(base_port=ports[0], boot_s=0.5), folder)
    with FleetThread(specs, speedup=40.0, tracks_dir=folder / "tracks") as ft:
        report = asyncio.run(dispatch([(m, port_url(p)) for m, p in zip(missions, ports, strict=True)], start=True))
        assert report.ok, report
        assert ft.wait_landed(30.0)
    rows = list(csv.DictReader((folder / "tracks" / "near_misses.csv").read_text(encoding="utf-8").splitlines()))
    assert rows, "a near miss was recorded"
    assert {(r["drone_a"], r["drone_b"]) for r in rows} == {("drone-01", "drone-02")}
    assert min(float(r["min_horizontal_m"]) for r in rows) < 5.0
    closest = min(ft.fleet.near_misses.episodes, key=lambda e: e.min_horizontal_m)
    assert re.match(r"near miss: drone-01 and drone-02 [0-4]\.\d m apart", closest.describe())


def test_vehicles_start_at_their_takeoff_pads(tmp_path: Path) -> None:
    """plan.json pads.takeoff first, else the .plan's NAV_TAKEOFF position, else the start base; --offset moves."""
    m1 = drone_mission("drone-01", 51.7880, 4.2600)
    m2 = drone_mission("drone-02", 51.7890, 4.2610)
    keys = {"drone-01": {"pads": {"takeoff": {"lat_deg": 51.7885, "lon_deg": 4.2605}}}}
    folder = write_mission_folder(tmp_path / "m", [m1, m2], PX4, drone_keys=keys)
    doc = load_manifest(folder)
    doc["bases"][1]["lat_deg"] = 51.70  # the base is elsewhere: the .plan's TAKEOFF wins
    specs = specs_from_manifest(doc, FleetSettings(), folder)
    assert (specs[0].home_lat_deg, specs[0].home_lon_deg) == (51.7885, 4.2605)
    assert (specs[1].home_lat_deg, specs[1].home_lon_deg) == pytest.approx((51.7890, 4.2610), abs=1e-7)
    assert specs_from_manifest(doc, FleetSettings())[1].home_lat_deg == 51.70  # no folder: the base
    moved = specs_from_manifest(doc, FleetSettings(offsets_m={1: 50.0}), folder)[1]
    assert (moved.home_lon_deg - 4.2610) * 111_320 * 0.6178 == pytest.approx(50.0, rel=1e-2)
    json.dumps(doc)
