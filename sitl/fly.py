#!/usr/bin/env python3
"""Fly a mission folder on real SITL autopilots and print planned vs flown per drone.

    uavmission plan missions/example/field.geojson --drones 4 --firmware ardupilot --out /tmp/ex4
    python sitl/fly.py /tmp/ex4 --firmware ardupilot --binary ~/ardupilot/build/sitl/bin/arducopter \\
        --defaults ~/ardupilot/Tools/autotest/default_params/copter.parm --speedup 10
    uavmission plan missions/example/field.geojson --drones 4 --firmware px4 --out /tmp/px4
    python sitl/fly.py /tmp/px4 --firmware px4 --build ~/PX4-Autopilot/build/px4_sitl_default --speedup 4

What it does, with ``launch.py``'s functions (imported from beside this file):

1. starts one ArduCopter SITL instance per drone of ``plan.json``, at the drone's take-off pad
   (``pads.takeoff``; the start base for an older plan.json without pads), each in its own folder
   of a new run folder, sending MAVLink to UDP 14540+i, and waits until every one is armable
   (``launch.wait_ready``: the pre-arm bit and an EKF position, on SERIAL1);
2. records every vehicle's track on its SERIAL1 link (TCP 5762+10·i, a second MAVLink link, so the
   ports ``upload`` uses stay free): GLOBAL_POSITION_INT and HEARTBEAT, both asked for at 10 Hz of
   simulated time with SET_MESSAGE_INTERVAL (ArduCopter streams nothing unasked). A row is kept
   per position message: ``time_boot_ms``, lat, lon, relative_alt, velocity, and the armed state
   and custom mode of the last HEARTBEAT;
3. runs ``uavmission upload FOLDER --ports 14540-… --start --speedup K`` (a subprocess, as a user
   would), then waits until every vehicle that armed has disarmed again (bounded by
   ``--timeout-s``, by default twice the plan's makespan / K plus two minutes of wall time);
   A campaign (plan.json with several sorties per vehicle, ``drone-01-s2``): one instance per
   vehicle, at its first sortie's pad, and ``uavmission fly FOLDER --ports … --speedup K --plain``
   instead of upload (its output in RUN/fly.log); the recorders play the crew at the base: half of
   ``swap_s`` (plan seconds) after each landing but a vehicle's last, MAV_CMD_BATTERY_RESET to
   100 % (SITL's battery otherwise keeps what the flight left). Each flight of a vehicle is one
   sortie: its table row, its track file (``tracks/drone-01-s2.csv``) and its checks; a vehicle's
   sorties are not compared with each other for the separation, and a sortie between two others
   counts from its vehicle's previous landing to its next take-off;
   ``--drop drone-02@600`` kills that vehicle's instance when the campaign clock (plan seconds from
   the first arming) reaches 600 s, a vehicle lost in the air; ``--replan`` runs ``fly --replan``.
   The dropped vehicle's unfinished sorties are left out of the per-sortie checks and a ``cells``
   check asks that every covering waypoint of plan.json (re-read after the run: a replan extends
   it) was hovered over by some vehicle; the dropped vehicle is gone after its last sample;
4. stops the recorders, then every instance (``launch.stop_all``: SIGTERM, then SIGKILL after a
   grace period), writes ``OUT/tracks/drone-NN.csv`` and prints a table per drone: planned
   ``total_s``, flown seconds (arming to disarm, in the vehicle's own ``time_boot_ms``, i.e.
   simulated seconds), flown/planned − 1, the take-off offset (planned ``takeoff_s`` against the
   observed one relative to the first arming) and the landing distance to the NAV_LAND point
   (``pads.land``), then the minimum separation between any two tracks.

Checks (exit code 1 if any fails): every covering waypoint hovered over (a track point within
1 m horizontally while slower than 0.5 m/s), no track point inside a no-fly zone of plan.json,
every vehicle landed (and disarmed) within 1 m of its NAV_LAND point, and no two vehicles closer
than ``separation_m`` horizontally while closer than ``vertical_separation_m`` vertically. The
±5 % timing target of the flight model is printed as information, never a failure.

**Time alignment for the separation.** Each instance has its own boot clock (``time_boot_ms``
starts when that process started), so tracks cannot be compared by their own timestamps. We put
each track on the plan's common clock by its arming moment: simulated time ``t`` of drone i is
``takeoff_s[i] + (time_boot_ms − arm_ms[i]) / 1000``. The alternative, wall-clock arrival times
× speedup, measures how the separate processes happened to be scheduled: an instance that cannot
keep up with the speed-up (a loaded CPU) runs slower than K× wall time, so wall clock × K drifts
away from its simulated clock over a flight, and that drift is an artefact of the simulation,
not something real vehicles would do. Aligning on the arming moment uses only simulated time
after the start and asks what the fleet flies when every vehicle starts at its planned
``takeoff_s`` — what ``upload --start`` aims for and what the plan's separation promises. The
difference between the two (the start offset ``upload`` really achieved, measured from wall
arrival times × K) is printed per drone as the take-off offset. Before its arming a vehicle is
counted as standing on its take-off pad, after its disarm on the spot where it landed, so the
separation covers the ground too, from the first take-off to the last landing.

**PX4** (``--firmware px4 --build BUILD/px4_sitl_default``, default ``$PX4_SITL``): PX4 SIH instances
(``launch.px4``, ready on the GCS link's pre-arm bit or the console), recorded on each instance's GCS link
(UDP 18570+i: our heartbeats tell it where to send; its 50 Hz attitude and target streams are turned off on
that link, GLOBAL_POSITION_INT asked at 10 Hz). One sortie per drone only (SIH's battery cannot be swapped),
and no battery check (SIH drains its battery on its own clock, SIM_BAT_DRAIN). PX4 1.15 does not come to rest
at a waypoint with a 1 s hold: the hold starts on entering the acceptance radius and the vehicle passes the
waypoint at 1.0-1.2 m/s, 0.2-1.24 m from it; so on PX4 a covering waypoint counts as passed over within
1.5 m slower than 2 m/s. SIH lands 0.17-1.69 m from the NAV_LAND point (its position estimate): the landing
check allows 2.5 m there (pads are 15 m apart).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import importlib.util
import io
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import ModuleType
from typing import Any

PROG = "fly.py"
HERE = Path(__file__).resolve().parent
BASE_PORT = 14540
MSG_HEARTBEAT, MSG_SYS_STATUS, MSG_GLOBAL_POSITION_INT = 0, 1, 33
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_BATTERY_RESET = 42651  # ArduPilot: param1 battery mask, param2 the percentage to reset to
SWAP_SHARE = 0.5  # the emulated swap: the battery is reset this share of swap_s after the landing
MAV_MODE_FLAG_SAFETY_ARMED = 128
PX4_GCS_LOCAL_PORT = 18570  # PX4 SITL instance i's GCS link listens on 18570+i and answers whoever talks to it
MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID = 6, 8
# the GCS link's 50 Hz streams (px4-rc.mavlink) a recorder does not read: turned off on its link, so eight
# instances at a speed-up of a few do not send Python thousands of messages a second
PX4_UNREAD_STREAMS = (30, 31, 32, 36, 65, 83, 85, 106)  # ATTITUDE(_QUATERNION), LOCAL_POSITION_NED, SERVO_OUTPUT_RAW,
# RC_CHANNELS, ATTITUDE_TARGET, POSITION_TARGET_LOCAL_NED, OPTICAL_FLOW_RAD
RATE_US = 100_000  # 10 Hz of simulated time
COVER_M = 1.0  # a covering waypoint is hovered over within this distance ...
STATIONARY_M_S = 0.5  # ... by a track point slower than this
LAND_M = 1.0
TIMING_TARGET = 0.05
EARTH_R_M = 6_371_008.8
CSV_FIELDS = ("time_boot_ms", "t_s", "wall_s", "lat_deg", "lon_deg", "rel_alt_m", "vx_m_s", "vy_m_s", "vz_m_s",
              "armed", "custom_mode")  # fmt: skip


def _load_launch() -> ModuleType:
    name = "uavmission_sitl_launch"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, HERE / "launch.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


launch = _load_launch()
FlyError = launch.LaunchError


# -- the plan ------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class PlannedDrone:
    """One sortie of plan.json (a single-sortie plan: one per vehicle)."""

    name: str
    index: int  # the vehicle's instance (0-based, in plan.json's order of drones)
    vehicle: str  # drone-01
    sortie: int  # 1-based
    sorties: int  # the vehicle's sorties
    total_s: float
    takeoff_s: float
    takeoff: tuple[float, float]  # lat, lon
    land: tuple[float, float]
    covers: list[tuple[float, float]]
    energy_pct: float | None = None  # the battery plan.json says the sortie uses


@dataclass(frozen=True, kw_only=True)
class Plan:
    folder: Path
    drones: list[PlannedDrone]
    nofly: list[tuple[str, list[tuple[float, float]]]]  # name, [lat, lon] ring
    separation_m: float
    vertical_separation_m: float
    makespan_s: float
    flight_model: str
    swap_s: float = 120.0
    reserve_pct: float = 0.0
    dropped: frozenset[str] = frozenset()  # vehicles killed during the run (--drop)

    @property
    def vehicles(self) -> list[str]:
        """The vehicles (one SITL instance each), in instance order."""
        return list(dict.fromkeys(d.vehicle for d in self.drones))

    @property
    def campaign(self) -> bool:
        """Some vehicle flies several sorties: ``uavmission fly`` flies it, with battery swaps."""
        return any(d.sorties > 1 for d in self.drones)


def load_plan(folder: Path) -> Plan:
    path = folder / "plan.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FlyError(f"{path}: no such file (a mission folder written by `uavmission plan`)") from None
    except (OSError, ValueError) as exc:
        raise FlyError(f"{path}: not a readable plan.json ({exc})") from None
    try:
        bases = {b["name"]: (float(b["lat_deg"]), float(b["lon_deg"])) for b in doc["bases"]}
        drones = []
        order: dict[int, int] = {}
        for i, d in enumerate(doc["drones"]):
            pads = d.get("pads") or {}
            take = pads.get("takeoff")
            land = pads.get("land")
            number = int(d.get("drone", i + 1))
            index = order.setdefault(number, len(order))
            vehicle = str(d.get("vehicle") or f"drone-{number:02d}")
            drones.append(PlannedDrone(
                name=str(d["name"]), index=index, vehicle=vehicle, sortie=int(d.get("sortie", 1)),
                sorties=int(d.get("sorties", 1)), total_s=float(d["total_s"]), takeoff_s=float(d.get("takeoff_s", 0.0)),
                takeoff=(float(take["lat_deg"]), float(take["lon_deg"])) if take else bases[d["start_base"]],
                land=(float(land["lat_deg"]), float(land["lon_deg"])) if land else bases[d["end_base"]],
                covers=[(float(w["lat_deg"]), float(w["lon_deg"])) for w in d["waypoints"] if w.get("covers")],
                energy_pct=float(d["energy_pct"]) if d.get("energy_pct") is not None else None,
            ))  # fmt: skip
        params = doc.get("params", {})
        nofly = [(str(z.get("name", f"nofly-{k + 1}")), [(float(p[0]), float(p[1])) for p in z["polygon"]])
                 for k, z in enumerate(doc.get("nofly", []))]  # fmt: skip
        return Plan(
            folder=folder, drones=drones, nofly=nofly, separation_m=float(params.get("separation_m", 10.0)),
            vertical_separation_m=float(params.get("vertical_separation_m", 5.0)),
            makespan_s=float(doc.get("makespan_s", max((d.takeoff_s + d.total_s for d in drones), default=0.0))),
            flight_model=str(params.get("flight_model", "paper")), swap_s=float(params.get("swap_s") or 120.0),
            reserve_pct=float(params.get("reserve_pct") or 0.0),
        )  # fmt: skip
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise FlyError(f"{path}: not a plan.json of uavmission ({type(exc).__name__}: {exc})") from None


# -- recording -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Sample:
    time_boot_ms: int
    wall_s: float  # monotonic arrival time
    lat_deg: float
    lon_deg: float
    rel_alt_m: float
    vx_m_s: float
    vy_m_s: float
    vz_m_s: float
    armed: bool
    custom_mode: int


@dataclass(kw_only=True)
class Span:
    """One flight of a vehicle: arming to disarming, on its boot clock (ms) and in wall time."""

    arm_ms: float
    arm_wall_s: float
    disarm_ms: float | None = None
    disarm_wall_s: float | None = None


@dataclass(kw_only=True)
class Track:
    """What one vehicle said on its SERIAL1 link (for a campaign, see :func:`sortie_tracks`)."""

    name: str
    sysid: int
    samples: list[Sample] = field(default_factory=list)
    armed: bool | None = None
    custom_mode: int | None = None
    arm_ms: float | None = None  # first HEARTBEAT armed (its time estimated on the vehicle's boot clock)
    arm_wall_s: float | None = None
    disarm_ms: float | None = None  # first HEARTBEAT disarmed after that
    heartbeats: int = 0
    texts: list[str] = field(default_factory=list)
    error: str | None = None
    flights: list[Span] = field(default_factory=list)  # every flight (arm_ms ... above: the first)
    battery: list[tuple[int, float]] = field(default_factory=list)  # (time_boot_ms, SYS_STATUS battery_remaining %)
    resets: int = 0  # emulated battery swaps sent

    @property
    def done(self) -> bool:
        return self.arm_ms is not None and self.disarm_ms is not None

    def flown_s(self) -> float | None:
        if self.arm_ms is None or self.disarm_ms is None:
            return None
        return (self.disarm_ms - self.arm_ms) / 1000.0


class Recorder(threading.Thread):
    """Reads one instance's second link until stopped: ArduCopter's SERIAL1 (TCP 5762+10·i), PX4's GCS link
    (UDP 18570+i, told where we are by our heartbeats, its unread 50 Hz streams turned off); asks for the
    streams it needs every 5 s of wall time until they come (ArduCopter streams nothing unasked)."""

    def __init__(
        self, name: str, index: int, speedup: float, *, swaps: int = 0, swap_wall_s: float = 0.0,
        firmware: str = "ardupilot",
    ) -> None:  # fmt: skip
        super().__init__(name=f"record-{name}", daemon=True)
        self.firmware = firmware
        self.port = 5762 + 10 * index if firmware == "ardupilot" else PX4_GCS_LOCAL_PORT + index
        self.url = f"tcp:127.0.0.1:{self.port}" if firmware == "ardupilot" else f"udpout:127.0.0.1:{self.port}"
        self.speedup = speedup
        self.swaps = swaps  # battery swaps to emulate: after each landing but the last, ...
        self.swap_wall_s = swap_wall_s  # ... this many wall seconds after it (MAV_CMD_BATTERY_RESET to 100 %)
        self._reset_at: float | None = None
        self.track = Track(name=name, sysid=index + 1)
        self.lock = threading.Lock()
        self._stop_event = threading.Event()
        self.connected = threading.Event()

    def stop(self) -> None:
        self._stop_event.set()

    def extend(self, swaps: int) -> None:
        """The vehicle flies more sorties (a replan gave it some): swaps after more landings; one that has
        landed its last known sortie and is waiting gets its battery now."""
        with self.lock:
            flights = self.track.flights
            waiting = bool(flights) and flights[-1].disarm_ms is not None and len(flights) > self.swaps
            self.swaps = swaps
            if waiting and len(flights) <= swaps and self._reset_at is None:
                self._reset_at = time.monotonic()

    def run(self) -> None:
        try:
            from pymavlink import mavutil

            conn = mavutil.mavlink_connection(self.url, source_system=254, source_component=191)
        except Exception as exc:  # never let a thread die with an exception: pytest turns it into an error
            self.track.error = f"cannot open {self.url}: {exc}"
            self.connected.set()
            return
        self.connected.set()
        try:
            self._loop(conn)
        except Exception as exc:
            self.track.error = f"recording stopped: {type(exc).__name__}: {exc}"
        finally:
            conn.close()

    def _loop(self, conn: Any) -> None:
        tr = self.track
        asked_at = greeted_at = -1e9
        last_ms: int | None = None
        last_wall = 0.0
        while not self._stop_event.is_set():
            now = time.monotonic()
            if self.firmware == "px4" and now - greeted_at > 1.0:  # PX4 sends its GCS link to who talks to it
                greeted_at = now
                conn.mav.heartbeat_send(MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0, 0)
            if self._reset_at is not None and now >= self._reset_at:
                # what the crew does at the base: a charged battery (the reading restarts at 100 %)
                self._reset_at = None
                conn.mav.command_long_send(tr.sysid, 1, MAV_CMD_BATTERY_RESET, 0, 0xFFFF, 100, 0, 0, 0, 0, 0)
                with self.lock:
                    tr.resets += 1
            if now - asked_at > 5.0 and (len(tr.samples) < 10 or tr.heartbeats < 10 or len(tr.battery) < 2):
                asked_at = now
                for msg_id in (MSG_GLOBAL_POSITION_INT, MSG_HEARTBEAT, MSG_SYS_STATUS):
                    conn.mav.command_long_send(tr.sysid, 1, MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, RATE_US,
                                               0, 0, 0, 0, 0)  # fmt: skip
                for msg_id in PX4_UNREAD_STREAMS if self.firmware == "px4" else ():
                    conn.mav.command_long_send(tr.sysid, 1, MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, -1,
                                               0, 0, 0, 0, 0)  # fmt: skip
            msg = conn.recv_match(type=["GLOBAL_POSITION_INT", "HEARTBEAT", "STATUSTEXT", "SYS_STATUS"], blocking=True,
                                  timeout=0.1)  # fmt: skip
            if msg is None or msg.get_srcSystem() != tr.sysid or msg.get_srcComponent() != 1:
                continue  # other systems' messages are routed to this link too (the GCS on SERIAL0)
            wall = time.monotonic()
            kind = msg.get_type()
            with self.lock:
                if kind == "GLOBAL_POSITION_INT":
                    last_ms, last_wall = int(msg.time_boot_ms), wall
                    if tr.armed is None:
                        continue
                    tr.samples.append(Sample(
                        int(msg.time_boot_ms), wall, msg.lat / 1e7, msg.lon / 1e7, msg.relative_alt / 1000.0,
                        msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0, bool(tr.armed), int(tr.custom_mode or 0),
                    ))  # fmt: skip
                elif kind == "HEARTBEAT":
                    tr.heartbeats += 1
                    armed = bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
                    tr.custom_mode = int(msg.custom_mode)
                    # a HEARTBEAT carries no time: place it on the boot clock from the last position message
                    est = None if last_ms is None else last_ms + (wall - last_wall) * self.speedup * 1000.0
                    open_span = tr.flights[-1] if tr.flights and tr.flights[-1].disarm_ms is None else None
                    if armed and not tr.armed and open_span is None and est is not None:
                        tr.flights.append(Span(arm_ms=est, arm_wall_s=wall))
                    elif not armed and tr.armed and open_span is not None and est is not None:
                        climbed = any(s.rel_alt_m > 1.0 for s in tr.samples
                                      if s.armed and s.time_boot_ms >= open_span.arm_ms)  # fmt: skip
                        if climbed:
                            open_span.disarm_ms, open_span.disarm_wall_s = est, wall
                            if len(tr.flights) <= self.swaps:
                                self._reset_at = wall + self.swap_wall_s
                        else:  # disarmed itself on the ground before the start (DISARM_DELAY): count the next one
                            tr.flights.pop()
                    first = tr.flights[0] if tr.flights else None
                    tr.arm_ms = first.arm_ms if first else None
                    tr.arm_wall_s = first.arm_wall_s if first else None
                    tr.disarm_ms = first.disarm_ms if first else None
                    tr.armed = armed
                elif kind == "SYS_STATUS":
                    if last_ms is not None and 0 <= msg.battery_remaining <= 100:
                        est_ms = last_ms + (wall - last_wall) * self.speedup * 1000.0
                        tr.battery.append((int(est_ms), float(msg.battery_remaining)))
                else:
                    tr.texts.append(str(msg.text).strip())


# -- results -------------------------------------------------------------------------------
@dataclass(kw_only=True)
class DroneResult:
    name: str
    planned_s: float
    flown_s: float | None
    takeoff_s: float
    observed_takeoff_s: float | None
    land_dist_m: float | None
    covered: int
    covers: int
    worst_cover_m: float | None  # the largest of the per-waypoint closest distances
    nofly_points: int
    samples: int
    rate_hz: float | None  # position samples per simulated second while armed
    battery_start_pct: float | None = None  # the reading at take-off ...
    battery_low_pct: float | None = None  # ... and the lowest from take-off to the disarm
    planned_pct: float | None = None  # plan.json's energy_pct

    @property
    def battery_used_pct(self) -> float | None:
        if self.battery_start_pct is None or self.battery_low_pct is None:
            return None
        return self.battery_start_pct - self.battery_low_pct

    @property
    def ratio(self) -> float | None:
        return None if self.flown_s is None or self.planned_s <= 0 else self.flown_s / self.planned_s - 1.0


@dataclass(frozen=True, kw_only=True)
class Rules:
    """What a track must show, per firmware: a covering waypoint passed within ``cover_m`` slower than
    ``slow_m_s``, a landing within ``land_m`` of its NAV_LAND point, and (``battery``) no sortie below the
    reserve on the vehicle's own battery reading."""

    slow_m_s: float = STATIONARY_M_S
    cover_m: float = COVER_M
    land_m: float = LAND_M
    battery: bool = True


