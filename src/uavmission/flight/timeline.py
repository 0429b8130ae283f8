"""A sortie in time: where the vehicle is at every moment, under a flight model.

:func:`sortie_timeline` turns the points a mission flies (the take-off pad,
the waypoints with their holds, the land point) into *pieces*: at rest on
the pad, the climb, each run (a stop-to-stop S-curve along a polyline
through pass-through waypoints), each stop, the descent, landed.

Which waypoints are stops, as the real autopilots fly them (measured on
ArduCopter SITL, ``sitl/`` in the shared folder): every waypoint with a hold,
and the last waypoint before the landing even without one (the landing is
not blended into the route, so the vehicle stops there first). Every other
waypoint is passed through without stopping.

Times are seconds after MISSION_START; :meth:`Timeline.position` samples
the track at any times (vectorised), which is what the separation check
and the emulator's tests use.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt

from .base import FlightModel, turn_rad
from .profile import FloatArray, Limits, move_distance_m, move_time_s, peak_speed_m_s, ramp_time_s

IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True, kw_only=True)
class Piece:
    """One phase: from ``t0_s`` to ``t1_s`` along ``path`` ((k, 3): x, y, z in metres)."""

    kind: str  # pad | climb | run | stop | descent | landed
    t0_s: float
    t1_s: float
    path: FloatArray
    limits: Limits | None = None  # an S-curve along the path; None: constant speed
    stretch: float = 1.0  # the run's duration over its S-curve's (corner time spread over it)


@dataclass(frozen=True, kw_only=True)
class Event:
    """A change of motion, for the trajectory written to plan.json."""

    t_s: float
    x_m: float
    y_m: float
    alt_m: float
    what: str


KINDS = ("pad", "climb", "run", "stop", "descent", "landed")
PAD, CLIMB, RUN, STOP, DESCENT, LANDED = range(len(KINDS))
EVENTS = ("pass", "arrive", "depart")  # numbered by waypoint; every other event's name is its own


@dataclass(frozen=True, kw_only=True, eq=False)
class _Table:
    """A timeline's pieces as arrays: piece k is ``KINDS[kind[k]]`` from ``t0[k]`` to ``t1[k]`` along
    ``points[first[k] : first[k] + count[k]]``, on the S-curve ``limits[lim[k]]`` (-1: none)."""

    kind: npt.NDArray[np.int64]
    t0: FloatArray
    t1: FloatArray
    first: npt.NDArray[np.int64]
    count: npt.NDArray[np.int64]
    points: FloatArray
    limits: tuple[Limits, ...]
    lim: npt.NDArray[np.int64]
    stretch: FloatArray


@dataclass(frozen=True, kw_only=True, eq=False)
class _EventTable:
    """A timeline's events as arrays; ``what[k]`` names event k (``number[k] > 0``: that many after it)."""

    t_s: FloatArray
    xyz: FloatArray
    what: tuple[str, ...]  # the distinct names
    name: npt.NDArray[np.int64]  # index into what
    number: npt.NDArray[np.int64]


@dataclass(frozen=True, kw_only=True, eq=False)
class Timeline:
    table: _Table
    event_table: _EventTable
    arrivals_s: tuple[float, ...]  # per waypoint: arrival (a stop) or closest approach (passed)
    departures_s: tuple[float, ...]  # per waypoint: when it leaves (= arrival where it passes through)
    stops: tuple[bool, ...]  # per waypoint: does the vehicle stop there
    moving_s: float
    stationary_s: float

    @property
    def total_s(self) -> float:
        """MISSION_START -> disarmed."""
        return float(self.table.t1[-1]) if self.table.t1.size else 0.0

    def position(self, t_s: FloatArray) -> FloatArray:
        """Positions (n, 3) at times ``t_s`` (before the start: on the pad; after: landed)."""
        return self._arrays.position(np.asarray(t_s, dtype=np.float64).ravel())

    @cached_property
    def pieces(self) -> tuple[Piece, ...]:
        tb = self.table
        return tuple(
            Piece(
                kind=KINDS[int(tb.kind[k])],
                t0_s=float(tb.t0[k]),
                t1_s=float(tb.t1[k]),
                path=tb.points[tb.first[k] : tb.first[k] + tb.count[k]],
                limits=tb.limits[int(tb.lim[k])] if tb.lim[k] >= 0 else None,
                stretch=float(tb.stretch[k]),
            )
            for k in range(tb.kind.size)
        )

    @cached_property
    def events(self) -> tuple[Event, ...]:
        e = self.event_table
        names = [
            e.what[k] if n == 0 else f"{e.what[k]} {n}" for k, n in zip(e.name.tolist(), e.number.tolist(), strict=True)
        ]
        return tuple(
            Event(t_s=t, x_m=x, y_m=y, alt_m=z, what=w)
            for t, (x, y, z), w in zip(e.t_s.tolist(), e.xyz.tolist(), names, strict=True)
        )

    @cached_property
    def _arrays(self) -> _PieceArrays:
        return _PieceArrays.of(self.table)


