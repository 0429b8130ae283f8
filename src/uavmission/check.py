"""``check``: what a mission folder promises, recomputed from its files alone.

Reads ``plan.json`` (parameters, projection, grid, take-off times) and each
drone's ``.plan`` (the items an autopilot flies, the exclusion geofences),
never the planner's memory, and recomputes:

* coverage: every free cell of the grid has a waypoint inside its square
  (grown by :data:`COVER_TOL_M`: its centre, or the point inside the area or
  clear of a no-fly zone it is flown at) where a picture is taken: it holds
  (the hover), or the camera triggers by distance when the vehicle gets there
  (a DO_SET_CAM_TRIGG_DIST > 0 before it and not turned off) or right after it
  (one with p1 > 0 or p3 = 1);
* no-fly: no straight leg (pad -> waypoints -> landing pad) enters an
  exclusion polygon (running along its edge is allowed);
* boundary, fence and seen fraction (``check_area.py``): no route point and
  no leg between route points outside the area grown by the boundary margin,
  everything inside each ``.plan``'s inclusion fence, and the part of the
  area the camera footprints see (hovers and distance triggers);
* energy: each sortie, timed by the plan's flight model, within the
  battery less the reserve;
* sorties: a vehicle's next sortie takes off where the one before landed,
  no earlier than its landing plus ``swap_s``;
* separation: the closest two vehicles come (horizontally, while within the
  vertical separation), when and where, from the flown timelines sampled
  every :data:`DT_S`, on the ground too (on its pad between two sorties);
  every pair at every sample, measuring only the pairs that near in x
  (``check_separation.py``).

``uavmission plan`` runs the same check on the files it is about to write
and refuses a plan that fails.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import Polygon

from .check_area import check_area, leg_geometries
from .check_fork import Forked, Shares, shared_floats
from .check_separation import closest_pair
from .energy import energy_pct
from .errors import MissionFileError
from .flight import Timeline, model_for, sortie_timeline
from .geo import LocalFrame
from .manifest import read_manifest
from .mission import MavCmd, MissionItem
from .params import PlanParams
from .plan import drone_name
from .qgcplan import read_plan
from .schedule import Approach, Track

COVER_TOL_M = 0.5
DT_S = 0.1
SWAP_TOL_S = 0.05  # plan.json rounds times to 1 ms; the timeline is recomputed from rounded coordinates
PAD_TOL_M = 0.5
POSITIONS_AT_ONCE = 65536  # samples asked of a timeline in one call
INTERIOR_M = 1e-3  # a leg along a zone's edge is allowed; the files' 1e-7 deg rounding is far below this


@dataclass(frozen=True, kw_only=True)
class Sortie:
    """One drone's mission as read from its files, in frame metres."""

    name: str
    points: list[tuple[float, float]]  # pad, waypoints, landing pad
    holds_s: list[float]
    altitude_m: float  # the take-off climbs to it
    seen: list[bool]  # per waypoint: a picture is taken there (a hold, or the distance trigger)
    speed_m_s: float
    takeoff_s: float
    exclusions: list[Any]
    drone: int = 1  # the vehicle that flies it
    sortie: int = 1  # 1-based, in the vehicle's flying order
    inclusions: list[Any] = field(default_factory=list)
    alts_m: list[float] = field(default_factory=list)  # per waypoint, above take-off (empty: altitude_m)


@dataclass(kw_only=True)
class CheckReport:
    """What :func:`check_folder` found; ``failures`` empty means the folder keeps its promises."""

    folder: str
    drones: int = 0
    free_cells: int = 0
    covered_cells: int = 0
    uncovered: list[tuple[int, int]] = field(default_factory=list)
    nofly_legs: list[str] = field(default_factory=list)
    energy: list[tuple[str, float, float]] = field(default_factory=list)  # name, energy %, allowed %
    times: list[tuple[str, float, float]] = field(default_factory=list)  # name, takeoff s, land s
    swaps: list[str] = field(default_factory=list)  # sorties that take off before the swap after the one before
    closest: Approach | None = None
    closest_latlon: tuple[float, float] | None = None
    outside_points: list[str] = field(default_factory=list)  # route points or legs outside the area + margin
    fence_breaches: list[str] = field(default_factory=list)  # points or legs outside a .plan's inclusion fence
    seen_fraction: float | None = None  # what the camera footprints see of the area less the no-fly zones
    separation_m: float = 0.0
    vertical_separation_m: float = 0.0
    failures: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.failures


