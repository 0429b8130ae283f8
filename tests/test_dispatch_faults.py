"""Faults give named outcomes per vehicle and leave the healthy vehicles uploaded (real UDP, loopback)."""

from __future__ import annotations

import asyncio

import pytest

from conftest_dispatch import FleetThread, drone_mission, free_ports, vehicle_spec
from uavmission.dispatch import Retry, dispatch, port_url
from uavmission.dispatch.results import MavMissionResult
from uavmission.mission import MavAutopilot
from uavmission.sim import Faults

pytestmark = pytest.mark.slow

FAULTS = {
    1: Faults(reject=MavMissionResult.MAV_MISSION_DENIED),
    2: Faults(drop_after_items=3, drop_s=30.0),  # every upload loses the link
    3: Faults(silent=True),
    6: Faults(drop_after_items=2, drop_uploads=1, drop_s=7.0),  # the first upload only, past MAVSDK's retries
    7: Faults(drop_after_items=2, drop_uploads=1, drop_s=1.0),  # short: MAVSDK's item retries absorb it
}
SYSIDS = {4: 42, 5: 42}


def test_each_fault_is_named_and_healthy_vehicles_keep_their_mission() -> None:
    """Reject -> MAV_MISSION_DENIED; drop -> link lost after retries; silent -> timeout naming the endpoint;
    same system id -> both refused; one long drop -> retried and verified; nothing is started."""
    ports = free_ports(8)
    specs = [
        vehicle_spec(f"drone-{i + 1:02d}", p, system_id=SYSIDS.get(i, i + 1), firmware=MavAutopilot.PX4,
                     faults=FAULTS.get(i), lat_deg=51.788 + i * 1e-4)
        for i, p in enumerate(ports)
    ]  # fmt: skip
    missions = [drone_mission(s.name, s.home_lat_deg, s.home_lon_deg, n=20) for s in specs]
    urls = [port_url(p) for p in ports]
    with FleetThread(specs, speedup=20.0) as ft:
        report = asyncio.run(
            dispatch(list(zip(missions, urls, strict=True)), start=True, connect_timeout_s=3.0,
                     retry=Retry(attempts=2, reconnect_s=6.0))
        )  # fmt: skip
    rows = report.vehicles
    vs = ft.fleet.vehicles
    assert rows[0].verified and rows[0].error is None and vs[0].uploads == 1 and len(vs[0].items) == 23
    assert rows[1].error == "vehicle rejected the mission: MAV_MISSION_DENIED" and vs[1].uploads == 0
    assert rows[2].error is not None and "link lost during upload (2 attempts" in rows[2].error
    assert rows[3].error == "no autopilot heartbeat within 3 s" and rows[3].endpoint == urls[3]
    assert rows[4].error is not None and f"system id 42 is also used by {urls[5]}" in rows[4].error
    assert rows[5].error is not None and f"system id 42 is also used by {urls[4]}" in rows[5].error
    assert rows[6].verified and vs[6].link.uploads_started == 2 and vs[6].uploads == 1
    assert rows[7].verified and vs[7].link.uploads_started == 1 and vs[7].uploads == 1
    assert not report.ok
    assert not any(r.started for r in rows) and not any(v.started for v in vs)


def test_port_in_use_fails_that_vehicle_only() -> None:
    """A UDP port someone else holds: that row says the link cannot be opened, nothing is raised."""
    import socket

    (port,) = free_ports(1)
    holder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    holder.bind(("127.0.0.1", port))
    try:
        report = asyncio.run(
            dispatch([(drone_mission("drone-01", 51.788, 4.26), port_url(port))], connect_timeout_s=1.0)
        )
    finally:
        holder.close()
    assert report.vehicles[0].error == "cannot open the link (Connection failed: BIND_ERROR)"
    assert not report.ok
