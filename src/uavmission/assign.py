"""Assignment: split P̂ into one stretch per drone (paper Algorithm 1, 2).

A drone takes off at a base, flies the shortest safe path to the first
uncovered position of P̂ (Fig. 6: it does not retrace the tour), covers a
contiguous stretch of P̂, and flies the shortest safe path home. With
``chain`` (MBS, Algorithm 2) it lands at the base nearest to its last cell
and the next drone takes off from there; without, every drone starts and
lands at the one base.

Our reading of the garbled pseudo-code: for a per-drone time budget T each
drone, in turn, extends its stretch while (time so far + the next move and
hover + the return) <= T and the same in energy <= E; the binary search
finds the smallest T for which N drones cover every target. A stretch ends
at a hovering position (trailing transit is never worth flying).

Because the distance fields are shortest paths over the grid's moves
(each as long as the leg between the two fly points, D between centres),
the return distance changes by at most the move between adjacent
positions, which is what the stretch grows by, so a stretch's cost never
decreases as it grows. Each drone's furthest position is
therefore found with one ``searchsorted`` on a non-decreasing array, and
(without chaining) the greedy split is optimal for its budget: the binary
search returns the optimal min-max split of P̂, which the tests check
against brute force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from .detour import DetouredTour
from .energy import energy_pct
from .errors import InfeasibleError
from .pad_lattice import pad_spacing_m, rings_for
from .params import PlanParams
from .search import Station

FloatArray = npt.NDArray[np.float64]
RAMP_PROBE_M = 1e5  # a run long enough to reach cruise speed: its time over L / V is the ramps' whole cost


@dataclass(frozen=True, kw_only=True)
class Stretch:
    start: int  # station index
    end: int  # station index
    first: int  # position in P̂ (hovers)
    last: int  # position in P̂ (hovers), inclusive
    time_s: float
    energy_pct: float
    drone: int = -1  # 0-based drone of a multi-sortie assignment; -1: one stretch per drone, in order
    sortie: int = 1  # 1-based sortie of that drone


@dataclass(frozen=True, kw_only=True)
class Assignment:
    stretches: tuple[Stretch, ...]
    maxtime_s: float = 0.0  # eq. 5: one drone flies all of P̂ from the start base and back
    budget_s: float = 0.0  # the per-drone time budget T the binary search settled on
    iterations: int = 0
    swap_s: float = 0.0  # between two sorties of one drone

    def owners(self) -> list[tuple[int, int, int]]:
        """(drone, sortie, sorties of that drone) per stretch; drones 0-based in order of first stretch."""
        drones = [s.drone if s.drone >= 0 else k for k, s in enumerate(self.stretches)]
        count = {d: drones.count(d) for d in drones}
        order = {d: k for k, d in enumerate(dict.fromkeys(drones))}
        return [(order[d], s.sortie, count[d]) for d, s in zip(drones, self.stretches, strict=True)]

    @property
    def makespan_s(self) -> float:
        """The latest landing: a drone's sorties back to back with a swap between two."""
        busy: dict[int, float] = {}
        for (d, k, _), s in zip(self.owners(), self.stretches, strict=True):
            busy[d] = busy.get(d, 0.0) + s.time_s + (self.swap_s if k > 1 else 0.0)
        return max(busy.values(), default=0.0)


