"""One ground-station link to one autopilot: connect, upload, download, arm and start.

What the real autopilots do (../shared/sitl/README.md), and how we meet it:
ArduCopter reports system_status BOOT at first and refuses an upload then with
MAV_MISSION_NO_SPACE (we wait for it to leave BOOT, and retry that refusal
while it boots); it refuses arming with MAV_RESULT_FAILED and says why in
STATUSTEXT until its EKF converges (we retry FAILED as well as
TEMPORARILY_REJECTED, for as long as ``arm_timeout_s`` of wall time, and keep
the last reason); it sends no position or battery unless asked (we ask, with
``set_rate_*``). PX4 1.15 sends its reasons (pre-arm, "First waypoint too far
away") as events: we read MAVSDK's events plugin as well as STATUSTEXT.
ArduCopter stays in AUTO after a mission has landed, and MAVSDK's arm() switches
an ArduPilot vehicle in AUTO to its "hold" mode first, BRAKE, in which ArduCopter
refuses to arm ("Arm: BRAKE mode not armable", measured on SITL 4.7 between two
sorties of a campaign): before arming we switch such a vehicle to GUIDED.
:meth:`VehicleLink.start_monitor` starts the subscriptions that keep
:attr:`VehicleLink.state` current.

One MAVSDK instance per link keeps vehicles apart (FORMATS.md); vehicles
sharing a link (``URL#sysid=N``) share its instance and are matched by system
id (:meth:`VehicleLink.connect_shared`). Every
blocking MAVSDK call runs on the loop's executor (see :func:`ensure_executor`);
MAVSDK's own transfer timeouts bound them, so nothing is cancelled mid-call.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import json
import logging
import math
import time
from collections import deque
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from typing import Any

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, MavsdkConnectionError
from mavsdk.asyncio.plugins.action import ActionAsync, ActionError
from mavsdk.asyncio.plugins.events import EventsAsync
from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync, MavlinkMessage
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync, MissionRawError
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.autopilot import Autopilot
from mavsdk.exceptions import MavsdkError

from ..mission import COPTER_GUIDED, COPTER_NOT_ARMABLE, MavAutopilot
from .endpoints import split_sysid
from .errors import LinkLostError, LinkOpenError, MissionRejectedError, NoAnswerError, StartError, VehicleError
from .results import mission_result_name

log = logging.getLogger(__name__)
RETRYABLE = {"TIMEOUT", "NO_SYSTEM", "BUSY", "TRANSFER_CANCELLED"}
# MAV_RESULT_FAILED (MAVSDK: FAILED) is what ArduCopter answers during its pre-arm checks.
ARM_RETRYABLE = {"COMMAND_DENIED", "TIMEOUT", "BUSY", "TEMPORARILY_REJECTED", "NO_SYSTEM", "UNKNOWN", "FAILED"}
MAV_STATE = {0: "UNINIT", 1: "BOOT", 2: "CALIBRATING", 3: "STANDBY", 4: "ACTIVE", 5: "CRITICAL", 6: "EMERGENCY"}
BOOTING = {"BOOT", "CALIBRATING"}
NO_SPACE = "MAV_MISSION_NO_SPACE"
ANNOUNCEMENTS = {"Arming motors", "Disarming motors"}  # ArduCopter's state changes, never a refusal's reason
MAV_CMD_DO_SET_MODE = 176
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MODE_SWITCH_WAIT_S = 3.0
Progress = Callable[[str], None]


def _quiet(_: str) -> None:
    pass


@dataclass(kw_only=True)
class LinkTelemetry:
    """The latest of what the vehicle said (None: not heard yet); updated by the monitor's tasks."""

    system_status: str | None = None
    armed: bool | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_rel_m: float | None = None
    battery_pct: float | None = None
    landed_state: str | None = None
    texts: deque[tuple[float, str]] = field(default_factory=lambda: deque(maxlen=50))  # (monotonic s, text)
    boot_seen_at: float | None = None
    heard_at: float | None = None  # monotonic s of the last heartbeat
    mission_seq: int | None = None  # MISSION_CURRENT.seq: the item being flown
    reached_seq: int | None = None  # MISSION_ITEM_REACHED.seq: the last item the vehicle says it reached
    custom_mode: int | None = None  # HEARTBEAT.custom_mode (ArduCopter: its mode number)

    @property
    def has_position(self) -> bool:
        """A position fix: ArduPilot sends 0,0 before its EKF has an origin."""
        return self.lat_deg is not None and self.lon_deg is not None and (self.lat_deg != 0.0 or self.lon_deg != 0.0)

    def last_text(self, since: float | None = None) -> str | None:
        for t, text in reversed(self.texts):
            if since is None or t >= since:
                return text
        return None

    def reason_since(self, since: float) -> str | None:
        """The first text after ``since`` that can be a refusal's reason (not an announcement such as
        ArduCopter's "Arming motors", which trails a re-arm and once stood in for "requires position")."""
        for t, text in self.texts:
            if t >= since and text.strip() not in ANNOUNCEMENTS:
                return text
        return None


