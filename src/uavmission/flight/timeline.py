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

from dataclasses import dataclass

import numpy as np

from .base import FlightModel, turn_rad
from .profile import FloatArray, Limits, move_distance_m, move_time_s, peak_speed_m_s, ramp_time_s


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


@dataclass(frozen=True, kw_only=True)
class Timeline:
    pieces: tuple[Piece, ...]
    events: tuple[Event, ...]
    arrivals_s: tuple[float, ...]  # per waypoint: arrival (a stop) or closest approach (passed)
    departures_s: tuple[float, ...]  # per waypoint: when it leaves (= arrival where it passes through)
    stops: tuple[bool, ...]  # per waypoint: does the vehicle stop there
    moving_s: float
    stationary_s: float

    @property
    def total_s(self) -> float:
        """MISSION_START -> disarmed."""
        return self.pieces[-1].t1_s if self.pieces else 0.0

    def position(self, t_s: FloatArray) -> FloatArray:
        """Positions (n, 3) at times ``t_s`` (before the start: on the pad; after: landed)."""
        t = np.asarray(t_s, dtype=np.float64)
        out = np.empty((t.size, 3))
        starts = np.array([p.t0_s for p in self.pieces])
        idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.pieces) - 1)
        for k in np.unique(idx):
            sel = idx == k
            out[sel] = _piece_position(self.pieces[int(k)], t[sel])
        return out


def _along(path: FloatArray, s_m: FloatArray) -> FloatArray:
    """Points at distances ``s_m`` along the polyline ``path``."""
    if len(path) == 1:
        return np.repeat(path, len(s_m), axis=0)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    out = np.empty((len(s_m), 3))
    for c in range(3):
        out[:, c] = np.interp(s_m, cum, path[:, c])
    return out


def _length(path: FloatArray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0


def _piece_position(p: Piece, t: FloatArray) -> FloatArray:
    length = _length(p.path)
    dur = p.t1_s - p.t0_s
    tau = np.clip(t - p.t0_s, 0.0, dur)
    if length <= 0 or dur <= 0:
        s = np.zeros_like(tau) if dur > 0 or length <= 0 else np.full_like(tau, length)
    elif p.limits is None:
        s = length * tau / dur
    else:
        s = move_distance_m(tau / p.stretch, length, p.limits)
    return _along(p.path, s)


class _Builder:
    def __init__(self, model: FlightModel) -> None:
        self.model = model
        self.t = 0.0
        self.pieces: list[Piece] = []
        self.events: list[Event] = []
        self.moving = 0.0
        self.stationary = 0.0

    def rest(self, kind: str, at: FloatArray, dur_s: float) -> None:
        if dur_s <= 0:
            return
        self.pieces.append(Piece(kind=kind, t0_s=self.t, t1_s=self.t + dur_s, path=at.reshape(1, 3)))
        self.t += dur_s
        self.stationary += dur_s

    def move(self, kind: str, path: FloatArray, dur_s: float, limits: Limits | None, stretch: float = 1.0) -> None:
        if dur_s <= 0:
            return
        self.pieces.append(Piece(kind=kind, t0_s=self.t, t1_s=self.t + dur_s, path=path, limits=limits,
                                 stretch=stretch))  # fmt: skip
        self.t += dur_s
        self.moving += dur_s

    def event(self, at: FloatArray, what: str, t_s: float | None = None) -> None:
        self.events.append(
            Event(t_s=self.t if t_s is None else t_s, x_m=float(at[0]), y_m=float(at[1]), alt_m=float(at[2]), what=what)
        )


def sortie_timeline(
    model: FlightModel, points_xy: list[tuple[float, float]], holds_s: list[float], altitude_m: float
) -> Timeline:
    """The timeline of pad -> waypoints -> land point.

    ``points_xy`` = [pad, waypoint 1 .. waypoint n, land point]; ``holds_s`` has one
    hold per waypoint (n values).
    """
    n = len(points_xy) - 2
    if n < 0 or len(holds_s) != n:
        raise ValueError(f"expected pad + {len(holds_s)} waypoints + land point, got {len(points_xy)} points")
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
    arrivals = [0.0] * n
    departures = [0.0] * n
    prev = 0  # index into points of the current stop (0 = pad)
    for s in stop_at:
        end_pt = s + 1  # points index of this stop
        idx = list(range(prev, end_pt + 1))
        path = np.array([[*points_xy[i], alt] for i in idx])
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        length = float(seg.sum())
        move = float(model.move_s(length))
        passes = len(idx) - 2
        run = move + model.corner_s * passes
        t0 = b.t
        if run > 0:
            b.move("run", path, run, model.horizontal, stretch=run / move if move > 0 else 1.0)
            cum = np.cumsum(seg)
            at = _times_at(model, length, cum[:passes], run, move)
            for q in range(passes):  # pass-through waypoints: when the run is closest to them
                wp = idx[q + 1] - 1
                arrivals[wp] = departures[wp] = t0 + float(at[q])
                b.event(path[q + 1], f"pass {wp + 1}", arrivals[wp])
        if s < n:
            arrivals[s] = b.t
            b.event(path[-1], f"arrive {s + 1}")
            nxt = points_xy[s + 2]
            here, before = points_xy[s + 1], points_xy[idx[-2]] if len(idx) > 1 else points_xy[s + 1]
            turn = turn_rad(*before, *here, *nxt)
            b.rest("stop", path[-1], model.stop_s(holds_s[s], turn) if not model.is_paper else holds_s[s])
            departures[s] = b.t
            b.event(path[-1], f"depart {s + 1}")
        prev = end_pt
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
    if not b.pieces or b.pieces[-1].kind != "landed":
        b.pieces.append(Piece(kind="landed", t0_s=b.t, t1_s=b.t, path=ground.reshape(1, 3)))
    return Timeline(
        pieces=tuple(b.pieces),
        events=tuple(b.events),
        arrivals_s=tuple(arrivals),
        departures_s=tuple(departures),
        stops=tuple(stops),
        moving_s=b.moving,
        stationary_s=b.stationary,
    )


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