RULES = {
    "ardupilot": Rules(),
    # PX4 1.15 starts a waypoint's hold on entering its acceptance radius and, with a 1 s hold, never comes to
    # rest: it passes the waypoint at 1.0-1.2 m/s within 0.2-0.8 m (SIH, real time and speed-up 4; the shared
    # folder's px4/flights too), cutting in by up to 1.24 m (the first waypoint after the climb); the camera's
    # footprint is 2R wide. SIH lands where its position estimate says: 0.17-1.69 m from the NAV_LAND point over
    # 20 landings (5 runs of 4 drones, v1.15.4, speed-up 4), against ArduCopter's <= 0.06 m; pads are 15 m
    # apart. Its battery follows SIM_BAT_DRAIN, not the flight: nothing to check it against
    "px4": Rules(slow_m_s=2.0, cover_m=1.5, land_m=2.5, battery=False),
}


@dataclass(kw_only=True)
class Check:
    name: str
    ok: bool
    detail: str


@dataclass(kw_only=True)
class Flight:
    plan: Plan
    speedup: float
    drones: list[DroneResult]
    checks: list[Check]
    min_sep_m: float | None
    min_sep_at: str
    upload_code: int | None
    ready_wall_s: float | None
    flight_wall_s: float
    run_dir: Path
    out: Path
    vehicle_tracks: list[Track] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    def check(self, name: str) -> Check:
        return next(c for c in self.checks if c.name == name)