def _params(doc: dict[str, Any]) -> PlanParams:
    p = doc.get("params", {})
    battery = p.get("battery_pct")
    model = str(p.get("flight_model", "paper"))
    known = {**(p.get("flight_model_params") or {})}
    return PlanParams(
        drones=int(p.get("drones", 1)),
        radius_m=float(p.get("radius_m", 25.0)),
        speed_m_s=float(p.get("speed_m_s", 5.0)),
        hover_s=float(p.get("hover_s", 1.0)),
        flight_drain_pct_s=float(p.get("flight_drain_pct_s", 0.11)),
        hover_drain_pct_s=float(p.get("hover_drain_pct_s", 0.0757)),
        battery_pct=math.inf if battery is None else float(battery),
        altitude_m=float(p.get("altitude_m", 30.0)),
        flight_model=model,
        reserve_pct=float(p.get("reserve_pct", 0.0)),
        model_params=tuple(sorted((str(k), float(v)) for k, v in known.items())),
        separation_m=float(p.get("separation_m", 10.0)),
        vertical_separation_m=float(p.get("vertical_separation_m", 5.0)),
        swap_s=float(p.get("swap_s", 0.0)),
    )


def _sortie(name: str, path: Path, frame: LocalFrame, takeoff_s: float, drone: int, sortie: int) -> Sortie:
    qgc = read_plan(path)
    items: list[MissionItem] = qgc.items
    take = [it for it in items if it.command == MavCmd.NAV_TAKEOFF]
    lands = [it for it in items if it.command == MavCmd.NAV_LAND]
    if not take or not lands:
        raise MissionFileError(f"{path}: expected a NAV_TAKEOFF and a NAV_LAND item")
    speeds = [it.params[1] for it in items if it.command == MavCmd.DO_CHANGE_SPEED and it.params[1]]
    wps = [it for it in items if it.command == MavCmd.NAV_WAYPOINT]
    seen = _seen(items)
    lat = [take[0].lat_deg, *[w.lat_deg for w in wps], lands[-1].lat_deg]
    lon = [take[0].lon_deg, *[w.lon_deg for w in wps], lands[-1].lon_deg]
    x, y = frame.to_local(lon, lat)
    exclusions: list[Any] = []
    inclusions: list[Any] = []
    for rings, out in ((qgc.exclusions, exclusions), (qgc.inclusions, inclusions)):
        for ring in rings:
            ex, ey = frame.to_local([v[1] for v in ring], [v[0] for v in ring])
            out.append(Polygon(list(zip(ex.tolist(), ey.tolist(), strict=True))))
    return Sortie(
        name=name,
        points=list(zip(x.tolist(), y.tolist(), strict=True)),
        holds_s=[float(w.params[0] or 0.0) for w in wps],
        altitude_m=float(take[0].alt_m),
        alts_m=[float(w.alt_m) for w in wps],
        seen=seen,
        speed_m_s=float(speeds[0]) if speeds else 5.0,
        takeoff_s=takeoff_s,
        exclusions=exclusions,
        drone=drone,
        sortie=sortie,
        inclusions=inclusions,
    )


def _entry(root: Path, frame: LocalFrame, k: int, d: dict[str, Any]) -> Sortie:
    """The sortie of plan.json's ``drones[k]`` (older folders: one sortie per drone, drone k + 1)."""
    return _sortie(
        str(d["name"]),
        root / str(d["files"]["plan"]),
        frame,
        float(d.get("takeoff_s", 0.0)),
        int(d.get("drone", k + 1)),
        int(d.get("sortie", 1)),
    )


def _seen(items: list[MissionItem]) -> list[bool]:
    """Per NAV_WAYPOINT: is a picture taken there (a hold, or the distance trigger on arrival or right after)."""
    seen: list[bool] = []
    trigger_on = False
    for it in items:
        if it.command == MavCmd.NAV_WAYPOINT:
            seen.append(float(it.params[0] or 0.0) > 0 or trigger_on)
        elif it.command == MavCmd.DO_SET_CAM_TRIGG_DIST:
            dist, now = float(it.params[0] or 0.0), float(it.params[2] or 0.0)
            if seen and (dist > 0 or now == 1.0):
                seen[-1] = True
            trigger_on = dist > 0
    return seen


