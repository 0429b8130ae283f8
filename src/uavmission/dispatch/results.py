"""MAVLink result codes we name in messages, and MAVSDK's names for them."""

from __future__ import annotations

from enum import IntEnum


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


# MAVSDK's MissionRawResult names -> the MAV_MISSION_RESULT a vehicle sent to cause them
# (MavlinkMissionTransfer folds several codes into one MAVSDK result; we name them all).
MAVSDK_TO_MISSION_RESULT: dict[str, tuple[MavMissionResult, ...]] = {
    "DENIED": (MavMissionResult.MAV_MISSION_DENIED,),
    "UNSUPPORTED": (
        MavMissionResult.MAV_MISSION_UNSUPPORTED,
        MavMissionResult.MAV_MISSION_UNSUPPORTED_FRAME,
    ),
    "TOO_MANY_MISSION_ITEMS": (MavMissionResult.MAV_MISSION_NO_SPACE,),
    "INVALID_ARGUMENT": tuple(
        r for r in MavMissionResult if r.name.startswith("MAV_MISSION_INVALID") and "SEQUENCE" not in r.name
    ),
    "INVALID_SEQUENCE": (MavMissionResult.MAV_MISSION_INVALID_SEQUENCE,),
    "TRANSFER_CANCELLED": (MavMissionResult.MAV_MISSION_OPERATION_CANCELLED,),
    "PROTOCOL_ERROR": (MavMissionResult.MAV_MISSION_ERROR,),
    "ERROR": (MavMissionResult.MAV_MISSION_ERROR,),
}


def mission_result_name(mavsdk_result: str) -> str:
    """The MAV_MISSION_RESULT name(s) behind a MAVSDK MissionRawResult name."""
    codes = MAVSDK_TO_MISSION_RESULT.get(mavsdk_result)
    if not codes:
        return mavsdk_result
    if len(codes) == 1:
        return codes[0].name
    if mavsdk_result == "INVALID_ARGUMENT":  # MAVSDK does not say which param
        return f"MAV_MISSION_INVALID or MAV_MISSION_INVALID_PARAMn (MAVSDK: {mavsdk_result})"
    return " or ".join(c.name for c in codes) + f" (MAVSDK: {mavsdk_result})"