REST, LINEAR, SCURVE, END = 0, 1, 2, 3  # how a piece moves along its path (see _PieceArrays)


@dataclass(frozen=True, kw_only=True, eq=False)
class _PieceArrays:
    """A timeline's pieces as arrays, so that positions at any number of times cost a few numpy passes.

    Each piece's path is stored in one array of points, with the distance along its own path at each
    point, shifted by ``offset`` (the paths one after the other, a metre apart, so that a search for
    a distance never leaves its piece).
    """

    t0: FloatArray
    dur: FloatArray
    length: FloatArray
    stretch: FloatArray
    kind: npt.NDArray[np.int64]  # REST: at its first point; LINEAR: constant speed; SCURVE; END: at its end
    limits: tuple[Limits, ...]
    lim: npt.NDArray[np.int64]  # index into limits (SCURVE)
    first: npt.NDArray[np.int64]  # index of the piece's first point
    count: npt.NDArray[np.int64]  # its number of points
    offset: FloatArray
    at: FloatArray  # offset + distance along the path, per point
    points: FloatArray  # (points, 3)

    @classmethod
    def of(cls, table: _Table) -> _PieceArrays:
        n = table.kind.size
        count = table.count
        first = table.first
        points = table.points if n else np.zeros((0, 3))
        seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
        inside = np.ones(seg.size, dtype=bool)
        inside[first[1:] - 1] = False  # from one piece's last point to the next one's first: a gap of 1 m
        at = np.concatenate([[0.0], np.cumsum(np.where(inside, seg, 1.0))]) if points.size else np.zeros(0)
        offset = at[first] if n else np.zeros(0)
        length = at[first + count - 1] - offset if n else np.zeros(0)
        t0 = table.t0
        dur = table.t1 - t0
        limits = list(table.limits)
        curve = table.lim >= 0
        lim = np.where(curve, table.lim, 0).astype(np.int64)
        still = (length <= 0) | (dur <= 0)
        kind = np.where(still, np.where((dur > 0) | (length <= 0), REST, END), np.where(curve, SCURVE, LINEAR))
        return cls(
            t0=t0,
            dur=dur,
            length=length,
            stretch=table.stretch,
            kind=kind.astype(np.int64),
            limits=tuple(limits),
            lim=lim,
            first=first,
            count=count,
            offset=offset,
            at=at,
            points=points,
        )

    def position(self, t: FloatArray) -> FloatArray:
        if self.t0.size == 0:
            return np.zeros((t.size, 3))
        k = np.clip(np.searchsorted(self.t0, t, side="right") - 1, 0, self.t0.size - 1)
        dur, length, kind = self.dur[k], self.length[k], self.kind[k]
        tau = np.clip(t - self.t0[k], 0.0, dur)
        s = np.zeros(t.size)
        lin = kind == LINEAR
        s[lin] = length[lin] * tau[lin] / dur[lin]
        end = kind == END
        s[end] = length[end]
        for q, limits in enumerate(self.limits):
            sel = (kind == SCURVE) & (self.lim[k] == q)
            if sel.any():
                s[sel] = move_distance_many_m(tau[sel] / self.stretch[k][sel], length[sel], limits)
        # the segment of the piece's path that holds distance s, and the point along it
        first, last = self.first[k], self.first[k] + np.maximum(self.count[k] - 2, 0)
        d = self.offset[k] + s
        seg = np.clip(np.searchsorted(self.at, d, side="right") - 1, first, last)
        nxt = np.minimum(seg + 1, self.first[k] + self.count[k] - 1)
        span = self.at[nxt] - self.at[seg]
        frac = np.where(span > 0, np.clip((d - self.at[seg]) / np.where(span > 0, span, 1.0), 0.0, 1.0), 0.0)
        a, b = self.points[seg], self.points[nxt]
        out: FloatArray = a + frac[:, None] * (b - a)
        return out


