"""Take-off times and waits that keep every pair of drones apart.

The scheme, and why: drones fly their routes as planned; only *when* they
fly each part is chosen. Drones are taken in order of their flight time,
longest first, and each is checked against the drones already scheduled,
over its whole flight, from standing on its pad to standing on its landing
pad (before and after, it stands on pads no one else uses, which are kept
the separation apart: other drones pass them at altitude, so those moments
are not searched). At the first conflict it either takes off :data:`STEP_S` later (when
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

Waiting is not always enough: routes stay inside the work area, so with
one base and no-fly zones drones share corridors on their way out and home,
and two meeting head-on in a corridor can only be separated in time by
flying one after the other. So a drone that waiting would hold up by more
than a step is tried on the transit layers too (``layers.py``: its commute
flown 9 m, 18 m, ... higher, every cell still covered at the survey
altitude), each with the same greedy, and the one that lands it first is
kept, the survey altitude included; a try is given up as soon as it cannot
land earlier than the best so far. In a fleet of more than
:data:`LAYERS_ALL_UP_TO` drones (already tried in one order only), layers
are tried upwards only while each lands it earlier than the best so far:
on 40,000 cells with 64 drones, 47 of them layered, layers 3 and 4 never
beat 1 and 2 and were a third of the schedule's time (the same schedule);
on the small bench cases the same rule cost up to 1 s of makespan, so
there every layer is tried. Pennovation, 8 drones from one base,
px4 model, heading 0: scan 987 -> 349 s (331 s without separation), ours
469 -> 312 s (292 s).

The promise must hold on the real vehicle, whose timing drifts from the
model by up to a couple of per cent: the scheduler compares drone i at t
with drone j at every moment within :func:`timing_window_s` of t and keeps
:data:`BUFFER_M` more than the separation horizontally and vertically. The
drift counts from the common start, or, for a drone's second and later
sorties (each started at its planned time, ``fly``), from the earlier of
the two sorties' take-offs.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import PlanningError
from ..flight import Timeline
from .separation import Conflicts
from .spatial import Positions, index_cell_m
from .tracks import Flight, Track, sample

STEP_S = 1.0
DT_S = 0.5
ORDERS = 4  # the longest-first order, then seeded shuffles (fewer for large fleets); the best makespan wins
SEED = 0
BUFFER_M = 2.0
MAX_ROUNDS = 5000
LINEAR_STEPS = 4  # steps of one second at the same stop before they double
LAYERS_ALL_UP_TO = 16  # drones; in a larger fleet the layers are tried upwards only while each beats the best


def timing_window_s(t_s: np.ndarray) -> np.ndarray:
    """How far in time a drone's position may be off at ``t_s`` after the common start."""
    out: np.ndarray = 1.0 + 0.01 * t_s
    return out


@dataclass(frozen=True, kw_only=True)
class Slot:
    """When one drone flies: its take-off delay and the extra waits at its waypoints."""

    takeoff_s: float = 0.0
    waits_s: tuple[float, ...] = ()  # per waypoint
    layer: int = 0  # its transit layer (0: the survey altitude all the way; layers.py)


