"""Upload, verify, arm and start against emulated ArduPilot and PX4 vehicles over real UDP on loopback."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from conftest_dispatch import FleetThread, drone_mission, free_ports, vehicle_spec
from uavmission import mission as mi
from uavmission.dispatch import Retry, StartError, VehicleLink, dispatch, port_url
from uavmission.dispatch.items import Home, compare, to_raw
from uavmission.dispatch.missions import DroneMission
from uavmission.mission import MavAutopilot, MavCmd, MavFrame

pytestmark = pytest.mark.slow
AP, PX4 = MavAutopilot.ARDUPILOTMEGA, MavAutopilot.PX4


def _fleet(firmware: MavAutopilot, n: int, **kw: float) -> tuple[list[int], FleetThread]:
    ports = free_ports(n)
    specs = [vehicle_spec(f"drone-{i + 1:02d}", p, system_id=i + 1, firmware=firmware, lat_deg=51.788 + i * 2e-4, **kw)
             for i, p in enumerate(ports)]  # fmt: skip
    return ports, FleetThread(specs, speedup=25.0)


def test_ardupilot_waits_for_position_then_flies_from_seq_1() -> None:
    """Arming is refused for the 40 s boot; start retries, then both vehicles fly every item after home."""
    ports, ft = _fleet(AP, 2, boot_s=40.0)
    with ft:
        missions = [drone_mission(v.spec.name, v.spec.home_lat_deg, v.spec.home_lon_deg) for v in ft.fleet.vehicles]
        report = asyncio.run(dispatch([(m, port_url(p)) for m, p in zip(missions, ports, strict=True)], start=True))
        assert report.ok, report
        assert ft.wait_landed(30.0)
    for row, v, m in zip(report.vehicles, ft.fleet.vehicles, missions, strict=True):
        assert row.autopilot == "ArduPilot" and row.items == len(m.items) + 1  # + home at seq 0
        assert v.items[0].frame == MavFrame.GLOBAL and v.items[1].command == MavCmd.NAV_TAKEOFF
        assert v.model.track[0].time_s >= 40.0  # started only once the "EKF" had a position
        assert v.model.seq == len(v.items)  # flew through the LAND item


def test_ardupilot_download_is_normalised_and_still_verifies() -> None:
    """Read back: seq 0 is the vehicle's own home, a 1.5 s hold is 1 s, WAYPOINT p2-p4 are 0 -- and it verifies."""
    ports, ft = _fleet(AP, 1)
    items = [mi.takeoff(51.788, 4.26, 20.0), mi.change_speed(5.0), mi.waypoint(51.7881, 4.2601, 20.0, 1.5),
             mi.land(51.788, 4.26)]  # fmt: skip
    m = DroneMission(name="drone-01", path=Path("drone-01.plan"), items=items, home=Home(lat_deg=51.0, lon_deg=4.0))

    async def go() -> tuple[list[object], list[object]]:
        link = await VehicleLink.connect(port_url(ports[0]), timeout_s=5.0)
        try:
            sent = to_raw(m.items, home_item=m.home)
            await link.upload(sent, Retry())
            return sent, await link.download(Retry())
        finally:
            link.close()

    with ft:
        sent, got = asyncio.run(go())
    assert got[0].x == round(51.788 * 1e7) and got[0].frame == MavFrame.GLOBAL  # type: ignore[attr-defined]
    assert sent[0].x == round(51.0 * 1e7)  # type: ignore[attr-defined]
    assert (got[3].param1, got[3].param2) == (1.0, 0.0)  # type: ignore[attr-defined]
    assert compare(sent, got, ardupilot=True) == []  # type: ignore[arg-type]


def test_ardupilot_refuses_auto_without_takeoff() -> None:
    """A mission whose first NAV item is not TAKEOFF is uploaded and verified, but starting it is refused."""
    ports, ft = _fleet(AP, 1)
    items = [mi.change_speed(5.0), mi.waypoint(51.7881, 4.2601, 20.0, 0.0), mi.land(51.788, 4.26)]
    m = DroneMission(name="drone-01", path=Path("drone-01.plan"), items=items, home=Home(lat_deg=51.788, lon_deg=4.26))
    with ft:
        report = asyncio.run(dispatch([(m, port_url(ports[0]))], start=True))
    row = report.vehicles[0]
    assert row.verified and not row.started and not report.ok
    assert row.error is not None and row.error.startswith("mission start refused")
    assert not ft.fleet.vehicles[0].started


