"""A fleet of emulated autopilots, one per drone of a mission folder, on one event loop.

Simulated time runs ``speedup`` times faster than wall time. Vehicle ``i``
(0-based, in plan.json's drone order) stands at its drone's start base,
has system id ``i + 1`` and talks to UDP ``base_port + i`` on 127.0.0.1, or
with ``shared_port`` every vehicle to that one port (a radio mesh, or SITL
instances sharing a port): the ground station tells them apart by system id.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import MissionFileError
from ..mission import FIRMWARE, MavAutopilot
from .link import Faults
from .model import FlightConfig
from .tracks import write_track
from .vehicle import EmulatedVehicle, VehicleSpec

log = logging.getLogger(__name__)
BOOT_S = {MavAutopilot.ARDUPILOTMEGA: 40.0, MavAutopilot.PX4: 5.0}


@dataclass(frozen=True, kw_only=True)
class FleetSettings:
    """Options of ``uavmission sim`` that apply to every vehicle; None = from plan.json."""

    base_port: int = 14540
    shared_port: int | None = None  # every vehicle sends to this port instead of base_port + i
    firmware: str | None = None
    speed_m_s: float | None = None
    flight_drain_pct_s: float | None = None
    hover_drain_pct_s: float | None = None
    battery_pct: float | None = None
    boot_s: float | None = None
    home_alt_amsl_m: float = 0.0
    faults: Mapping[int, Faults] = field(default_factory=dict)  # by 0-based vehicle index
    system_ids: Mapping[int, int] = field(default_factory=dict)  # overrides, by index


def load_manifest(folder: Path) -> dict[str, Any]:
    path = folder / "plan.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise MissionFileError(f"{path}: no plan.json (run `uavmission plan` first)") from None
    except json.JSONDecodeError as exc:
        raise MissionFileError(f"{path}: not JSON ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("drones"), list):
        raise MissionFileError(f"{path}: expected an object with a 'drones' list")
    return doc


def specs_from_manifest(doc: dict[str, Any], settings: FleetSettings) -> list[VehicleSpec]:
    """One :class:`VehicleSpec` per drone of a plan.json document."""
    params = doc.get("params", {})
    fw_name = settings.firmware or str(params.get("firmware", "px4"))
    if fw_name not in FIRMWARE:
        raise MissionFileError(f"unknown firmware {fw_name!r}; expected one of {sorted(FIRMWARE)}")
    firmware = FIRMWARE[fw_name]

    def pick(override: float | None, key: str, default: float) -> float:
        return float(override) if override is not None else float(params.get(key, default))

    flight = FlightConfig(
        speed_m_s=pick(settings.speed_m_s, "speed_m_s", 5.0),
        flight_drain_pct_s=pick(settings.flight_drain_pct_s, "flight_drain_pct_s", 0.11),
        hover_drain_pct_s=pick(settings.hover_drain_pct_s, "hover_drain_pct_s", 0.0757),
        battery_pct=pick(settings.battery_pct, "battery_pct", 100.0),
    )
    bases = {b["name"]: b for b in doc.get("bases", [])}
    specs = []
    for i, drone in enumerate(doc["drones"]):
        base = bases.get(drone.get("start_base"))
        if base is None:
            raise MissionFileError(f"plan.json: drone {drone.get('name')}: unknown start_base")
        specs.append(
            VehicleSpec(
                name=str(drone.get("name", f"drone-{i + 1:02d}")),
                system_id=settings.system_ids.get(i, i + 1),
                port=settings.shared_port if settings.shared_port is not None else settings.base_port + i,
                firmware=firmware,
                home_lat_deg=float(base["lat_deg"]),
                home_lon_deg=float(base["lon_deg"]),
                home_alt_amsl_m=settings.home_alt_amsl_m,
                flight=flight,
                boot_s=settings.boot_s if settings.boot_s is not None else BOOT_S[firmware],
                faults=settings.faults.get(i, Faults()),
            )
        )
    return specs


class Fleet:
    """``async with Fleet(specs, ...) as fleet: await fleet.run(...)``; writes tracks on exit."""

    def __init__(
        self,
        specs: list[VehicleSpec],
        *,
        speedup: float = 1.0,
        tracks_dir: Path | None = None,
        rate_hz: float = 20.0,
        telemetry_hz: float = 5.0,
    ) -> None:
        if not speedup > 0:
            raise ValueError(f"expected speedup > 0, got {speedup}")
        self.vehicles = [EmulatedVehicle(s) for s in specs]
        self.speedup = speedup
        self.tracks_dir = tracks_dir
        self.rate_hz = rate_hz
        self.telemetry_hz = telemetry_hz
        self.written: dict[str, Path] = {}

    async def __aenter__(self) -> Fleet:
        for v in self.vehicles:
            await v.open()
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.write_tracks()
        for v in self.vehicles:
            await v.close()

    def write_tracks(self) -> None:
        if self.tracks_dir is None:
            return
        for v in self.vehicles:
            if v.started and v.spec.name not in self.written:
                csv_path, _ = write_track(self.tracks_dir, v.spec.name, v.model.track)
                self.written[v.spec.name] = csv_path

    async def run(self, *, stop: asyncio.Event | None = None, until_done: bool = False, linger_s: float = 2.0) -> None:
        """Fly until ``stop`` is set (or, with ``until_done``, every vehicle that started has
        landed, plus ``linger_s`` wall seconds so ground stations see them disarmed)."""
        period_s = 1.0 / self.rate_hz
        last = time.monotonic()
        next_pub = last
        quit_at: float | None = None
        while (stop is None or not stop.is_set()) and (quit_at is None or last < quit_at):
            await asyncio.sleep(period_s)
            now = time.monotonic()
            dt_s, last = (now - last) * self.speedup, now
            for v in self.vehicles:
                v.tick(dt_s)
                if v.done and self.tracks_dir is not None and v.spec.name not in self.written:
                    self.written[v.spec.name] = write_track(self.tracks_dir, v.spec.name, v.model.track)[0]
                    log.info("%s: landed, track written", v.spec.name)
            if now >= next_pub:
                next_pub = now + 1.0 / self.telemetry_hz
                for v in self.vehicles:
                    v.publish()
            started = [v for v in self.vehicles if v.started]
            if until_done and quit_at is None and started and all(v.done for v in started):
                quit_at = now + linger_s