def stagger(
    n_waypoints: Sequence[int],
    timeline_of: Callable[[int, tuple[float, ...], int], Timeline],
    *,
    drones: Sequence[int],
    horizontal_m: float,
    vertical_m: float,
    after: Sequence[tuple[int, float] | None] | None = None,
    max_wait_s: Callable[[int, int], float] | None = None,
    layers: int = 0,
    moving_weight: float = 1.0,
    give_up_s: float = math.inf,
) -> list[Slot] | None:
    """A slot per route (input order), or None when no order tried lands every route before ``give_up_s``
    (an order is abandoned as soon as one of its routes lands then or later, as it is once it cannot beat
    the best order so far). ``timeline_of(k, waits, layer)`` is route k's timeline with those
    waits on that transit layer (0: the survey altitude; ``layers.py``).

    ``after[k] = (j, gap_s)``: route k (a drone's next sortie) takes off no earlier than ``gap_s``
    after route j has landed; routes of one drone are never checked against each other (they
    fly one after the other, from the pad where the previous one landed). ``max_wait_s(k, layer)``
    caps what route k's waits cost its battery, in seconds of waiting stationary (its battery's slack on
    that layer; negative: the layer is out of reach); past it, it takes off later instead. A wait where
    the vehicle stops anyway costs its seconds; one where it would fly through makes it brake, settle and
    accelerate again, and that extra moving counts ``moving_weight`` (flight drain / hover drain) per
    second. Layers 1 .. ``layers`` are tried for a route that
    waiting would hold up; the one that lands it first is kept.
    """
    n = len(n_waypoints)
    chain = list(after) if after is not None else [None] * n
    if horizontal_m <= 0 or vertical_m <= 0:
        if not any(chain):
            return [Slot(waits_s=(0.0,) * w) for w in n_waypoints]
        horizontal_m = vertical_m = -math.inf  # nothing conflicts; the chain still sets take-off times
        layers = 0
    cache: dict[tuple[int, int], _Sampled] = {}
    cell_m = index_cell_m(horizontal_m + BUFFER_M)

    def plain(k: int, layer: int) -> _Sampled:  # route k on layer without waits, sampled
        if (k, layer) not in cache:
            tl = timeline_of(k, (0.0,) * n_waypoints[k], layer)
            cache[k, layer] = _Sampled.of(tl, sample(tl, drones[k], DT_S), cell_m)
        return cache[k, layer]

    ctx = _Context(
        n_waypoints=n_waypoints, timeline_of=timeline_of, drones=drones, horizontal_m=horizontal_m,
        vertical_m=vertical_m, chain=chain, plain=plain, layers=layers, cell_m=cell_m, fleet=len(set(drones)),
        caps=max_wait_s if max_wait_s is not None else (lambda k, layer: math.inf), moving_weight=moving_weight,
    )  # fmt: skip
    level = _levels(chain)
    longest_first = sorted(range(n), key=lambda k: (level[k], -len(plain(k, 0).track.xyz)))
    bound = max(len(plain(k, 0).track.xyz) for k in range(n)) * DT_S  # no order beats the longest flight itself
    rng = random.Random(SEED)
    best: tuple[float, list[Slot]] | None = None
    for attempt in range(ORDERS if n <= 8 else 2 if n <= 16 else 1):  # larger fleets: too slow to repeat
        order = list(longest_first)
        if attempt:
            rng.shuffle(order)
            order.sort(key=lambda k: level[k])  # a sortie after the one before it
        done = _in_order(order, ctx, give_up_s if best is None else min(give_up_s, best[0]))
        if done is not None:
            best = (done[1], done[0])
        if best is not None and best[0] <= bound + 1e-9:
            break
    return None if best is None else best[1]


@dataclass(frozen=True, kw_only=True, eq=False)
class _Sampled:
    """A timeline sampled every :data:`DT_S` and indexed (``spatial.py``), with what a wait needs of it."""

    timeline: Timeline
    track: Track
    base: Positions
    at_departure: np.ndarray  # (waypoints, 3): where it leaves each waypoint
    arrivals_s: np.ndarray
    departures_s: np.ndarray
    last_stop: np.ndarray  # per waypoint: the last one up to it the vehicle stops at (-1: none)
    ordered: bool  # departures never earlier than the one before (a binary search finds the last before t)

    @classmethod
    def of(cls, tl: Timeline, track: Track, cell_m: float) -> _Sampled:
        departures = np.asarray(tl.departures_s, dtype=np.float64)
        stops = np.asarray(tl.stops, dtype=bool)
        last_stop = np.maximum.accumulate(np.where(stops, np.arange(stops.size), -1)) if stops.size else stops
        return cls(
            timeline=tl, track=track, base=Positions(track.xyz, cell_m), at_departure=tl.position(departures),
            arrivals_s=np.asarray(tl.arrivals_s, dtype=np.float64), departures_s=departures,
            last_stop=np.asarray(last_stop, dtype=np.int64),
            ordered=bool((np.diff(departures) >= 0).all()),
        )  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class _Context:
    """What every placement needs: the routes' timelines and tracks, the limits, the chains."""

    n_waypoints: Sequence[int]
    timeline_of: Callable[[int, tuple[float, ...], int], Timeline]
    drones: Sequence[int]
    horizontal_m: float
    vertical_m: float
    chain: Sequence[tuple[int, float] | None]
    plain: Callable[[int, int], _Sampled]  # without waits, sampled, cached
    caps: Callable[[int, int], float]
    layers: int
    cell_m: float  # the spatial index's cells (at least the separation with the buffer)
    fleet: int = 1  # drones (a drone's sorties count once)
    moving_weight: float = 1.0  # a second moving costs the battery this many seconds of waiting (stationary)