class _Tables:
    """Prefix sums over P̂ that make a stretch's time and energy O(1).

    Under the paper's model a move costs its length / V (D / V between two
    cell centres; a leg to a fly point off its centre is as long as it is)
    and a hover HT.
    Under a real flight model (``flight/``) the vehicle stops at every
    hovering position: the run from one hovering position to the next along
    P̂ costs the S-curve time of its length, and every stop its hold,
    its settling and a right-angle turn (an upper bound: the tour turns by
    at most that). Taking off climbs first, landing descends last. A stretch
    starts and ends at hovering positions, so the runs between its stops
    are exactly the prefix differences below. Fly-in and fly-home legs are
    timed as one run of the distance field's length; the exact time of the
    written waypoints (their corners too) is computed afterwards by
    ``plan.route_metrics`` and checked against the battery by ``check``.

    With no hover (``hover_s`` 0, as ``--capture distance`` flies) the
    covering positions are not stops: the vehicle flies the whole sortie as
    one run through pass-through waypoints, as the flight model times it
    (``flight/timeline.py``). Then a move of one cell costs D / V plus the
    model's ``corner_s`` of a pass-through waypoint, the S-curve's
    acceleration and braking are added once at the start and once at the end
    (the largest overhead of a run over L / V, reached once it cruises), and
    the stop at the last waypoint before the landing once.
    """

    def __init__(
        self, tour: DetouredTour, stations: list[Station], returns: list[int], params: PlanParams, cell_m: float
    ) -> None:
        p = params
        n = len(tour)
        self.n = n
        self.hover = tour.hover
        self.dist = np.stack([s.dist_m[tour.cells] for s in stations])  # (stations, positions)
        ret = self.dist[returns]
        self.out_m = ret.min(axis=0)
        self.out_station = np.asarray(returns)[ret.argmin(axis=0)]
        self.model = model = p.flight()
        self.paper = model.is_paper
        self.through = not self.paper and p.hover_s == 0  # no stops at the covering positions
        pos = np.arange(n, dtype=np.float64)
        cum_m = tour.cum_m if tour.cum_m is not None else np.arange(n, dtype=np.float64) * cell_m
        if self.paper:
            self.fly_cum = cum_m / p.speed_m_s  # flight seconds from position 0 to position b along P̂
            hov = tour.hover.astype(np.float64) * p.hover_s
            self.in_stat_s = 0.0
            out_fly = self.out_m / p.speed_m_s
            self.out_stat = np.zeros(n)
        elif self.through:
            ramp_s = float(model.move_s(RAMP_PROBE_M)) - RAMP_PROBE_M / p.speed_m_s  # accelerating + braking
            self.fly_cum = cum_m / p.speed_m_s + pos * model.corner_s  # the length flown, a corner a cell
            hov = np.zeros(n)
            up = model.takeoff(p.altitude_m)
            down = model.landing(p.altitude_m)
            self.climb_s = up.moving_s + ramp_s
            self.in_stat_s = up.stationary_s
            out_fly = self.out_m / p.speed_m_s + ramp_s + down.moving_s
            self.out_stat = np.full(n, down.stationary_s + model.stop_bound_s(0.0))
        else:
            hover_idx = np.flatnonzero(tour.hover)
            at = cum_m[hover_idx]
            runs_m = np.diff(at, prepend=at[0] if hover_idx.size else 0.0)
            seg = np.zeros(n)
            seg[hover_idx] = model.move_s(runs_m)  # the run that ends at each stop
            self.fly_cum = np.cumsum(seg)
            hov = np.where(tour.hover, model.stop_bound_s(p.hover_s), 0.0)
            up = model.takeoff(p.altitude_m)
            down = model.landing(p.altitude_m)
            self.climb_s = up.moving_s
            self.in_stat_s = up.stationary_s
            out_fly = model.move_s(self.out_m) + down.moving_s
            self.out_stat = np.full(n, down.stationary_s)
        self.hov_cum = np.cumsum(hov)  # stationary seconds of positions 0..b
        self.hov_at = hov
        # cost of ending at b (plus a start term): non-decreasing in b, enforced against rounding
        self.g_time = np.maximum.accumulate(self.fly_cum + self.hov_cum + out_fly + self.out_stat)
        self.g_energy = np.maximum.accumulate(energy_pct(p, self.fly_cum + out_fly, self.hov_cum + self.out_stat))
        self.out_s = out_fly
        idx = np.where(tour.hover, np.arange(n), -1)
        self.last_hover = np.maximum.accumulate(idx) if n else idx  # last hovering position <= b
        nxt = np.where(tour.hover, np.arange(n), n)
        self.next_hover = np.minimum.accumulate(nxt[::-1])[::-1] if n else nxt  # first >= b
        self.p = p
        self.in_tab: FloatArray | None = None  # cache_runs: fly-in seconds (stations, positions)
        self.in_out: FloatArray = np.zeros(0)  # cache_runs: fly-in seconds to each position from its nearest base

    def in_fly_s(self, dist_m: FloatArray | float) -> FloatArray:
        """Moving seconds from lift-off to the first stop, ``dist_m`` away (vectorised)."""
        d = np.asarray(dist_m, dtype=np.float64)
        if self.paper:
            out: FloatArray = d / self.p.speed_m_s
            return out
        if self.through:
            run: FloatArray = self.climb_s + d / self.p.speed_m_s
            return run
        return self.climb_s + self.model.move_s(d)

    def start_terms(self, station: int, a: int) -> tuple[float, float]:
        p = self.p
        in_s = float(self.in_fly_s(self.dist[station, a]))
        hov_before = self.hov_cum[a] - self.hov_at[a]
        t0 = in_s + self.in_stat_s - self.fly_cum[a] - hov_before
        e0 = energy_pct(p, float(in_s - self.fly_cum[a]), float(self.in_stat_s - hov_before))
        return float(t0), float(e0)

    def cache_runs(self) -> None:
        """Tabulate the fly-in runs from every station to every position once (the multi-sortie split
        asks for them tens of thousands of times; a real model's run time is not cheap)."""
        if self.in_tab is None:
            self.in_tab = np.asarray(self.in_fly_s(self.dist), dtype=np.float64)
            self.in_out = np.asarray(self.in_fly_s(self.out_m), dtype=np.float64)

    def start_terms_cached(self, station: int, a: int) -> tuple[float, float]:
        """:meth:`start_terms` from the table of :meth:`cache_runs`."""
        p = self.p
        assert self.in_tab is not None
        in_s = float(self.in_tab[station, a])
        hov_before = self.hov_cum[a] - self.hov_at[a]
        t0 = in_s + self.in_stat_s - self.fly_cum[a] - hov_before
        e0 = energy_pct(p, float(in_s - self.fly_cum[a]), float(self.in_stat_s - hov_before))
        return float(t0), float(e0)

    def stretch(self, station: int, a: int, b: int) -> Stretch:
        p = self.p
        in_s = float(self.in_fly_s(self.dist[station, a]))
        fly = in_s + self.fly_cum[b] - self.fly_cum[a] + self.out_s[b]
        hov = self.hov_cum[b] - self.hov_cum[a] + self.hov_at[a] + self.in_stat_s + self.out_stat[b]
        return Stretch(
            start=station,
            end=int(self.out_station[b]),
            first=a,
            last=b,
            time_s=float(fly + hov),
            energy_pct=energy_pct(p, float(fly), float(hov)),
        )


