"""The first conflict the scheduler finds (``conflicts_with``, ``Conflicts``) is the one of a brute-force search."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmission.schedule import Placed, Track, conflicts_with
from uavmission.schedule.separation import Conflicts
from uavmission.schedule.spatial import Positions
from uavmission.schedule.stagger import timing_window_s
from uavmission.schedule.tracks import Flight

DT_S = 0.5


def _walk(seed: int, n: int, speed_m_s: float) -> np.ndarray:
    """A random flight: a walk at up to ``speed_m_s`` in x, y, and altitude between 25 and 45 m."""
    rng = np.random.default_rng(seed)
    step = rng.uniform(-1.0, 1.0, size=(n, 3)) * np.array([speed_m_s * DT_S, speed_m_s * DT_S, 1.0])
    xyz = np.cumsum(step, axis=0) + np.array([rng.uniform(-60, 60), rng.uniform(-60, 60), 35.0])
    xyz[:, 2] = np.clip(xyz[:, 2], 25.0, 45.0)
    return xyz


def _first_conflict(cand: Track, delay: int, others: list[Placed], h_m: float, v_m: float) -> int | None:
    """By definition: the first global sample where the candidate is within h_m / v_m of another drone at any
    moment within the timing window (counted from the common start)."""
    horizon = len(cand.xyz) + delay
    for g in range(delay, horizon):
        c = cand.at(np.array([g]), delay)[0]
        w = int(np.floor(timing_window_s(np.array([g * DT_S]))[0] / DT_S + 1e-9))
        for o in others:
            p = o.at(np.arange(g - w, g + w + 1))
            if ((np.hypot(p[:, 0] - c[0], p[:, 1] - c[1]) < h_m) & (np.abs(p[:, 2] - c[2]) < v_m)).any():
                return g
    return None


@settings(max_examples=30, deadline=None)
@given(seeds=st.lists(st.integers(0, 10_000), min_size=2, max_size=4), delay=st.integers(0, 40),
       length=st.integers(20, 400), late=st.sampled_from([0, 20_000]))  # fmt: skip
def test_the_first_conflict_is_the_one_by_definition(seeds: list[int], delay: int, length: int, late: int) -> None:
    """Random walks near each other, early in a flight or 10,000 s into it (a timing window of about 100 s):
    the first conflict (or none) equals a brute-force search of every sample and every moment of its window."""
    cand = Track(drone=1, xyz=_walk(seeds[0], length, 6.0), dt_s=DT_S)
    walks = [_walk(s, 300 + 2 * late // 100, 6.0) for s in seeds[1:]]
    others = [Placed(xyz=np.vstack([np.repeat(w[:1], late, axis=0), w]), start=0) for w in walks]
    delay += late
    got = conflicts_with(cand, delay, others, horizontal_m=12.0, vertical_m=7.0, window_s=timing_window_s,
                         from_g=delay, until_g=delay + len(cand.xyz))  # fmt: skip
    assert got == _first_conflict(cand, delay, others, 12.0, 7.0)


def _flight_by_definition(cand: Flight, others: list[Flight], h_m: float, v_m: float, from_g: int) -> int | None:
    """By definition, from every sample of the flights written out: the first global sample from ``from_g`` where
    the candidate is within h_m / v_m of another drone at any moment within the timing window (counted from the
    earlier of the two clocks), positions clipped at both ends."""
    horizon = max(max(o.horizon for o in others), cand.horizon)
    c_all, o_all = cand.xyz(), [o.xyz() for o in others]
    for g in range(max(from_g, 0), horizon):
        c = c_all[min(g, len(c_all) - 1)]
        for o, full in zip(others, o_all, strict=True):
            since = min(cand.clock, o.clock)
            w = int(np.floor(timing_window_s(np.array([max(g - since, 0) * DT_S]))[0] / DT_S + 1e-9))
            p = full[np.clip(np.arange(g - w, g + w + 1), 0, len(full) - 1)]
            if ((np.hypot(p[:, 0] - c[0], p[:, 1] - c[1]) < h_m) & (np.abs(p[:, 2] - c[2]) < v_m)).any():
                return g
    return None


def _with_holds(f: Flight, rng: np.random.Generator, count: int) -> Flight:
    """``count`` holds of 1 to 30 samples, each at one of the flight's own samples (as a wait at a stop)."""
    for _ in range(count):
        j = int(rng.integers(0, f.length))
        f = f.hold(j, int(rng.integers(1, 31)), f.base.xyz[int(rng.integers(0, len(f.base)))])
    return f


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 10_000), others=st.integers(1, 3), delay=st.integers(0, 40), length=st.integers(20, 300),
       late=st.sampled_from([0, 8_000]), holds=st.integers(0, 4), low=st.booleans(), chained=st.booleans(),
       early=st.integers(0, 10), chunk=st.sampled_from([1, 3, 64, 2048]))  # fmt: skip