def check_folder(folder: str | Path, *, timings: dict[str, float] | None = None) -> CheckReport:
    """Check a mission folder written by ``uavmission plan`` (see the module docstring).

    On two cores the area's stages (coverage, no-fly, area) and part of the tracks are computed in a forked child
    (``check_fork.py``) while this process computes the energy, the swaps and the other tracks; the report is the
    same as one process makes, failures in the same order. ``timings``, when given, receives the seconds each stage
    took (read, coverage, nofly, area, energy, swaps, tracks, separation; the child's stages in their own process,
    at the same time as the others), for benchmarks."""
    clock = _Clock(timings)
    root = Path(folder)
    doc = read_manifest(root)
    try:
        params = _params(doc)
        proj = doc["projection"]
        frame = LocalFrame(lat0_deg=float(proj["lat0_deg"]), lon0_deg=float(proj["lon0_deg"]),
                           heading_deg=float(proj.get("heading_deg", 0.0)))  # fmt: skip
        sorties = [_entry(root, frame, k, d) for k, d in enumerate(doc["drones"])]
        grid = doc["grid"]
    except (KeyError, TypeError, ValueError) as exc:
        raise MissionFileError(f"{root / 'plan.json'}: missing or malformed entry ({exc})") from None
    clock.lap("read")
    rep = CheckReport(folder=str(root), drones=len({s.drone for s in sorties}), separation_m=params.separation_m,
                      vertical_separation_m=params.vertical_separation_m)  # fmt: skip
    timelines = _timelines(sorties, params)
    clock.lap("energy")
    tracks = _Tracks(sorties, timelines)

    def area_and_tracks() -> tuple[CheckReport, dict[str, float], list[int]]:
        part = CheckReport(folder=rep.folder)
        laps = _Clock({})
        lost = {(int(u["cell"][0]), int(u["cell"][1])) for u in doc.get("unreachable", [])}
        _coverage(part, grid, sorties, lost)
        laps.lap("coverage")
        _nofly(part, sorties)
        laps.lap("nofly")
        check_area(part, doc, sorties, frame)
        laps.lap("area")
        return part, laps.timings or {}, tracks.fill()

    child = Forked(area_and_tracks)
    try:
        _energy(rep, sorties, timelines, params)
        clock.lap("energy")
        _swaps(rep, sorties, timelines, params)
        clock.lap("swaps")
        tracks.fill()
        part, laps, _ = child.result()
    finally:
        child.stop()
        tracks.shares.close()
    clock.lap("tracks")
    for name, seconds in laps.items():
        clock.add(name, seconds)
    ours = rep.failures
    _adopt_area(rep, part)
    rep.failures = [*part.failures, *ours]  # in the order of the stages, as one process finds them
    _separation(rep, tracks.done(), params, frame)
    clock.lap("separation")
    return rep


def _adopt_area(rep: CheckReport, part: CheckReport) -> None:
    """What the area's stages found (coverage, no-fly, area: ``part``), into ``rep``."""
    rep.free_cells, rep.covered_cells, rep.uncovered = part.free_cells, part.covered_cells, part.uncovered
    rep.nofly_legs, rep.outside_points, rep.fence_breaches = part.nofly_legs, part.outside_points, part.fence_breaches
    rep.seen_fraction = part.seen_fraction


class _Clock:
    """Seconds between laps into ``timings`` (nothing when it is None)."""

    def __init__(self, timings: dict[str, float] | None) -> None:
        self.timings = timings
        self.t = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.add(name, now - self.t)
        self.t = now

    def add(self, name: str, seconds: float) -> None:
        if self.timings is not None:
            self.timings[name] = self.timings.get(name, 0.0) + seconds


def _coverage(rep: CheckReport, grid: dict[str, Any], sorties: list[Sortie], lost: set[tuple[int, int]]) -> None:
    """Every free cell the plan does not report unreachable has a picture taken inside its square."""
    m, n, d = int(grid["m"]), int(grid["n"]), float(grid["cell_m"])
    x0, y0 = float(grid["origin_x_m"]), float(grid["origin_y_m"])
    states: list[str] = grid["states"]
    free = _free_mask(states, m, n)  # [j, i]
    holds = np.array(
        [pt for s in sorties for pt, ok in zip(s.points[1:-1], s.seen, strict=True) if ok] or np.zeros((0, 2))
    )
    seen = _cells_with_a_hold(holds, m, n, d, x0, y0) & free
    rep.free_cells = int(np.count_nonzero(free))
    rep.covered_cells = int(np.count_nonzero(seen))
    jj, ii = np.nonzero(free & ~seen)  # row by row, south first: the order cells are named in
    rep.uncovered = [(i, j) for i, j in zip(ii.tolist(), jj.tolist(), strict=True) if (i, j) not in lost]
    if rep.uncovered:
        shown = ", ".join(str(c) for c in rep.uncovered[:5]) + (" ..." if len(rep.uncovered) > 5 else "")
        rep.failures.append(
            f"{len(rep.uncovered)} free cells have no hover or camera trigger inside their square ({shown})"
        )


