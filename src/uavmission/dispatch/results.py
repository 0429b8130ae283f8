"""MAVSDK's result names and the MAVLink result codes behind them (the codes live in ``mission``)."""

from __future__ import annotations

from ..mission import MavMissionResult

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