def move_distance_many_m(t_s: FloatArray, length_m: FloatArray, lim: Limits) -> FloatArray:
    """:func:`~.profile.move_distance_m` for moves of many lengths at once (one time per move)."""
    t = np.asarray(t_s, dtype=np.float64)
    d = np.maximum(np.asarray(length_m, dtype=np.float64), 0.0)
    v = peak_speed_m_s(d, lim)
    tr = ramp_time_s(v, lim)
    total = move_time_s(d, lim)
    acc = _ramp_distance_many(t, v, tr, lim)
    cruise = v * tr / 2.0 + v * (t - tr)
    dec = d - _ramp_distance_many(total - t, v, tr, lim)
    out = np.where(t <= tr, acc, np.where(t <= total - tr, cruise, dec))
    res: FloatArray = np.where(d > 0, np.clip(out, 0.0, d), 0.0)
    return res


def _ramp_distance_many(t: FloatArray, v: FloatArray, big_t: FloatArray, lim: Limits) -> FloatArray:
    """Distance ``t`` seconds into ramps from rest to speeds ``v`` (taking ``big_t`` seconds each)."""
    a, j = lim.accel_m_s2, lim.jerk_m_s3
    tri = v <= a * a / j  # acceleration never reaches A
    t1 = np.where(tri, big_t / 2.0, a / j)
    a_peak = np.where(tri, j * t1, a)
    tt = np.clip(t, 0.0, big_t)
    s1 = j * np.minimum(tt, t1) ** 3 / 6.0
    v1 = j * t1 * t1 / 2.0
    tc = np.clip(tt - t1, 0.0, np.maximum(big_t - 2.0 * t1, 0.0))
    s2 = j * t1**3 / 6.0 + v1 * tc + a_peak * tc * tc / 2.0
    u = big_t - tt
    s3 = v * big_t / 2.0 - (v * u - j * u**3 / 6.0)
    out: FloatArray = np.where(tt <= t1, s1, np.where(tt <= big_t - t1, s2, s3))
    return out