@dataclass(frozen=True, kw_only=True)
class _Placement:
    delay: int  # samples after the common start
    waits: list[float]
    total_s: float  # MISSION_START -> disarmed
    flight: Flight
    layer: int

    @property
    def land_s(self) -> float:
        return self.delay * DT_S + self.total_s


def _in_order(order: list[int], ctx: _Context, give_up_s: float = math.inf) -> tuple[list[Slot], float] | None:
    """Slots when the routes are scheduled in ``order``, and the makespan they give (None as soon as a route
    lands at ``give_up_s`` or later: the order cannot beat one that lands them all earlier)."""
    n = len(order)
    placed: list[tuple[int, Flight]] = []
    out = [Slot()] * n
    landed_s: dict[int, float] = {}
    makespan = 0.0
    for k in order:
        earliest = 0
        if ctx.chain[k] is not None:
            j, gap_s = ctx.chain[k]  # type: ignore[misc]
            earliest = math.ceil((landed_s[j] + gap_s) / DT_S - 1e-9)
        done = [p for d, p in placed if d != ctx.drones[k]]
        best = _best_placement(k, earliest, done, ctx)
        chained = ctx.chain[k] is not None
        placed.append((ctx.drones[k], best.flight.placed(best.delay, clock=best.delay if chained else 0)))
        out[k] = Slot(takeoff_s=best.delay * DT_S, waits_s=tuple(best.waits), layer=best.layer)
        landed_s[k] = best.land_s
        makespan = max(makespan, landed_s[k])
        if makespan >= give_up_s - 1e-9:
            return None
    return out, makespan


def _best_placement(k: int, earliest: int, placed: list[Flight], ctx: _Context) -> _Placement:
    """Route k placed clear of ``placed``: at the survey altitude when that costs it (almost) nothing,
    else on the layer (the survey altitude included) that lands it first (in a fleet of more than
    :data:`LAYERS_ALL_UP_TO` drones, of the layers tried upwards until one does not beat the best)."""
    done = Conflicts(
        placed, horizontal_m=ctx.horizontal_m + BUFFER_M, vertical_m=ctx.vertical_m + BUFFER_M,
        window_s=timing_window_s, dt_s=DT_S, earliest_g=earliest,
    )  # fmt: skip
    free_s = earliest * DT_S + ctx.plain(k, 0).timeline.total_s
    quick = _place(k, 0, earliest, done, ctx, give_up_s=free_s + STEP_S) if ctx.layers else None
    if quick is not None:
        return quick
    best: _Placement | None = None
    for layer in range(1, ctx.layers + 1):
        if ctx.caps(k, layer) < 0:
            break  # higher layers need even more battery
        alt = _place(k, layer, earliest, done, ctx, give_up_s=best.land_s if best else math.inf)
        if alt is not None and (best is None or alt.land_s < best.land_s - 1e-9):
            best = alt
        elif best is not None and ctx.fleet > LAYERS_ALL_UP_TO:
            break  # a large fleet: the layers above one that does not beat the best are not tried
    flat = _place(k, 0, earliest, done, ctx, give_up_s=best.land_s if best else math.inf)
    out = flat if flat is not None else best
    assert out is not None
    return out


