"""One emulated autopilot: MAVSDK server plugins around a :class:`FlightModel`.

``mission_raw_server`` takes uploads and serves downloads, ``action_server``
arms and changes modes (refusing MISSION without a valid mission),
``telemetry_server`` streams position, home, battery and landed state.
:class:`~uavmission.sim.link.UdpLink` carries the bytes.

As the real autopilots (../shared/sitl/README.md): system_status BOOT for
``boot_status_s`` (ArduCopter refuses uploads then); arming refused until
``boot_s`` -- ArduCopter with MAV_RESULT_FAILED and its pre-arm STATUSTEXTs
("Arm: Accels inconsistent", "Arm: EKF attitude is bad", ...), PX4 with
DENIED and "Preflight Fail: ..."; PX4 refuses MISSION when the first
waypoint is more than 900 m away ("First waypoint too far away"); ArduCopter
stays in AUTO after its mission has landed and refuses arming in AUTO, BRAKE,
LAND, RTL ("Arm: BRAKE mode not armable"; MAVSDK's arm() switches a vehicle in
AUTO to BRAKE); after a flight (landed, disarmed) a new mission is taken and flown from where the
vehicle landed, with the battery it has left -- or, with ``swap_s``, a full battery once it has
stood landed and disarmed for ``swap_s`` simulated seconds (a battery swap at the base; the
battery reading, BATTERY_STATUS and SYS_STATUS, shows it). Faults for pre-flight tests:
``armed`` (armed on the ground, never disarming by itself) and
``airborne_alt_m`` (hovering, armed).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

from mavsdk.asyncio import Configuration, Mavsdk
from mavsdk.asyncio.plugins.action_server import ActionServerAsync, AllowableFlightModes
from mavsdk.asyncio.plugins.mission_raw_server import MissionRawServerAsync
from mavsdk.plugins import telemetry_server as ts

from ..mission import COPTER_AUTO, COPTER_NOT_ARMABLE, MavAutopilot, MavCmd, MavFrame, MavResult, MissionItem, land
from .link import Answer, Faults, LinkState, UdpLink
from .model import FlightConfig, FlightModel, Phase, TrackPoint, distance_m
from .modes import FlightMode

log = logging.getLogger(__name__)
PX4_MAX_FIRST_WAYPOINT_M = 900.0  # PX4 MIS_DIST_1WP
BOOT_STATUS_S = {MavAutopilot.ARDUPILOTMEGA: 4.0, MavAutopilot.PX4: 0.0}
# ArduCopter's pre-arm refusals as its EKF converges, by the fraction of boot_s gone (measured on SITL).
ARDUPILOT_PREARM = (
    (0.25, "Arm: Accels inconsistent"),
    (0.5, "Arm: AHRS: not using configured AHRS type"),
    (0.9, "Arm: EKF attitude is bad"),
    (1.0, "Arm: Need Position Estimate"),
)
PX4_PREARM = "Preflight Fail: horizontal velocity unstable"
SUCCESS = 1  # ActionServerResult.SUCCESS / MissionRawServerResult.SUCCESS
_FRAMES = {
    0: MavFrame.GLOBAL,
    2: MavFrame.MISSION,
    3: MavFrame.GLOBAL_RELATIVE_ALT,
    5: MavFrame.GLOBAL,  # GLOBAL_INT
    6: MavFrame.GLOBAL_RELATIVE_ALT,  # GLOBAL_RELATIVE_ALT_INT
}


@dataclass(frozen=True, kw_only=True)
class VehicleSpec:
    """Who the vehicle is and where it stands. ``port``: the ground station's UDP port."""

    name: str
    system_id: int
    port: int
    firmware: MavAutopilot
    home_lat_deg: float
    home_lon_deg: float
    home_alt_amsl_m: float = 0.0
    flight: FlightConfig
    boot_s: float = 5.0  # simulated seconds from boot until arming is allowed
    boot_status_s: float | None = None  # ... with system_status BOOT for this long (None: ArduPilot 4, PX4 0)
    disarm_delay_s: float = 10.0  # simulated seconds armed on the ground before disarming
    disarm_min_wall_s: float = 3.0  # ...and never sooner in real time: a ground station's latency is real
    faults: Faults = field(default_factory=Faults)
    armed: bool = False  # fault: armed on the ground at boot (and stays armed)
    airborne_alt_m: float | None = None  # fault: hovering armed at this height above home at boot
    missions: int = 1  # flights it is to fly (a campaign's sorties): a fleet run until done waits for them
    swap_s: float | None = None  # simulated seconds landed and disarmed until a full battery; None: never
    swap_battery_pct: float | None = None  # the battery after a swap; None: ``flight.battery_pct``
    land_early: tuple[int, int] | None = None  # fault (flight F, waypoints W): flight F lands after W waypoints

    def __post_init__(self) -> None:
        if not 1 <= self.system_id <= 255:
            raise ValueError(f"expected system_id in 1..255, got {self.system_id}")
        if not 1 <= self.port <= 65535:
            raise ValueError(f"expected a UDP port, got {self.port}")


