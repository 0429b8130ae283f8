"""The watcher against what real autopilots do, over real UDP on loopback.

:class:`StandIn` is a few lines of pymavlink that behave as ``../shared/sitl/README.md``
says ArduCopter and PX4 do where the emulator does not (yet): no position, battery or
landed-state stream until asked for (SET_MESSAGE_INTERVAL), the final NAV_LAND never
reported reached, MISSION_CURRENT with a ``total``, PX4's termination mode, a link that
goes quiet. The emulated fleet covers the rest (uploads while watching, a whole flight).
"""

from __future__ import annotations

import asyncio
import socket
import threading
import time
from dataclasses import dataclass
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from conftest_dispatch import FleetThread, drone_mission, free_ports, vehicle_spec
from uavmission.dispatch import dispatch, port_url
from uavmission.dispatch.watch import VehicleStatus, Watcher, mode_name
from uavmission.mission import MavAutopilot

AP, PX4 = MavAutopilot.ARDUPILOTMEGA, MavAutopilot.PX4
ARMED = 128 | 1  # MAV_MODE_FLAG_SAFETY_ARMED | CUSTOM_MODE_ENABLED
ON_GROUND, IN_AIR = 1, 2


def px4_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


def test_every_mode_is_named() -> None:
    """PX4's flight termination and ArduCopter's modes MAVSDK has no name for are named."""
    assert mode_name(PX4, 2, px4_mode(10)) == "TERMINATION"
    assert mode_name(PX4, 2, px4_mode(4, 4)) == "MISSION"
    assert mode_name(PX4, 2, px4_mode(4, 3)) == "HOLD"
    assert mode_name(PX4, 2, px4_mode(4, 5)) == "RETURN"
    assert mode_name(PX4, 2, px4_mode(3, 1)) == "ORBIT"
    assert mode_name(PX4, 2, px4_mode(6)) == "OFFBOARD"
    assert mode_name(AP, 2, 3) == "AUTO"
    assert mode_name(AP, 2, 17) == "BRAKE"
    assert mode_name(AP, 2, 21) == "SMART_RTL"
    assert mode_name(AP, 2, 99) == "mode 99"
    assert mode_name(PX4, 2, px4_mode(42, 7)) == "mode 42.7"


def test_ardupilot_progress_counts_home_out_and_done_fills_it() -> None:
    """ArduPilot: seq 0 is home; at the never-reached final LAND (seq N) N-1 items are behind; done is N/N."""
    st = VehicleStatus(endpoint="udpin://127.0.0.1:1", autopilot_id=int(AP), items=7, seq=7, armed=True)
    assert st.done_items == 6
    st.flew, st.armed, st.landed_state = True, False, "ON_GROUND"
    st.update_flew()
    assert st.done and st.done_items == 7 and st.progress == 1.0
    px4 = VehicleStatus(endpoint="udpin://127.0.0.1:2", autopilot_id=int(PX4), items=7, seq=3)
    assert px4.done_items == 3


@dataclass
class Script:
    """What the stand-in says; the test changes it while the watcher listens."""

    autopilot: int
    custom_mode: int
    base_mode: int = 1
    seq: int = 0
    total: int = 0
    rel_alt_m: float = 0.0
    landed: int = ON_GROUND
    battery: int = 87
    silent: bool = False