def _greedy(
    t: _Tables, start: int, chain: bool, budget_s: float, max_drones: int, free_start: bool = False
) -> list[Stretch] | None:
    """Stretches for budget T, or None when ``max_drones`` do not cover P̂ within it.

    With ``free_start`` each drone takes off from the base nearest to its first cell
    (among the return bases) instead of ``start`` or the previous landing.
    """
    out: list[Stretch] = []
    a = int(t.next_hover[0]) if t.n else 0
    station = start
    battery = t.p.usable_pct
    while a < t.n:
        if len(out) == max_drones:
            return None
        if free_start:
            station = int(t.out_station[a])
        t0, e0 = t.start_terms(station, a)
        b_t = int(np.searchsorted(t.g_time, budget_s - t0, side="right")) - 1
        b_e = int(np.searchsorted(t.g_energy, battery - e0, side="right")) - 1
        b = min(b_t, b_e)
        if b < a:
            return None
        b = int(t.last_hover[b])
        s = t.stretch(station, a, b)
        out.append(s)
        if chain:
            station = s.end
        a = int(t.next_hover[b + 1]) if b + 1 < t.n else t.n
    return out


def _greedy_sorties(
    t: _Tables, start: int, chain: bool, budget_s: float, max_drones: int, free_start: bool, limits: _Limits
) -> list[Stretch] | None:
    """Stretches for budget T when a drone may fly several sorties, or None when the fleet cannot.

    Each drone in turn flies sorties back to back: every sortie as far as the battery (less
    the reserve) goes, a swap after each, until the drone's budget T ends its last sortie
    (or it reaches ``limits.max_sorties``). Its first sortie takes off as in :func:`_greedy`,
    the next ones where the previous one landed (the battery is swapped there).
    """
    out: list[Stretch] = []
    a = int(t.next_hover[0]) if t.n else 0
    station = start
    battery = t.p.usable_pct - limits.spare_pct
    drone = 0
    while a < t.n:
        if drone == max_drones or (limits.batteries and len(out) >= limits.batteries):
            return None
        if free_start:
            station = int(t.out_station[a])
        elapsed, sortie = 0.0, 0
        while a < t.n:
            if sortie:
                elapsed += limits.swap_s
            t0, e0 = t.start_terms_cached(station, a)
            b_t = int(np.searchsorted(t.g_time, budget_s - elapsed - t0, side="right")) - 1
            b_e = int(np.searchsorted(t.g_energy, battery - e0, side="right")) - 1
            b = min(b_t, b_e)
            if b < a:
                if sortie == 0:
                    return None
                break
            b = int(t.last_hover[b])
            if b_e < b_t and b + 1 < t.n:  # the battery ends it and another sortie follows: end it where it pays
                b = _best_end(t, station, a, b, limits.swap_s)
            s = t.stretch(station, a, b)
            sortie += 1
            out.append(Stretch(**{**s.__dict__, "drone": drone, "sortie": sortie}))
            elapsed += s.time_s
            station = s.end
            a = int(t.next_hover[b + 1]) if b + 1 < t.n else t.n
            if b_t <= b_e or sortie == limits.max_sorties or (limits.batteries and len(out) >= limits.batteries):
                break
        drone += 1
        if not chain:
            station = start
    return out


