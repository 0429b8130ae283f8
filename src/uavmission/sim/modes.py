"""Flight modes, and how PX4 and ArduCopter put them in a heartbeat's custom_mode."""

from __future__ import annotations

from enum import IntEnum

from ..mission import MavAutopilot


class FlightMode(IntEnum):
    """The modes the emulator flies; values are MAVSDK action_server's ``FlightMode``."""

    TAKEOFF = 2
    HOLD = 3
    MISSION = 4
    RETURN_TO_LAUNCH = 5
    LAND = 6


class Px4MainMode(IntEnum):
    POSCTL = 3
    AUTO = 4


class Px4AutoMode(IntEnum):
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


class CopterMode(IntEnum):
    """ArduCopter's flight modes (custom_mode)."""

    STABILIZE = 0
    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    LAND = 9


_PX4_AUTO = {
    FlightMode.TAKEOFF: Px4AutoMode.TAKEOFF,
    FlightMode.HOLD: Px4AutoMode.LOITER,
    FlightMode.MISSION: Px4AutoMode.MISSION,
    FlightMode.RETURN_TO_LAUNCH: Px4AutoMode.RTL,
    FlightMode.LAND: Px4AutoMode.LAND,
}
_COPTER = {
    FlightMode.TAKEOFF: CopterMode.GUIDED,
    FlightMode.HOLD: CopterMode.LOITER,
    FlightMode.MISSION: CopterMode.AUTO,
    FlightMode.RETURN_TO_LAUNCH: CopterMode.RTL,
    FlightMode.LAND: CopterMode.LAND,
}
_COPTER_TO_PX4 = {
    CopterMode.AUTO: Px4AutoMode.MISSION,
    CopterMode.GUIDED: Px4AutoMode.LOITER,
    CopterMode.LOITER: Px4AutoMode.LOITER,
    CopterMode.RTL: Px4AutoMode.RTL,
    CopterMode.LAND: Px4AutoMode.LAND,
}

# The ArduCopter modes MAVSDK's action_server sees; the link answers the others itself, GUIDED among them:
# ArduCopter accepts it on the ground, the action_server refused it as a PX4 hold (TEMPORARILY_REJECTED).
COPTER_MODES_FLOWN = frozenset(int(m) for m in _COPTER_TO_PX4) - {int(CopterMode.GUIDED)}


def encode_custom_mode(firmware: MavAutopilot, mode: FlightMode) -> int:
    """HEARTBEAT.custom_mode for ``mode`` on ``firmware``."""
    if firmware == MavAutopilot.ARDUPILOTMEGA:
        return int(_COPTER[mode])
    return (int(Px4MainMode.AUTO) << 16) | (int(_PX4_AUTO[mode]) << 24)


def ardupilot_to_px4(copter_mode: int) -> tuple[int, int]:
    """The PX4 (main, sub) mode pair MAVSDK's action_server understands for an ArduCopter mode."""
    try:
        return int(Px4MainMode.AUTO), int(_COPTER_TO_PX4[CopterMode(copter_mode)])
    except (ValueError, KeyError):
        return int(Px4MainMode.POSCTL), 0