def from_raw(raw: Any) -> MissionItem:
    """A mission_raw_server item as our MissionItem (the link refused what we cannot fly)."""
    return MissionItem(
        command=MavCmd(raw.command),
        frame=_FRAMES.get(raw.frame, MavFrame.GLOBAL_RELATIVE_ALT),
        params=(raw.param1, raw.param2, raw.param3, raw.param4, raw.x * 1e-7, raw.y * 1e-7, raw.z),
        autocontinue=bool(raw.autocontinue),
    )


class EmulatedVehicle:
    """An autopilot on ``127.0.0.1``; :meth:`open`, then :meth:`tick` it, then :meth:`close`."""

    def __init__(self, spec: VehicleSpec) -> None:
        self.spec = spec
        self.state = LinkState(
            home_lat_deg=spec.home_lat_deg, home_lon_deg=spec.home_lon_deg, home_alt_amsl_m=spec.home_alt_amsl_m,
            booting=self.boot_status_s > 0, streams_on_request=spec.firmware == MavAutopilot.ARDUPILOTMEGA,
            armed=spec.armed or spec.airborne_alt_m is not None,
        )  # fmt: skip
        self.items: list[MissionItem] = []
        self.model = self._new_model()
        self.flights = 0  # missions started
        self.uploads = 0
        self.swaps = 0  # batteries swapped
        self._ground_s = 0.0  # simulated seconds landed and disarmed since the last flight
        self._failsafe_seq: int | None = None  # the land_early fault's landing, in the model's items
        self.texts: list[str] = []  # every STATUSTEXT sent
        self._flown: list[TrackPoint] = []  # the tracks of earlier flights
        self._landed_seen = False
        self._uptime_s = 0.0
        self._armed_idle_s = 0.0
        self._armed_wall_s = 0.0
        self._armable = False
        self._tasks: list[asyncio.Task[None]] = []
        self._mavsdk: Mavsdk | None = None
        self._plugins: list[Any] = []

    def _new_model(self) -> FlightModel:
        s = self.spec
        return FlightModel(config=s.flight, home_lat_deg=s.home_lat_deg, home_lon_deg=s.home_lon_deg)

    @property
    def boot_status_s(self) -> float:
        s = self.spec
        return s.boot_status_s if s.boot_status_s is not None else BOOT_STATUS_S.get(s.firmware, 0.0)

    @property
    def ardupilot(self) -> bool:
        return self.spec.firmware == MavAutopilot.ARDUPILOTMEGA

    @property
    def first_seq(self) -> int:
        return 1 if self.ardupilot else 0

    @property
    def started(self) -> bool:
        """Started at least one mission."""
        return self.flights > 0

    @property
    def done(self) -> bool:
        """Its last mission is flown: landed."""
        return self.started and self.model.phase == Phase.LANDED

    @property
    def track(self) -> list[TrackPoint]:
        """Every flight's track, in order."""
        return self._flown + self.model.track

    @property
    def hovering(self) -> bool:
        """The ``airborne_alt_m`` fault: in the air without a mission."""
        return self.spec.airborne_alt_m is not None and not self.started

    async def open(self) -> None:
        s = self.spec
        self._mavsdk = Mavsdk(Configuration.create_manual(s.system_id, 1, True))
        self.link = UdpLink(
            port=s.port,
            system_id=s.system_id,
            firmware=s.firmware,
            state=self.state,
            faults=s.faults,
            to_mavsdk=self._mavsdk._mavsdk.pass_received_raw_bytes,
            on_mission_start=self._mission_start_command,
            on_arm_ack=self._set_armed,
            on_arm_request=self._arm_request,
            on_mission_mode=self._mission_mode_check,
        )
        await self._mavsdk.add_any_connection("raw://")
        self._mavsdk._mavsdk.subscribe_raw_bytes_to_be_sent(self.link.from_mavsdk)
        component = await self._mavsdk.server_component()
        self.mission = MissionRawServerAsync(component)
        self.action = ActionServerAsync(component)
        self.telemetry = ts.TelemetryServer(component)
        self._plugins = [self.mission, self.action, self.telemetry]
        self.action._plugin.set_armable(False, False)
        self.action._plugin.set_disarmable(True, True)
        self._allow_modes()
        for coro in (self.link.pump(), self._on_upload(), self._on_arm(), self._on_mode()):
            self._tasks.append(asyncio.create_task(coro))

    async def close(self) -> None:
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await t
        self._tasks.clear()
        for p in self._plugins:
            p.destroy()
        if self._mavsdk is not None:
            self._mavsdk.destroy()
            self._mavsdk = None
            self.link.close()

    def mission_valid(self) -> bool:
        """ArduCopter refuses AUTO on the ground unless the first NAV item is a TAKEOFF."""
        todo = self.items[self.first_seq :]
        if not todo:
            return False
        if self.spec.firmware != MavAutopilot.ARDUPILOTMEGA:
            return True
        nav = [it for it in todo if it.command != MavCmd.DO_CHANGE_SPEED and it.is_position]
        return bool(nav) and nav[0].command == MavCmd.NAV_TAKEOFF

    def first_waypoint_m(self) -> float | None:
        """Distance from the vehicle to the mission's first position item (None: there is none)."""
        nav = [it for it in self.items[self.first_seq :] if it.is_position and (it.lat_deg or it.lon_deg)]
        if not nav:
            return None
        return distance_m(self.model.lat_deg, self.model.lon_deg, nav[0].lat_deg, nav[0].lon_deg)

    def _allow_modes(self) -> None:
        # The plain (blocking-API) plugin: it returns at once, and a trip through the
        # executor would let a mode change overtake it.
        auto = self.mission_valid() and not self.model.flying
        self.action._plugin.set_allowable_flight_modes(
            AllowableFlightModes(
                can_auto_mode=auto,
                can_guided_mode=True,
                can_stabilize_mode=True,
                can_auto_rtl_mode=True,
                can_auto_takeoff_mode=False,
                can_auto_land_mode=True,
                can_auto_loiter_mode=True,
            )
        )

    def _text(self, text: str) -> str:
        self.texts.append(text)
        log.info("%s: %s", self.spec.name, text)
        return text

    async def _on_upload(self) -> None:
        async for result, plan in self.mission.subscribe_incoming_mission():
            if result != SUCCESS or self.model.flying:
                continue
            self.items = [from_raw(r) for r in plan.mission_items]
            self.uploads += 1
            log.info("%s: mission of %d items received", self.spec.name, len(self.items))
            self._allow_modes()

    async def _on_arm(self) -> None:
        async for result, request in self.action.subscribe_arm_disarm():
            if result != SUCCESS:
                continue
            self._set_armed(request.arm)

    def _arm_request(self, arm: bool) -> Answer | None:
        """Refuse arming during the pre-arm checks as the firmware does; None: let MAVSDK answer."""
        if arm and self.ardupilot and not self.state.armed:
            mode = self.state.copter_mode
            if mode is None and self.state.mode == FlightMode.MISSION:
                mode = COPTER_AUTO
            if mode in COPTER_NOT_ARMABLE:
                return MavResult.FAILED, self._text(f"Arm: {COPTER_NOT_ARMABLE[mode]} mode not armable")
        if not arm or self._armable or self.state.armed:
            return None
        if self.ardupilot:
            frac = self._uptime_s / self.spec.boot_s if self.spec.boot_s > 0 else 1.0
            reason = next((t for f, t in ARDUPILOT_PREARM if frac < f), ARDUPILOT_PREARM[-1][1])
            return MavResult.FAILED, self._text(reason)
        return MavResult.DENIED, self._text(PX4_PREARM)

    def _set_armed(self, arm: bool) -> None:
        """Arm (restarting the idle-disarm timers) or disarm on the ground; called once by the
        link when the acknowledgement goes out, and again when MAVSDK reports the command."""
        if arm and not self.state.armed:
            self.state.armed, self._armed_idle_s, self._armed_wall_s = True, 0.0, time.monotonic()
        elif not arm and not self.model.flying:
            self.state.armed = False

    async def _on_mode(self) -> None:
        async for result, mode in self.action.subscribe_flight_mode_change():
            if result != SUCCESS:
                continue
            if int(mode) in set(FlightMode):
                self.state.mode = FlightMode(int(mode))
            if (
                self.state.mode == FlightMode.MISSION
                and self.state.armed
                and not self.model.flying
                and not self.ardupilot
                and self.mission_valid()
            ):
                self._start_mission()  # PX4 takes off when switched to MISSION while armed

    def _mission_mode_check(self) -> Answer | None:
        """PX4's mission feasibility check on a switch to MISSION (MIS_DIST_1WP); None: fine."""
        if self.model.flying:
            return None
        d = self.first_waypoint_m()
        if d is not None and d > PX4_MAX_FIRST_WAYPOINT_M:
            return MavResult.DENIED, self._text(f"First waypoint too far away: {d:.0f}m, 900 max")
        return None

    def _mission_start_command(self) -> Answer:
        """MAV_CMD_MISSION_START (ArduPilot): switches to AUTO and starts, if armed and the mission
        starts with a TAKEOFF (as ArduCopter's handler does)."""
        if self.model.flying:
            return MavResult.DENIED, None
        if not self.state.armed:
            return MavResult.DENIED, self._text("Mission start refused: not armed")
        if not self.mission_valid():
            return MavResult.DENIED, self._text("Mission start refused: first NAV item is not a TAKEOFF")
        self._start_mission()
        return MavResult.ACCEPTED, None

    def _start_mission(self) -> None:
        prev = self.model
        if self.started:
            self._flown.extend(prev.track)
        self.model = self._new_model()
        self.model.lat_deg, self.model.lon_deg = prev.lat_deg, prev.lon_deg  # where it stands now
        self.model.battery_pct = prev.battery_pct  # no new battery between flights
        self.model.items = self._flown_items()
        self.model.time_s = self._uptime_s
        self.model.on_item_done = self._item_done
        self.flights += 1
        self._landed_seen = False
        self._ground_s = 0.0
        self.state.mode = FlightMode.MISSION
        self.state.copter_mode = None  # AUTO
        for _ in range(self.first_seq):  # ArduPilot's home item is never flown
            self.mission._plugin.set_current_item_complete()
        self.model.start(self.first_seq)
        self._allow_modes()
        log.info("%s: mission started", self.spec.name)

    def _flown_items(self) -> list[MissionItem]:
        """The uploaded items, or with the ``land_early`` fault on this flight, those up to its W-th waypoint and a
        landing where it took off (as a failsafe would: the rest of the mission is not flown)."""
        items = list(self.items)
        self._failsafe_seq = None
        if self.spec.land_early is None or self.spec.land_early[0] != self.flights + 1:
            return items
        wps = [k for k, it in enumerate(items) if it.command == MavCmd.NAV_WAYPOINT]
        cut = wps[min(self.spec.land_early[1], len(wps)) - 1] + 1 if self.spec.land_early[1] > 0 else wps[0]
        log.info("%s: fault: landing after %d waypoints", self.spec.name, self.spec.land_early[1])
        self._failsafe_seq = cut  # its landing is no mission item: MISSION_CURRENT stays where it was
        return [*items[:cut], land(self.model.lat_deg, self.model.lon_deg)]

    def _item_done(self, seq: int) -> None:
        if seq == self._failsafe_seq:
            return
        self.mission._plugin.set_current_item_complete()

    def tick(self, dt_s: float) -> None:
        """Advance ``dt_s`` simulated seconds."""
        self._uptime_s += dt_s
        self.state.booting = self._uptime_s < self.boot_status_s
        if not self._armable and self._uptime_s >= self.spec.boot_s:
            self._armable = True
            self.action._plugin.set_armable(True, True)
        if self.started and not self.done:
            self.model.step(dt_s)  # once landed, the track ends: no points while it stands between flights
        else:
            self.model.time_s = self._uptime_s
        if self.done and not self._landed_seen:
            self._landed_seen = True  # landed at the end: disarm, take a new mission
            self.state.armed = False
            if not self.ardupilot:  # ArduCopter stays in AUTO
                self.state.mode = FlightMode.HOLD
            self._allow_modes()
        if self.done and not self.state.armed and self.spec.swap_s is not None:
            self._swap_battery(dt_s)
        stays_armed = (self.spec.armed or self.spec.airborne_alt_m is not None) and not self.started
        if self.state.armed and not self.model.flying and not stays_armed:
            self._armed_idle_s += dt_s
            idle_wall_s = time.monotonic() - self._armed_wall_s
            if self._armed_idle_s >= self.spec.disarm_delay_s and idle_wall_s >= self.spec.disarm_min_wall_s:
                self.state.armed = False  # DISARM_DELAY

    def _swap_battery(self, dt_s: float) -> None:
        """Landed and disarmed for ``swap_s``: a full battery (once per landing)."""
        before = self._ground_s
        self._ground_s += dt_s
        swap_s = self.spec.swap_s
        assert swap_s is not None
        if before < swap_s <= self._ground_s:
            full = self.spec.swap_battery_pct
            self.model.battery_pct = self.spec.flight.battery_pct if full is None else full
            self.swaps += 1
            log.info("%s: battery swapped after %g s: %.0f %%", self.spec.name, swap_s, self.model.battery_pct)

    def publish(self) -> None:
        """Send one round of telemetry."""
        if self._mavsdk is None:
            return
        m, s = self.model, self.spec
        alt_rel_m = s.airborne_alt_m if self.hovering and s.airborne_alt_m is not None else m.alt_rel_m
        amsl = s.home_alt_amsl_m + alt_rel_m
        v = m.speed_m_s if m.phase == Phase.CRUISE else 0.0
        pos = ts.Position(m.lat_deg, m.lon_deg, amsl, alt_rel_m)
        home = ts.Position(s.home_lat_deg, s.home_lon_deg, s.home_alt_amsl_m, 0.0)
        landed = {
            Phase.GROUND: ts.LandedState.ON_GROUND,
            Phase.LANDED: ts.LandedState.ON_GROUND,
            Phase.CLIMB: ts.LandedState.TAKING_OFF,
            Phase.DESCEND: ts.LandedState.LANDING,
        }.get(m.phase, ts.LandedState.IN_AIR)
        if self.hovering:
            landed = ts.LandedState.IN_AIR
        volts = 12.6 - 2.6 * (1.0 - m.battery_pct / 100.0)
        try:
            self.telemetry.publish_position(pos, ts.VelocityNed(v, 0.0, 0.0), ts.Heading(math.nan))
            self.telemetry.publish_home(home)
            self.telemetry.publish_battery(ts.Battery(volts, m.battery_pct / 100.0))
            self.telemetry.publish_extended_sys_state(ts.VtolState.UNDEFINED, landed)
        except ts.TelemetryServerError as exc:  # no ground station yet
            log.debug("%s: telemetry not sent: %s", s.name, exc)