class StandIn:
    """A MAVLink autopilot on UDP that sends heartbeats and MISSION_CURRENT, answers commands,
    and streams position / battery / landed state only once they are requested."""

    def __init__(self, port: int, script: Script, system_id: int = 1) -> None:
        self.port, self.script = port, script
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=1)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.requested: dict[int, float] = {}  # message id -> interval in µs
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> StandIn:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5)
        self.sock.close()

    def _send(self, msg: Any) -> None:
        if not self.script.silent:
            self.sock.sendto(msg.pack(self.mav), ("127.0.0.1", self.port))

    def _run(self) -> None:
        next_hb = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            s = self.script
            if now >= next_hb:
                next_hb = now + 0.2
                self._send(mavlink.MAVLink_heartbeat_message(2, s.autopilot, s.base_mode, s.custom_mode, 3, 3))
                self._send(mavlink.MAVLink_mission_current_message(s.seq, s.total))
                if 33 in self.requested:
                    alt = round(s.rel_alt_m * 1000)
                    pos = mavlink.MAVLink_global_position_int_message(0, 517880000, 42600000, alt, alt, 0, 0, 0, 0)
                    self._send(pos)
                if 1 in self.requested:
                    self._send(mavlink.MAVLink_sys_status_message(0, 0, 0, 0, 12000, -1, s.battery, 0, 0, 0, 0, 0, 0))
                if 245 in self.requested:
                    self._send(mavlink.MAVLink_extended_sys_state_message(0, s.landed))
            try:
                data = self.sock.recv(4096)
            except (TimeoutError, OSError):
                continue
            for m in self.parser.parse_buffer(data) or []:
                self._answer(m)

    def _answer(self, m: Any) -> None:
        """Acknowledge commands (recording message-interval requests); serve mission downloads."""
        s, kind, gcs = self.script, m.get_type(), (m.get_srcSystem(), m.get_srcComponent())
        home = 1 if s.autopilot == AP else 0
        if kind == "MISSION_REQUEST_LIST":
            self._send(mavlink.MAVLink_mission_count_message(*gcs, s.total + home if s.total or home else 0))
        elif kind == "MISSION_REQUEST_INT":
            self._send(mavlink.MAVLink_mission_item_int_message(*gcs, m.seq, 3, 16, 0, 1, 0, 0, 0, 0, 517880000,
                                                                42600000, 20.0))  # fmt: skip
        elif kind == "COMMAND_LONG":
            if m.command == 511:  # MAV_CMD_SET_MESSAGE_INTERVAL
                self.requested[int(m.param1)] = m.param2
            self._send(mavlink.MAVLink_command_ack_message(m.command, 0, 0, 0, *gcs))


