"""One ground-station link to one autopilot: connect, upload, download, arm and start.

One MAVSDK instance per link keeps vehicles apart (FORMATS.md); vehicles
sharing a link (``URL#sysid=N``) share its instance and are matched by system
id (:meth:`VehicleLink.connect_shared`). Every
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
from .endpoints import split_sysid
from .errors import LinkLostError, LinkOpenError, MissionRejectedError, NoAnswerError, StartError, VehicleError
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
        for plugin in (self.mission, self.action):
            if plugin is not None:
                plugin.destroy()
        self.mission = self.action = None
        if self._instance is not None:
            self._instance.release()
            self._instance = None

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
