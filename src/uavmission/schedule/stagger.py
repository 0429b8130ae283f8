"""Take-off times and waits that keep every pair of drones apart.

The scheme, and why: drones fly their routes as planned; only *when* they
fly each part is chosen. Drones are taken in order of their flight time,
longest first, and each is checked against the drones already scheduled,
over its whole flight, from standing on its pad to standing on its landing
pad. At the first conflict it either takes off :data:`STEP_S` later (when
the conflict comes before its first stop) or waits :data:`STEP_S` longer at
the last stop it makes before the conflict (a hold the mission item
carries), and the check runs again. A wait shifts only what follows it, so
a meeting in mid-flight does not undo the separation already found at the
take-off. The longest flights go first because they decide the makespan:
delays fall on drones that land early anyway and often cost nothing; as
the greedy depends on the order, :data:`ORDERS` - 1 seeded shuffles are
tried too (unless the first order already costs nothing) and the smallest
makespan wins (Pennovation, 8 drones from one base: +34 % -> +25 %). The
search ends: past the last landing of the scheduled drones nothing is in
the air, and pads never coincide.

Altitude layers were the alternative: every drone gets its own transit
altitude. They cost every drone a climb and a descent of a few metres per
layer at every transit (at 2.5 m/s up and 1.5 m/s down on ArduCopter, plus
the stops the autopilot makes to change altitude), and the camera's
footprint is tied to one survey altitude, so layers could only separate
transit legs. Conflicts are few, near the shared bases and where a drone's
way home crosses a neighbour's stretch; a wait of seconds resolves each,
so waits are the cheaper scheme.

The promise must hold on the real vehicle, whose timing drifts from the
model by up to a couple of per cent: the scheduler compares drone i at t
with drone j at every moment within :func:`timing_window_s` of t and keeps
:data:`BUFFER_M` more than the separation horizontally and vertically.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import PlanningError
from ..flight import Timeline
from .separation import conflicts_with
from .tracks import Placed, Track, sample

STEP_S = 1.0
DT_S = 0.5
ORDERS = 4  # the longest-first order, then seeded shuffles (fewer for large fleets); the best makespan wins
SEED = 0
BUFFER_M = 2.0
MAX_ROUNDS = 5000


def timing_window_s(t_s: np.ndarray) -> np.ndarray:
    """How far in time a drone's position may be off at ``t_s`` after the common start."""
    out: np.ndarray = 1.0 + 0.01 * t_s
    return out


@dataclass(frozen=True, kw_only=True)
class Slot:
    """When one drone flies: its take-off delay and the extra waits at its waypoints."""

    takeoff_s: float = 0.0
    waits_s: tuple[float, ...] = ()  # per waypoint


def stagger(
    n_waypoints: Sequence[int],
    timeline_of: Callable[[int, tuple[float, ...]], Timeline],
    *,
    drones: Sequence[int],
    horizontal_m: float,
    vertical_m: float,
) -> list[Slot]:
    """A slot per drone (input order). ``timeline_of(k, waits)`` is drone k's timeline with those waits."""
    n = len(n_waypoints)
    if horizontal_m <= 0 or vertical_m <= 0:
        return [Slot(waits_s=(0.0,) * w) for w in n_waypoints]
    base = [sample(timeline_of(k, (0.0,) * n_waypoints[k]), drones[k], DT_S) for k in range(n)]
    longest_first = sorted(range(n), key=lambda k: -len(base[k].xyz))
    bound = max(len(t.xyz) for t in base) * DT_S  # no order beats the longest flight itself
    rng = random.Random(SEED)
    best: tuple[float, list[Slot]] | None = None
    for attempt in range(ORDERS if n <= 8 else 2 if n <= 16 else 1):  # larger fleets: too slow to repeat
        order = list(longest_first)
        if attempt:
            rng.shuffle(order)
        slots, makespan = _in_order(order, base, n_waypoints, timeline_of, drones, horizontal_m, vertical_m)
        if best is None or makespan < best[0] - 1e-9:
            best = (makespan, slots)
        if best[0] <= bound + 1e-9:
            break
    assert best is not None
    return best[1]


def _in_order(
    order: list[int],
    base: list[Track],
    n_waypoints: Sequence[int],
    timeline_of: Callable[[int, tuple[float, ...]], Timeline],
    drones: Sequence[int],
    horizontal_m: float,
    vertical_m: float,
) -> tuple[list[Slot], float]:
    """Slots when the drones are scheduled in ``order``, and the makespan they give."""
    n = len(order)
    step = round(STEP_S / DT_S)
    done: list[Placed] = []
    out = [Slot()] * n
    makespan = 0.0
    for k in order:
        waits = [0.0] * n_waypoints[k]
        delay = 0
        tl = timeline_of(k, tuple(waits))
        track = base[k]
        last_hit, before = -1, None  # no progress at a stop: try the stop before it
        checked = 0  # global samples before this one are conflict-free and unchanged by the last wait
        for _ in range(MAX_ROUNDS):
            hit = conflicts_with(
                track, delay, done, horizontal_m=horizontal_m + BUFFER_M, vertical_m=vertical_m + BUFFER_M,
                window_s=timing_window_s, from_g=checked,
            )  # fmt: skip
            if hit is None:
                break
            if hit < delay:  # still on its pad: no delay can help (pads are kept apart, so never seen)
                raise PlanningError(f"drone {drones[k]}'s pad is within the separation of another drone's pad")
            t_local = (hit - delay) * DT_S - timing_window_s(np.array([hit * DT_S]))[0]
            stop = _last_stop_before(tl, t_local if hit > last_hit or before is None else tl.arrivals_s[before])
            last_hit, before = hit, stop
            if stop is None:
                delay += step
                checked = 0
            else:
                checked = min(hit, delay + int(tl.departures_s[stop] / DT_S))  # before the wait: as it was
                waits[stop] += STEP_S
                tl = timeline_of(k, tuple(waits))
                track = sample(tl, drones[k], DT_S)
        else:  # never seen; the bound keeps a pathological field from spinning
            waits = [0.0] * n_waypoints[k]
            tl = timeline_of(k, tuple(waits))
            track = sample(tl, drones[k], DT_S)
            delay = max((t.horizon for t in done), default=0)
        done.append(Placed.of(track, delay))
        out[k] = Slot(takeoff_s=delay * DT_S, waits_s=tuple(waits))
        makespan = max(makespan, delay * DT_S + tl.total_s)
    return out, makespan


def _last_stop_before(tl: Timeline, t_s: float) -> int | None:
    """The last waypoint the vehicle stops at and leaves before ``t_s`` (None: none does)."""
    best = None
    for k, (dep, stops) in enumerate(zip(tl.departures_s, tl.stops, strict=True)):
        if stops and dep < t_s:
            best = k
    return best
