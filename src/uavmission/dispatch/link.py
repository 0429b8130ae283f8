"""One ground-station link to one autopilot: connect, upload, download, arm and start.

One MAVSDK instance per endpoint keeps vehicles apart (FORMATS.md). Every
blocking MAVSDK call runs on the loop's executor (see :func:`ensure_executor`);
MAVSDK's own transfer timeouts bound them, so nothing is cancelled mid-call.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import logging
import time
from dataclasses import dataclass
from typing import Any

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, MavsdkConnectionError
from mavsdk.asyncio.plugins.action import ActionAsync, ActionError
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync, MissionRawError
from mavsdk.autopilot import Autopilot

from ..mission import MavAutopilot
from .errors import LinkLostError, LinkOpenError, MissionRejectedError, NoAnswerError, StartError
from .results import mission_result_name

log = logging.getLogger(__name__)
RETRYABLE = {"TIMEOUT", "NO_SYSTEM", "BUSY", "TRANSFER_CANCELLED"}
ARM_RETRYABLE = {"COMMAND_DENIED", "TIMEOUT", "BUSY", "TEMPORARILY_REJECTED", "NO_SYSTEM", "UNKNOWN"}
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


class VehicleLink:
    """A connected autopilot; create with :meth:`connect`, end with :meth:`close`."""

    def __init__(self, endpoint: str, mavsdk: Mavsdk) -> None:
        self.endpoint = endpoint
        self._mavsdk = mavsdk
        self.system: Any = None
        self.system_id = 0
        self.autopilot = MavAutopilot.PX4
        self.autopilot_name = "unknown"
        self.mission: Any = None
        self.action: Any = None

    @classmethod
    async def connect(cls, endpoint: str, *, timeout_s: float) -> VehicleLink:
        """Open ``endpoint`` and wait for an autopilot; :class:`NoAnswerError` after ``timeout_s``."""
        ensure_executor(asyncio.get_running_loop())
        mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        link = cls(endpoint, mavsdk)
        try:
            try:
                await mavsdk.add_any_connection(endpoint)
            except MavsdkConnectionError as exc:  # port in use, no such serial device, bad URL
                raise LinkOpenError(endpoint, f"cannot open the link ({exc})") from None
            system = await mavsdk.first_autopilot(timeout_s=timeout_s)
            if system is None:
                raise NoAnswerError(endpoint, f"no autopilot heartbeat within {timeout_s:g} s")
            link.system = system
            link.system_id = await system.get_system_id()
            kind = await system.autopilot_type()
            link.autopilot_name = {Autopilot.ARDUPILOT: "ArduPilot", Autopilot.PX4: "PX4"}.get(kind, kind.name)
            link.autopilot = MavAutopilot.ARDUPILOTMEGA if kind == Autopilot.ARDUPILOT else MavAutopilot.PX4
            link.mission = MissionRawAsync(system)
            link.action = ActionAsync(system)
        except BaseException:
            link.close()
            raise
        return link

    @property
    def ardupilot(self) -> bool:
        return self.autopilot == MavAutopilot.ARDUPILOTMEGA

    def close(self) -> None:
        for plugin in (self.mission, self.action):
            if plugin is not None:
                plugin.destroy()
        self.mission = self.action = None
        self._mavsdk.destroy()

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

    async def upload(self, items: list[Any], retry: Retry, *, vehicle: str | None = None) -> None:
        await self._transfer("upload", lambda: self.mission.upload_mission(items), retry, vehicle)

    async def download(self, retry: Retry, *, vehicle: str | None = None) -> list[Any]:
        got: list[Any] = await self._transfer("download", self.mission.download_mission, retry, vehicle)
        return got

    async def arm_and_start(self, retry: Retry, *, vehicle: str | None = None) -> None:
        """Arm (retrying while the vehicle refuses, e.g. no position estimate yet), then start."""
        end = time.monotonic() + retry.arm_timeout_s
        while True:
            try:
                await self.action.arm()
                break
            except ActionError as exc:
                if exc.result.name not in ARM_RETRYABLE or time.monotonic() >= end:
                    raise StartError(
                        self.endpoint, f"arming refused: {exc.result.name} (waited {retry.arm_timeout_s:g} s)",
                        vehicle=vehicle,
                    ) from None  # fmt: skip
                await asyncio.sleep(retry.arm_interval_s)
        try:
            await self.mission.start_mission()
        except MissionRawError as exc:
            raise StartError(self.endpoint, f"mission start refused: {exc.result.name}", vehicle=vehicle) from None