_EXECUTOR_WORKERS = 64


def ensure_executor(loop: asyncio.AbstractEventLoop) -> None:
    """MAVSDK's asyncio wrapper runs blocking calls on the default executor; give it room
    for every vehicle at once (the stock one has ``cpu + 4`` threads: 6 on 2 cores)."""
    if not getattr(loop, "_uavmission_executor", False):
        loop.set_default_executor(concurrent.futures.ThreadPoolExecutor(max_workers=_EXECUTOR_WORKERS))
        loop._uavmission_executor = True  # type: ignore[attr-defined]


@dataclass(frozen=True, kw_only=True)
class Retry:
    """How hard to try: transfers ``attempts`` times; after a timeout wait ``backoff_s`` (long
    enough for MAVSDK to notice missing heartbeats), then up to ``reconnect_s`` for the link."""

    attempts: int = 3
    backoff_s: float = 1.5
    reconnect_s: float = 10.0
    arm_timeout_s: float = 90.0
    arm_interval_s: float = 1.0
    boot_timeout_s: float = 60.0  # wait this long for a vehicle to leave system_status BOOT
    progress_every_s: float = 5.0  # repeat a "still waiting" line this often


class _Instance:
    """One MAVSDK instance on one link; the vehicle links on it share it, the last to close destroys it."""

    def __init__(self) -> None:
        self.mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        self.users = 0

    async def open(self, url: str) -> None:
        try:
            await self.mavsdk.add_any_connection(url)
        except MavsdkConnectionError as exc:  # port in use, no such serial device, bad URL
            raise LinkOpenError(url, f"cannot open the link ({exc})") from None

    def release(self) -> None:
        self.users -= 1
        if self.users <= 0:
            self.mavsdk.destroy()


async def _wait_systems(mavsdk: Mavsdk, wanted: set[int], timeout_s: float) -> dict[int, Any]:
    """The autopilots on ``mavsdk`` by system id, once all of ``wanted`` showed up or ``timeout_s`` passed."""
    end = time.monotonic() + timeout_s
    found: dict[int, Any] = {}
    while True:
        for system in await mavsdk.get_systems():
            if await system.has_autopilot():
                found.setdefault(await system.get_system_id(), system)
        if wanted <= found.keys() or time.monotonic() >= end:
            return found
        await asyncio.sleep(0.1)