def _best_end(t: _Tables, station: int, a: int, b: int, swap_s: float) -> int:
    """Where a battery-limited sortie from ``a`` (as far as ``b``) covers the most cells per second.

    A sortie that runs until the battery ends deep in the field flies home from there, and the next
    one flies all the way back out: ending earlier, where the tour passes near a base, often covers
    more per second of the campaign. Counted for each possible end: the sortie's time, the next
    sortie's fly-in and a swap; only ends keeping at least half of the sortie's cells are tried.
    """
    ends = np.flatnonzero(t.hover[a : b + 1]) + a
    cells = np.cumsum(t.hover[a : b + 1])[ends - a].astype(np.float64)
    keep = cells >= 0.5 * cells[-1]
    ends, cells = ends[keep], cells[keep]
    t0, _ = t.start_terms_cached(station, a)
    nxt = t.next_hover[np.minimum(ends + 1, t.n - 1)]
    next_in = t.in_out[nxt] + t.in_stat_s
    cost = t0 + t.g_time[ends] + next_in + swap_s
    return int(ends[int(np.argmax(cells / cost))])


@dataclass(frozen=True, kw_only=True)
class _Limits:
    swap_s: float
    max_sorties: int  # 0: no limit
    batteries: int  # 0: no limit
    spare_pct: float = 0.0  # battery each sortie leaves for the schedule: pad legs and waits


def spare_pct(params: PlanParams, *, reach_m: float | None = None, wait_s: float | None = None) -> float:
    """Battery a full sortie keeps for what the fleet schedule adds after planning.

    Sorties planned back to back fill their batteries, so the schedule's additions must
    fit in a margin: the legs to and from the drone's own pads (each at most the pad's
    distance from the base longer, ``schedule/pads.py``) and up to ``wait_s`` of waits at
    stops (None: ``params.wait_room_s``, else :data:`SPARE_WAIT_S`; the schedule never waits
    longer than a sortie has battery for, so with less it delays a take-off instead). ``reach_m`` is how far the
    farthest pad lies from its base (``pad_lattice.pad_reach_m``); None: the rings of the
    hexagonal lattice that hold every drone at one base.
    """
    if reach_m is None:
        reach_m = pad_spacing_m(params.separation_m) * rings_for(params.drones)
    wait = wait_s if wait_s is not None else params.wait_room_s if params.wait_room_s is not None else SPARE_WAIT_S
    return float(energy_pct(params, 2.0 * reach_m / params.speed_m_s, wait))


SPARE_WAIT_S = 10.0


def _span(stretches: list[Stretch], swap_s: float) -> float:
    return Assignment(stretches=tuple(stretches), swap_s=swap_s).makespan_s


def min_drones(t: _Tables, start: int, chain: bool, free_start: bool = False) -> int | None:
    """Drones needed when only the battery limits a sortie (None: some cell is out of range)."""
    got = _greedy(t, start, chain, math.inf, max(1, int(t.hover.sum())), free_start)
    return None if got is None else len(got)