class _Builder:
    """Pieces and events in the order they are flown, one at a time (:meth:`rest`, :meth:`move`,
    :meth:`event`) or a stretch of them at once (:meth:`add`); :meth:`timeline` puts them together."""

    def __init__(self, model: FlightModel) -> None:
        self.model = model
        self.t = 0.0
        self.moving = 0.0
        self.stationary = 0.0
        self.limits: list[Limits] = []
        self.chunks: list[tuple[IntArray, IntArray]] = []  # kind, lim per piece
        self.times: list[FloatArray] = []  # t0, t1 per chunk, stacked
        self.stretches: list[FloatArray] = []
        self.paths: list[FloatArray] = []
        self.counts: list[IntArray] = []
        self.ev_t: list[FloatArray] = []
        self.ev_xyz: list[FloatArray] = []
        self.ev_name: list[IntArray] = []
        self.ev_number: list[IntArray] = []
        self.names: list[str] = list(EVENTS)

    def lim(self, limits: Limits | None) -> int:
        if limits is None:
            return -1
        if limits not in self.limits:
            self.limits.append(limits)
        return self.limits.index(limits)

    def _one(self, kind: int, path: FloatArray, dur_s: float, lim: int, stretch: float) -> None:
        self.chunks.append((np.array([kind]), np.array([lim])))
        self.times.append(np.array([[self.t, self.t + dur_s]]))
        self.stretches.append(np.array([stretch]))
        self.paths.append(path.reshape(-1, 3))
        self.counts.append(np.array([len(path.reshape(-1, 3))]))
        self.t += dur_s

    def rest(self, kind: str, at: FloatArray, dur_s: float) -> None:
        if dur_s <= 0:
            return
        self._one(KINDS.index(kind), at.reshape(1, 3), dur_s, -1, 1.0)
        self.stationary += dur_s

    def move(self, kind: str, path: FloatArray, dur_s: float, limits: Limits | None, stretch: float = 1.0) -> None:
        if dur_s <= 0:
            return
        self._one(KINDS.index(kind), path, dur_s, self.lim(limits), stretch)
        self.moving += dur_s

    def event(self, at: FloatArray | list[float], what: str, t_s: float | None = None) -> None:
        if what not in self.names:
            self.names.append(what)
        self.ev_t.append(np.array([self.t if t_s is None else t_s]))
        self.ev_xyz.append(np.array([[float(at[0]), float(at[1]), float(at[2])]]))
        self.ev_name.append(np.array([self.names.index(what)]))
        self.ev_number.append(np.array([0]))

    def add(
        self,
        kind: IntArray,
        t: FloatArray,
        lim: IntArray,
        stretch: FloatArray,
        paths: FloatArray,
        counts: IntArray,
    ) -> None:
        """Pieces one after the other: piece k from ``t[k]`` to ``t[k + 1]``; the clock moves to ``t[-1]``."""
        self.chunks.append((kind, lim))
        self.times.append(np.column_stack([t[:-1], t[1:]]))
        self.stretches.append(stretch)
        self.paths.append(paths)
        self.counts.append(counts)
        self.t = float(t[-1])

    def events(self, t_s: FloatArray, xyz: FloatArray, name: IntArray, number: IntArray) -> None:
        self.ev_t.append(t_s)
        self.ev_xyz.append(xyz)
        self.ev_name.append(name)
        self.ev_number.append(number)

    def pieces(self) -> int:
        return sum(len(c[0]) for c in self.chunks)

    def last_kind(self) -> int | None:
        return int(self.chunks[-1][0][-1]) if self.chunks and len(self.chunks[-1][0]) else None

    def tables(self) -> tuple[_Table, _EventTable]:
        counts = np.concatenate(self.counts).astype(np.int64) if self.counts else np.zeros(0, np.int64)
        times = np.concatenate(self.times) if self.times else np.zeros((0, 2))
        table = _Table(
            kind=np.concatenate([np.asarray(c[0]) for c in self.chunks]).astype(np.int64),
            t0=np.ascontiguousarray(times[:, 0]),
            t1=np.ascontiguousarray(times[:, 1]),
            first=(np.concatenate([[0], np.cumsum(counts)[:-1]]) if counts.size else counts).astype(np.int64),
            count=counts,
            points=np.concatenate(self.paths) if self.paths else np.zeros((0, 3)),
            limits=tuple(self.limits),
            lim=np.concatenate([np.asarray(c[1]) for c in self.chunks]).astype(np.int64),
            stretch=np.concatenate(self.stretches).astype(np.float64),
        )
        events = _EventTable(
            t_s=np.concatenate(self.ev_t).astype(np.float64),
            xyz=np.concatenate(self.ev_xyz).astype(np.float64),
            what=tuple(self.names),
            name=np.concatenate(self.ev_name).astype(np.int64),
            number=np.concatenate(self.ev_number).astype(np.int64),
        )
        return table, events


