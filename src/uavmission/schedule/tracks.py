"""Where every drone is at every moment: sampled tracks for the separation checks.

A drone stands on its take-off pad until its ``takeoff_s``, flies its
timeline (``flight/timeline.py``) and then stands on its landing pad. A
:class:`Track` holds the flight sampled every ``dt_s`` from MISSION_START;
shifting it by a whole number of samples is how the scheduler tries
take-off delays without sampling again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..flight import Timeline, sortie_timeline
from ..params import PlanParams
from ..plan import DroneRoute, waypoint_alts_m
from .spatial import IntArray, Positions

FloatArray = np.ndarray


@dataclass(frozen=True, kw_only=True)
class Track:
    """A drone's flight sampled at ``dt_s``: ``xyz[k]`` is its position ``k * dt_s`` after MISSION_START."""

    drone: int
    xyz: FloatArray  # (n, 3): x, y (frame metres), altitude above the take-off point
    dt_s: float

    def at(self, g: np.ndarray, delay: int) -> FloatArray:
        """Positions at global sample indices ``g`` when it starts ``delay`` samples after the common start."""
        rel = g - delay
        idx = np.clip(rel, 0, len(self.xyz) - 1)
        out: FloatArray = self.xyz[idx].copy()
        out[rel < 0, 2] = 0.0  # on the pad until MISSION_START (the paper's model climbs in no time)
        return out


@dataclass(frozen=True, kw_only=True)
class Placed:
    """A track placed on the common clock: ``xyz[g]`` is where it is at global sample g (clipped at both ends)."""

    xyz: FloatArray
    start: int = 0  # global sample of MISSION_START (before it, on its pad)
    clock: int = 0  # global sample its timing drift counts from (the common start; a later sortie's own start)

    @classmethod
    def of(cls, track: Track, delay: int, clock: int = 0) -> Placed:
        return cls(xyz=track.at(np.arange(len(track.xyz) + delay), delay), start=delay, clock=clock)

    @property
    def horizon(self) -> int:
        return len(self.xyz)

    def at(self, g: np.ndarray) -> FloatArray:
        out: FloatArray = self.xyz[np.clip(g, 0, len(self.xyz) - 1)]
        return out


@dataclass(frozen=True, kw_only=True)
class Hold:
    """``count`` samples at ``point`` ((3,)) inserted before sample ``before`` of a flight's base track."""

    before: int
    count: int
    point: FloatArray = field(compare=False)