def test_px4_gets_no_home_item_and_flies_from_seq_0() -> None:
    """PX4: the .plan items exactly, TAKEOFF at seq 0; three vehicles start together and land."""
    ports, ft = _fleet(PX4, 3)
    with ft:
        missions = [drone_mission(v.spec.name, v.spec.home_lat_deg, v.spec.home_lon_deg) for v in ft.fleet.vehicles]
        report = asyncio.run(dispatch([(m, port_url(p)) for m, p in zip(missions, ports, strict=True)], start=True))
        assert report.ok, report
        assert ft.wait_landed(30.0)
    for v, m in zip(ft.fleet.vehicles, missions, strict=True):
        assert len(v.items) == len(m.items) and v.items[0].command == MavCmd.NAV_TAKEOFF
        assert v.model.battery_pct < 100.0 and not v.state.armed


def test_arming_refusal_is_bounded() -> None:
    """A vehicle that keeps refusing to arm fails with StartError after the bounded wait, naming the endpoint."""
    ports, ft = _fleet(PX4, 1, boot_s=1e9)

    async def go() -> None:
        link = await VehicleLink.connect(port_url(ports[0]), timeout_s=5.0)
        try:
            await link.arm_and_start(Retry(arm_timeout_s=1.0, arm_interval_s=0.2))
        finally:
            link.close()

    with ft, pytest.raises(StartError, match=rf"127\.0\.0\.1:{ports[0]}: arming refused: COMMAND_DENIED"):
        asyncio.run(go())


def test_ardupilot_rejects_nan_outside_p4() -> None:
    """ArduPilot takes NaN only in p4 of WAYPOINT/TAKEOFF/LAND: a null hold time is refused."""
    ports, ft = _fleet(AP, 1)
    bad = mi.MissionItem(
        command=MavCmd.NAV_WAYPOINT,
        frame=MavFrame.GLOBAL_RELATIVE_ALT,
        params=(None, 0.0, 0.0, None, 51.7881, 4.26, 20.0),
    )
    items = [mi.takeoff(51.788, 4.26, 20.0), bad, mi.land(51.788, 4.26)]
    m = DroneMission(name="drone-01", path=Path("drone-01.plan"), items=items, home=Home(lat_deg=51.788, lon_deg=4.26))
    with ft:
        report = asyncio.run(dispatch([(m, port_url(ports[0]))], retry=Retry(attempts=1)))
    row = report.vehicles[0]
    assert not row.verified and ft.fleet.vehicles[0].uploads == 0
    assert row.error == (
        "vehicle rejected the mission: MAV_MISSION_INVALID or MAV_MISSION_INVALID_PARAMn (MAVSDK: INVALID_ARGUMENT)"
    )


def test_distance_capture_trigger_items_upload_verify_and_fly() -> None:
    """A mission with DO_SET_CAM_TRIGG_DIST items (12 m on, 0 off; frame 2) is accepted by the emulated ArduPilot
    and PX4 (one of each, in one fleet), read back and verified, started, and flown through every item."""
    ports = free_ports(2)
    specs = [vehicle_spec(f"drone-0{i + 1}", p, system_id=i + 1, firmware=fw, lat_deg=51.788 + i * 2e-4)
             for i, (p, fw) in enumerate(zip(ports, (AP, PX4), strict=True))]  # fmt: skip

    def mission(name: str, lat: float, lon: float) -> DroneMission:
        items = [mi.takeoff(lat, lon, 20.0), mi.change_speed(5.0), mi.waypoint(lat + 2e-4, lon, 20.0, 0.0),
                 mi.camera_trigger_distance(12.0), mi.waypoint(lat + 4e-4, lon, 20.0, 0.0),
                 mi.waypoint(lat + 6e-4, lon, 20.0, 0.0), mi.camera_trigger_distance(0.0),
                 mi.land(lat, lon)]  # fmt: skip
        return DroneMission(name=name, path=Path(f"{name}.plan"), items=items, home=Home(lat_deg=lat, lon_deg=lon))

    missions = [mission(s.name, s.home_lat_deg, s.home_lon_deg) for s in specs]
    with FleetThread(specs, speedup=25.0) as ft:
        report = asyncio.run(dispatch([(m, port_url(p)) for m, p in zip(missions, ports, strict=True)], start=True))
        assert report.ok, report
        assert ft.wait_landed(30.0)
    assert [v.spec.firmware for v in ft.fleet.vehicles] == [AP, PX4]
    for v in ft.fleet.vehicles:
        trig = [it for it in v.items if it.command == MavCmd.DO_SET_CAM_TRIGG_DIST]
        want = [(MavFrame.MISSION, 12.0, 1.0), (MavFrame.MISSION, 0.0, 1.0)]
        assert [(it.frame, it.params[0], it.params[2]) for it in trig] == want, v.spec.name
        assert v.model.seq == len(v.items), v.spec.name