def _local_m(lat0: float, lon0: float) -> Callable[[float, float], tuple[float, float]]:
    """Equirectangular metres around (lat0, lon0): millimetre-exact over a field's extent."""
    k = math.cos(math.radians(lat0))

    def xy(lat: float, lon: float) -> tuple[float, float]:
        return (math.radians(lon - lon0) * k * EARTH_R_M, math.radians(lat - lat0) * EARTH_R_M)

    return xy


def _dist(xy: Callable[[float, float], tuple[float, float]], a: tuple[float, float], b: tuple[float, float]) -> float:
    (x1, y1), (x2, y2) = xy(*a), xy(*b)
    return math.hypot(x1 - x2, y1 - y2)


def sortie_tracks(plan: Plan, vehicle_tracks: list[Track]) -> list[Track]:
    """One track per sortie of ``plan.drones`` from the vehicles' tracks (instance order): sortie k of a
    vehicle is its k-th flight, with the samples on the ground from its previous landing to its next
    take-off. A single-sortie vehicle's track is its own."""
    out: list[Track] = []
    for d in plan.drones:
        tr = vehicle_tracks[d.index]
        if d.sorties == 1:
            out.append(tr)
            continue
        k = d.sortie - 1
        flights = tr.flights
        span = flights[k] if k < len(flights) else None
        before = flights[k - 1].disarm_ms if 0 < k <= len(flights) else None
        if k == 0:
            lo = -math.inf
        elif before is not None:
            lo = float(before)
        else:
            lo = math.inf  # the sortie before it never ended: this one never flew
        hi = float(flights[k + 1].arm_ms) if k + 1 < len(flights) else math.inf
        out.append(Track(
            name=d.name, sysid=tr.sysid, samples=[x for x in tr.samples if lo <= x.time_boot_ms <= hi],
            armed=tr.armed, custom_mode=tr.custom_mode, arm_ms=span.arm_ms if span else None,
            arm_wall_s=span.arm_wall_s if span else None, disarm_ms=span.disarm_ms if span else None,
            heartbeats=tr.heartbeats, texts=tr.texts, error=tr.error, flights=[span] if span else [],
            resets=tr.resets, battery=[b for b in tr.battery if lo <= b[0] <= hi],
        ))  # fmt: skip
    return out


