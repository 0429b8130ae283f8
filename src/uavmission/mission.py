"""Mission items: the MAVLink vocabulary (enums of the values we use, one item type).

Imports nothing from the package, so readers of files (``field_qgc``,
``qgcplan``), the exporters, the uploader and the emulator all share it
without a cycle. Turning a route into items is the exporters' job
(:func:`uavmission.export.missionfiles.drone_items`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class MavCmd(IntEnum):
    """The MAV_CMD values we use (MAVLink common.xml)."""

    NAV_WAYPOINT = 16
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    DO_CHANGE_SPEED = 178
    DO_DIGICAM_CONTROL = 203
    DO_SET_CAM_TRIGG_DIST = 206
    IMAGE_START_CAPTURE = 2000


class MavFrame(IntEnum):
    """The MAV_FRAME values we use."""

    GLOBAL = 0  # AMSL altitude (home row of .waypoints)
    MISSION = 2  # DO commands: no position
    GLOBAL_RELATIVE_ALT = 3


class MavAutopilot(IntEnum):
    """MAV_AUTOPILOT, as QGroundControl's ``firmwareType``."""

    ARDUPILOTMEGA = 3
    PX4 = 12


class MavMissionResult(IntEnum):
    """MAV_MISSION_RESULT (MAVLink common.xml): what a vehicle answers to a mission upload."""

    MAV_MISSION_ACCEPTED = 0
    MAV_MISSION_ERROR = 1
    MAV_MISSION_UNSUPPORTED_FRAME = 2
    MAV_MISSION_UNSUPPORTED = 3
    MAV_MISSION_NO_SPACE = 4
    MAV_MISSION_INVALID = 5
    MAV_MISSION_INVALID_PARAM1 = 6
    MAV_MISSION_INVALID_PARAM2 = 7
    MAV_MISSION_INVALID_PARAM3 = 8
    MAV_MISSION_INVALID_PARAM4 = 9
    MAV_MISSION_INVALID_PARAM5_X = 10
    MAV_MISSION_INVALID_PARAM6_Y = 11
    MAV_MISSION_INVALID_PARAM7 = 12
    MAV_MISSION_INVALID_SEQUENCE = 13
    MAV_MISSION_DENIED = 14
    MAV_MISSION_OPERATION_CANCELLED = 15


class MavResult(IntEnum):
    """MAV_RESULT: the answer to a COMMAND_LONG."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4


class MavType(IntEnum):
    QUADROTOR = 2


FIRMWARE = {"px4": MavAutopilot.PX4, "ardupilot": MavAutopilot.ARDUPILOTMEGA}
COPTER_AUTO, COPTER_GUIDED = 3, 4  # ArduCopter mode numbers (HEARTBEAT.custom_mode)
# ArduCopter modes that refuse arming (Mode::allows_arming; AUTO unless AUTO_OPTIONS allows it), by number
COPTER_NOT_ARMABLE = {3: "AUTO", 6: "RTL", 7: "CIRCLE", 9: "LAND", 17: "BRAKE", 21: "SMART_RTL", 27: "AUTO_RTL"}

Param = float | None  # None = NaN = "unused / keep current" (written as JSON null)


@dataclass(frozen=True, kw_only=True)
class MissionItem:
    """One mission item. For position items p5..p7 are lat, lon (deg) and altitude (m)."""

    command: MavCmd
    frame: MavFrame
    params: tuple[Param, Param, Param, Param, float, float, float]
    autocontinue: bool = True

    @property
    def is_position(self) -> bool:
        return self.frame != MavFrame.MISSION

    @property
    def lat_deg(self) -> float:
        return self.params[4]

    @property
    def lon_deg(self) -> float:
        return self.params[5]

    @property
    def alt_m(self) -> float:
        return self.params[6]


def takeoff(lat_deg: float, lon_deg: float, alt_rel_m: float) -> MissionItem:
    return MissionItem(
        command=MavCmd.NAV_TAKEOFF,
        frame=MavFrame.GLOBAL_RELATIVE_ALT,
        params=(0.0, 0.0, 0.0, None, lat_deg, lon_deg, alt_rel_m),
    )


def change_speed(speed_m_s: float) -> MissionItem:
    return MissionItem(
        command=MavCmd.DO_CHANGE_SPEED,
        frame=MavFrame.MISSION,
        params=(1.0, speed_m_s, -1.0, 0.0, 0.0, 0.0, 0.0),
    )


def waypoint(lat_deg: float, lon_deg: float, alt_rel_m: float, hold_s: float) -> MissionItem:
    return MissionItem(
        command=MavCmd.NAV_WAYPOINT,
        frame=MavFrame.GLOBAL_RELATIVE_ALT,
        params=(hold_s, 0.0, 0.0, None, lat_deg, lon_deg, alt_rel_m),
    )


def capture_image() -> MissionItem:
    return MissionItem(
        command=MavCmd.IMAGE_START_CAPTURE,
        frame=MavFrame.MISSION,
        params=(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0),
    )


def camera_trigger_distance(distance_m: float) -> MissionItem:
    """DO_SET_CAM_TRIGG_DIST: a picture every ``distance_m`` along the track (0: stop), and one at once
    (p3 = 1), as QGroundControl's survey writes it on entering and leaving a transect."""
    return MissionItem(
        command=MavCmd.DO_SET_CAM_TRIGG_DIST,
        frame=MavFrame.MISSION,
        params=(float(distance_m), 0.0, 1.0, 0.0, 0.0, 0.0, 0.0),
    )


def land(lat_deg: float, lon_deg: float) -> MissionItem:
    return MissionItem(
        command=MavCmd.NAV_LAND,
        frame=MavFrame.GLOBAL_RELATIVE_ALT,
        params=(0.0, 0.0, 0.0, None, lat_deg, lon_deg, 0.0),
    )


def home(lat_deg: float, lon_deg: float, alt_amsl_m: float = 0.0) -> MissionItem:
    """ArduPilot's seq 0 (overwritten by the vehicle with its own home)."""
    return MissionItem(
        command=MavCmd.NAV_WAYPOINT,
        frame=MavFrame.GLOBAL,
        params=(0.0, 0.0, 0.0, 0.0, lat_deg, lon_deg, alt_amsl_m),
    )
