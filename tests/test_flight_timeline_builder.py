"""``sortie_timeline`` builds its runs and stops at once (arrays, cumulative sums): the very pieces, events,
stop times and phase sums of the builder that added them one at a time (kept here as the reference)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmission.flight import model_for, sortie_timeline
from uavmission.flight.base import FlightModel, turn_rad
from uavmission.flight.profile import FloatArray, Limits, move_time_s
from uavmission.flight.timeline import Event, Piece, _level_equivalent_m, _times_at


class _OneByOne:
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

    def event(self, at: FloatArray | list[float], what: str, t_s: float | None = None) -> None:
        self.events.append(
            Event(t_s=self.t if t_s is None else t_s, x_m=float(at[0]), y_m=float(at[1]), alt_m=float(at[2]), what=what)
        )


def _one_by_one(
    model: FlightModel,
    points_xy: list[tuple[float, float]],
    holds_s: list[float],
    altitude_m: float,
    alts_m: Sequence[float] | None = None,
) -> tuple[list[Piece], list[Event], list[float], list[float], list[bool], float, float]:
    """The timeline as it was built before: one piece and one event at a time (the reference)."""
    n = len(points_xy) - 2
    if n < 0 or len(holds_s) != n:
        raise ValueError(f"expected pad + {len(holds_s)} waypoints + land point, got {len(points_xy)} points")
    if alts_m is not None and len(alts_m) != n:
        raise ValueError(f"expected {n} waypoint altitudes, got {len(alts_m)}")
    b = _OneByOne(model)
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
    # every point at its altitude and every leg's length at once; then each run is a slice of them
    z = [alt] * n if alts_m is None else [float(a) for a in alts_m]
    zs = [alt, *z, z[-1] if n else alt]
    pts = np.array([[*xy, h] for xy, h in zip(points_xy, zs, strict=True)], dtype=np.float64)
    rows = pts.tolist()
    seg_all = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    level_all = _level_equivalent_m(model, pts)
    starts = [0, *[s + 1 for s in stop_at[:-1]]]
    lengths = [float(seg_all[a : s + 1].sum()) for a, s in zip(starts, stop_at, strict=True)]
    levels = [float(level_all[a : s + 1].sum()) for a, s in zip(starts, stop_at, strict=True)]
    curves_s = np.asarray(model.move_s(np.array(lengths)), dtype=np.float64).tolist()  # along each 3-D path
    levels_s = np.asarray(model.move_s(np.array(levels)), dtype=np.float64).tolist()  # how long each takes
    # a run lasts as long as its level equivalent (plus its corners); the vehicle moves along its 3-D path
    # on the S-curve of that path's length, stretched to the run's duration
    for prev, s, length, move, level_s in zip(starts, stop_at, lengths, curves_s, levels_s, strict=True):
        end_pt = s + 1  # points index of this stop
        path = pts[prev : end_pt + 1]
        passes = end_pt - prev - 1
        run = level_s + model.corner_s * passes
        t0 = b.t
        if run > 0:
            b.move("run", path, run, model.horizontal, stretch=run / move if move > 0 else 1.0)
            if passes:
                cum = np.cumsum(seg_all[prev:end_pt])
                at = _times_at(model, length, cum[:passes], run, move).tolist()
                for q in range(passes):  # pass-through waypoints: when the run is closest to them
                    wp = prev + q
                    arrivals[wp] = departures[wp] = t0 + at[q]
                    b.event(rows[prev + q + 1], f"pass {wp + 1}", arrivals[wp])
        if s < n:
            arrivals[s] = b.t
            b.event(rows[end_pt], f"arrive {s + 1}")
            nxt = points_xy[s + 2]
            here, before = points_xy[s + 1], points_xy[end_pt - 1] if end_pt > prev else points_xy[s + 1]
            turn = turn_rad(*before, *here, *nxt)
            b.rest("stop", path[-1], model.stop_s(holds_s[s], turn) if not model.is_paper else holds_s[s])
            departures[s] = b.t
            b.event(rows[end_pt], f"depart {s + 1}")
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
    if not b.pieces or b.pieces[-1].kind != "landed":
        b.pieces.append(Piece(kind="landed", t0_s=b.t, t1_s=b.t, path=ground.reshape(1, 3)))
    return b.pieces, b.events, arrivals, departures, stops, b.moving, b.stationary


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(0, 30),
    model=st.sampled_from(["paper", "ardupilot", "px4"]),
    holds=st.sampled_from([(0.0,), (1.0,), (0.0, 1.0, 2.5), (0.0, 0.0, 0.0, 3.0)]),
    layered=st.booleans(),
)
def test_the_timeline_is_the_one_built_piece_by_piece(
    seed: int, n: int, model: str, holds: tuple[float, ...], layered: bool
) -> None:
    """Random routes (no waypoints to 30, every waypoint a stop or few of them, waypoint altitudes changing or
    not, repeated points: legs of no length) under every model: every piece (kind, times, path, S-curve,
    stretch), every event, the arrivals, departures, stops and the moving and stationary sums are equal,
    bit for bit, to the one-at-a-time builder's."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-200.0, 200.0, size=(n + 2, 2)).round(1)
    if n > 3:
        xy[2] = xy[1]  # a leg of no length
    points = [(float(x), float(y)) for x, y in xy]
    hold = [float(rng.choice(holds)) for _ in range(n)]
    alts = [float(rng.choice([30.0, 39.0])) for _ in range(n)] if layered else None
    fm = model_for(model, 5.0)
    tl = sortie_timeline(fm, points, hold, 30.0, alts)
    pieces, events, arrivals, departures, stops, moving, stationary = _one_by_one(fm, points, hold, 30.0, alts)
    assert len(tl.pieces) == len(pieces)
    for got, want in zip(tl.pieces, pieces, strict=True):
        assert (got.kind, got.t0_s, got.t1_s, got.limits, got.stretch) == (
            want.kind, want.t0_s, want.t1_s, want.limits, want.stretch
        )  # fmt: skip
        assert np.array_equal(got.path, want.path)
    assert list(tl.events) == events
    assert list(tl.arrivals_s) == arrivals and list(tl.departures_s) == departures
    assert list(tl.stops) == stops
    assert (tl.moving_s, tl.stationary_s, tl.total_s) == (moving, stationary, pieces[-1].t1_s)