def _aligned_t(tr: Track, d: PlannedDrone) -> list[float]:
    """Each sample's time on the plan's common clock (the module docstring says why)."""
    if tr.arm_ms is None:
        return [d.takeoff_s + (s.time_boot_ms - tr.samples[-1].time_boot_ms) / 1000.0 for s in tr.samples]
    return [d.takeoff_s + (s.time_boot_ms - tr.arm_ms) / 1000.0 for s in tr.samples]


def min_separation(plan: Plan, tracks: list[Track], step_s: float = 0.1) -> tuple[float | None, str]:
    """The closest horizontal distance between two tracks while they are within the vertical
    separation, on the common clock from the first take-off to the last landing; (metres, where).
    ``tracks`` are per sortie (:func:`sortie_tracks`): a vehicle's sorties are never compared with each
    other, and a sortie between two others counts only from its first sample to its last."""
    import numpy as np

    live = [(d, tr) for d, tr in zip(plan.drones, tracks, strict=True) if tr.samples]
    if len(live) < 2:
        return None, "fewer than two tracks"
    lat0, lon0 = live[0][0].takeoff
    xy = _local_m(lat0, lon0)
    series = []
    for d, tr in live:
        t = np.array(_aligned_t(tr, d))
        pts = np.array([xy(s.lat_deg, s.lon_deg) for s in tr.samples])
        z = np.array([s.rel_alt_m for s in tr.samples])
        series.append((d, t, pts[:, 0], pts[:, 1], z))
    start = min(d.takeoff_s for d, *_ in series)
    end = max(float(t[-1]) for _, t, *_ in series)
    grid = np.arange(start, end + step_s, step_s)
    # before its first sample a vehicle stands on its pad, after its last one where it landed (np.interp holds)
    xs = [np.interp(grid, t, x) for _, t, x, _, _ in series]
    ys = [np.interp(grid, t, y) for _, t, _, y, _ in series]
    zs = [np.interp(grid, t, z) for _, t, _, _, z in series]
    # ... except between two sorties of a campaign, where the vehicle is in its neighbours' tracks
    # (a dropped vehicle is gone after its last sample)
    last = {d.vehicle: max(d2.sortie for d2, *_ in series if d2.vehicle == d.vehicle) for d, *_ in series}
    held = [(grid >= (t[0] if d.sortie > 1 else -np.inf))
            & (grid <= (t[-1] if d.sortie < d.sorties or (d.vehicle in plan.dropped and d.sortie == last[d.vehicle])
                        else np.inf))
            for d, t, *_ in series]  # fmt: skip
    best: tuple[float, str] | None = None
    for a in range(len(series)):
        for b in range(a + 1, len(series)):
            if series[a][0].vehicle == series[b][0].vehicle:
                continue
            h = np.hypot(xs[a] - xs[b], ys[a] - ys[b])
            close = (np.abs(zs[a] - zs[b]) < plan.vertical_separation_m) & held[a] & held[b]
            if not close.any():
                continue
            h = np.where(close, h, np.inf)
            k = int(np.argmin(h))
            if best is None or h[k] < best[0]:
                where = (f"{series[a][0].name}/{series[b][0].name} at t = {grid[k]:.1f} s "
                         f"(altitudes {zs[a][k]:.1f} m, {zs[b][k]:.1f} m)")  # fmt: skip
                best = (float(h[k]), where)
    return (best[0], best[1]) if best else (None, "never within the vertical separation")


