"""Live state of every vehicle: position, battery, mission progress, flight mode, armed.

:class:`Watcher` connects to each endpoint, subscribes to MAVSDK telemetry
and mission_raw progress, and keeps one :class:`VehicleStatus` per endpoint
up to date; the CLI renders them.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from typing import Any

from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from .errors import VehicleError
from .link import Retry, VehicleLink


@dataclass(kw_only=True)
class VehicleStatus:
    """The latest telemetry of one vehicle (mutable: updated as messages arrive)."""

    endpoint: str
    system_id: int | None = None
    autopilot: str = "-"
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_rel_m: float | None = None
    battery_pct: float | None = None
    flight_mode: str = "-"
    armed: bool | None = None  # None until the first heartbeat says
    landed_state: str = "-"
    mission_current: int = 0
    mission_total: int = 0
    flew: bool = False
    error: str | None = None

    @property
    def progress(self) -> float:
        return self.mission_current / self.mission_total if self.mission_total else 0.0

    @property
    def finished(self) -> bool:
        """Flew, and is now disarmed on the ground."""
        return self.flew and self.armed is False and self.landed_state == "ON_GROUND"


class Watcher:
    """``async with Watcher(endpoints) as w:`` then read ``w.status`` while it runs."""

    def __init__(self, endpoints: list[str], *, connect_timeout_s: float = 10.0) -> None:
        self.status = {ep: VehicleStatus(endpoint=ep) for ep in endpoints}
        self._timeout_s = connect_timeout_s
        self._links: list[VehicleLink] = []
        self._tasks: list[asyncio.Task[None]] = []
        self._telemetry: list[TelemetryAsync] = []

    async def __aenter__(self) -> Watcher:
        await asyncio.gather(*(self._open(ep) for ep in self.status))
        return self

    async def __aexit__(self, *exc: object) -> None:
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await t
        for tel in self._telemetry:
            tel.destroy()
        for link in self._links:
            link.close()

    @property
    def all_done(self) -> bool:
        live = [s for s in self.status.values() if s.error is None]
        return bool(live) and all(s.finished for s in live)

    async def _open(self, ep: str) -> None:
        st = self.status[ep]
        try:
            link = await VehicleLink.connect(ep, timeout_s=self._timeout_s)
        except VehicleError as exc:
            st.error = exc.reason
            return
        self._links.append(link)
        st.system_id, st.autopilot = link.system_id, link.autopilot_name
        tel = TelemetryAsync(link.system)
        self._telemetry.append(tel)

        def on_position(p: Any) -> None:
            st.lat_deg, st.lon_deg, st.alt_rel_m = p.latitude_deg, p.longitude_deg, p.relative_altitude_m

        def on_battery(b: Any) -> None:
            st.battery_pct = b.remaining_percent

        def on_mode(m: Any) -> None:
            st.flight_mode = m.name

        def on_armed(a: bool) -> None:
            st.armed = a

        def on_landed(s: Any) -> None:
            st.landed_state = s.name
            st.flew = st.flew or s.name in ("IN_AIR", "TAKING_OFF", "LANDING")

        def on_progress(p: Any) -> None:
            st.mission_current, st.mission_total = p.current, max(p.total, st.mission_total)

        with contextlib.suppress(VehicleError):  # this instance did not upload: read the count
            st.mission_total = len(await link.download(Retry(attempts=1)))

        streams: list[tuple[Callable[[], AsyncIterator[Any]], Callable[[Any], None]]] = [
            (tel.subscribe_position, on_position),
            (tel.subscribe_battery, on_battery),
            (tel.subscribe_flight_mode, on_mode),
            (tel.subscribe_armed, on_armed),
            (tel.subscribe_landed_state, on_landed),
            (link.mission.subscribe_mission_progress, on_progress),
        ]
        for sub, fn in streams:
            self._tasks.append(asyncio.create_task(_pump(sub, fn)))


async def _pump(subscribe: Callable[[], AsyncIterator[Any]], on_value: Callable[[Any], None]) -> None:
    async for value in subscribe():
        on_value(value)