class _Waited:
    """Route k's flight with waits: its timeline's stop times and its sampled flight.

    A wait at a waypoint where the vehicle stops anyway only holds it there longer: the flight gets
    that many samples at the stop's position at its departure (a :class:`~.tracks.Hold`) and every
    later time moves by the wait, exactly (waits are whole samples), so no timeline is rebuilt. A wait
    at a waypoint it passes through makes it stop there, which changes the runs around it: the
    timeline is rebuilt (and sampled and indexed again).
    """

    def __init__(self, k: int, layer: int, ctx: _Context) -> None:
        self.k, self.layer, self.ctx = k, layer, ctx
        self.reset()

    def reset(self) -> None:
        self.waits = [0.0] * self.ctx.n_waypoints[self.k]
        self.cost_s = 0.0  # what the waits cost the battery, in seconds stationary (see stagger's max_wait_s)
        self._adopt(self.ctx.plain(self.k, self.layer))

    def _adopt(self, sampled: _Sampled) -> None:
        tl = sampled.timeline
        self.sampled = sampled
        self.flight = Flight(base=sampled.base)
        self.total_s = tl.total_s
        self.arrivals_s = sampled.arrivals_s.copy()
        self.departures_s = sampled.departures_s.copy()
        self.stops = tl.stops

    def wait(self, stop: int, wait_s: float) -> None:
        self.waits[stop] += wait_s
        if not self.stops[stop]:
            tl = self.ctx.timeline_of(self.k, tuple(self.waits), self.layer)
            self._adopt(_Sampled.of(tl, sample(tl, self.ctx.drones[self.k], DT_S), self.ctx.cell_m))
            plain = self.ctx.plain(self.k, self.layer).timeline
            self.cost_s = (tl.stationary_s - plain.stationary_s) + self.ctx.moving_weight * (
                tl.moving_s - plain.moving_s
            )
            return
        self.cost_s += wait_s
        j = min(math.ceil(float(self.departures_s[stop]) / DT_S - 1e-9), self.flight.length - 1)
        self.flight = self.flight.hold(j, round(wait_s / DT_S), self.sampled.at_departure[stop])
        self.total_s += wait_s
        self.departures_s[stop:] += wait_s
        self.arrivals_s[stop + 1 :] += wait_s

    def set_wait(self, stop: int, wait_s: float) -> None:
        """Waits as they are, but ``wait_s`` at ``stop``."""
        waits = list(self.waits)
        waits[stop] = wait_s
        self.reset()
        for k in np.flatnonzero(np.asarray(waits) > 0).tolist():  # as before, in the order of the waypoints
            self.wait(k, waits[k])

    def last_stop_before(self, t_s: float) -> int | None:
        """The last waypoint the vehicle stops at and leaves before ``t_s``; where it stops at none
        (flying through, distance capture), the last waypoint it leaves before ``t_s``: a wait there
        makes it stop (None: it leaves no waypoint before ``t_s``)."""
        if self.sampled.ordered:
            anywhere = int(np.searchsorted(self.departures_s, t_s, side="left")) - 1
            if anywhere < 0:
                return None
            best = int(self.sampled.last_stop[anywhere])
            return best if best >= 0 else anywhere
        found = stops_at = None
        for k, (dep, stops) in enumerate(zip(self.departures_s, self.stops, strict=True)):
            if dep >= t_s:
                break
            found = k
            if stops:
                stops_at = k
        return stops_at if stops_at is not None else found

    def placement(self, delay: int) -> _Placement:
        return _Placement(
            delay=delay, waits=list(self.waits), total_s=self.total_s, flight=self.flight, layer=self.layer
        )