class VehicleLink:
    """A connected autopilot; create with :meth:`connect` or :meth:`connect_shared`, end with :meth:`close`."""

    def __init__(self, endpoint: str, instance: _Instance) -> None:
        self.endpoint = endpoint
        self._instance: _Instance | None = instance
        instance.users += 1
        self.system: Any = None
        self.system_id = 0
        self.autopilot = MavAutopilot.PX4
        self.autopilot_name = "unknown"
        self.mission: Any = None
        self.action: Any = None
        self.telemetry: Any = None
        self.direct: Any = None
        self.state = LinkTelemetry()
        self._monitor_plugins: list[Any] = []
        self._tasks: list[asyncio.Task[None]] = []

    async def _attach(self, system: Any) -> None:
        self.system = system
        self.system_id = await system.get_system_id()
        kind = await system.autopilot_type()
        self.autopilot_name = {Autopilot.ARDUPILOT: "ArduPilot", Autopilot.PX4: "PX4"}.get(kind, kind.name)
        self.autopilot = MavAutopilot.ARDUPILOTMEGA if kind == Autopilot.ARDUPILOT else MavAutopilot.PX4
        self.mission = MissionRawAsync(system)
        self.action = ActionAsync(system)

    @classmethod
    async def connect(cls, endpoint: str, *, timeout_s: float) -> VehicleLink:
        """Open ``endpoint`` and wait for an autopilot (the one with ``#sysid=N`` if given);
        :class:`NoAnswerError` after ``timeout_s``."""
        base, sysid = split_sysid(endpoint)
        if sysid is not None:
            found = (await cls.connect_shared(base, [sysid], timeout_s=timeout_s))[sysid]
            if isinstance(found, VehicleError):
                raise found
            return found
        ensure_executor(asyncio.get_running_loop())
        instance = _Instance()
        link = cls(endpoint, instance)
        try:
            await instance.open(endpoint)
            system = await instance.mavsdk.first_autopilot(timeout_s=timeout_s)
            if system is None:
                raise NoAnswerError(endpoint, f"no autopilot heartbeat within {timeout_s:g} s")
            await link._attach(system)
        except BaseException:
            link.close()
            raise
        return link

    @classmethod
    async def connect_shared(
        cls, url: str, system_ids: list[int], *, timeout_s: float
    ) -> dict[int, VehicleLink | VehicleError]:
        """One MAVSDK instance on ``url``, and a link (endpoint ``url#sysid=N``) to each of
        ``system_ids`` that shows up within ``timeout_s``; an error for each that does not."""
        ensure_executor(asyncio.get_running_loop())
        instance = _Instance()
        instance.users += 1  # held while waiting, so no link's close destroys it early
        out: dict[int, VehicleLink | VehicleError] = {}
        try:
            try:
                await instance.open(url)
            except LinkOpenError as exc:
                return {sid: LinkOpenError(f"{url}#sysid={sid}", exc.reason) for sid in system_ids}
            systems = await _wait_systems(instance.mavsdk, set(system_ids), timeout_s)
            for sid in system_ids:
                endpoint = f"{url}#sysid={sid}"
                if sid not in systems:
                    why = f"no autopilot with system id {sid} on {url} within {timeout_s:g} s"
                    out[sid] = NoAnswerError(endpoint, why)
                    continue
                link = cls(endpoint, instance)
                out[sid] = link
                await link._attach(systems[sid])
        except BaseException:
            for v in out.values():
                if isinstance(v, VehicleLink):
                    v.close()
            raise
        finally:
            instance.release()
        return out

    @property
    def ardupilot(self) -> bool:
        return self.autopilot == MavAutopilot.ARDUPILOTMEGA

    def close(self) -> None:
        for t in self._tasks:
            t.cancel()
        self._tasks.clear()
        for plugin in (self.mission, self.action, *self._monitor_plugins):
            if plugin is not None:
                plugin.destroy()
        self.mission = self.action = self.telemetry = None
        self._monitor_plugins = []
        if self._instance is not None:
            self._instance.release()
            self._instance = None

    async def aclose(self) -> None:
        """Stop the monitor's subscriptions (letting them unsubscribe), then :meth:`close`."""
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, MavsdkError):
                await t
        self._tasks.clear()
        self.close()

    # -- what the vehicle says ---------------------------------------------------------
    def start_monitor(self) -> None:
        """Follow the vehicle's heartbeat status, STATUSTEXT (and PX4's events), armed state,
        position, battery and landed state into :attr:`state`."""
        if self._tasks:
            return
        st = self.state
        self.telemetry = tel = TelemetryAsync(self.system)
        self.direct = direct = MavlinkDirectAsync(self.system)
        self._monitor_plugins = [tel, direct]

        def on_heartbeat(m: Any) -> None:
            if m.component_id != 1 or (m.system_id and m.system_id != self.system_id):
                return
            st.heard_at = time.monotonic()
            with contextlib.suppress(ValueError, KeyError, TypeError):
                fields = json.loads(m.fields_json)
                st.custom_mode = int(fields["custom_mode"])
                st.system_status = MAV_STATE.get(int(fields["system_status"]), "UNKNOWN")
                if st.system_status in BOOTING:
                    st.boot_seen_at = time.monotonic()

        def on_mission_current(m: Any) -> None:
            if m.system_id and m.system_id != self.system_id:
                return
            with contextlib.suppress(ValueError, KeyError, TypeError):
                st.mission_seq = int(json.loads(m.fields_json)["seq"])

        def on_item_reached(m: Any) -> None:
            if m.system_id and m.system_id != self.system_id:
                return
            with contextlib.suppress(ValueError, KeyError, TypeError):
                seq = int(json.loads(m.fields_json)["seq"])
                st.reached_seq = seq if st.reached_seq is None else max(st.reached_seq, seq)

        def on_text(t: Any) -> None:
            st.texts.append((time.monotonic(), str(t.text)))

        def on_position(p: Any) -> None:
            st.lat_deg, st.lon_deg, st.alt_rel_m = p.latitude_deg, p.longitude_deg, p.relative_altitude_m

        def on_battery(b: Any) -> None:
            pct = float(b.remaining_percent)
            st.battery_pct = pct if math.isfinite(pct) else None

        def on_armed(a: bool) -> None:
            st.armed = bool(a)

        def on_landed(s: Any) -> None:
            st.landed_state = s.name

        streams: list[tuple[Callable[[], AsyncIterator[Any]], Callable[[Any], None]]] = [
            (lambda: direct.subscribe_message("HEARTBEAT"), on_heartbeat),
            (lambda: direct.subscribe_message("MISSION_CURRENT"), on_mission_current),
            (lambda: direct.subscribe_message("MISSION_ITEM_REACHED"), on_item_reached),
            (tel.subscribe_status_text, on_text),
            (tel.subscribe_position, on_position),
            (tel.subscribe_battery, on_battery),
            (tel.subscribe_armed, on_armed),
            (tel.subscribe_landed_state, on_landed),
        ]
        if not self.ardupilot:
            # PX4 1.15 sends its reasons (pre-arm failures, mission checks) as events only; MAVSDK
            # decodes them with the metadata it downloads from the vehicle.
            events = EventsAsync(self.system)
            self._monitor_plugins.append(events)

            def on_event(e: Any) -> None:
                if e.message:
                    st.texts.append((time.monotonic(), str(e.message)))

            streams.append((events.subscribe_events, on_event))
        for sub, fn in streams:
            self._tasks.append(asyncio.create_task(_pump(sub, fn)))

    async def request_streams(self, rate_hz: float = 2.0) -> None:
        """Ask for position, battery and landed state: ArduPilot sends none unless asked."""
        if self.telemetry is None:
            self.start_monitor()
        for name in ("set_rate_position", "set_rate_battery", "set_rate_landed_state"):
            try:
                await getattr(self.telemetry, name)(rate_hz)
            except MavsdkError as exc:  # some vehicles do not acknowledge; the stream may come anyway
                log.info("%s: %s(%g): %s", self.endpoint, name, rate_hz, exc)

    @property
    def booting(self) -> bool:
        """The vehicle says BOOT/CALIBRATING, or said so within the last 3 s."""
        st = self.state
        recent = st.boot_seen_at is not None and time.monotonic() - st.boot_seen_at < 3.0
        return st.system_status in BOOTING or recent

    async def wait_boot(self, retry: Retry, progress: Progress = _quiet) -> None:
        """Wait (at most ``retry.boot_timeout_s``) until the heartbeat's system_status is past BOOT."""
        t0 = time.monotonic()
        said = 0.0
        while time.monotonic() - t0 < retry.boot_timeout_s:
            status = self.state.system_status
            if status is None and time.monotonic() - t0 > 3.0:
                return  # no heartbeat status readable: go ahead (a BOOT refusal is retried)
            if status is not None and status not in BOOTING:
                if said:
                    progress(f"booted (system_status {status}) after {time.monotonic() - t0:.1f} s")
                return
            if status is not None and time.monotonic() - said >= retry.progress_every_s:
                said = time.monotonic()
                progress(f"waiting for the vehicle to boot (system_status {status})")
            await asyncio.sleep(0.1)
        progress(f"still system_status {self.state.system_status} after {retry.boot_timeout_s:g} s; uploading anyway")

    async def _wait_connected(self, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and not await self.system.is_connected():
            await asyncio.sleep(0.2)

    async def _transfer(self, operation: str, call: Any, retry: Retry, vehicle: str | None) -> Any:
        for attempt in range(1, retry.attempts + 1):
            try:
                return await call()
            except MissionRawError as exc:
                name = exc.result.name
                if name not in RETRYABLE:
                    raise MissionRejectedError(self.endpoint, mission_result_name(name), vehicle=vehicle) from None
                log.info("%s: %s attempt %d: %s", self.endpoint, operation, attempt, name)
                if attempt < retry.attempts:
                    await asyncio.sleep(retry.backoff_s)
                    await self._wait_connected(retry.reconnect_s)
        raise LinkLostError(self.endpoint, operation, retry.attempts, vehicle=vehicle)

    async def upload(
        self, items: list[Any], retry: Retry, *, vehicle: str | None = None, progress: Progress = _quiet
    ) -> None:
        """Upload; a MAV_MISSION_NO_SPACE while the vehicle boots (ArduCopter's answer then) is retried
        for up to ``retry.boot_timeout_s``."""
        t0 = time.monotonic()
        while True:
            try:
                await self._transfer("upload", lambda: self.mission.upload_mission(items), retry, vehicle)
                return
            except MissionRejectedError as exc:
                if exc.result != NO_SPACE:
                    raise
                end = time.monotonic() + 2.5  # no heartbeat status yet: wait for one (they come at 1 Hz)
                while self.state.system_status is None and self._tasks and time.monotonic() < end:
                    await asyncio.sleep(0.05)
                if not self.booting or time.monotonic() - t0 >= retry.boot_timeout_s:
                    raise
                progress(f"upload refused with {NO_SPACE} while booting; retrying")
                await asyncio.sleep(retry.arm_interval_s)

    async def download(self, retry: Retry, *, vehicle: str | None = None) -> list[Any]:
        got: list[Any] = await self._transfer("download", self.mission.download_mission, retry, vehicle)
        return got

    async def _reason(self, since: float, wait_s: float = 0.5) -> str | None:
        """The vehicle's own words after ``since`` (a STATUSTEXT or event often trails the refusal)."""
        end = time.monotonic() + wait_s
        while (text := self.state.reason_since(since)) is None and time.monotonic() < end:
            await asyncio.sleep(0.05)
        return text

    async def arm(self, retry: Retry, *, vehicle: str | None = None, progress: Progress = _quiet) -> float:
        """Arm, retrying while the vehicle refuses for a reason that passes (pre-arm checks, no position
        yet) until ``retry.arm_timeout_s`` of wall time has elapsed; the seconds it took."""
        t0 = time.monotonic()
        said_at, said = 0.0, ""
        while True:
            tried = time.monotonic()
            if self.ardupilot:
                await self._armable_mode(progress)
            try:
                await self.action.arm()
            except ActionError as exc:
                name = exc.result.name
                reason = await self._reason(tried) or self.state.last_text()
                waited = time.monotonic() - t0
                if name not in ARM_RETRYABLE or waited >= retry.arm_timeout_s:
                    why = f": {reason}" if reason else ""
                    raise StartError(
                        self.endpoint,
                        f"arming refused: {name} after {waited:.1f} s (--arm-timeout-s {retry.arm_timeout_s:g}){why}",
                        vehicle=vehicle,
                    ) from None
                line = f"waiting to arm: {name}" + (f": {reason}" if reason else "")
                if line != said or time.monotonic() - said_at >= retry.progress_every_s:
                    progress(f"{line} ({waited:.0f} s)")
                    said, said_at = line, time.monotonic()
                await asyncio.sleep(max(0.0, retry.arm_interval_s - (time.monotonic() - tried)))
                continue
            self.state.armed = True
            return time.monotonic() - t0

    async def _armable_mode(self, progress: Progress) -> None:
        """An ArduCopter in a mode that refuses arming (AUTO after a landed mission, BRAKE) goes to GUIDED
        first (the module docstring says why); a refusal is left to arming to report."""
        mode = self.state.custom_mode
        if mode not in COPTER_NOT_ARMABLE or self.direct is None:
            return
        fields = {"target_system": self.system_id, "target_component": 1, "command": MAV_CMD_DO_SET_MODE,
                  "confirmation": 0, "param1": float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), "param2": float(COPTER_GUIDED),
                  "param3": 0.0, "param4": 0.0, "param5": 0.0, "param6": 0.0, "param7": 0.0}  # fmt: skip
        cmd = MavlinkMessage(message_name="COMMAND_LONG", target_system_id=self.system_id, target_component_id=1,
                             fields_json=json.dumps(fields))  # fmt: skip
        try:
            ack = await self.direct.send_command(cmd)
        except MavsdkError as exc:
            log.info("%s: mode GUIDED: %s", self.endpoint, exc)
            return
        with contextlib.suppress(ValueError, TypeError, AttributeError):
            result = json.loads(ack.fields_json).get("result")
            if result not in (None, 0):  # not MAV_RESULT_ACCEPTED: arming will say why it fails
                progress(f"mode {COPTER_NOT_ARMABLE[mode]} refuses arming; GUIDED refused (MAV_RESULT {result})")
                return
        progress(f"mode {COPTER_NOT_ARMABLE[mode]} refuses arming: switched to GUIDED")
        end = time.monotonic() + MODE_SWITCH_WAIT_S  # until a heartbeat shows the new mode
        while self.state.custom_mode in COPTER_NOT_ARMABLE and time.monotonic() < end:
            await asyncio.sleep(0.05)

    async def start_mission(self, *, vehicle: str | None = None) -> None:
        """MAV_CMD_MISSION_START (ArduPilot) / MISSION mode (PX4); a refusal names the vehicle's reason."""
        tried = time.monotonic()
        try:
            await self.mission.start_mission()
        except MissionRawError as exc:
            reason = await self._reason(tried, wait_s=1.0)
            why = f": {reason}" if reason else ""
            raise StartError(self.endpoint, f"mission start refused: {exc.result.name}{why}", vehicle=vehicle) from None

    async def disarm(self) -> bool:
        """Disarm (best effort, retried briefly); whether the vehicle said yes."""
        for _ in range(3):
            try:
                await self.action.disarm()
                self.state.armed = False
                return True
            except ActionError as exc:
                log.info("%s: disarm: %s", self.endpoint, exc.result.name)
                await asyncio.sleep(0.3)
        return False

    async def arm_and_start(self, retry: Retry, *, vehicle: str | None = None, progress: Progress = _quiet) -> None:
        """Arm (retrying while the vehicle refuses), then start; disarm again if the start is refused."""
        self.start_monitor()
        await self.arm(retry, vehicle=vehicle, progress=progress)
        try:
            await self.start_mission(vehicle=vehicle)
        except StartError:
            await self.disarm()
            raise


PUMP_RETRY_S = 0.5  # a telemetry stream that ended is subscribed again after this long


async def _pump(subscribe: Callable[[], AsyncIterator[Any]], on_value: Callable[[Any], None]) -> None:
    """Feed every value of a telemetry stream to ``on_value`` until cancelled (``close``): a stream that ends
    or fails is subscribed again, so one dropped subscription never leaves a state stale for the rest of the
    flight (a silent HEARTBEAT stream would look like a lost vehicle, a silent MISSION_CURRENT like no
    progress)."""
    while True:
        with contextlib.suppress(MavsdkError):
            async for value in subscribe():
                on_value(value)
        log.info("a telemetry stream ended: subscribing again in %g s", PUMP_RETRY_S)
        await asyncio.sleep(PUMP_RETRY_S)
