"""The package's exceptions.

Every error a user can cause derives from :class:`UavMissionError`; the CLI
prints ``str(error)`` as one line and exits with :attr:`exit_code`.

    UavMissionError
    ├── FieldError          the field file or one of its features is wrong
    ├── ParameterError      a planning parameter is out of range
    ├── PlanningError       the planner cannot produce a plan
    │   ├── InfeasibleError     not enough drones / battery for full coverage
    │   └── UnreachableError    free cells no base can reach
    ├── OutputError         the output folder cannot be written safely
    ├── MissionFileError    a mission file cannot be read back
    └── DispatchError       a vehicle or link failed (see dispatch)
"""

from __future__ import annotations


class UavMissionError(Exception):
    """Base of every error a user can act on."""

    exit_code = 2


class FieldError(UavMissionError):
    """A field file is unreadable or describes an impossible field."""

    def __init__(self, source: str, message: str, *, feature: str | None = None) -> None:
        self.source = source
        self.feature = feature
        where = f"{source}: feature {feature}" if feature is not None else source
        super().__init__(f"{where}: {message}")


class ParameterError(UavMissionError):
    """A parameter is outside the range the model accepts."""

    def __init__(self, name: str, message: str) -> None:
        self.name = name
        super().__init__(f"parameter {name}: {message}")


class PlanningError(UavMissionError):
    """The planner cannot produce a plan for this field and these parameters."""


class InfeasibleError(PlanningError):
    """Full coverage needs more drones (or a bigger battery) than given."""

    def __init__(self, message: str, *, drones_needed: int | None = None) -> None:
        self.drones_needed = drones_needed
        super().__init__(message)


class UnreachableError(PlanningError):
    """Free cells exist that no base can reach without crossing a no-fly zone."""

    def __init__(self, message: str, *, cells: list[tuple[int, int]]) -> None:
        self.cells = cells
        super().__init__(message)


class OutputError(UavMissionError):
    """The output folder cannot be written without losing someone's files."""


class MissionFileError(UavMissionError):
    """A mission file we are asked to read is missing or malformed."""


class DispatchError(UavMissionError):
    """A vehicle or link failed during discovery, upload, verification or start."""

    exit_code = 1
