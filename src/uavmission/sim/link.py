"""The emulated vehicle's radio: UDP on loopback between MAVSDK and the ground station.

MAVSDK runs with a ``raw://`` connection; this class carries its bytes over
a UDP socket to ``127.0.0.1:port`` (where the ground station listens, the
PX4 SITL convention) and back. On the way it makes the server component
look and behave like a real autopilot where MAVSDK's server plugins cannot:

- HEARTBEAT: MAVSDK sends MAV_AUTOPILOT_GENERIC / MAV_TYPE_GENERIC; we send
  the firmware's autopilot, a quadrotor, the armed flag and the flight mode
  in the firmware's custom-mode encoding, so a ground station's MAVSDK
  picks the right dialect.
- ArduPilot's DO_SET_MODE carries ArduCopter mode numbers, which MAVSDK's
  action_server decodes as PX4 modes: we translate them on the way in.
- ArduPilot's download normalisation (FORMATS.md): seq 0 comes back as the
  vehicle's own home, hold times as whole seconds, unused params zeroed,
  altitude in centimetres. NaN outside p4 of WAYPOINT/TAKEOFF/LAND, unknown
  commands or frames are refused with the MAV_MISSION_RESULT ArduPilot sends.
- Boot and pre-arm as the real autopilots (../shared/sitl/README.md): HEARTBEAT
  system_status BOOT at first, and a mission upload during BOOT answered with
  MAV_MISSION_NO_SPACE (ArduCopter); arming refused with the firmware's result
  (ArduCopter MAV_RESULT_FAILED, PX4 DENIED) and its reason as STATUSTEXT.
  PX4 1.15 sends its reasons as events (the MAVLink events protocol, which
  needs the component's event metadata served over MAVLink FTP); the emulator
  sends the same text as STATUSTEXT instead, which ground stations read too.
- ArduCopter sends no position or battery stream until one is requested
  (SET_MESSAGE_INTERVAL, MAVSDK's ``set_rate_*``): GLOBAL_POSITION_INT,
  BATTERY_STATUS and SYS_STATUS are dropped until then.
- Faults for tests (:class:`Faults`): reject uploads, drop the link after K
  items, never answer.
- Messages addressed to another system id are dropped, as an autopilot on a
  shared link (radio mesh, one UDP port for several vehicles) ignores them.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from ..mission import MavAutopilot, MavCmd, MavFrame, MavMissionResult, MavResult, MavType
from .modes import COPTER_MODES_FLOWN, FlightMode, Px4AutoMode, Px4MainMode, ardupilot_to_px4, encode_custom_mode

MAV_CMD_DO_SET_MODE = 176
MAV_CMD_MISSION_START = 300  # MAVSDK sends it to ArduPilot after switching to AUTO
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_STATE_BOOT, MAV_STATE_STANDBY, MAV_STATE_ACTIVE = 1, 3, 4
MAV_SEVERITY_CRITICAL, MAV_SEVERITY_INFO = 2, 6
# Streams ArduCopter sends only when asked: GLOBAL_POSITION_INT, BATTERY_STATUS, SYS_STATUS.
ON_REQUEST_STREAMS = {33: "GLOBAL_POSITION_INT", 147: "BATTERY_STATUS", 1: "SYS_STATUS"}
NAN_OK_P4 = {MavCmd.NAV_WAYPOINT, MavCmd.NAV_TAKEOFF, MavCmd.NAV_LAND}


@dataclass(frozen=True, kw_only=True)
class Faults:
    """Faults to inject. ``drop_uploads`` = how many uploads lose the link (None: every one)."""

    reject: MavMissionResult | None = None
    drop_after_items: int | None = None
    drop_uploads: int | None = None
    drop_s: float = 4.0
    silent: bool = False


@dataclass(kw_only=True)
class LinkState:
    """What the heartbeat and the download rewrite need to know about the vehicle."""

    armed: bool = False
    mode: FlightMode = FlightMode.HOLD
    home_lat_deg: float = 0.0
    home_lon_deg: float = 0.0
    home_alt_amsl_m: float = 0.0
    booting: bool = False  # HEARTBEAT system_status BOOT; uploads refused with NO_SPACE
    streams_on_request: bool = False  # ArduCopter: no position/battery until SET_MESSAGE_INTERVAL
    copter_mode: int | None = None  # ArduCopter: the mode number last set by DO_SET_MODE (None: from ``mode``)


# What the vehicle answers to a command it handles itself: a MAV_RESULT and maybe a STATUSTEXT.
Answer = tuple[MavResult, str | None]


def _repack(original: Any, msg: Any) -> bytes:
    enc = mavlink.MAVLink(None, srcSystem=original.get_srcSystem(), srcComponent=original.get_srcComponent())
    enc.seq = original.get_seq()
    data: bytes = msg.pack(enc)
    return data


class UdpLink:
    """Bytes between a MAVSDK ``raw://`` connection and ``127.0.0.1:port``."""

    def __init__(
        self,
        *,
        port: int,
        system_id: int,
        firmware: MavAutopilot,
        state: LinkState,
        faults: Faults,
        to_mavsdk: Callable[[bytes], None],
        on_mission_start: Callable[[], Answer] | None = None,
        on_arm_ack: Callable[[bool], None] | None = None,
        on_arm_request: Callable[[bool], Answer | None] | None = None,
        on_mission_mode: Callable[[], Answer | None] | None = None,
    ) -> None:
        self._on_mission_start = on_mission_start
        self._on_arm_ack = on_arm_ack
        self._on_arm_request = on_arm_request
        self._on_mission_mode = on_mission_mode
        self.requested_streams: set[int] = set()
        self._text_enc = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=1)
        self._arm_requested: bool | None = None
        self.port = port
        self.system_id = system_id
        self.firmware = firmware
        self.state = state
        self.faults = faults
        self._to_mavsdk = to_mavsdk
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 0))
        self._sock.setblocking(False)
        self._out_parser = mavlink.MAVLink(None)
        self._out_parser.robust_parsing = True
        self._in_parser = mavlink.MAVLink(None)
        self._in_parser.robust_parsing = True
        self._lock = threading.Lock()
        self._down_until = 0.0
        self._items_this_upload = 0
        self._uploads_dropped = 0
        self.uploads_started = 0

    def close(self) -> None:
        self._sock.close()

    @property
    def down(self) -> bool:
        return self.faults.silent or time.monotonic() < self._down_until

    # -- vehicle -> ground station (called on MAVSDK's thread) -------------------------
    def from_mavsdk(self, data: bytes) -> None:
        with self._lock:
            if self.down:
                return
            msgs = self._out_parser.parse_buffer(data) or []
            if msgs:
                data = b"".join(self._rewrite_out(m) for m in msgs)
        if data:
            self._send(data)

    def status_text(self, text: str, severity: int = MAV_SEVERITY_CRITICAL) -> None:
        """Send a STATUSTEXT, as the autopilot (component 1) does with its refusals."""
        if self.down:
            return
        msg = mavlink.MAVLink_statustext_message(severity, text.encode("utf-8")[:50], 0, 0)
        with self._lock:
            data = msg.pack(self._text_enc)
        self._send(data)

    def _send(self, data: bytes) -> None:
        with contextlib.suppress(OSError):  # nobody listening yet: a radio would lose it too
            self._sock.sendto(data, ("127.0.0.1", self.port))

    def _rewrite_out(self, m: Any) -> bytes:
        kind = m.get_type()
        if kind == "HEARTBEAT" and m.get_srcComponent() == 1:
            st = self.state
            base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if st.armed else 0)
            status = MAV_STATE_BOOT if st.booting else (MAV_STATE_ACTIVE if st.armed else MAV_STATE_STANDBY)
            custom = st.copter_mode if st.copter_mode is not None else encode_custom_mode(self.firmware, st.mode)
            hb = mavlink.MAVLink_heartbeat_message(int(MavType.QUADROTOR), int(self.firmware), base, custom, status, 3)
            return _repack(m, hb)
        msg_id = m.get_msgId()
        if self.state.streams_on_request and msg_id in ON_REQUEST_STREAMS and msg_id not in self.requested_streams:
            return b""

        if kind == "MISSION_ITEM_INT" and m.mission_type == 0 and self.firmware == MavAutopilot.ARDUPILOTMEGA:
            return _repack(m, self._ardupilot_download(m))
        if (
            kind == "COMMAND_ACK"
            and m.command == MAV_CMD_COMPONENT_ARM_DISARM
            and m.result == MavResult.ACCEPTED
            and self._arm_requested is not None
            and self._on_arm_ack is not None
        ):
            # A real autopilot is armed before it acknowledges; MAVSDK tells the vehicle later,
            # on another thread. Settle the state now, so a MISSION_START right after the ack
            # (as our uploader sends) finds the vehicle armed.
            self._on_arm_ack(self._arm_requested)
        buf: bytes = m.get_msgbuf()
        return buf

    def _ardupilot_download(self, m: Any) -> Any:
        p = [m.param1, m.param2, m.param3, m.param4]
        frame, x, y, z = m.frame, m.x, m.y, round(m.z * 100.0) / 100.0
        if m.seq == 0:
            st = self.state
            frame, p = int(MavFrame.GLOBAL), [0.0, 0.0, 0.0, 0.0]
            x, y = round(st.home_lat_deg * 1e7), round(st.home_lon_deg * 1e7)
            z = st.home_alt_amsl_m
        elif m.command == MavCmd.NAV_WAYPOINT:
            p = [float(math.trunc(p[0])) if math.isfinite(p[0]) else 0.0, 0.0, 0.0, 0.0]
        elif m.command == MavCmd.NAV_RETURN_TO_LAUNCH:
            frame, p, x, y, z = int(MavFrame.GLOBAL), [0.0, 0.0, 0.0, 0.0], 0, 0, 0.0
        elif m.command == MavCmd.NAV_LAND:
            p[3] = math.copysign(1.0, p[3]) if math.isfinite(p[3]) else 1.0
        elif m.command == MavCmd.NAV_LOITER_TIME:
            p[2] = math.copysign(1.0, p[2]) if math.isfinite(p[2]) else 1.0
        elif m.command == MavCmd.DO_SET_CAM_TRIGG_DIST:  # AP_Mission keeps the distance and the trigger flag
            p = [p[0], 0.0, p[2], 0.0]
        return mavlink.MAVLink_mission_item_int_message(
            m.target_system, m.target_component, m.seq, frame, m.command, m.current,
            m.autocontinue, p[0], p[1], p[2], p[3], x, y, z, m.mission_type,
        )  # fmt: skip

    # -- ground station -> vehicle -----------------------------------------------------
    async def pump(self) -> None:
        """Receive from the ground station and feed MAVSDK, until cancelled."""
        loop = asyncio.get_running_loop()
        while True:
            try:
                data = await loop.sock_recv(self._sock, 65536)
            except OSError:
                await asyncio.sleep(0.05)  # ICMP port unreachable: the GCS is not up yet
                continue
            if self.down:
                continue
            msgs = self._in_parser.parse_buffer(data) or []
            out = []
            for m in msgs:
                if getattr(m, "target_system", 0) not in (0, self.system_id):
                    continue  # for another vehicle on a shared link
                fwd = self._rewrite_in(m)
                if fwd is not None:
                    out.append(fwd)
            if out or not msgs:
                self._to_mavsdk(b"".join(out) if msgs else data)

    def _nack(self, m: Any, result: MavMissionResult) -> None:
        ack = mavlink.MAVLink_mission_ack_message(m.get_srcSystem(), m.get_srcComponent(), int(result), 0)
        enc = mavlink.MAVLink(None, srcSystem=m.target_system, srcComponent=m.target_component)
        self._send(ack.pack(enc))

    def _rewrite_in(self, m: Any) -> bytes | None:
        kind = m.get_type()
        if kind == "MISSION_COUNT" and m.mission_type == 0:
            self.uploads_started += 1
            self._items_this_upload = 0
            if self.state.booting and self.firmware == MavAutopilot.ARDUPILOTMEGA:
                self._nack(m, MavMissionResult.MAV_MISSION_NO_SPACE)  # the mission store is not up yet
                return None
            if self.faults.reject is not None:
                self._nack(m, self.faults.reject)
                return None
        elif kind == "MISSION_ITEM_INT" and m.mission_type == 0:
            self._items_this_upload += 1
            f = self.faults
            budget = f.drop_uploads is None or self._uploads_dropped < f.drop_uploads
            if f.drop_after_items is not None and budget and self._items_this_upload > f.drop_after_items:
                self._uploads_dropped += 1
                self._down_until = time.monotonic() + f.drop_s
                return None
            refusal = self._refuse_item(m)
            if refusal is not None:
                self._nack(m, refusal)
                return None
        elif kind == "COMMAND_LONG" and m.command == MAV_CMD_SET_MESSAGE_INTERVAL:
            if m.param2 < 0:
                self.requested_streams.discard(int(m.param1))
            else:
                self.requested_streams.add(int(m.param1))
        elif kind == "COMMAND_LONG" and m.command == MAV_CMD_COMPONENT_ARM_DISARM:
            self._arm_requested = m.param1 > 0.5
            answer = self._on_arm_request(self._arm_requested) if self._on_arm_request else None
            if answer is not None:
                self._answer(m, answer)
                return None
        elif kind == "COMMAND_LONG" and m.command == MAV_CMD_MISSION_START and self._on_mission_start:
            self._answer(m, self._on_mission_start())
            return None
        elif (
            kind == "COMMAND_LONG"
            and m.command == MAV_CMD_DO_SET_MODE
            and self.firmware == MavAutopilot.PX4
            and self._on_mission_mode is not None
            and (int(m.param2), int(m.param3)) == (int(Px4MainMode.AUTO), int(Px4AutoMode.MISSION))
        ):
            answer = self._on_mission_mode()  # PX4 checks the mission when switched to MISSION
            if answer is not None:
                self._answer(m, answer)
                return None
        elif (
            kind == "COMMAND_LONG" and m.command == MAV_CMD_DO_SET_MODE and self.firmware == MavAutopilot.ARDUPILOTMEGA
        ):
            self.state.copter_mode = int(m.param2)  # what the heartbeat says from now on (BRAKE, GUIDED, ...)
            if int(m.param2) not in COPTER_MODES_FLOWN:
                # a mode the emulator does not fly (BRAKE, STABILIZE on the ground): ArduCopter accepts it
                self._answer(m, (MavResult.ACCEPTED, None))
                return None
            main, sub = ardupilot_to_px4(int(m.param2))
            cmd = mavlink.MAVLink_command_long_message(
                m.target_system, m.target_component, m.command, m.confirmation,
                m.param1, float(main), float(sub), 0.0, 0.0, 0.0, 0.0,
            )  # fmt: skip
            return _repack(m, cmd)
        buf: bytes = m.get_msgbuf()
        return buf

    def _answer(self, m: Any, answer: Answer) -> None:
        """COMMAND_ACK for a command the vehicle handles itself; its reason as STATUSTEXT first."""
        result, text = answer
        if text:
            self.status_text(text)
        ack = mavlink.MAVLink_command_ack_message(
            m.command, int(result), 255, 0, m.get_srcSystem(), m.get_srcComponent()
        )
        enc = mavlink.MAVLink(None, srcSystem=m.target_system, srcComponent=m.target_component)
        self._send(ack.pack(enc))

    def _refuse_item(self, m: Any) -> MavMissionResult | None:
        try:
            cmd = MavCmd(m.command)
        except ValueError:
            return MavMissionResult.MAV_MISSION_UNSUPPORTED
        if m.frame not in (0, 2, 3, 5, 6):
            return MavMissionResult.MAV_MISSION_UNSUPPORTED_FRAME
        if self.firmware != MavAutopilot.ARDUPILOTMEGA:
            return None
        params = (m.param1, m.param2, m.param3, m.param4)
        for k, v in enumerate(params):
            if math.isnan(v) and not (k == 3 and cmd in NAN_OK_P4):
                return MavMissionResult(MavMissionResult.MAV_MISSION_INVALID_PARAM1 + k)
        return None
