"""Live state of every vehicle: position, battery, mission progress, flight mode, armed.

:class:`Watcher` listens on each link (one MAVSDK instance per link; several
vehicles may share one, told apart by ``URL#sysid=N``), keeps listening for
vehicles that have not answered yet, and keeps one :class:`VehicleStatus`
per endpoint up to date; the CLI renders them. What real autopilots need
(``../shared/sitl/README.md``):

- ArduCopter sends no position, battery or landed-state stream unless asked:
  the watcher requests them (MAVSDK ``set_rate_*`` and SET_MESSAGE_INTERVAL),
  and again whenever they stop arriving while heartbeats do (a rebooted
  vehicle forgets the request).
- The final NAV_LAND is never reported reached on ArduPilot (progress stops
  at N-1/N): a vehicle that flew and is disarmed again is done, N/N.
- Flight modes are decoded from the HEARTBEAT's custom_mode with each
  autopilot's own table (PX4's flight termination, ArduCopter's BRAKE or
  SMART_RTL are named, not "UNKNOWN").
- The item count follows new uploads: MISSION_CURRENT's ``total`` where the
  autopilot fills it (PX4 1.15, ArduPilot 4.5+), else the mission is read
  back when the vehicle is first heard and whenever it arms (after any upload,
  never during one).
- A vehicle heard before and silent for ``lost_after_s`` is lost.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from collections import defaultdict
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from typing import Any

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, MavsdkConnectionError
from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync, MavlinkMessage
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from ..mission import MavAutopilot
from .endpoints import split_sysid
from .link import ensure_executor

log = logging.getLogger(__name__)

MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_AUTOPILOT_INVALID = 8
MAV_SEVERITY_WARNING = 4
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MSG_SYS_STATUS, MSG_MISSION_CURRENT = 1, 42
NO_MISSION = 0xFFFF  # MISSION_CURRENT.total when the vehicle holds no mission
FLYING = {"IN_AIR", "TAKING_OFF", "LANDING"}
AUTOPILOT_NAMES = {int(MavAutopilot.ARDUPILOTMEGA): "ArduPilot", int(MavAutopilot.PX4): "PX4"}

# ArduCopter's custom_mode numbers (ArduCopter/mode.h)
COPTER_MODES = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL", 7: "CIRCLE",
    9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE", 16: "POSHOLD", 17: "BRAKE", 18: "THROW",
    19: "AVOID_ADSB", 20: "GUIDED_NOGPS", 21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG",
    25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL", 28: "TURTLE",
}  # fmt: skip
# PX4's custom_mode: main mode in bits 16-23, sub mode in bits 24-31 (commander/px4_custom_mode.h)
PX4_MAIN_MODES = {
    1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED",
    8: "RATTITUDE", 9: "SIMPLE", 10: "TERMINATION",
}  # fmt: skip
PX4_AUTO_MODES = {
    1: "READY", 2: "TAKEOFF", 3: "HOLD", 4: "MISSION", 5: "RETURN", 6: "LAND", 7: "RTGS", 8: "FOLLOW",
    9: "PRECLAND", 10: "VTOL_TAKEOFF", **{10 + k: f"EXTERNAL{k}" for k in range(1, 9)},
}  # fmt: skip
PX4_POSCTL_MODES = {0: "POSCTL", 1: "ORBIT", 2: "POSCTL_SLOW"}
MAV_STATES = {
    0: "UNINIT", 1: "BOOT", 2: "CALIBRATING", 3: "STANDBY", 4: "ACTIVE", 5: "CRITICAL", 6: "EMERGENCY",
    7: "POWEROFF", 8: "FLIGHT_TERMINATION",
}  # fmt: skip
# MAV_TYPEs flown with ArduCopter's mode table: quadrotor, coaxial, helicopter, hexa, octo, tri, dodeca, deca
COPTER_TYPES = {2, 3, 4, 13, 14, 15, 29, 35}


def mode_name(autopilot: int, vehicle_type: int, custom_mode: int) -> str:
    """The flight mode a HEARTBEAT's ``custom_mode`` means, in the autopilot's own words."""
    if autopilot == MavAutopilot.ARDUPILOTMEGA:
        if vehicle_type in COPTER_TYPES and custom_mode in COPTER_MODES:
            return COPTER_MODES[custom_mode]
        return f"mode {custom_mode}"
    if autopilot == MavAutopilot.PX4:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        if main == 4 and sub in PX4_AUTO_MODES:
            return PX4_AUTO_MODES[sub]
        if main == 3 and sub in PX4_POSCTL_MODES:
            return PX4_POSCTL_MODES[sub]
        if main in PX4_MAIN_MODES and main not in (3, 4):
            return PX4_MAIN_MODES[main]
        return f"mode {main}.{sub}"
    return f"mode {custom_mode}"


@dataclass(kw_only=True)
class VehicleStatus:
    """The latest state of one vehicle (mutable: updated as messages arrive).

    ``items``: mission items the vehicle flies (ArduPilot's home at seq 0 not
    counted); ``done_items``: how many of them are behind it."""

    endpoint: str
    name: str | None = None
    system_id: int | None = None
    autopilot: str = "-"
    autopilot_id: int | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_rel_m: float | None = None
    battery_pct: float | None = None
    flight_mode: str = "-"
    system_status: str = "-"
    armed: bool | None = None  # None until the first heartbeat says
    landed_state: str = "-"
    seq: int | None = None  # MISSION_CURRENT.seq
    items: int | None = None
    flew: bool = False
    done: bool = False
    peak_items: int = 0  # the most items behind it in this flight (ArduCopter goes back to item 1 on landing)
    message: str | None = None  # the last STATUSTEXT of severity WARNING or worse
    error: str | None = None  # the link could not be opened
    heard_at: float | None = None  # time.monotonic() of the last heartbeat
    position_at: float | None = None
    lost_after_s: float = 5.0

    @property
    def label(self) -> str:
        return self.name or self.endpoint.split("://", 1)[-1]

    @property
    def heard(self) -> bool:
        return self.heard_at is not None

    @property
    def lost(self) -> bool:
        """Heard before, silent for ``lost_after_s`` since."""
        return self.heard_at is not None and time.monotonic() - self.heard_at > self.lost_after_s

    @property
    def ardupilot(self) -> bool:
        return self.autopilot_id == MavAutopilot.ARDUPILOTMEGA

    @property
    def done_items(self) -> int:
        if self.items is None:
            return 0
        if self.done:
            return self.items
        if self.seq is None:
            return 0
        behind = self.seq - 1 if self.ardupilot else self.seq  # ArduPilot: seq 0 is home, 1 the first item
        if self.flew:
            behind = max(behind, self.peak_items)
        return max(0, min(self.items, behind))

    @property
    def progress(self) -> float:
        return self.done_items / self.items if self.items else 0.0

    @property
    def finished(self) -> bool:
        """Flew, and is now disarmed on the ground."""
        return self.done

    @property
    def state(self) -> str:
        """One word: connecting (not heard yet), failed, lost, done, flying or ready."""
        if self.error is not None:
            return "failed"
        if not self.heard:
            return "waiting"
        if self.lost:
            return "lost"
        if self.done:
            return "done"
        return "flying" if self.flew else "ready"

    def update_flew(self) -> None:
        in_air = self.landed_state in FLYING or (self.alt_rel_m is not None and self.alt_rel_m > 1.0)
        if self.armed and in_air:
            self.flew, self.done = True, False
        elif self.flew and self.armed is False and self.landed_state not in ("IN_AIR", "TAKING_OFF"):
            self.done = True


@dataclass(kw_only=True)
class _Attached:
    status: VehicleStatus
    system: Any
    telemetry: TelemetryAsync
    mission: MissionRawAsync
    direct: MavlinkDirectAsync
    tasks: list[asyncio.Task[None]] = field(default_factory=list)
    reading: bool = False  # a mission download is under way
    reread_seq: int | None = None  # the MISSION_CURRENT seq that made us read the mission again

    def destroy(self) -> None:
        for plugin in (self.telemetry, self.mission, self.direct):
            plugin.destroy()


class Watcher:
    """``async with Watcher(endpoints) as w:`` then read ``w.status`` while it runs.

    ``names`` gives endpoints a drone name; ``rate_hz`` is the position rate
    asked for; a vehicle not heard within ``connect_timeout_s`` of the start
    counts as not answering (:attr:`unheard`) but is still listened for."""

    def __init__(
        self,
        endpoints: list[str],
        *,
        names: dict[str, str] | None = None,
        connect_timeout_s: float = 10.0,
        lost_after_s: float = 5.0,
        rate_hz: float = 2.0,
    ) -> None:
        names = names or {}
        self.status = {
            ep: VehicleStatus(endpoint=ep, name=names.get(ep), lost_after_s=lost_after_s) for ep in endpoints
        }
        self.connect_timeout_s = connect_timeout_s
        self.rate_hz = rate_hz
        self.started_at = time.monotonic()
        self._instances: list[Mavsdk] = []
        self._attached: list[_Attached] = []
        self._tasks: list[asyncio.Task[None]] = []

    async def __aenter__(self) -> Watcher:
        ensure_executor(asyncio.get_running_loop())
        self.started_at = time.monotonic()
        links: dict[str, dict[int | None, VehicleStatus]] = defaultdict(dict)
        for ep, st in self.status.items():
            base, sysid = split_sysid(ep)
            links[base][sysid] = st
        for base, wanted in links.items():
            self._tasks.append(asyncio.create_task(self._serve(base, wanted)))
        return self

    async def __aexit__(self, *exc: object) -> None:
        for a in self._attached:
            if a.reading:  # do not leave a read-back blocking a thread until MAVSDK's timeout
                with contextlib.suppress(Exception):
                    await a.mission.cancel_mission_download()
        tasks = self._tasks + [t for a in self._attached for t in a.tasks]
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t
        for a in self._attached:
            a.destroy()
        for m in self._instances:
            m.destroy()

    @property
    def timed_out(self) -> bool:
        return time.monotonic() - self.started_at > self.connect_timeout_s

    @property
    def unheard(self) -> list[VehicleStatus]:
        """Vehicles not heard within ``connect_timeout_s`` of the start (empty before then)."""
        if not self.timed_out:
            return []
        return [s for s in self.status.values() if not s.heard and s.error is None]

    @property
    def settled(self) -> bool:
        """Nothing more to wait for: every vehicle is done, lost, failed, or never answered in time."""
        return all(s.done or s.lost or s.error is not None or s in self.unheard for s in self.status.values())

    @property
    def all_done(self) -> bool:
        return all(s.done and not s.lost for s in self.status.values())

    # -- links ---------------------------------------------------------------------------
    async def _serve(self, url: str, wanted: dict[int | None, VehicleStatus]) -> None:
        """Open ``url`` and attach each wanted vehicle (by system id, or the first autopilot) when it appears."""
        mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        self._instances.append(mavsdk)
        try:
            await mavsdk.add_any_connection(url)
        except MavsdkConnectionError as exc:  # port in use, no such serial device
            for st in wanted.values():
                st.error = f"cannot open the link ({exc})"
            return
        pending = dict(wanted)
        taken: set[int] = set()
        while pending:
            for system in await mavsdk.get_systems():
                if not await system.has_autopilot():
                    continue
                sid = await system.get_system_id()
                if sid in taken:
                    continue
                target = pending.pop(sid) if sid in pending else pending.pop(None) if None in pending else None
                if target is None:
                    continue
                taken.add(sid)
                self._attach(target, system, sid)
            await asyncio.sleep(0.2)

    def _attach(self, st: VehicleStatus, system: Any, sid: int) -> None:
        a = _Attached(
            status=st, system=system, telemetry=TelemetryAsync(system), mission=MissionRawAsync(system),
            direct=MavlinkDirectAsync(system),
        )  # fmt: skip
        self._attached.append(a)
        st.system_id = sid
        tel = a.telemetry

        def on_position(p: Any) -> None:
            st.lat_deg, st.lon_deg, st.alt_rel_m = p.latitude_deg, p.longitude_deg, p.relative_altitude_m
            st.position_at = time.monotonic()
            st.update_flew()

        def on_battery(b: Any) -> None:
            if b.remaining_percent == b.remaining_percent and b.remaining_percent >= 0:  # not NaN, not "unknown"
                st.battery_pct = b.remaining_percent

        def on_landed(s: Any) -> None:
            if s.name != "UNKNOWN":
                st.landed_state = s.name
            st.update_flew()

        streams: list[tuple[Callable[[], AsyncIterator[Any]], Callable[[Any], None]]] = [
            (tel.subscribe_position, on_position),
            (tel.subscribe_battery, on_battery),
            (tel.subscribe_landed_state, on_landed),
            (lambda: a.direct.subscribe_message("HEARTBEAT"), lambda m: self._on_heartbeat(a, m)),
            (lambda: a.direct.subscribe_message("MISSION_CURRENT"), lambda m: self._on_mission_current(a, m)),
            (lambda: a.direct.subscribe_message("STATUSTEXT"), lambda m: self._on_statustext(a, m)),
            (a.mission.subscribe_mission_changed, lambda _: self._read_count(a)),  # uploaded over this link
        ]
        for sub, fn in streams:
            a.tasks.append(asyncio.create_task(_pump(sub, fn)))
        a.tasks.append(asyncio.create_task(self._keep_streams(a)))

    # -- messages ------------------------------------------------------------------------
    def _fields(self, a: _Attached, m: MavlinkMessage) -> dict[str, Any] | None:
        if m.system_id != a.status.system_id:
            return None  # another vehicle on a shared link
        try:
            got: dict[str, Any] = json.loads(m.fields_json)
        except ValueError:
            return None
        return got

    def _on_heartbeat(self, a: _Attached, m: MavlinkMessage) -> None:
        f = self._fields(a, m)
        if f is None or f.get("autopilot") == MAV_AUTOPILOT_INVALID or m.component_id != 1:
            return
        st = a.status
        first = st.heard_at is None
        st.heard_at = time.monotonic()
        autopilot = int(f.get("autopilot", 0))
        st.autopilot_id = autopilot
        st.autopilot = AUTOPILOT_NAMES.get(autopilot, f"autopilot {autopilot}")
        st.flight_mode = mode_name(autopilot, int(f.get("type", 0)), int(f.get("custom_mode", 0)))
        st.system_status = MAV_STATES.get(int(f.get("system_status", 0)), str(f.get("system_status")))
        was_armed = st.armed
        st.armed = bool(int(f.get("base_mode", 0)) & MAV_MODE_FLAG_SAFETY_ARMED)
        armed_now = st.armed and was_armed is False
        if armed_now:
            st.flew = st.done = False  # a new flight
            st.peak_items = 0
        st.update_flew()
        if first or armed_now:
            self._read_count(a)  # first heard, or armed: any upload is over by now

    def _on_mission_current(self, a: _Attached, m: MavlinkMessage) -> None:
        f = self._fields(a, m)
        if f is None:
            return
        st = a.status
        st.seq = int(f.get("seq", 0))
        if st.flew:
            st.peak_items = st.done_items
        total = int(f.get("total", 0) or 0)
        if total == NO_MISSION:
            st.items = 0
        elif total > 0:
            st.items = total  # excludes ArduPilot's home, as MAVLink says
        elif total == 0 and st.items is not None and st.seq > st.items - (0 if st.ardupilot else 1) != a.reread_seq:
            a.reread_seq = st.seq  # beyond the last item we know of: the mission changed, read it again
            self._read_count(a)

    def _on_statustext(self, a: _Attached, m: MavlinkMessage) -> None:
        f = self._fields(a, m)
        if f is not None and f.get("text") and int(f.get("severity", 7)) <= MAV_SEVERITY_WARNING:
            a.status.message = str(f["text"]).strip()  # "PreArm: ...", failsafes; not "Mission: 4 WP"

    def _read_count(self, a: _Attached) -> None:
        if not a.reading:
            a.reading = True
            a.tasks.append(asyncio.create_task(self._download_count(a)))

    async def _download_count(self, a: _Attached) -> None:
        """The number of items on the vehicle, read back (for autopilots whose MISSION_CURRENT has no total)."""
        try:
            items = await a.mission.download_mission()
        except Exception as exc:  # MissionRawError: no mission, busy, timeout; the next arming tries again
            log.info("%s: mission not read back: %s", a.status.endpoint, exc)
            return
        finally:
            a.reading = False
        st = a.status
        home = 1 if st.ardupilot and items else 0
        st.items = len(items) - home

    # -- streams -------------------------------------------------------------------------
    async def _keep_streams(self, a: _Attached, period_s: float = 5.0) -> None:
        """Ask for the streams once the vehicle is heard (even if another ground station already
        did: it may have asked for position but not MISSION_CURRENT), and again while heartbeats
        come but positions do not (a rebooted vehicle forgets)."""
        last_asked: float | None = None
        while True:
            st, now = a.status, time.monotonic()
            heard = st.heard_at is not None and now - st.heard_at < period_s
            stale = st.position_at is None or now - st.position_at > period_s
            due = last_asked is None or (stale and now - last_asked >= period_s)
            if heard and due:
                last_asked = now
                await self._request_streams(a)
            await asyncio.sleep(0.5)

    async def _request_streams(self, a: _Attached) -> None:
        tel, hz = a.telemetry, self.rate_hz
        calls: list[Callable[[], Any]] = [
            lambda: tel.set_rate_position(hz),
            lambda: tel.set_rate_battery(1.0),
            lambda: tel.set_rate_landed_state(1.0),
            lambda: self._set_interval(a, MSG_SYS_STATUS, 1.0),
            lambda: self._set_interval(a, MSG_MISSION_CURRENT, 1.0),
        ]
        for call in calls:
            try:
                await call()
            except Exception as exc:  # TelemetryError / MavlinkDirectError: unsupported, or no answer
                log.info("%s: stream request: %s", a.status.endpoint, exc)

    async def _set_interval(self, a: _Attached, msg_id: int, hz: float) -> None:
        sid = a.status.system_id or 1
        fields = {"target_system": sid, "target_component": 1, "command": MAV_CMD_SET_MESSAGE_INTERVAL,
                  "confirmation": 0, "param1": float(msg_id), "param2": 1e6 / hz, "param3": 0.0, "param4": 0.0,
                  "param5": 0.0, "param6": 0.0, "param7": 0.0}  # fmt: skip
        cmd = MavlinkMessage(message_name="COMMAND_LONG", target_system_id=sid, target_component_id=1,
                             fields_json=json.dumps(fields))  # fmt: skip
        await a.direct.send_command(cmd)


async def _pump(subscribe: Callable[[], AsyncIterator[Any]], on_value: Callable[[Any], None]) -> None:
    async for value in subscribe():
        try:
            on_value(value)
        except Exception:  # a malformed message must not end the subscription
            log.exception("watch: message not understood")