def _place(
    k: int, layer: int, earliest: int, done: Conflicts, ctx: _Context, *, give_up_s: float = math.inf
) -> _Placement | None:
    """Route k on ``layer``: the first take-off delay and waits (greedy, see the module docstring)
    that keep it clear of ``done``; None once it could only land at ``give_up_s`` or later.

    Where one conflict needs a long wait (a drone sitting in the way), the steps at the same stop
    (or of the take-off delay) double after :data:`LINEAR_STEPS` of them, 1, 2, 4, ... s, and once
    the conflict has moved on the last step is bisected back to the first whole step that also
    moves it on: a handful of checks instead of one per second (3 km square, 8 drones, one
    sortie each: 47 -> 10 s)."""
    step = round(STEP_S / DT_S)
    chained = ctx.chain[k] is not None
    cap = ctx.caps(k, layer)
    fl = _Waited(k, layer, ctx)
    delay = earliest
    last_hit, before = -1, None  # no progress at a stop: try the stop before it
    checked = 0  # global samples before this one are conflict-free and unchanged by the last wait
    streak, grown = 0, False  # doublings at the same target; whether the last step was more than one

    def first_hit(from_g: int, at: int) -> int | None:  # the first conflict from from_g, taking off at sample at
        flight = fl.flight.placed(at, clock=at if chained else 0)
        return done.first(flight, from_g=max(from_g, at), until_g=flight.horizon)

    def target(hit: int, at: int) -> int | None:  # where to wait for the conflict at hit (None: take off later)
        since = at if chained else 0
        t_local = (hit - at) * DT_S - timing_window_s(np.array([(hit - since) * DT_S]))[0]
        return fl.last_stop_before(t_local if hit > last_hit or before is None else fl.arrivals_s[before])

    previous: tuple[str, int | None] | None = None  # what the last round changed: ("wait", stop) or ("delay", None)
    last_step = 0.0
    for _ in range(MAX_ROUNDS):
        if delay * DT_S + fl.total_s >= give_up_s - 1e-9:
            return None
        hit = first_hit(checked, delay)
        stop = target(hit, delay) if hit is not None else None
        action = _action(hit, stop)
        if grown and action != previous and previous is not None:  # moved on after a long step: bisect it back
            delay, hit = _bisect(previous, last_step, fl, delay, checked, first_hit, target)
            checked, streak, grown = 0, 0, False
            stop = target(hit, delay) if hit is not None else None
            action = _action(hit, stop)
        if hit is None:
            return fl.placement(delay)
        if hit < delay:  # still on its pad: no delay can help (pads are kept apart, so never seen)
            raise PlanningError(f"drone {ctx.drones[k]}'s pad is within the separation of another drone's pad")
        last_hit, before = hit, stop
        streak = streak + 1 if action == previous else 0
        inc_s = STEP_S * 2 ** min(max(streak - LINEAR_STEPS, 0), 8)
        if stop is not None and fl.cost_s + inc_s > cap + 1e-9:  # its battery has no room for that much
            inc_s = STEP_S * math.floor((cap - fl.cost_s) / STEP_S + 1e-9)
        waited = stop is not None and inc_s >= STEP_S
        if waited:
            assert stop is not None
            was, clear = fl.waits[stop], min(hit, delay + int(fl.departures_s[stop] / DT_S))  # before the wait
            fl.wait(stop, inc_s)
            if fl.cost_s > cap + 1e-9:  # a new stop: braking and accelerating again cost more than the wait
                fl.set_wait(stop, was)
                waited, inc_s = False, 0.0
        if stop is not None and inc_s < STEP_S:  # no room left: take off later instead
            stop = None
            fl.reset()
            last_hit, before = -1, None
            action, inc_s, streak = ("delay", None), STEP_S, 0
        grown, previous, last_step = inc_s > STEP_S + 1e-9, action, inc_s
        if stop is None:
            delay += step * round(inc_s / STEP_S)
            checked = 0
        elif waited:
            checked = clear  # samples before the wait: as they were
    # never seen; the bound keeps a pathological field from spinning
    fl.reset()
    return fl.placement(max(earliest, done.horizon))


def _action(hit: int | None, stop: int | None) -> tuple[str, int | None] | None:
    """What a round does about the conflict at ``hit``: ("wait", stop), ("delay", None), or None (no conflict)."""
    return None if hit is None else ("delay", None) if stop is None else ("wait", stop)