Evaluation = tuple[list[DroneResult], list[Check], float | None, str]


def evaluate(plan: Plan, tracks: list[Track], speedup: float, rules: Rules = RULES["ardupilot"]) -> Evaluation:
    """Per-drone results, the checks (as ``rules`` has them), and the minimum separation with where it
    happened."""
    from shapely.geometry import Point, Polygon
    from shapely.prepared import prep

    zones = [(name, prep(Polygon([(lon, lat) for lat, lon in ring]))) for name, ring in plan.nofly]
    arms = [tr.arm_wall_s for tr in tracks if tr.arm_wall_s is not None]
    first_arm = min(arms) if arms else None
    first_planned = min(d.takeoff_s for d, tr in zip(plan.drones, tracks, strict=True) if tr.arm_wall_s is not None) \
        if arms else 0.0  # fmt: skip
    results: list[DroneResult] = []
    problems: dict[str, list[str]] = {"coverage": [], "no-fly": [], "landing": [], "flown": []}
    lost: list[str] = []  # sorties of a dropped vehicle it did not finish (the "cells" check judges their cells)
    hovers: list[tuple[float, float]] = []
    for d, tr in zip(plan.drones, tracks, strict=True):
        xy = _local_m(*d.takeoff)
        slow = [(s.lat_deg, s.lon_deg) for s in tr.samples
                if math.hypot(s.vx_m_s, s.vy_m_s) < rules.slow_m_s and s.rel_alt_m > 1.0]  # fmt: skip
        hovers += slow
        if d.vehicle in plan.dropped and not tr.done:
            lost.append(d.name)
        covered, worst = 0, None
        for k, wp in enumerate(d.covers):
            near = min((_dist(xy, wp, p) for p in slow), default=math.inf)
            worst = near if worst is None else max(worst, near)
            if near <= rules.cover_m:
                covered += 1
            elif d.name not in lost:
                problems["coverage"].append(f"{d.name} covering waypoint {k + 1}: closest hover {near:.2f} m")
        inside = 0
        for s in tr.samples:
            pt = Point(s.lon_deg, s.lat_deg)
            for name, zone in zones:
                if zone.contains(pt):
                    inside += 1
                    if inside == 1:
                        problems["no-fly"].append(f"{d.name} in {name} at {s.lat_deg:.7f},{s.lon_deg:.7f}, "
                                                  f"{s.rel_alt_m:.1f} m")  # fmt: skip
        land = None
        after = [s for s in tr.samples if not s.armed and tr.disarm_ms is not None and s.time_boot_ms >= tr.disarm_ms]
        if tr.done and after:
            land = _dist(xy, d.land, (after[-1].lat_deg, after[-1].lon_deg))
            if land > rules.land_m:
                problems["landing"].append(f"{d.name} landed {land:.2f} m from its NAV_LAND point")
        elif d.name not in lost:
            problems["flown"].append(f"{d.name}: " + ("never armed" if tr.arm_ms is None else "never disarmed")
                                     + (f" ({tr.error})" if tr.error else ""))  # fmt: skip
            problems["landing"].append(f"{d.name} did not land")
        armed = [s for s in tr.samples if s.armed]
        rate = None
        if len(armed) > 1 and armed[-1].time_boot_ms > armed[0].time_boot_ms:
            rate = (len(armed) - 1) / ((armed[-1].time_boot_ms - armed[0].time_boot_ms) / 1000.0)
        observed = None
        if tr.arm_wall_s is not None and first_arm is not None:
            observed = first_planned + (tr.arm_wall_s - first_arm) * speedup
        results.append(DroneResult(
            name=d.name, planned_s=d.total_s, flown_s=tr.flown_s(), takeoff_s=d.takeoff_s, observed_takeoff_s=observed,
            land_dist_m=land, covered=covered, covers=len(d.covers), worst_cover_m=worst, nofly_points=inside,
            samples=len(tr.samples), rate_hz=rate, planned_pct=d.energy_pct, **_battery(tr),
        ))  # fmt: skip
    sep, where = min_separation(plan, tracks)
    low = [r for r in results if r.battery_low_pct is not None and r.battery_low_pct < plan.reserve_pct]
    what = "sorties" if plan.campaign else "vehicles"
    if lost:
        what += f" but the dropped vehicle's {', '.join(lost)}"
    n_cov = sum(r.covers for r in results)
    checks = [
        Check(name="flown", ok=not problems["flown"],
              detail="; ".join(problems["flown"]) or f"all {len(results)} {what} armed, flew and disarmed"),
        Check(name="coverage", ok=not problems["coverage"] and not problems["flown"],
              detail="; ".join(problems["coverage"][:5]) or
              f"{sum(r.covered for r in results)}/{n_cov} covering waypoints "
              + (f"hovered over within {rules.cover_m:g} m" if rules.slow_m_s <= STATIONARY_M_S
                 else f"passed within {rules.cover_m:g} m slower than {rules.slow_m_s:g} m/s")),
        Check(name="no-fly", ok=not problems["no-fly"],
              detail="; ".join(problems["no-fly"]) or f"no track point in the {len(zones)} no-fly zones"),
        Check(name="landing", ok=not problems["landing"],
              detail="; ".join(problems["landing"])
              or f"every vehicle landed within {rules.land_m:g} m of its NAV_LAND point"),
        *([_cells_check(plan, hovers)] if plan.dropped else []),
        *([Check(name="battery", ok=not low,
                 detail="; ".join(f"{r.name} down to {r.battery_low_pct:.0f} % (used {r.battery_used_pct:.0f} %, "
                                  f"planned {r.planned_pct or 0:.1f} %)" for r in low)
                 or f"no sortie below the {plan.reserve_pct:g} % reserve")] if rules.battery else []),
        Check(name="separation", ok=sep is None or sep >= plan.separation_m,
              detail=(f"min {sep:.1f} m ({where}); required {plan.separation_m:g} m within "
                      f"{plan.vertical_separation_m:g} m vertically") if sep is not None else where),
    ]  # fmt: skip
    return results, checks, sep, where