async def _until(cond: object, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():  # type: ignore[operator]
            return True
        await asyncio.sleep(0.1)
    return False


def test_streams_requested_final_land_never_reached_then_done_then_lost() -> None:
    """An ArduCopter that streams nothing unasked: position, battery, landed state show once requested;
    MISSION_CURRENT's total is the item count; stuck at the final LAND it is done once landed and
    disarmed; when its link goes quiet it is lost and nothing is left to wait for."""
    (port,) = free_ports(1)
    script = Script(autopilot=int(AP), custom_mode=5)  # LOITER, disarmed, on the ground

    async def go() -> None:
        async with Watcher([port_url(port)], lost_after_s=1.0, rate_hz=5.0) as w:
            st = w.status[port_url(port)]
            assert await _until(lambda: st.lat_deg is not None and st.battery_pct is not None, 15.0), st
            assert {33, 1, 245, 42} <= set(stand_in.requested), stand_in.requested
            assert st.autopilot == "ArduPilot" and st.flight_mode == "LOITER" and st.armed is False
            assert st.battery_pct == 87 and st.landed_state == "ON_GROUND" and st.state == "ready"
            script.total = 7  # uploaded: 7 items after home
            assert await _until(lambda: st.items == 7, 5.0)
            script.base_mode, script.custom_mode, script.seq = ARMED, 3, 4  # armed, AUTO, past item 3
            script.rel_alt_m, script.landed = 30.0, IN_AIR
            assert await _until(lambda: st.state == "flying" and st.done_items == 3, 5.0), st
            assert st.flight_mode == "AUTO"
            script.seq, script.rel_alt_m = 7, 5.0  # the final LAND: never reported reached
            assert await _until(lambda: st.done_items == 6, 5.0)
            script.seq, script.rel_alt_m, script.landed = 1, 0.0, ON_GROUND  # landed: back to item 1, still armed
            await asyncio.sleep(1.0)
            assert st.done_items == 6 and st.armed and not st.done
            script.base_mode = 1  # "SIM Hit ground", "Disarming motors"
            assert await _until(lambda: st.done, 5.0), st
            assert st.done_items == 7 and w.all_done and w.settled
            script.silent = True
            assert await _until(lambda: st.lost, 5.0)
            assert st.state == "lost" and w.settled and not w.all_done

    with StandIn(port, script) as stand_in:
        asyncio.run(go())


def test_px4_termination_is_named_and_a_vehicle_never_heard_is_waiting() -> None:
    """PX4 in flight termination shows TERMINATION; an endpoint nobody answers on stays 'waiting',
    and counts as unheard (settled) only after the connect timeout."""
    port, quiet = free_ports(2)
    script = Script(autopilot=int(PX4), custom_mode=px4_mode(10), base_mode=ARMED)

    async def go() -> None:
        async with Watcher([port_url(port), port_url(quiet)], connect_timeout_s=1.5, lost_after_s=1.0) as w:
            st, nobody = w.status[port_url(port)], w.status[port_url(quiet)]
            assert await _until(lambda: st.flight_mode == "TERMINATION", 10.0), st
            assert st.autopilot == "PX4" and nobody.state == "waiting" and not w.settled
            assert await _until(lambda: w.unheard == [nobody], 5.0)
            assert not w.settled  # the PX4 is still there and not done
            script.silent = True
            assert await _until(lambda: w.settled, 5.0) and st.lost

    with StandIn(port, script):
        asyncio.run(go())


@pytest.mark.slow
def test_watch_before_upload_follows_the_new_mission_to_done() -> None:
    """Watching emulated vehicles (an ArduPilot and a PX4, one fleet) before anything is uploaded: the count
    follows the upload (not '7/0'), the flight is followed to done with position, battery and mode (AUTO on the
    ArduPilot, MISSION on the PX4), all items behind."""
    ports = free_ports(2)
    firmwares = (AP, PX4)
    specs = [vehicle_spec(f"drone-0{i + 1}", p, system_id=i + 1, firmware=fw, boot_s=2.0, lat_deg=51.788 + i * 2e-4)
             for i, (p, fw) in enumerate(zip(ports, firmwares, strict=True))]  # fmt: skip
    missions = [drone_mission(s.name, s.home_lat_deg, s.home_lon_deg) for s in specs]
    modes: dict[str, set[str]] = {port_url(p): set() for p in ports}

    async def go() -> None:
        async with Watcher([port_url(p) for p in ports], lost_after_s=3.0) as w:
            assert await _until(lambda: all(s.heard and s.items == 0 for s in w.status.values()), 15.0), w.status
            report = await dispatch([(m, port_url(p)) for m, p in zip(missions, ports, strict=True)], start=True)
            assert report.ok, report

            def seen() -> bool:
                for ep, s in w.status.items():
                    modes[ep].add(s.flight_mode)
                return w.all_done

            assert await _until(seen, 40.0), w.status
            for s, m in zip(w.status.values(), missions, strict=True):
                assert s.items == len(m.items) and s.done_items == s.items
                assert s.lat_deg is not None and s.battery_pct is not None and s.battery_pct < 100.0
                assert s.armed is False and not s.lost

    with FleetThread(specs, speedup=20.0):
        asyncio.run(go())
    assert "AUTO" in modes[port_url(ports[0])] and "MISSION" in modes[port_url(ports[1])], modes


@pytest.mark.slow
def test_vehicles_sharing_a_link_are_told_apart_by_system_id() -> None:
    """Two emulated vehicles on one UDP port (a radio mesh, PX4's GCS link 14550): one MAVSDK instance,
    each endpoint URL#sysid=N gets its own vehicle."""
    (port,) = free_ports(1)
    specs = [vehicle_spec(f"drone-0{k}", port, system_id=k, firmware=PX4, boot_s=1.0, lat_deg=51.788 + k * 1e-3)
             for k in (1, 2)]  # fmt: skip
    eps = [f"{port_url(port)}#sysid=2", f"{port_url(port)}#sysid=1"]

    async def go() -> None:
        async with Watcher(eps) as w:
            heard = lambda: all(s.heard and s.lat_deg is not None for s in w.status.values())  # noqa: E731
            assert await _until(heard, 15.0), w.status
            for ep, sid in zip(eps, (2, 1), strict=True):
                st = w.status[ep]
                assert st.system_id == sid and st.autopilot == "PX4"
                assert st.lat_deg is not None and abs(st.lat_deg - (51.788 + sid * 1e-3)) < 1e-6

    with FleetThread(specs, speedup=20.0):
        asyncio.run(go())
