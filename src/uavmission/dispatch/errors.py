"""Dispatch errors: each names the endpoint (and vehicle) it is about.

DispatchError                      (uavmission.errors)
├── EndpointError       an endpoint, port range or map cannot be understood (exit 2)
├── MatchError          drone files and vehicles cannot be matched one to one (exit 2)
└── VehicleError        one vehicle failed; ``endpoint`` says which (exit 1)
    ├── NoAnswerError       no autopilot heartbeat (or not the system id asked for) within the timeout
    ├── DuplicateSystemIdError  two endpoints answer with the same system id
    ├── MissionRejectedError    the vehicle answered the upload with a MAV_MISSION_RESULT
    ├── LinkLostError           the transfer timed out, retried, still failed
    ├── VerificationError       the mission read back differs from what was sent
    ├── StartError              arming or mission start refused
    └── PreflightError          a pre-flight check failed (off its pad, armed, in the air, low battery)
"""

from __future__ import annotations

from ..errors import DispatchError


class EndpointError(DispatchError):
    """A ``--ports``/``--connect``/``--map`` value is malformed: the user's input, exit code 2."""

    exit_code = 2


class MatchError(DispatchError):
    """Drone files cannot be matched to vehicles without guessing: the user's input, exit code 2."""

    exit_code = 2


class VehicleError(DispatchError):
    """One vehicle failed; the others may be fine."""

    def __init__(self, endpoint: str, message: str, *, vehicle: str | None = None) -> None:
        self.endpoint = endpoint
        self.vehicle = vehicle
        who = f"{vehicle} at {endpoint}" if vehicle else endpoint
        self.reason = message
        super().__init__(f"{who}: {message}")


class LinkOpenError(VehicleError):
    """MAVSDK cannot open the endpoint (UDP port in use, serial device missing, ...)."""


class NoAnswerError(VehicleError):
    """Nothing on the endpoint answered as an autopilot."""


class DuplicateSystemIdError(VehicleError):
    def __init__(self, endpoint: str, system_id: int, other: str) -> None:
        self.system_id = system_id
        self.other = other
        super().__init__(endpoint, f"system id {system_id} is also used by {other}; give each vehicle its own SYSID")


class SharedSystemIdError(VehicleError):
    """Two vehicles send as one system id on one link: MAVSDK merges them and both would take the mission."""

    def __init__(self, endpoint: str, system_id: int, senders: list[str]) -> None:
        self.system_id = system_id
        super().__init__(
            endpoint,
            f"two vehicles answer as system id {system_id} here (from {' and '.join(senders)}); nothing sent: give "
            "each vehicle its own SYSID (sim: another --sysid, or stop the second emulator)",
        )


class MissionRejectedError(VehicleError):
    def __init__(self, endpoint: str, result: str, *, vehicle: str | None = None) -> None:
        self.result = result
        super().__init__(endpoint, f"vehicle rejected the mission: {result}", vehicle=vehicle)


class LinkLostError(VehicleError):
    def __init__(self, endpoint: str, operation: str, attempts: int, *, vehicle: str | None = None) -> None:
        self.operation = operation
        self.attempts = attempts
        super().__init__(
            endpoint, f"link lost during {operation} ({attempts} attempts, all timed out)", vehicle=vehicle
        )


class VerificationError(VehicleError):
    def __init__(self, endpoint: str, mismatches: list[str], *, vehicle: str | None = None) -> None:
        self.mismatches = mismatches
        more = f" (+{len(mismatches) - 3} more)" if len(mismatches) > 3 else ""
        super().__init__(endpoint, "mission read back differs: " + "; ".join(mismatches[:3]) + more, vehicle=vehicle)


class StartError(VehicleError):
    """Arming or starting the mission was refused."""


class PreflightError(VehicleError):
    """The vehicle is not fit to start: ``failed`` lists each check that failed."""

    def __init__(self, endpoint: str, failed: list[str], *, vehicle: str | None = None) -> None:
        self.failed = failed
        super().__init__(endpoint, "pre-flight: " + "; ".join(failed), vehicle=vehicle)