def sortie_timeline(
    model: FlightModel,
    points_xy: list[tuple[float, float]],
    holds_s: list[float],
    altitude_m: float,
    alts_m: Sequence[float] | None = None,
) -> Timeline:
    """The timeline of pad -> waypoints -> land point.

    ``points_xy`` = [pad, waypoint 1 .. waypoint n, land point]; ``holds_s`` has one
    hold per waypoint (n values). The take-off climbs to ``altitude_m``; ``alts_m`` (n
    values, default ``altitude_m`` each) is every waypoint's altitude, reached along the leg
    to it (a straight line in 3-D); the vehicle flies to the land point at the last
    waypoint's altitude and descends from there (NAV_LAND keeps the altitude it has).
    """
    n = len(points_xy) - 2
    if n < 0 or len(holds_s) != n:
        raise ValueError(f"expected pad + {len(holds_s)} waypoints + land point, got {len(points_xy)} points")
    if alts_m is not None and len(alts_m) != n:
        raise ValueError(f"expected {n} waypoint altitudes, got {len(alts_m)}")
    b = _Builder(model)
    alt = altitude_m
    pad = np.array([*points_xy[0], 0.0])
    top = np.array([*points_xy[0], alt])
    b.event(pad, "pad")
    b.rest("pad", pad, model.spool_s)
    b.event(pad, "liftoff")
    if model.climb is not None:
        b.move("climb", np.stack([pad, top]), float(move_time_s(alt, model.climb)), model.climb)
    b.event(top, "top of climb")
    b.rest("stop", top, model.climb_settle_s)
    # which waypoints stop: a hold, or the last one before the landing
    stops = [h > 0 for h in holds_s]
    if n:
        stops[-1] = True
    stop_at = [k for k in range(n) if stops[k]] + [n]  # index n = the land point
    # every point at its altitude and every leg's length at once; then each run is a slice of them
    z = [alt] * n if alts_m is None else [float(a) for a in alts_m]
    zs = [alt, *z, z[-1] if n else alt]
    pts = np.array([[*xy, h] for xy, h in zip(points_xy, zs, strict=True)], dtype=np.float64)
    seg_all = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    level_all = _level_equivalent_m(model, pts)
    starts = np.array([0, *[s + 1 for s in stop_at[:-1]]], dtype=np.int64)
    ends = np.array(stop_at, dtype=np.int64)
    lengths = _run_sums(seg_all, starts, ends)
    levels = _run_sums(level_all, starts, ends)
    curves_s = np.asarray(model.move_s(lengths), dtype=np.float64)  # along each 3-D path
    levels_s = np.asarray(model.move_s(levels), dtype=np.float64)  # how long each takes
    arrivals, departures = _runs(b, model, points_xy, holds_s, pts, seg_all, starts, ends, lengths, curves_s, levels_s)
    alt = zs[-1]
    land = np.array([*points_xy[-1], alt])
    b.event(land, "above land point")
    b.rest("stop", land, model.land_delay_s)
    fast, slow = model.descent_s(alt)
    low = min(model.land_alt_low_m, alt)
    if fast + slow > 0:
        b.event(land, "descent")
        b.move("descent", np.stack([land, np.array([*points_xy[-1], low])]), fast, None)
        if slow > 0:
            b.event(np.array([*points_xy[-1], low]), "slow descent")
            b.move("descent", np.stack([np.array([*points_xy[-1], low]), np.array([*points_xy[-1], 0.0])]), slow, None)
    ground = np.array([*points_xy[-1], 0.0])
    b.event(ground, "touchdown")
    b.rest("landed", ground, model.disarm_s)
    b.event(ground, "disarmed")
    if not b.pieces() or b.last_kind() != LANDED:
        b._one(LANDED, ground.reshape(1, 3), 0.0, -1, 1.0)
    table, events = b.tables()
    return Timeline(
        table=table,
        event_table=events,
        arrivals_s=tuple(arrivals),
        departures_s=tuple(departures),
        stops=tuple(stops),
        moving_s=b.moving,
        stationary_s=b.stationary,
    )


def _run_sums(values: FloatArray, starts: npt.NDArray[np.int64], ends: npt.NDArray[np.int64]) -> FloatArray:
    """``values[a : e + 1].sum()`` per run, as numpy sums each slice (a single leg: the leg itself)."""
    out = values[ends].copy() if ends.size else np.zeros(0)
    longer = np.flatnonzero(ends > starts)
    for k in longer.tolist():
        out[k] = values[starts[k] : ends[k] + 1].sum()
    return out