def test_the_first_conflict_of_flights_with_holds_is_the_one_by_definition(
    seed: int,
    others: int,
    delay: int,
    length: int,
    late: int,
    holds: int,
    low: bool,
    chained: bool,
    early: int,
    chunk: int,
) -> None:
    """Flights with holds (inside and next to one another), take-off delays (standing on the pad before), clocks
    of later sorties (the drift counted from their take-off or later), an hour into the flight (a window of
    about 37 s) or not, flying low over the pads or not: Conflicts.first gives the first conflict (or none) of
    a brute-force search of every sample written out, from the take-off and from a few samples before it (the
    pad), looking at the near pairs a few at a time or all at once."""
    rng = np.random.default_rng(seed)
    h_m, v_m = 12.0, 7.0

    def flight(k: int, n: int) -> Flight:
        xyz = _walk(seed + k, n, 6.0)
        if low:
            xyz[:, 2] -= 30.0 + 10.0 * rng.random()  # between the pads' height and 15 m
            xyz[:, 2] = np.clip(xyz[:, 2], 0.0, 15.0)
        return _with_holds(Flight(base=Positions(xyz, h_m)), rng, holds)

    placed = []
    for k in range(1, others + 1):
        d = late + int(rng.integers(0, 60))
        clock = [0, d, d + int(rng.integers(0, 300))][int(rng.integers(0, 3))]  # drift from the start, or later
        placed.append(flight(k, int(rng.integers(20, 300))).placed(d, clock=clock))
    at = late + delay
    cand = flight(0, length).placed(at, clock=at + int(rng.integers(0, 100)) if chained else 0)
    index = Conflicts(placed, horizontal_m=h_m, vertical_m=v_m, window_s=timing_window_s, dt_s=DT_S, chunk=chunk)
    from_g = max(at - early, 0)
    assert index.first(cand, from_g) == _flight_by_definition(cand, placed, h_m, v_m, from_g)
    until = at + cand.length
    got = index.first(cand, at, until)
    want = _flight_by_definition(cand, placed, h_m, v_m, at)
    assert got == (want if want is not None and want < until else None)


@pytest.mark.parametrize("since", [0, 300, 5_000])
@pytest.mark.parametrize("hold", [1, 7])
def test_a_conflict_is_found_exactly_at_the_edges_of_the_window(since: int, hold: int) -> None:
    """One drone passes a point at sample j only; the other is there at sample g only (or for ``hold`` samples
    from g): they conflict exactly when g (or a sample it is there) is within the window S = floor(window /
    dt) of j, the window counted from the clock ``since`` (before it, the window at the clock)."""
    far = np.array([5_000.0, 5_000.0, 30.0])
    spot = np.array([0.0, 0.0, 30.0])
    j = since + 1  # it is seen from samples before the clock too
    other_xyz = np.repeat(far[None, :], j + 200, axis=0)
    other_xyz[j] = spot
    other = Flight(base=Positions(other_xyz, 12.0), clock=since)
    index = Conflicts([other], horizontal_m=12.0, vertical_m=7.0, window_s=timing_window_s, dt_s=DT_S)

    def window(g: int) -> int:
        return int(np.floor(timing_window_s(np.array([max(g - since, 0) * DT_S]))[0] / DT_S + 1e-9))

    for g in range(max(j - 12, 0), j + 12):
        xyz = np.repeat(-far[None, :], j + 200, axis=0)
        cand = Flight(base=Positions(xyz, 12.0), clock=since).hold(g, hold, spot)
        want = next((k for k in range(g, g + hold) if abs(k - j) <= window(k)), None)
        assert index.first(cand) == want, (g, want)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), others=st.integers(1, 5), length=st.integers(20, 300),
       late=st.sampled_from([400, 8_000]), low=st.booleans(), early=st.integers(0, 10))  # fmt: skip
def test_flights_landed_before_the_earliest_take_off_are_seen_where_they_landed(
    seed: int, others: int, length: int, late: int, low: bool, early: int
) -> None:
    """Placed flights spread over time, some landed long before the candidate may take off (a campaign's
    earlier sorties): an index told the earliest take-off (which keeps of those only where they landed)
    finds the first conflict from it of a brute-force search of every sample of every flight written out."""
    rng = np.random.default_rng(seed)
    h_m, v_m = 12.0, 7.0

    def flight(k: int, n: int) -> Flight:
        xyz = _walk(seed + k, n, 6.0)
        if low:
            xyz[:, 2] = np.clip(xyz[:, 2] - 30.0, 0.0, 15.0)
        return Flight(base=Positions(xyz, h_m))

    placed = [
        flight(k, int(rng.integers(20, 300))).placed(int(rng.integers(0, late + 100))) for k in range(1, others + 1)
    ]
    at = late + int(rng.integers(0, 40))
    cand = flight(0, length).placed(at)
    earliest = at - early
    index = Conflicts(placed, horizontal_m=h_m, vertical_m=v_m, window_s=timing_window_s, dt_s=DT_S,
                      earliest_g=earliest)  # fmt: skip
    assert index.first(cand, earliest) == _flight_by_definition(cand, placed, h_m, v_m, earliest)


def test_a_landed_flight_in_the_way_is_a_conflict() -> None:
    """A flight that landed long before the candidate takes off, on a spot the candidate later flies over low:
    the index drops it from the flights it compares in time yet finds the conflict where the candidate passes."""
    spot = np.array([0.0, 0.0, 0.0])
    landed_xyz = np.linspace([-500.0, 0.0, 0.0], spot, 100)
    other = Flight(base=Positions(landed_xyz, 12.0))
    cand_xyz = np.linspace([400.0, 0.0, 3.0], [-400.0, 0.0, 3.0], 801)  # 1 m a sample, over the spot at 400
    cand = Flight(base=Positions(cand_xyz, 12.0)).placed(5_000)
    index = Conflicts([other], horizontal_m=12.0, vertical_m=7.0, window_s=timing_window_s, dt_s=DT_S,
                      earliest_g=5_000)  # fmt: skip
    assert index.others == []
    assert index.first(cand, 5_000) == 5_000 + 400 - 11
