"""Route MAVSDK's own log lines into Python logging (logger ``mavsdk``) instead of stderr."""

from __future__ import annotations

import logging

from mavsdk import logging as mavsdk_logging

_LEVELS = {0: logging.DEBUG, 1: logging.INFO, 2: logging.WARNING, 3: logging.ERROR}
_log = logging.getLogger("mavsdk")


def route_mavsdk_logs() -> None:
    """From now on MAVSDK logs through ``logging.getLogger("mavsdk")``."""

    def handler(level: int, message: str, file: str | None, line: int) -> bool:
        _log.log(_LEVELS.get(int(level), logging.INFO), "%s", message)
        return True  # suppress MAVSDK's default printing

    mavsdk_logging.log_subscribe(handler)