def _cells_check(plan: Plan, hovers: list[tuple[float, float]]) -> Check:
    """With a vehicle dropped: every covering waypoint of every sortie (a cell; the replan's sorties cover the
    dropped vehicle's cells again) hovered over within COVER_M by some vehicle."""
    import numpy as np

    cells = sorted({(round(lat, 7), round(lon, 7)) for d in plan.drones for lat, lon in d.covers})
    if not cells:
        return Check(name="cells", ok=True, detail="no covering waypoints")
    xy = _local_m(*cells[0])
    c = np.array([xy(*p) for p in cells])
    h = np.array([xy(*p) for p in hovers]) if hovers else np.zeros((0, 2))
    missed = []
    for k in range(0, len(c), 256):
        block = c[k : k + 256]
        near = np.full(len(block), np.inf) if h.size == 0 else \
            np.hypot(block[:, None, 0] - h[None, :, 0], block[:, None, 1] - h[None, :, 1]).min(axis=1)  # fmt: skip
        missed += [cells[k + i] for i in np.flatnonzero(near > COVER_M)]
    detail = (f"{len(cells) - len(missed)}/{len(cells)} cells hovered over by some vehicle"
              + (f"; not: {', '.join(f'{a:.6f},{b:.6f}' for a, b in missed[:5])}" if missed else ""))  # fmt: skip
    return Check(name="cells", ok=not missed, detail=detail)


def _battery(tr: Track) -> dict[str, float | None]:
    """The battery reading at take-off (the last before arming) and the lowest until the disarm."""
    if tr.arm_ms is None or not tr.battery:
        return {}
    before = [pct for ms, pct in tr.battery if ms <= tr.arm_ms]
    end = tr.disarm_ms if tr.disarm_ms is not None else math.inf
    during = [pct for ms, pct in tr.battery if tr.arm_ms <= ms <= end]
    if not before or not during:
        return {}
    return {"battery_start_pct": before[-1], "battery_low_pct": min(during)}


def write_tracks(out: Path, plan: Plan, tracks: list[Track]) -> None:
    folder = out / "tracks"
    folder.mkdir(parents=True, exist_ok=True)
    for d, tr in zip(plan.drones, tracks, strict=True):
        t_plan = _aligned_t(tr, d) if tr.samples else []
        w0 = tr.samples[0].wall_s if tr.samples else 0.0
        with (folder / f"{d.name}.csv").open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(CSV_FIELDS)
            for s, t in zip(tr.samples, t_plan, strict=True):
                w.writerow([s.time_boot_ms, f"{t:.3f}", f"{s.wall_s - w0:.3f}", f"{s.lat_deg:.7f}", f"{s.lon_deg:.7f}",
                            f"{s.rel_alt_m:.3f}", f"{s.vx_m_s:.2f}", f"{s.vy_m_s:.2f}", f"{s.vz_m_s:.2f}",
                            int(s.armed), s.custom_mode])  # fmt: skip


def format_report(flight: Flight) -> str:
    head = ("drone", "planned s", "flown s", "flown/planned-1", "take-off s", "observed s", "landing m",
            "covered", "samples/s", "battery used %", "planned %")  # fmt: skip
    rows = []
    for r in flight.drones:
        rows.append((
            r.name, f"{r.planned_s:.1f}", "-" if r.flown_s is None else f"{r.flown_s:.1f}",
            "-" if r.ratio is None else f"{100 * r.ratio:+.1f} %", f"{r.takeoff_s:.1f}",
            "-" if r.observed_takeoff_s is None else f"{r.observed_takeoff_s:.1f}",
            "-" if r.land_dist_m is None else f"{r.land_dist_m:.2f}", f"{r.covered}/{r.covers}",
            "-" if r.rate_hz is None else f"{r.rate_hz:.1f}",
            "-" if r.battery_used_pct is None else f"{r.battery_used_pct:.0f}",
            "-" if r.planned_pct is None else f"{r.planned_pct:.1f}",
        ))  # fmt: skip
    widths = [max(len(x[k]) for x in [head, *rows]) for k in range(len(head))]
    lines = ["  ".join(c.rjust(w) if k else c.ljust(w) for k, (c, w) in enumerate(zip(x, widths, strict=True)))
             for x in [head, *rows]]  # fmt: skip
    ratios = [r.ratio for r in flight.drones if r.ratio is not None]
    if ratios:
        inside = sum(abs(x) <= TIMING_TARGET for x in ratios)
        lines.append(f"timing (information, not a check): {inside}/{len(flight.drones)} drones within "
                     f"±{100 * TIMING_TARGET:g} % of plan.json total_s (flight model {flight.plan.flight_model}); "
                     f"flown/planned-1 from {100 * min(ratios):+.1f} % to {100 * max(ratios):+.1f} %")  # fmt: skip
    sep = "-" if flight.min_sep_m is None else f"{flight.min_sep_m:.1f} m"
    lines.append(f"min separation: {sep} ({flight.min_sep_at})")
    resets = sum(tr.resets for tr in flight.vehicle_tracks)
    if resets:
        lines.append(f"battery swaps emulated: {resets} (MAV_CMD_BATTERY_RESET to 100 %)")
    for c in flight.checks:
        lines.append(f"{'ok  ' if c.ok else 'FAIL'} {c.name}: {c.detail}")
    return "\n".join(lines)


# -- the run -------------------------------------------------------------------------------
def _launch_args(
    firmware: str, binary: Path | str | None, defaults: Path | str | None, build: Path | str | None, speedup: float
) -> argparse.Namespace:
    args = argparse.Namespace(
        firmware=firmware, binary=str(binary) if binary else None, defaults=str(defaults) if defaults else None,
        build=str(build) if build else None, speedup=speedup, base_port=BASE_PORT, home_alt_m=0.0, heading_deg=0.0,
    )  # fmt: skip
    launch.check_inputs(args)
    return args