@dataclass(frozen=True, kw_only=True)
class Flight:
    """A drone's flight on the common clock, kept as its sampled flight without waits (``base``), the holds a
    wait at a stop inserts into it, and its take-off delay: the samples are never copied, and what is near
    what (``spatial.py``) is found once per base, whatever the waits and delays.

    On the common clock it is at ``(x0, y0, 0)`` (``base.xyz[0]`` on the ground) for the ``delay`` samples
    before it starts, then flies the base track with the holds inserted; before 0 and from its
    :attr:`horizon` on it stays where it is at either end (as :class:`Track` and :class:`Placed`).
    ``clock``: the sample its timing drift counts from (``separation.py``)."""

    base: Positions
    holds: tuple[Hold, ...] = ()  # in the order they are flown
    delay: int = 0
    clock: int = 0
    # its samples on the common clock as separation.Conflicts compares them, once it has been compared
    stretches: tuple[tuple[IntArray, IntArray], list[tuple[int, int, FloatArray]]] | None = field(
        default=None, compare=False, repr=False
    )

    @cached_property
    def length(self) -> int:
        """Samples from MISSION_START to the end, holds included."""
        return len(self.base) + sum(h.count for h in self.holds)

    @property
    def horizon(self) -> int:
        return self.delay + self.length

    @property
    def final(self) -> FloatArray:
        """Where it is from its horizon on (its last sample)."""
        if self.holds and self.holds[-1].before >= len(self.base):
            return self.holds[-1].point
        out: FloatArray = self.base.xyz[-1]
        return out

    def placed(self, delay: int, clock: int = 0) -> Flight:
        return Flight(base=self.base, holds=self.holds, delay=delay, clock=clock)

    def base_samples(self, i: IntArray) -> IntArray:
        """The global samples at which it is at base samples ``i``."""
        if not self.holds:
            return i + self.delay
        before = np.array([h.before for h in self.holds], dtype=np.int64)
        held = np.concatenate([[0], np.cumsum([h.count for h in self.holds])]).astype(np.int64)
        out: IntArray = i + self.delay + held[np.searchsorted(before, i, side="right")]
        return out

    def runs(self) -> list[tuple[int, int, FloatArray]]:
        """(first, last global sample, position) of each stretch it stays put that is not in the base track:
        on its pad before it starts, and every hold."""
        x0, y0 = self.base.xyz[0, :2]
        out = [(0, self.delay - 1, np.array([x0, y0, 0.0]))] if self.delay > 0 else []
        at = self.delay
        for h in self.holds:
            first = at + h.before
            out.append((first, first + h.count - 1, h.point))
            at += h.count
        return out

    def hold(self, j: int, count: int, point: FloatArray) -> Flight:
        """The flight with ``count`` samples at ``point`` inserted before its sample ``j`` after MISSION_START
        (``j`` counts the holds; one inside a hold splits it)."""
        if count <= 0:
            return self
        new = Hold(before=0, count=count, point=np.asarray(point, dtype=np.float64).reshape(3))
        holds: list[Hold] = []
        held = 0  # hold samples before the one looked at
        placed = False
        for h in self.holds:
            start = h.before + held
            if not placed and j <= start:
                holds.append(Hold(before=j - held, count=count, point=new.point))
                placed = True
            elif not placed and j < start + h.count:  # inside it: split it around the new one
                holds += [Hold(before=h.before, count=j - start, point=h.point),
                          Hold(before=h.before, count=count, point=new.point),
                          Hold(before=h.before, count=start + h.count - j, point=h.point)]  # fmt: skip
                placed = True
                held += h.count
                continue
            holds.append(h)
            held += h.count
        if not placed:
            holds.append(Hold(before=j - held, count=count, point=new.point))
        merged: list[Hold] = []
        for h in holds:  # neighbours at one place, one after the other: one hold
            if merged and merged[-1].before == h.before and np.array_equal(merged[-1].point, h.point):
                merged[-1] = Hold(before=h.before, count=merged[-1].count + h.count, point=h.point)
            else:
                merged.append(h)
        return Flight(base=self.base, holds=tuple(merged), delay=self.delay, clock=self.clock)

    def xyz(self) -> FloatArray:
        """Every sample from the common start to the horizon (the definition, for checks and tests)."""
        parts = []
        if self.delay > 0:
            x0, y0 = self.base.xyz[0, :2]
            parts.append(np.repeat(np.array([[x0, y0, 0.0]]), self.delay, axis=0))
        at = 0
        for h in self.holds:
            parts += [self.base.xyz[at : h.before], np.repeat(h.point[None, :], h.count, axis=0)]
            at = h.before
        parts.append(self.base.xyz[at:])
        out: FloatArray = np.concatenate(parts)
        return out


def route_points(route: DroneRoute) -> list[tuple[float, float]]:
    """Pad, waypoints, landing pad: the points the mission flies, in frame metres."""
    return [
        (route.launch.x_m, route.launch.y_m),
        *[(w.x_m, w.y_m) for w in route.waypoints],
        (route.touchdown.x_m, route.touchdown.y_m),
    ]


def route_timeline(route: DroneRoute, params: PlanParams) -> Timeline:
    return sortie_timeline(
        params.flight(),
        route_points(route),
        [w.hold_s for w in route.waypoints],
        route.takeoff_alt_m(params),
        waypoint_alts_m(route.waypoints, params),
    )


def sample(timeline: Timeline, drone: int, dt_s: float) -> Track:
    """The timeline every ``dt_s`` from 0 to its end (the last sample is landed)."""
    n = math.ceil(timeline.total_s / dt_s) + 2
    t = np.arange(n, dtype=np.float64) * dt_s
    return Track(drone=drone, xyz=timeline.position(t), dt_s=dt_s)
