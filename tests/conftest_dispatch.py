"""Shared helpers for the dispatch and emulator tests (imported, not a conftest plugin).

- :func:`free_ports`: a run of consecutive free UDP ports on 127.0.0.1.
- :class:`FleetThread`: emulated vehicles on their own event loop in a thread.
- :func:`square_mission` / :func:`write_mission_folder`: hand-built missions.
"""

from __future__ import annotations

import asyncio
import json
import random
import socket
import threading
from pathlib import Path

from uavmission import mission as mi
from uavmission import qgcplan
from uavmission.dispatch.items import Home
from uavmission.dispatch.missions import DroneMission
from uavmission.mission import MavAutopilot, MissionItem
from uavmission.sim import Faults, Fleet, FlightConfig, VehicleSpec

LAT0, LON0 = 51.7880, 4.2600
_lock = threading.Lock()
_used: set[int] = set()


def free_ports(n: int) -> list[int]:
    """``n`` consecutive UDP ports nobody on 127.0.0.1 is bound to (and no other test got)."""
    with _lock:
        for _ in range(200):
            base = random.randrange(20000, 60000 - n)
            run = list(range(base, base + n))
            if _used.intersection(run):
                continue
            socks = []
            try:
                for p in run:
                    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                    socks.append(s)
                    s.bind(("127.0.0.1", p))
            except OSError:
                continue
            finally:
                for s in socks:
                    s.close()
            _used.update(run)
            return run
    raise RuntimeError("no free UDP port range")


def square_mission(
    lat_deg: float, lon_deg: float, *, n: int = 4, side_m: float = 40.0, hold_s: float = 1.0, alt_m: float = 20.0
) -> list[MissionItem]:
    """TAKEOFF, speed, ``n`` waypoints along a line east then back, LAND at the start."""
    dlat = side_m / 111_320.0
    items = [mi.takeoff(lat_deg, lon_deg, alt_m), mi.change_speed(5.0)]
    for k in range(n):
        items.append(mi.waypoint(lat_deg + dlat * (k % 2), lon_deg + dlat * 1.6 * (k // 2), alt_m, hold_s))
    items.append(mi.land(lat_deg, lon_deg))
    return items


def drone_mission(name: str, lat_deg: float, lon_deg: float, **kw: float) -> DroneMission:
    return DroneMission(
        name=name, path=Path(f"{name}.plan"), items=square_mission(lat_deg, lon_deg, **kw),  # type: ignore[arg-type]
        home=Home(lat_deg=lat_deg, lon_deg=lon_deg),
    )  # fmt: skip


def write_mission_folder(
    folder: Path,
    missions: list[DroneMission],
    firmware: MavAutopilot,
    *,
    drone_keys: dict[str, dict[str, object]] | None = None,
    params: dict[str, object] | None = None,
) -> Path:
    """A mission folder as the planner writes it (.plan files and the plan.json keys we read);
    ``drone_keys`` adds keys per drone (takeoff_s, pads, energy_pct), ``params`` to params."""
    folder.mkdir(parents=True, exist_ok=True)
    drones, bases = [], []
    for k, m in enumerate(missions):
        doc = qgcplan.plan_document(
            m.items, home_lat_deg=m.home.lat_deg, home_lon_deg=m.home.lon_deg, home_alt_amsl_m=0.0,
            firmware=firmware, cruise_speed_m_s=5.0, hover_speed_m_s=5.0, nofly=[], rally=[],
        )  # fmt: skip
        (folder / f"{m.name}.plan").write_text(qgcplan.dumps(doc), encoding="utf-8")
        bases.append({"name": f"B{k}", "lat_deg": m.home.lat_deg, "lon_deg": m.home.lon_deg, "x_m": 0.0, "y_m": 0.0})
        drone = {"drone": k + 1, "name": m.name, "files": {"plan": f"{m.name}.plan"}, "start_base": f"B{k}"}
        drones.append(drone | (drone_keys or {}).get(m.name, {}))
    fw = "ardupilot" if firmware == MavAutopilot.ARDUPILOTMEGA else "px4"
    manifest = {"tool": "uavmission", "params": {"speed_m_s": 5.0, "firmware": fw} | (params or {}), "bases": bases,
                "drones": drones}  # fmt: skip
    (folder / "plan.json").write_text(json.dumps(manifest), encoding="utf-8")
    return folder


def vehicle_spec(
    name: str,
    port: int,
    *,
    system_id: int,
    firmware: MavAutopilot,
    faults: Faults | None = None,
    boot_s: float = 2.0,
    lat_deg: float = LAT0,
    lon_deg: float = LON0,
    boot_status_s: float | None = None,
    battery_pct: float = 100.0,
) -> VehicleSpec:
    return VehicleSpec(
        name=name, system_id=system_id, port=port, firmware=firmware, home_lat_deg=lat_deg,
        home_lon_deg=lon_deg, flight=FlightConfig(speed_m_s=5.0, battery_pct=battery_pct), boot_s=boot_s,
        faults=faults or Faults(), boot_status_s=boot_status_s,
    )  # fmt: skip


class FleetThread:
    """``with FleetThread(specs, speedup=..) as ft:`` runs a :class:`Fleet` until the block ends."""

    def __init__(self, specs: list[VehicleSpec], *, speedup: float = 20.0, tracks_dir: Path | None = None) -> None:
        self.fleet = Fleet(specs, speedup=speedup, tracks_dir=tracks_dir)
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._main, daemon=True)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None

    def _main(self) -> None:
        try:
            asyncio.run(self._run())
        except BaseException as exc:  # surfaced in __exit__
            self._error = exc
            self._ready.set()

    async def _run(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        async with self.fleet:
            self._ready.set()
            await self.fleet.run(stop=self._stop)

    def __enter__(self) -> FleetThread:
        self._thread.start()
        self._ready.wait(30)
        if self._error:
            raise self._error
        return self

    def __exit__(self, *exc: object) -> None:
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(30)
        if self._error:
            raise self._error

    def wait_landed(self, timeout_s: float) -> bool:
        """Block until every vehicle that started has landed (and at least one started)."""
        import time

        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            vs = [v for v in self.fleet.vehicles if v.started]
            if vs and all(v.done for v in vs):
                return True
            time.sleep(0.1)
        return False