def assign(
    tour: DetouredTour,
    stations: list[Station],
    *,
    start: int,
    returns: list[int],
    chain: bool,
    params: PlanParams,
    cell_m: float,
    drones: int | None = None,
    free_start: bool = False,
) -> Assignment:
    """The binary search on the per-drone time budget (Algorithm 1; Algorithm 2 with ``chain``).

    ``free_start`` lets every drone take off from the return base nearest its stretch
    (the ``ours`` planner); then, as for one base, the greedy split is optimal per budget.
    """
    n_drones = params.drones if drones is None else drones
    t = _Tables(tour, stations, returns, params, cell_m)
    if t.n == 0 or not tour.hover.any():
        return Assignment(stretches=())
    need = min_drones(t, start, chain, free_start)
    if need is None:
        p = params
        in_m = t.dist.min(axis=0)
        single = energy_pct(p, t.in_fly_s(in_m) + t.out_s, t.in_stat_s + t.hov_at + t.out_stat)
        worst = float(single[tour.hover].max())
        where = f" (the farthest cell needs {worst:.0f} % for a bare return trip)" if worst > p.usable_pct else ""
        usable = f"{p.battery_pct:g} % less a {p.reserve_pct:g} % reserve" if p.reserve_pct else f"{p.battery_pct:g} %"
        raise InfeasibleError(
            f"some cells are too far from every base for one battery ({usable}){where}; "
            "use bases nearer to the area or a bigger battery"
        )
    if need > n_drones:
        if params.max_sorties == 1:
            raise InfeasibleError(
                f"covering the area within the battery takes at least {need} drones with this "
                f"planner, {n_drones} given; use --drones {need} (or allow several sorties per drone: "
                "--max-sorties 0)",
                drones_needed=need,
            )
        return _assign_sorties(t, start, chain, n_drones, free_start, params)
    maxtime = float(t.stretch(start, int(t.next_hover[0]), int(t.last_hover[-1])).time_s)
    best = _greedy(t, start, chain, math.inf, n_drones, free_start)
    assert best is not None
    hi = max(s.time_s for s in best)
    lo = _single_cell_bound_s(t, [start, *returns])
    rounds = 0
    while hi - lo > 1e-7 * max(1.0, hi) and rounds < 200:
        rounds += 1
        mid = 0.5 * (lo + hi)
        got = _greedy(t, start, chain, mid, n_drones, free_start)
        if got is None:
            lo = mid
        else:
            best = got
            hi = max(s.time_s for s in got)
    return Assignment(stretches=tuple(best), maxtime_s=maxtime, budget_s=hi, iterations=rounds)


def _assign_sorties(
    t: _Tables, start: int, chain: bool, n_drones: int, free_start: bool, params: PlanParams
) -> Assignment:
    """The binary search on T when one battery per drone does not cover P̂ (several sorties each)."""
    limits = _Limits(
        swap_s=params.swap_s, max_sorties=params.max_sorties, batteries=params.batteries, spare_pct=spare_pct(params)
    )
    t.cache_runs()
    best = _greedy_sorties(t, start, chain, math.inf, n_drones, free_start, limits)
    if best is None:
        if limits.batteries:
            fewest = _greedy_sorties(t, start, chain, math.inf, n_drones, free_start, replace(limits, batteries=0))
            if fewest is not None and len(fewest) > limits.batteries:
                raise InfeasibleError(
                    f"covering the area takes at least {len(fewest)} sorties with this planner, "
                    f"--batteries {limits.batteries} given; bring more batteries or use --batteries {len(fewest)}"
                )
        if not limits.max_sorties:
            raise InfeasibleError(
                f"some cells are too far from every base for one battery once each sortie keeps "
                f"{limits.spare_pct:.1f} % for the legs to its pad and the waits the fleet schedule adds; "
                "use bases nearer to the area or a bigger battery"
            )
        most = f"at most {limits.max_sorties} sorties each" if limits.max_sorties else "any number of sorties"
        raise InfeasibleError(
            f"{n_drones} drones flying {most} do not cover the area with this planner; "
            "raise --max-sorties or --drones, or move the bases nearer",
        )
    hi = _span(best, limits.swap_s)
    lo = _single_cell_bound_s(t, list(range(t.dist.shape[0])))
    rounds = 0
    while hi - lo > 1e-7 * max(1.0, hi) and rounds < 200:
        rounds += 1
        mid = 0.5 * (lo + hi)
        got = _greedy_sorties(t, start, chain, mid, n_drones, free_start, limits)
        if got is None:
            lo = mid
        else:
            span = _span(got, limits.swap_s)
            if span < hi:
                best, hi = got, span
            else:  # the greedy is not monotone in T everywhere; keep the best seen
                hi = min(hi, mid)
    return Assignment(stretches=tuple(best), budget_s=hi, iterations=rounds, swap_s=limits.swap_s)


def _single_cell_bound_s(t: _Tables, bases: list[int]) -> float:
    """A lower bound on any budget: the stretch covering cell p costs at least the trip
    base -> p -> base with its hover (distance fields obey the triangle inequality)."""
    in_m = t.dist[np.unique(bases)].min(axis=0)
    if t.paper:
        trip_s = (in_m + t.out_m) / t.p.speed_m_s + t.hov_at
    else:
        trip_s = t.in_fly_s(in_m) + t.in_stat_s + t.hov_at + t.out_s + t.out_stat
    return float(trip_s[t.hover].max()) * (1.0 - 1e-12)


def tables(
    tour: DetouredTour, stations: list[Station], returns: list[int], params: PlanParams, cell_m: float
) -> _Tables:
    """The prefix tables (exposed for tests and the brute-force check)."""
    return _Tables(tour, stations, returns, params, cell_m)