def _free_mask(states: list[str], m: int, n: int) -> npt.NDArray[np.bool_]:
    """plan.json's ``grid.states`` as a boolean array [j, i]: True where the cell is free ("0")."""
    if len(states) < n or not all(isinstance(row, str) and len(row) >= m for row in states[:n]):
        raise MissionFileError(f"plan.json: grid.states: expected {n} rows of {m} cell states")
    text = "".join(row[:m] for row in states[:n]).encode("ascii", "replace")  # one byte a cell
    free: npt.NDArray[np.bool_] = np.frombuffer(text, dtype=np.uint8).reshape(n, m) == ord("0")
    return free


def _cells_with_a_hold(
    holds: npt.NDArray[np.float64], m: int, n: int, d: float, x0: float, y0: float
) -> npt.NDArray[np.bool_]:
    """[j, i]: some hold lies within the cell's square grown by :data:`COVER_TOL_M` (the same comparison, in the
    same floating point, as testing every hold against every cell: each hold is tested against the cells whose
    centres lie within a few cells of it, a superset of those it can be inside)."""
    out = np.zeros((n, m), dtype=bool)
    if holds.size == 0 or m == 0 or n == 0 or np.isnan(holds).any():  # a NaN hold: no cell is inside anything
        return out
    reach = d / 2 + COVER_TOL_M
    k = math.ceil(reach / d + 0.5) + 1  # |i - nearest| <= reach / d + 1/2 for any cell the hold is in
    hx, hy = holds[:, 0], holds[:, 1]
    with np.errstate(invalid="ignore"):
        ci = np.rint((hx - x0) / d - 0.5)
        cj = np.rint((hy - y0) / d - 0.5)
    ok = np.isfinite(ci) & np.isfinite(cj) & (ci > -k - 1) & (ci < m + k) & (cj > -k - 1) & (cj < n + k)
    hx, hy, ci, cj = hx[ok], hy[ok], ci[ok].astype(np.int64), cj[ok].astype(np.int64)
    for di in range(-k, k + 1):
        i = ci + di
        cx = x0 + (i + 0.5) * d
        near_x = np.abs(hx - cx) <= reach
        for dj in range(-k, k + 1):
            j = cj + dj
            cy = y0 + (j + 0.5) * d
            hit = near_x & (np.abs(hy - cy) <= reach) & (i >= 0) & (i < m) & (j >= 0) & (j < n)
            out[j[hit], i[hit]] = True
    return out


def _nofly(rep: CheckReport, sorties: list[Sortie]) -> None:
    for s in sorties:
        if not s.exclusions:
            continue
        zone = shapely.union_all([z.buffer(-INTERIOR_M) for z in s.exclusions])
        hits = shapely.intersects(zone, leg_geometries(s.points))  # not prepared: as zone.intersects(leg) was
        rep.nofly_legs += [f"{s.name} leg {k + 1}" for k in np.flatnonzero(hits).tolist()]
    if rep.nofly_legs:
        shown = ", ".join(rep.nofly_legs[:5]) + (" ..." if len(rep.nofly_legs) > 5 else "")
        rep.failures.append(f"{len(rep.nofly_legs)} legs cross a no-fly zone ({shown})")


def _timelines(sorties: list[Sortie], params: PlanParams) -> list[Timeline]:
    """Each sortie's timeline under the plan's flight model."""
    overrides = dict(params.model_params)
    out = []
    for s in sorties:
        model = model_for(params.flight_model, s.speed_m_s, overrides)
        out.append(sortie_timeline(model, s.points, s.holds_s, s.altitude_m, s.alts_m or None))
    return out


def _energy(rep: CheckReport, sorties: list[Sortie], timelines: list[Timeline], params: PlanParams) -> None:
    for s, tl in zip(sorties, timelines, strict=True):
        e = energy_pct(params, tl.moving_s, tl.stationary_s)
        allowed = params.usable_pct
        rep.energy.append((s.name, e, allowed))
        rep.times.append((s.name, s.takeoff_s, s.takeoff_s + tl.total_s))
        if e > allowed + 1e-6:
            rep.failures.append(f"{s.name} needs {e:.1f} % of its battery, more than the {allowed:g} % allowed")