def fly(
    folder: Path,
    *,
    binary: Path | str | None = None,
    defaults: Path | str | None = None,
    firmware: str = "ardupilot",
    build: Path | str | None = None,
    speedup: float = 10.0,
    out: Path | None = None,
    run_dir: Path | None = None,
    timeout_s: float | None = None,
    ready_timeout_s: float = 180.0,
    arm_timeout_s: float = 120.0,
    stop_grace_s: float = 10.0,
    say: Callable[[str], None] = print,
    drop: tuple[str, float] | None = None,
    replan: bool = False,
) -> Flight:
    """Launch, record, upload --start, wait for every vehicle to disarm, stop, evaluate (see the module
    docstring). Raises :class:`FlyError` for what the user can fix (no binary, no plan.json).

    ``firmware="px4"``: PX4 SIH instances from the ``build`` folder (``px4_sitl_default``; default
    ``$PX4_SITL``), single-sortie plans only (SIH's simulated battery cannot be swapped), no battery check
    (SIH drains its battery on its own clock, SIM_BAT_DRAIN, not the vehicle's energy)."""
    if firmware not in RULES:
        raise FlyError(f"firmware {firmware!r}: expected one of {', '.join(RULES)}")
    plan = load_plan(folder)
    if not plan.drones:
        raise FlyError(f"{folder / 'plan.json'}: no drones")
    if firmware == "px4" and (plan.campaign or drop is not None or replan):
        raise FlyError(
            f"{folder}: campaigns, --drop and --replan fly on ArduCopter only (PX4 SIH's battery cannot be "
            "swapped); plan it with one sortie per drone, or fly it with --firmware ardupilot"
        )
    if firmware == "px4":
        args = _launch_args(firmware, None, None, build or os.environ.get("PX4_SITL"), speedup)
    else:
        args = _launch_args(firmware, binary, defaults or os.environ.get("ARDUPILOT_DEFAULTS"), None, speedup)
    out = out or folder
    run_dir = (run_dir or launch.default_run_dir(firmware)).absolute()
    firsts = [next(d for d in plan.drones if d.index == i) for i in range(len(plan.vehicles))]  # first sorties
    drop_at = None
    if drop is not None:
        if not plan.campaign or drop[0] not in plan.vehicles:
            raise FlyError(f"--drop {drop[0]}: expected a vehicle of a campaign ({', '.join(plan.vehicles)})")
        drop_at = (plan.vehicles.index(drop[0]), drop[1])
    insts = [launch.Instance(name=d.vehicle, index=d.index, lat_deg=d.takeoff[0], lon_deg=d.takeoff[1])
             for d in firsts]  # fmt: skip
    start = launch.px4 if firmware == "px4" else launch.ardupilot
    launches = [start(inst, args, run_dir) for inst in insts]
    launch.make_run_dir(run_dir, launches)
    say(f"# run folder: {run_dir}")
    (run_dir / "commands.txt").write_text("".join(launch.command_line(ln) + "\n" for ln in launches), encoding="utf-8")
    running: list[Any] = []
    recorders: list[Recorder] = []
    upload_code: int | None = None
    ready_s: float | None = None
    t0 = time.monotonic()
    t_fly = t0
    try:
        for ln in launches:
            log = ln.cwd / "console.log"
            with log.open("wb") as fh:
                proc = subprocess.Popen(ln.argv, cwd=ln.cwd, env={**os.environ, **ln.env}, stdout=fh,
                                        stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                        start_new_session=True)  # fmt: skip
            running.append(launch.Running(launch=ln, proc=proc, log=log))
        kind = "PX4 SIH" if firmware == "px4" else "ArduCopter"
        say(f"{len(running)} {kind} instances at speedup {speedup:g}; waiting until armable")
        heard = io.StringIO()
        with contextlib.redirect_stdout(heard):  # its "<drone> armable after" lines go to say()
            late = launch.wait_ready(firmware, running, ready_timeout_s, t0)
        for line in heard.getvalue().splitlines():
            say(line)
        if late:
            why = "; ".join(f"{r.launch.inst.name}: {r.last_text or 'no reason'} (console {r.log})" for r in late)
            raise FlyError(f"not armable after {ready_timeout_s:g} s: {why}")
        ready_s = time.monotonic() - t0
        say(f"ready: {len(running)} vehicles armable after {ready_s:.1f} s")
        swap_wall_s = SWAP_SHARE * plan.swap_s / speedup
        for d in firsts:
            rec = Recorder(d.vehicle, d.index, speedup, swaps=d.sorties - 1, swap_wall_s=swap_wall_s,
                           firmware=firmware)  # fmt: skip
            rec.start()
            recorders.append(rec)
        _wait_recording(recorders, 10.0)
        last = BASE_PORT + len(firsts) - 1
        limit = timeout_s if timeout_s is not None else 2.0 * plan.makespan_s / speedup + 120.0
        t_fly = time.monotonic()
        if plan.campaign:
            upload_code = _fly_campaign(plan, folder, run_dir, recorders, running, last, speedup, arm_timeout_s,
                                        limit, say, drop_at, replan)  # fmt: skip
        else:
            cmd = [sys.executable, "-m", "uavmission", "upload", str(folder), "--ports", f"{BASE_PORT}-{last}",
                   "--start", "--speedup", f"{speedup:g}", "--arm-timeout-s", f"{arm_timeout_s:g}"]  # fmt: skip
            say("$ uavmission " + " ".join(cmd[3:]))
            res = subprocess.run(cmd, capture_output=True, text=True, check=False)
            upload_code = res.returncode
            for line in (res.stdout + res.stderr).splitlines():
                say(f"  | {line}")
            (run_dir / "upload.log").write_text(res.stdout + res.stderr, encoding="utf-8")
            if upload_code == 0:
                _wait_flown(recorders, running, limit, say)
            else:
                time.sleep(2.0)  # a refused start disarms what it armed: let the recorders hear it
    finally:
        flight_wall = time.monotonic() - t_fly
        for rec in recorders:
            rec.stop()
        for rec in recorders:
            rec.join(timeout=5.0)
        stopped, killed = launch.stop_all(running, stop_grace_s)
        say(f"stopped {stopped} instances" + (f" ({killed} killed)" if killed else "") + f"; logs in {run_dir}")
    vehicle_tracks = [rec.track for rec in recorders] or [Track(name=d.vehicle, sysid=d.index + 1) for d in firsts]
    if replan:
        plan = replace(load_plan(folder), dropped=frozenset([drop[0]]) if drop else frozenset())  # the replan's sorties
    elif drop is not None:
        plan = replace(plan, dropped=frozenset([drop[0]]))
    tracks = sortie_tracks(plan, vehicle_tracks)
    write_tracks(out, plan, tracks)
    drones, checks, sep, where = evaluate(plan, tracks, speedup, RULES[firmware])
    if upload_code != 0:
        what = "fly" if plan.campaign else "upload"
        checks.insert(0, Check(name="upload", ok=False, detail=f"uavmission {what} exited with {upload_code}"))
    return Flight(
        plan=plan, speedup=speedup, drones=drones, checks=checks, min_sep_m=sep, min_sep_at=where,
        upload_code=upload_code, ready_wall_s=ready_s, flight_wall_s=flight_wall, run_dir=run_dir, out=out,
        vehicle_tracks=vehicle_tracks,
    )  # fmt: skip