def _runs(
    b: _Builder,
    model: FlightModel,
    points_xy: list[tuple[float, float]],
    holds_s: list[float],
    pts: FloatArray,
    seg_all: FloatArray,
    starts: npt.NDArray[np.int64],
    ends: npt.NDArray[np.int64],
    lengths: FloatArray,
    curves_s: FloatArray,
    levels_s: FloatArray,
) -> tuple[list[float], list[float]]:
    """Every run and every stop after it, at once: their pieces and events into ``b``; the arrival and
    departure at each waypoint.

    A run lasts as long as its level equivalent (plus its corners); the vehicle moves along its 3-D path
    on the S-curve of that path's length, stretched to the run's duration. The clock adds each piece's
    duration in turn (a cumulative sum: the same additions in the same order as one piece at a time)."""
    n = len(points_xy) - 2
    runs = starts.size
    end_pt = ends + 1  # points index of each run's stop
    passes = end_pt - starts - 1
    run_s = levels_s + model.corner_s * passes
    stretch = np.where(curves_s > 0, run_s / np.where(curves_s > 0, curves_s, 1.0), 1.0)
    stopping = ends[:-1]  # every run but the last ends at a waypoint (the last: at the land point)
    if model.is_paper:
        stop_s = np.array([holds_s[s] for s in stopping.tolist()], dtype=np.float64)
    else:
        stop_s = np.empty(stopping.size)
        for k, s in enumerate(stopping.tolist()):
            e = s + 1
            nxt = points_xy[s + 2]
            here, before = points_xy[e], points_xy[e - 1]
            stop_s[k] = model.stop_s(holds_s[s], turn_rad(*before, *here, *nxt))
    dur = np.empty(2 * runs - 1)
    dur[0::2] = run_s
    dur[1::2] = stop_s
    kept = dur > 0
    clock = np.cumsum(np.concatenate([[b.t], np.where(kept, dur, 0.0)]))  # clock[k]: when element k starts
    moving = [b.moving, *run_s[run_s > 0].tolist()]
    still = [b.stationary, *stop_s[stop_s > 0].tolist()]
    for v in moving[1:]:
        moving[0] += v
    for v in still[1:]:
        still[0] += v
    b.moving, b.stationary = moving[0], still[0]
    arrivals = [0.0] * n
    departures = [0.0] * n
    arrive_t, depart_t = clock[1:-1:2], clock[2::2]
    for s, a, d in zip(stopping.tolist(), arrive_t.tolist(), depart_t.tolist(), strict=True):
        arrivals[s], departures[s] = a, d
    # pass-through waypoints: when each run that moves is closest to them
    passed = np.flatnonzero((passes > 0) & (run_s > 0))
    for r in passed.tolist():
        a, e, p = int(starts[r]), int(end_pt[r]), int(passes[r])
        at = _times_at(model, float(lengths[r]), np.cumsum(seg_all[a:e])[:p], float(run_s[r]), float(curves_s[r]))
        t0 = float(clock[2 * r])
        for q, dt in enumerate(at.tolist()):
            arrivals[a + q] = departures[a + q] = t0 + dt
    # the pieces: each run along its points, each stop at its last point
    elem = np.flatnonzero(kept)
    is_run = elem % 2 == 0
    of = elem // 2  # the run each piece belongs to
    first = np.where(is_run, starts[of], end_pt[of])
    count = np.where(is_run, passes[of] + 2, 1)
    lim = b.lim(model.horizontal)
    b.add(
        kind=np.where(is_run, RUN, STOP).astype(np.int64),
        t=np.concatenate([clock[elem[:1]], clock[elem + 1]]) if elem.size else np.array([b.t]),
        lim=np.where(is_run, lim, -1).astype(np.int64),
        stretch=np.where(is_run, stretch[of], 1.0),
        paths=pts[_ranges(first, count)],
        counts=count.astype(np.int64),
    )
    # the events: per run, its passes (if it moves), then the arrival at and departure from its stop
    n_pass = np.where(run_s > 0, passes, 0)
    per_run = n_pass + np.where(np.arange(runs) < runs - 1, 2, 0)
    total = int(per_run.sum())
    run_of = np.repeat(np.arange(runs), per_run)
    pos = np.arange(total) - np.repeat(np.cumsum(per_run) - per_run, per_run)
    np_of = n_pass[run_of]
    wp = np.where(pos < np_of, starts[run_of] + pos, ends[run_of])  # the waypoint (0-based)
    point = np.where(pos < np_of, starts[run_of] + pos + 1, end_pt[run_of])
    name = np.where(pos < np_of, 0, np.where(pos == np_of, 1, 2))
    arr = np.asarray(arrivals)
    t_ev = np.where(name == 0, arr[np.minimum(wp, max(n - 1, 0))] if n else 0.0, 0.0)
    t_ev = np.where(name == 1, clock[np.minimum(2 * run_of + 1, clock.size - 1)], t_ev)
    t_ev = np.where(name == 2, clock[np.minimum(2 * run_of + 2, clock.size - 1)], t_ev)
    b.events(t_ev.astype(np.float64), pts[point], name.astype(np.int64), (wp + 1).astype(np.int64))
    if clock.size:
        b.t = float(clock[-1])
    return arrivals, departures