def _swaps(rep: CheckReport, sorties: list[Sortie], timelines: list[Timeline], params: PlanParams) -> None:
    """A vehicle's next sortie takes off from where the last one landed, a swap after its landing."""
    last: dict[int, tuple[Sortie, float]] = {}
    for k in sorted(range(len(sorties)), key=lambda k: (sorties[k].drone, sorties[k].sortie)):
        s = sorties[k]
        if s.drone in last:
            prev, landed_s = last[s.drone]
            if s.takeoff_s < landed_s + params.swap_s - SWAP_TOL_S:
                rep.swaps.append(
                    f"{s.name} takes off at {s.takeoff_s:.1f} s, before {prev.name} has landed ({landed_s:.1f} s) "
                    f"plus the {params.swap_s:g} s swap"
                )
            gap = math.dist(prev.points[-1], s.points[0])
            if gap > PAD_TOL_M:
                rep.swaps.append(f"{s.name} takes off {gap:.1f} m from where {prev.name} landed")
        last[s.drone] = (s, s.takeoff_s + timelines[k].total_s)
    if rep.swaps:
        rep.failures.append(f"{len(rep.swaps)} sorties break the swap order ({'; '.join(rep.swaps[:3])})")


class _Tracks:
    """One track per vehicle on the common clock: its sorties, and its pad between them (landed at the end of
    each until the next one), sampled every :data:`DT_S`.

    The tracks live in one shared anonymous mmap, so that a forked child fills some and this process the
    others (:meth:`fill`, each vehicle to whichever asks first, longest first: see :class:`~.check_fork.Shares`)
    and both see every one; positions are asked of the timelines :data:`POSITIONS_AT_ONCE` samples at a time
    (the same numbers, element by element, with arrays that stay in the cache)."""

    def __init__(self, sorties: list[Sortie], timelines: list[Timeline]) -> None:
        by_drone: dict[int, list[int]] = {}
        for k, s in enumerate(sorties):
            by_drone.setdefault(s.drone, []).append(k)
        self.sorties, self.timelines = sorties, timelines
        self.vehicles = sorted(by_drone.items())
        for _, ks in self.vehicles:
            ks.sort(key=lambda k: sorties[k].sortie)
        sizes = [math.ceil(max(sorties[k].takeoff_s + timelines[k].total_s for k in ks) / DT_S) + 2
                 for _, ks in self.vehicles]  # fmt: skip
        self.xyz = shared_floats(3 * sum(sizes))
        starts = np.cumsum([0, *sizes]) * 3
        self.views = [self.xyz[a:b].reshape(-1, 3) for a, b in itertools.pairwise(starts.tolist())]
        self.shares = Shares(sorted(range(len(sizes)), key=lambda v: (-sizes[v], v)))

    def fill(self) -> list[int]:
        """Fill the vehicles no process has taken yet, one at a time; returns those this process filled."""
        done = []
        while (v := self.shares.take()) is not None:
            self._fill(v)
            done.append(v)
        return done

    def done(self) -> list[tuple[int, Track]]:
        return [(drone, Track(drone=drone, xyz=self.views[v], dt_s=DT_S)) for v, (drone, _) in enumerate(self.vehicles)]

    def _fill(self, v: int) -> None:
        _, ks = self.vehicles[v]
        xyz = self.views[v]
        t = np.arange(len(xyz), dtype=np.float64) * DT_S
        first = self.sorties[ks[0]].points[0]
        xyz[:, 0], xyz[:, 1], xyz[:, 2] = first[0], first[1], 0.0
        for k in ks:  # each sortie from its take-off on (landed at its end until the next one)
            tl = self.timelines[k]
            t0, t1 = self.sorties[k].takeoff_s, self.sorties[k].takeoff_s + tl.total_s
            a, b = np.searchsorted(t, [t0, t1], side="left")
            for c in range(a, b, POSITIONS_AT_ONCE):
                d = min(c + POSITIONS_AT_ONCE, b)
                xyz[c:d] = tl.position(t[c:d] - t0)
            xyz[b:] = tl.position(np.array([tl.total_s]))[0]


def _separation(rep: CheckReport, tracks: list[tuple[int, Track]], params: PlanParams, frame: LocalFrame) -> None:
    ca = closest_pair([t for _, t in tracks], vertical_m=params.vertical_separation_m)  # = closest_approach(..)
    rep.closest = ca
    if ca is None:
        return
    lon, lat = frame.to_geodetic([ca.x_m], [ca.y_m])
    rep.closest_latlon = (float(lat[0]), float(lon[0]))
    if ca.horizontal_m < params.separation_m:
        a, b = drone_name(ca.drone_a), drone_name(ca.drone_b)
        rep.failures.append(
            f"{a} and {b} come {ca.horizontal_m:.1f} m apart ({ca.vertical_m:.1f} m vertically) "
            f"at t = {ca.t_s:.1f} s near {lat[0]:.6f}, {lon[0]:.6f}; the separation is {params.separation_m:g} m"
        )