def _bisect(
    what: tuple[str, int | None],
    step_s: float,
    fl: _Waited,
    delay: int,
    checked: int,
    first_hit: Callable[[int, int], int | None],
    target: Callable[[int, int], int | None],
) -> tuple[int, int | None]:
    """Take back as much of the last ``step_s`` (of a wait at a stop, or of the delay) as still moves the
    conflict on; returns the delay and the first conflict then. Samples before ``checked`` are clear and
    unchanged by a wait at the stop (nothing is, for the delay)."""
    kind, stop = what
    hi_s, lo_s = step_s, 0.0  # hi: the step taken (it moves the conflict on); lo: none of it (it does not)

    def set_back(back_s: float) -> None:  # the step minus back_s
        nonlocal delay
        if kind == "delay":
            delay -= round(back_s / DT_S)
        else:
            assert stop is not None
            fl.set_wait(stop, fl.waits[stop] - back_s)

    taken = hi_s
    while hi_s - lo_s > STEP_S + 1e-9:
        mid = lo_s + STEP_S * math.floor((hi_s - lo_s) / 2 / STEP_S)
        set_back(taken - mid)
        taken = mid
        hit = first_hit(checked if kind == "wait" else delay, delay)
        moved_on = _action(hit, None if hit is None else target(hit, delay)) != what
        if moved_on:
            hi_s = mid
        else:
            lo_s = mid
    set_back(taken - hi_s)
    return delay, first_hit(checked if kind == "wait" else delay, delay)


def _levels(chain: Sequence[tuple[int, float] | None]) -> list[int]:
    """How many routes come before each one in its chain (0: a first sortie)."""
    out = [-1] * len(chain)

    def level(k: int) -> int:
        if out[k] < 0:
            c = chain[k]
            out[k] = 0 if c is None else level(c[0]) + 1
        return out[k]

    return [level(k) for k in range(len(chain))]


def place(
    n_waypoints: int,
    timeline_of: Callable[[tuple[float, ...], int], Timeline],
    *,
    drone: int,
    fixed: Sequence[Flight],
    earliest_s: float,
    horizontal_m: float,
    vertical_m: float,
    max_wait_s: Callable[[int], float] | None = None,
    layers: int = 0,
    moving_weight: float = 1.0,
) -> Slot:
    """One more route (a drone's later sortie, its timing drift counted from its own take-off) placed clear
    of ``fixed`` -- tracks already on the common clock, none of them this drone's -- taking off no earlier
    than ``earliest_s``: the same greedy as :func:`stagger` (waits, later take-off, transit layers), with
    ``timeline_of(waits, layer)`` and ``max_wait_s(layer)`` as there for this one route."""
    earliest = math.ceil(earliest_s / DT_S - 1e-9)
    if horizontal_m <= 0 or vertical_m <= 0 or not fixed:
        return Slot(takeoff_s=earliest * DT_S, waits_s=(0.0,) * n_waypoints)
    cache: dict[int, _Sampled] = {}
    cell_m = index_cell_m(horizontal_m + BUFFER_M)

    def plain(k: int, layer: int) -> _Sampled:
        if layer not in cache:
            tl = timeline_of((0.0,) * n_waypoints, layer)
            cache[layer] = _Sampled.of(tl, sample(tl, drone, DT_S), cell_m)
        return cache[layer]

    caps = max_wait_s if max_wait_s is not None else (lambda layer: math.inf)
    ctx = _Context(
        n_waypoints=[n_waypoints], timeline_of=lambda k, waits, layer: timeline_of(waits, layer), drones=[drone],
        horizontal_m=horizontal_m, vertical_m=vertical_m, chain=[(0, 0.0)], plain=plain, layers=layers,
        caps=lambda k, layer: caps(layer), cell_m=cell_m, moving_weight=moving_weight,
    )  # fmt: skip
    best = _best_placement(0, earliest, list(fixed), ctx)
    return Slot(takeoff_s=best.delay * DT_S, waits_s=tuple(best.waits), layer=best.layer)