def _ranges(starts: npt.NDArray[np.int64], counts: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    """The concatenation of ``arange(s, s + c)`` for every start s and count c."""
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    ends = np.cumsum(counts)
    out: npt.NDArray[np.int64] = np.arange(total, dtype=np.int64) + np.repeat(starts - (ends - counts), counts)
    return out


def _level_equivalent_m(model: FlightModel, pts: FloatArray) -> FloatArray:
    """Per leg of ``pts`` ((k, 3)), the length of a level leg that takes as long at the mission speed.

    ArduCopter's and PX4's waypoint navigation fly a leg that changes altitude as a straight line,
    its speed along the line limited so that neither the horizontal speed nor the climb (or descent)
    rate exceeds its limit (AC_WPNav's kinematic limit; PX4's trajectory constraints): at cruise the
    leg takes max(horizontal / speed, climb / climb rate). A gentle slope costs nothing; a steep one
    is flown at the climb or descent rate. The paper's model climbs in no time: the horizontal length.
    """
    d = np.diff(pts, axis=0)
    flat: FloatArray = np.hypot(d[:, 0], d[:, 1])
    if model.is_paper or model.climb is None or not d.size:
        return flat
    v = model.speed_m_s
    up = np.maximum(d[:, 2], 0.0) * v / model.climb.speed_m_s
    down = np.maximum(-d[:, 2], 0.0) * v / model.descent_m_s
    out: FloatArray = np.maximum(flat, np.maximum(up, down))
    return out


def _times_at(model: FlightModel, length_m: float, s_m: FloatArray, run_s: float, move_s: float) -> FloatArray:
    """Seconds into a run of ``length_m`` at which it has covered each of ``s_m`` (bisection on the S-curve)."""
    if model.horizontal is None or move_s <= 0 or s_m.size == 0:
        out: FloatArray = run_s * s_m / length_m if length_m > 0 else np.zeros_like(s_m)
        return out
    lim = model.horizontal
    v = float(peak_speed_m_s(length_m, lim))
    tr = float(ramp_time_s(v, lim))
    d_ramp = v * tr / 2.0
    times = tr + (s_m - d_ramp) / v  # at cruise speed: closed form
    ramp = (s_m < d_ramp) | (s_m > length_m - d_ramp)
    if ramp.any():  # in an acceleration or a braking: bisection on the S-curve
        target = s_m[ramp]
        lo, hi = np.zeros_like(target), np.full_like(target, move_s)
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            below = move_distance_m(mid, length_m, lim) < target
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        times[ramp] = 0.5 * (lo + hi)
    scaled: FloatArray = times * (run_s / move_s)
    return scaled