def _fly_campaign(
    plan: Plan,
    folder: Path,
    run_dir: Path,
    recorders: list[Recorder],
    running: list[Any],
    last_port: int,
    speedup: float,
    arm_timeout_s: float,
    limit_s: float,
    say: Callable[[str], None],
    drop: tuple[int, float] | None = None,
    replan: bool = False,
) -> int | None:
    """``uavmission fly`` on the campaign folder, as a user would run it; the recorders play the crew that
    swaps the batteries. ``drop`` = (instance, plan seconds): that instance is killed (a vehicle lost in
    the air) when the campaign clock (from the first arming) reaches it. Returns fly's exit code (None:
    still running at ``limit_s``, then stopped)."""
    cmd = [sys.executable, "-m", "uavmission", "fly", str(folder), "--ports", f"{BASE_PORT}-{last_port}", "--plain",
           "--speedup", f"{speedup:g}", "--arm-timeout-s", f"{arm_timeout_s:g}", "--restart"]  # fmt: skip
    if replan:
        cmd.append("--replan")
    say("$ uavmission " + " ".join(cmd[3:]))
    log = run_dir / "fly.log"
    with log.open("w", encoding="utf-8") as fh:
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True)
        t_start = time.monotonic()
        end = t_start + limit_s
        said = time.monotonic()
        want = {d.index: d.sorties for d in plan.drones}
        dropped = False
        stamp = (folder / "plan.json").stat().st_mtime
        while proc.poll() is None and time.monotonic() < end:
            if replan and (folder / "plan.json").stat().st_mtime != stamp:  # a replan extended the campaign
                stamp = (folder / "plan.json").stat().st_mtime
                with contextlib.suppress(FlyError):
                    longer = load_plan(folder)
                    end = max(end, t_start + 2.0 * longer.makespan_s / speedup + 120.0)
                    want = {d.index: d.sorties for d in longer.drones}
                    for k, n in want.items():
                        recorders[k].extend(n - 1)
            if drop is not None and not dropped:
                arms = [rec.track.flights[0].arm_wall_s for rec in recorders if rec.track.flights]
                if arms and (time.monotonic() - min(arms)) * speedup >= drop[1]:
                    victim = running[drop[0]]
                    with contextlib.suppress(ProcessLookupError):
                        os.killpg(victim.proc.pid, signal.SIGKILL)
                    victim.proc.wait()
                    recorders[drop[0]].stop()  # its link is gone (pymavlink would report every failed read)
                    dropped = True
                    say(f"dropped {victim.launch.inst.name} at t = {drop[1]:g} s (instance killed)")
            if any(r.proc.poll() is not None for k, r in enumerate(running) if drop is None or k != drop[0]):
                say("an instance exited during the campaign")
                break
            if time.monotonic() - said > 15.0:
                said = time.monotonic()
                done = sum(sum(f.disarm_ms is not None for f in rec.track.flights) for rec in recorders)
                say(f"flying: {done}/{sum(want.values())} sorties landed and disarmed")
            time.sleep(0.2)
        if proc.poll() is None:
            say(f"timeout after {limit_s:.0f} s: stopping uavmission fly")
            proc.terminate()
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=10.0)
            if proc.poll() is None:
                proc.kill()
    time.sleep(1.0)  # the last disarm's HEARTBEAT
    for line in log.read_text(encoding="utf-8").splitlines():
        say(f"  | {line}")
    return proc.returncode if proc.returncode is not None and proc.returncode >= 0 else None


def _wait_recording(recorders: list[Recorder], timeout_s: float) -> None:
    """Until every recorder has heard its vehicle's position (armed state known) or ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if all(rec.track.armed is not None and rec.track.samples for rec in recorders):
            return
        time.sleep(0.1)


def _wait_flown(recorders: list[Recorder], running: list[Any], limit_s: float, say: Callable[[str], None]) -> None:
    end = time.monotonic() + limit_s
    said = time.monotonic()
    while time.monotonic() < end:
        if all(rec.track.done or rec.track.error for rec in recorders):
            return
        dead = [r.launch.inst.name for r in running if r.proc.poll() is not None]
        if dead:
            say(f"{', '.join(dead)} exited during the flight")
            return
        if time.monotonic() - said > 15.0:
            said = time.monotonic()
            left = [rec.track.name for rec in recorders if not rec.track.done]
            say(f"flying: {len(recorders) - len(left)}/{len(recorders)} landed and disarmed")
        time.sleep(0.2)
    left = [rec.track.name for rec in recorders if not rec.track.done]
    say(f"timeout after {limit_s:.0f} s: {', '.join(left)} not landed and disarmed")


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog=PROG, description=(__doc__ or "").splitlines()[0])
    ap.add_argument("folder", type=Path, help="mission folder with plan.json (uavmission plan --firmware ardupilot)")
    ap.add_argument("--firmware", choices=tuple(RULES), default="ardupilot",
                    help="ardupilot (ArduCopter SITL) or px4 (PX4 SIH; one sortie per drone)")  # fmt: skip
    ap.add_argument("--binary", help="the arducopter SITL binary (default: $ARDUCOPTER)")
    ap.add_argument("--build", help="px4: the px4_sitl_default build folder (default: $PX4_SITL)")
    ap.add_argument("--defaults", help="its copter.parm defaults file (default: $ARDUPILOT_DEFAULTS)")
    ap.add_argument("--speedup", type=float, default=10.0, help="simulation speed-up (default 10)")
    ap.add_argument("--out", type=Path, help="write tracks/drone-NN.csv here (default: the mission folder)")
    ap.add_argument("--run-dir", type=Path, help="a new folder for the instances (default: a new one in the temp dir)")
    ap.add_argument("--drop", metavar="VEHICLE@S", help="campaigns: kill VEHICLE's instance (lost in the air) when "
                    "the campaign clock reaches S plan seconds")  # fmt: skip
    ap.add_argument("--replan", action="store_true", help="campaigns: uavmission fly --replan")
    ap.add_argument("--timeout-s", type=float, help="wall seconds to wait for every vehicle to disarm after the "
                    "start (default: 2 x makespan / speedup + 120)")  # fmt: skip
    args = ap.parse_args(argv)
    if not args.speedup > 0:
        ap.error(f"--speedup {args.speedup:g}: expected a number > 0")
    if args.drop is not None:
        name, _, at = args.drop.partition("@")
        try:
            args.drop = (name, float(at))
        except ValueError:
            ap.error(f"--drop {args.drop}: expected VEHICLE@SECONDS, e.g. drone-02@300")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    binary = args.binary or os.environ.get("ARDUCOPTER") or ""
    stop = {"sig": 0}

    def on_term(signum: int, _frame: object) -> None:
        stop["sig"] = signum
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        flight = fly(args.folder, binary=binary, defaults=args.defaults, firmware=args.firmware, build=args.build,
                     speedup=args.speedup, out=args.out,
                     run_dir=args.run_dir, timeout_s=args.timeout_s, drop=args.drop, replan=args.replan)  # fmt: skip
    except FlyError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; instances stopped", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(format_report(flight))
    print(f"tracks: {flight.out / 'tracks'}; wall time {flight.flight_wall_s:.1f} s from upload to the last disarm")
    return 0 if flight.ok else 1


if __name__ == "__main__":
    sys.exit(main())
