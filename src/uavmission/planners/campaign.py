"""The local search of ``improve`` for campaigns: several sorties per drone, a battery swap between two.

When one battery per drone does not cover the field, ``ours`` cuts its tour
into battery-sized stretches and chains them onto the drones. Here every
drone gets a *home base* and flies all its sorties from it and back to it
(so sortie k + 1 takes off where sortie k landed), and the search of
:mod:`.improve` runs on the sorties with the objective of the campaign:

* a drone's *load* is the sum of its sorties' times plus ``swap_s`` between
  two of them; the makespan is the largest load (with the sorties back to
  back, as ``plan.chain_sorties`` times them);
* a move between two sorties is taken when it lowers the larger load of the
  two drones (or keeps it and lowers their sum); between two sorties of one
  drone, when it lowers that drone's load. So the sorted vector of loads
  falls lexicographically and the search cannot cycle;
* every sortie stays within the battery less the reserve and the margin the
  fleet schedule needs (``assign.spare_pct``), timed under the plan's flight
  model (the same tables as :mod:`.improve`: its stops, its S-curve runs;
  under a real model with the base legs and detours as the rebuilt
  waypoints fly them, :mod:`.ends`). A move's estimate counts each stop's
  turn as the sortie's average and leaves :data:`TURN_MARGIN_PCT`; a move
  taken is then timed with every turn (:meth:`CampaignSearch._holds`) and
  must leave :data:`EXACT_MARGIN_PCT` (5 x 5 km ArduCopter, seeds 0-2
  uncapped, with :mod:`.ends`: one margin of 0.3 % for both, 33,271-33,476 s;
  0.3 % and 0.1 %, 32,857-32,911 s and 312 sorties; 0.15 % and 0.1 % gave
  32,921-32,941 s but planned the example field's 2-drone campaign on
  SITL's drain with 7 sorties instead of 6, 1,407.6 s instead of 1,184.8 s);
* a sortie's first and last cell are nearest (among the home bases) to its
  drone's home base, so the tables' "nearest base" legs are the legs flown;
  the cells in between may be anywhere (a *transfer* sortie of a drone that
  tours several bases, below, starts nearest one and ends nearest the next,
  and is never emptied);
* whole sorties move between drones of one base (or swap) when that lowers
  the larger load; ruin and recreate starts from a sortie of the drone that
  lands last and may open a new sortie (a new battery) where that is
  cheapest; every :data:`WHOLE_EVERY`-th round it empties the shortest
  sortie of that drone instead (one battery fewer when its cells fit).

The start is a *sweep* (:mod:`.sweep`): each base's cells in order of angle
around it, each sortie as many as fit the battery, shared among the base's
drones longest first (under a real flight model also the ring sweep, far
cells in sorties of their own, kept when it is as good). With fewer drones
than bases, the bases that leave the farthest cell nearest get one each;
when a cell is then out of range, each drone tours a run of neighbouring
bases instead (:mod:`.campaign_tours`).

The sweep fills each sortie to the battery (less :data:`SWEEP_MARGIN_PCT`
under a real model) and adds a
second start whose bases hand a leftover sortie's cells to a neighbour
(:mod:`.territories`: on the 2 x 2 km ArduCopter bench 49 -> 48 sorties).
The search's cells are sorted, so its start and its result do not depend on
the tour ``ours`` handed it.

After the search the sorties are rebuilt into waypoints (the planners' own
fly-in, detours and taut legs) and timed exactly (``plan.route_metrics``); a
sortie whose waypoints need more battery than the tables said (a turn next
to a transit point, which the tables time from the cell centres: within
0.1 % of the battery on the 5 x 5 km bench; before :mod:`.ends` a fly-home
round a zone, 0.75-0.85 %, 21 sorties over on seed 0) gives a cell to a
neighbouring sortie with room, and is
rebuilt again; when no neighbour has room, it pushes the cell into the
neighbour it overfills least, which gives one of its own in turn (at most
:data:`EJECT_CHAIN` times: on the 2 x 2 km bench the repair had given a 48th
sortie's cells to a new 49th battery in four seeds of five, 1.20-1.23 of the
bound, now 1.137-1.144 with 48). When it still opened a battery, a short
descent of cell moves (:data:`SPREAD_WORK`), with what the rebuilt sorties
needed more counted in the battery test, spreads its cells onto other
sorties (5 x 5 km: 33,409 -> 33,981 s with three new sorties before,
33,670 -> 33,675 s now). The result
replaces ``ours``' campaign only when its exact makespan (sorties chained
with the swaps) is smaller and every sortie keeps its battery margin.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from ..assign import spare_pct
from ..flight import turn_rad
from ..pad_lattice import blocked_by, pad_reach_m, pad_spacing_m
from ..plan import DroneRoute, chain_sorties
from ..search import Station
from .base import Context
from .campaign_tours import tour_starts
from .ends import detour_timer, exact_ends
from .improve import EPS, Budget, Problem, Search, _fly, _inside, _rebuild, build_problem, search_routes
from .sweep import Layout, campaign_starts

Starts = Callable[[Problem, list[Station], int, float, int], tuple[Layout, list[list[list[int]]]] | None]

CAMPAIGN_WORK_PER_CELL = 50  # move evaluations of the default budget per cell (79,000 on 2 km) ...
CAMPAIGN_WORK_MAX = 160_000  # ... at most this many (about 10 s on 10,000 cells); the work ends the search ...
CAMPAIGN_CAP_S_PER_CELL = 0.0016  # ... unless a cap of this many CPU seconds per cell, from the search's start, ...
CAMPAIGN_CAP_S = (1.0, 14.0)  # ... within these bounds, comes first (a slow machine)
REPAIR_ROUNDS = 8  # rebuild and repair at most this often
REPAIR_SLACK_PCT = 0.05  # battery a repaired sortie keeps beyond what its waypoints needed over the estimate
TURN_MARGIN_PCT = 0.3  # battery a move's estimate leaves under a real model for the turns it does not time ...
EXACT_MARGIN_PCT = 0.1  # ... and a move's sorties with their turns timed exactly (what the rebuild adds beyond)
SWEEP_MARGIN_PCT = 0.07  # battery the sweep's sorties leave under a real model (its turns a quarter each)
EJECT_CHAIN = 6  # repair: cells pushed into a full neighbour (which gives one in turn) before a new battery
SPREAD_WORK = 4000  # move evaluations after a repair that opened a battery (its cells onto others' room) ...
SPREAD_S = 0.3  # ... for at most this long
WHOLE_EVERY = 4  # every so many rounds of ruin and recreate empty a whole sortie


def campaign_budget(cells: int) -> Budget:
    """The default search budget of a campaign of ``cells`` cells, from now (CPU seconds of this process)."""
    lo, hi = CAMPAIGN_CAP_S
    cap_s = min(hi, max(lo, CAMPAIGN_CAP_S_PER_CELL * cells))
    work = min(CAMPAIGN_WORK_MAX, CAMPAIGN_WORK_PER_CELL * cells)
    return Budget(deadline=time.process_time() + cap_s, work=work, clock=time.process_time)


class CampaignSearch(Search):
    """:class:`.improve.Search` on the sorties of a campaign (the module docstring)."""

    campaign = True

    def __init__(self, prob: Problem, routes: list[list[int]], seed: int, layout: Layout) -> None:
        self.layout = layout
        self.dr = list(layout.drone_of)
        ends = [layout.bases(q) for q in range(len(routes))]
        self.first = [a for a, _ in ends]  # per slot: the base its first cell is nearest to ...
        self.last = [b for _, b in ends]  # ... and its last
        self.transfer = [a != b for a, b in ends]  # a sortie between two bases: never empty
        self.mine = [layout.slots(d) for d in range(len(layout.home))]
        self.load = [0.0] * len(layout.home)
        self.cnt = [0] * len(layout.home)
        self.swap_s = layout.swap_s
        self.excess = [0.0] * len(routes)
        self.turn_memo: dict[int, float] = {}
        self.rounds = 0
        self.extra_pct: dict[int, float] = {}  # per sortie: battery its rebuilt waypoints needed beyond the estimate
        self.limit_pct = prob.usable_pct - (TURN_MARGIN_PCT if prob.turn_s_per_rad else 0.0)
        self.exact = EXACT_MARGIN_PCT >= 0 and bool(prob.turn_s_per_rad) and not math.isinf(prob.usable_pct)
        self.exact_pct = prob.usable_pct - EXACT_MARGIN_PCT
        super().__init__(prob, routes, seed)

    def _fits(self, r: int, fly_s: float, n: int) -> bool:
        """Whether sortie r, changed to ``n`` cells and ``fly_s`` moving seconds, keeps within the battery
        (its stops turning as much as they do now, a margin for the rest)."""
        p = self.p
        if n == 0 or math.isinf(p.usable_pct):
            return True
        still = (p.hover_s + self.excess[r]) * n + p.fixed_stop_s
        extra = self.extra_pct.get(r, 0.0) if self.extra_pct else 0.0  # what its rebuilt waypoints needed more
        return p.flight_drain * fly_s + p.hover_drain * still + extra <= self.limit_pct + 1e-9

    # -- bookkeeping --------------------------------------------------------------------------
    def _refresh(self, r: int) -> None:
        super()._refresh(r)
        if self.p.turn_s_per_rad:  # the stops' turns beyond the quarter turn the tables count, per cell
            route = self.routes[r]
            n = len(route)
            self.excess[r] = self.p.turn_s_per_rad * (self._turns(route) / n - math.pi / 4) if n else 0.0
        d = self.dr[r]
        total, n = 0.0, 0
        for q in self.mine[d]:
            if self.routes[q]:
                total += self.t[q]
                n += 1
        self.load[d] = total + self.swap_s * max(0, n - 1)
        self.cnt[d] = n

    def _turns(self, route: list[int]) -> float:
        """The radians ``route`` turns at its stops (base or cell, cell, cell or base), each turn remembered."""
        p, memo = self.p, self.turn_memo
        assert p.base_xy is not None
        xy, bxy = p.xy_list, p.base_xy
        k = len(p.cells) + 1
        total = 0.0
        last = len(route) - 1
        for t, c in enumerate(route):
            a = route[t - 1] if t else -1
            b = route[t + 1] if t < last else -1
            key = ((a + 1) * k + c) * k + b + 1
            got = memo.get(key)
            if got is None:
                pa = xy[a] if a >= 0 else bxy[c]
                pb = xy[b] if b >= 0 else bxy[c]
                got = memo[key] = turn_rad(*pa, *xy[c], *pb)
            total += got
        return total

    def key(self) -> tuple[float, float]:
        """(makespan, sum of the loads), the stops' turns timed exactly under a real model."""
        if any(tr and not route for tr, route in zip(self.transfer, self.routes, strict=True)):
            return math.inf, math.inf  # a drone would take off where it did not land
        t = self.t
        if self.p.turn_s_per_rad:  # _refresh keeps each sortie's turns: excess * cells = turned_s - t
            t = [self.t[r] + self.excess[r] * len(self.routes[r]) for r in range(len(self.routes))]
        loads = [0.0] * len(self.load)
        for d, slots in enumerate(self.mine):
            busy = [q for q in slots if self.routes[q]]
            loads[d] = math.fsum(t[q] for q in busy) + self.swap_s * max(0, len(busy) - 1)
        return max(loads), math.fsum(loads)

    def _ends_ok(self, r: int, route: list[int]) -> bool:
        if not route:
            return not self.transfer[r]
        base = self.p.base_of
        return base[route[0]] == self.first[r] and base[route[-1]] == self.last[r]

    def _better(self, a: int, b: int) -> tuple[Callable[[float, int, float, int], bool], float]:
        p = self.p
        h, fs, swap = p.hover_s, p.fixed_stop_s, self.swap_s
        da, db = self.dr[a], self.dr[b]
        ta0, tb0 = self.t[a], self.t[b]
        ea, eb = 1 if self.routes[a] else 0, 1 if self.routes[b] else 0
        fits = self._fits
        if da == db:
            load, n0 = self.load[da], self.cnt[da]
            base = load - ta0 - tb0 - swap * max(0, n0 - 1)

            def same(fa: float, na: int, fb: float, nb: int) -> bool:
                ta = fa + h * na + fs if na else 0.0
                tb = fb + h * nb + fs if nb else 0.0
                n = n0 - ea - eb + (1 if na else 0) + (1 if nb else 0)
                if base + ta + tb + (swap * (n - 1) if n > 1 else 0.0) < load - EPS:
                    return fits(a, fa, na) and fits(b, fb, nb)
                return False

            return same, math.inf
        la, lb = self.load[da], self.load[db]
        ca, cb = self.cnt[da], self.cnt[db]
        rest_a = la - ta0 - swap * max(0, ca - 1)
        rest_b = lb - tb0 - swap * max(0, cb - 1)
        old_m = la if la > lb else lb
        old_sum = la + lb - EPS

        def two(fa: float, na: int, fb: float, nb: int) -> bool:
            ta = fa + h * na + fs if na else 0.0
            tb = fb + h * nb + fs if nb else 0.0
            na_ = ca - ea + (1 if na else 0)
            nb_ = cb - eb + (1 if nb else 0)
            new_a = rest_a + ta + (swap * (na_ - 1) if na_ > 1 else 0.0)
            new_b = rest_b + tb + (swap * (nb_ - 1) if nb_ > 1 else 0.0)
            m = new_a if new_a > new_b else new_b
            if m < old_m - EPS or (m <= old_m and new_a + new_b < old_sum):
                return fits(a, fa, na) and fits(b, fb, nb)
            return False

        return two, la - lb

    def _pair_better(self, a: int, fa: float, na: int, b: int, fb: float, nb: int) -> bool:
        return self._better(a, b)[0](fa, na, fb, nb)

    def _apply2(self, a: int, ra: list[int], b: int, rb: list[int], touched: tuple[int, ...]) -> bool:
        p = self.p
        if p.e_out is not None and not self._pair_better(a, _fly(p, ra), len(ra), b, _fly(p, rb), len(rb)):
            return False  # the base legs differ each way (planners/ends.py): a part turned round is timed again
        if self.exact and not (self._holds(a, ra) and self._holds(b, rb)):
            return False
        return super()._apply2(a, ra, b, rb, touched)

    def _apply1(self, r: int, route: list[int], touched: tuple[int, ...]) -> bool:
        if self.exact and not self._holds(r, route):
            return False
        return super()._apply1(r, route, touched)

    def _holds(self, r: int, route: list[int]) -> bool:
        """Whether sortie r may fly ``route``: within the battery with its stops' turns timed exactly, or
        needing no more than it does now."""
        if not route:
            return True
        need = self.needs_pct(r, route)
        return need <= self.exact_pct + 1e-9 or need <= self.needs_pct(r, self.routes[r]) + 1e-9

    # -- ruin and recreate ---------------------------------------------------------------------
    def _critical(self) -> int:
        """A random sortie of the drone that lands last."""
        d = max(range(len(self.load)), key=lambda d: self.load[d])
        busy = [q for q in self.mine[d] if self.routes[q]]
        return busy[self.rng.randrange(len(busy))] if busy else self.mine[d][0]

    def ruin_recreate(self, size: int) -> list[int]:
        """Every :data:`WHOLE_EVERY`-th round, the shortest sortie of the drone that lands last, whole
        (its cells go to other sorties where they fit: one battery fewer); else as :class:`.improve.Search`."""
        self.rounds += 1
        if self.rounds % WHOLE_EVERY:
            return super().ruin_recreate(size)
        d = max(range(len(self.load)), key=lambda d: self.load[d])
        busy = [q for q in self.mine[d] if self.routes[q] and not self.transfer[q]]
        if len(busy) < 2:
            return super().ruin_recreate(size)
        r = min(busy, key=lambda q: (self.t[q], q))
        removed = self.routes[r]
        self.routes[r] = []
        for c in removed:
            self.rid[c] = -1
        self._refresh(r)
        order = removed[:]
        self.rng.shuffle(order)
        for c in order:
            self._insert(c, closed=r)
        return removed

    def _trim(self, touched: set[int], removed: list[int], seen: set[int]) -> None:
        base = self.p.base_of
        for r in touched:
            route, h0, h1 = self.routes[r], self.first[r], self.last[r]
            lo, hi = 0, len(route)
            while lo < hi and base[route[lo]] != h0:
                lo += 1
            while hi > lo and base[route[hi - 1]] != h1:
                hi -= 1
            for c in route[:lo] + route[hi:]:
                seen.add(c)
                removed.append(c)
            self.routes[r] = route[lo:hi]

    def energy_pct(self, route: list[int]) -> float:
        """The battery ``route`` needs, each stop's turn timed from the cell centres."""
        p = self.p
        if not route:
            return 0.0
        still = p.hover_s * len(route) + p.fixed_stop_s
        if p.turn_s_per_rad:  # the turns remembered per stop (the repair asks for many routes alike)
            still += p.turn_s_per_rad * (self._turns(route) - len(route) * math.pi / 4)
        return float(p.flight_drain * _fly(p, route) + p.hover_drain * still)

    def needs_pct(self, r: int, route: list[int]) -> float:
        """:meth:`energy_pct` of ``route`` flown as sortie r, with what the rebuilt waypoints of r needed more."""
        return self.energy_pct(route) + self.extra_pct.get(r, 0.0)

    def repair(self) -> int:
        """Move cells out of sorties whose battery, with the turns timed exactly, is over; the count moved."""
        p, w = self.p, self.p.w
        base = p.base_of
        moved = chained = 0
        pinned: set[int] = set()  # cells pushed into a full sortie: that sortie gives another one
        todo = [r for r, route in enumerate(self.routes) if route and self.needs_pct(r, route) > p.usable_pct]
        for _ in range(len(p.cells)):
            while todo and not (self.routes[todo[0]] and self.needs_pct(todo[0], self.routes[todo[0]]) > p.usable_pct):
                todo.pop(0)
            if not todo:
                break
            r = todo[0]
            route, h0, h1 = self.routes[r], self.first[r], self.last[r]
            n = len(route)
            ranked: list[tuple[float, int]] = []
            for t in range(n):
                if n > 1 and ((t == 0 and base[route[1]] != h0) or (t == n - 1 and base[route[-2]] != h1)):
                    continue
                if (n == 1 and self.transfer[r]) or route[t] in pinned:
                    continue
                prv = route[t - 1] if t > 0 else -1
                nxt = route[t + 1] if t + 1 < n else -1
                ranked.append((-(w[prv][route[t]] + w[route[t]][nxt] - w[prv][nxt]), t))
            if not ranked:
                break
            ranked.sort()
            # first a cell another sortie next to it takes within its battery; else the one that saves most
            t_out, place = ranked[0][1], None
            for _, t in ranked:
                place = self._beside(route[t], r)
                if place is not None:
                    t_out = t
                    break
            if place is None and chained < EJECT_CHAIN:  # no room: into the neighbour it overfills least, which
                for _, t in ranked:  # gives a cell of its own in turn
                    place = self._beside(route[t], r, forced=True)
                    if place is not None:
                        t_out = t
                        chained += 1
                        pinned.add(route[t])
                        break
            c = route.pop(t_out)
            self.rid[c] = -1
            self._refresh(r)
            if place is not None:
                q, at = place
                self.routes[q].insert(at, c)
                self._legs_exact(self.routes[q])
                self._refresh(q)
            else:
                self._insert(c, avoid=r)
                q = self.rid[c]
            if self.needs_pct(q, self.routes[q]) > p.usable_pct:
                todo.append(q)
            moved += 1
        return moved

    def _beside(self, c: int, r: int, forced: bool = False) -> tuple[int, int] | None:
        """Where next to a neighbour of ``c`` in another sortie than r it fits that sortie's battery (with exact
        turns) and grows its drone's load least; None: nowhere. ``forced``: where it overfills that sortie least
        (not a sortie emptied or of one cell)."""
        p, w = self.p, self.p.w
        base = p.base_of
        best: tuple[float, int, int] | None = None
        for v in p.neighbours[c]:
            q = self.rid[v]
            if q < 0 or q == r:
                continue
            route = self.routes[q]
            if forced and len(route) < 2:
                continue
            for at in (self.pos[v], self.pos[v] + 1):
                if (at == 0 and base[c] != self.first[q]) or (at == len(route) and base[c] != self.last[q]):
                    continue
                new = [*route[:at], c, *route[at:]]
                over = self.needs_pct(q, new) - p.usable_pct
                if over > 0 and not forced:
                    continue
                prv = route[at - 1] if at > 0 else -1
                nxt = route[at] if at < len(route) else -1
                grow = w[prv][c] + w[c][nxt] - w[prv][nxt]
                score = max(over, 0.0) if forced else grow
                if best is None or score < best[0]:
                    best = (score, q, at)
        return None if best is None else (best[1], best[2])

    def _insert(self, c: int, avoid: int = -1, closed: int = -1) -> None:
        """Put ``c`` where the load grows least without making its drone the latest (else where it
        ends soonest); a sortie of its own (a new battery) is one of the places. With ``avoid``
        (a sortie being repaired), not there, and only where the battery holds with exact turns; with
        ``closed`` (a sortie emptied whole), not there while other sorties can take it."""
        p, w = self.p, self.p.w
        span = max(self.load)
        base = p.base_of
        total = sum(self.cnt)
        places: set[tuple[int, int]] = set()
        for v in p.neighbours[c]:
            r = self.rid[v]
            if r >= 0:
                places.add((r, self.pos[v]))
                places.add((r, self.pos[v] + 1))
        if avoid >= 0:  # repairing: also anywhere in a sortie with room for a cell
            room = p.flight_drain * float(p.leg_s(p.ctx.grid.cell_m)) + p.hover_drain * p.hover_s
            for r, route in enumerate(self.routes):
                if route and r != avoid and self.needs_pct(r, route) < p.usable_pct - room:
                    places.update((r, t) for t in range(len(route) + 1))
        batteries_left = not self.layout.batteries or total < self.layout.batteries
        for slots in self.mine:
            if not batteries_left:
                break
            empty = [q for q in slots if not self.routes[q] and self.first[q] == self.last[q] == base[c]]
            if empty:
                places.add((empty[0], 0))
        best: tuple[tuple[int, float], int, int] | None = None
        for r, t in sorted(places):
            route = self.routes[r]
            n = len(route)
            if r == avoid or (t == 0 and base[c] != self.first[r]) or (t == n and base[c] != self.last[r]):
                continue  # c would be the sortie's first or last cell, away from its base
            prv = route[t - 1] if t > 0 else -1
            nxt = route[t] if t < n else -1
            d_fly = w[prv][c] + w[c][nxt] - w[prv][nxt] + (p.fixed_fly_s if n == 0 else 0.0)
            f = self.fly[r] + d_fly
            grow = p.time_s(f, n + 1) - self.t[r] + (self.swap_s if n == 0 and self.cnt[self.dr[r]] else 0.0)
            new_load = self.load[self.dr[r]] + grow
            fits = new_load <= span + EPS
            score = (0 if fits else 1, grow if fits else new_load)
            if (avoid >= 0 and n == 0) or r == closed:
                score = (2, new_load)  # repairing or emptying: a new battery only if no sortie has room
            if not self._fits(r, f, n + 1) or (
                (avoid >= 0 or self.exact)
                and self.needs_pct(r, [*route[:t], c, *route[t:]]) > (p.usable_pct if avoid >= 0 else self.exact_pct)
            ):
                score = (3, new_load)
            if best is None or score < best[0]:
                best = (score, r, t)
        if best is None:  # no neighbour's sortie may take it at its ends, and no slot is free: anywhere inside
            for r, route in enumerate(self.routes):
                if len(route) >= 2:
                    best = ((3, 0.0), r, 1)
                    break
        assert best is not None
        _, r, t = best
        self.routes[r].insert(t, c)
        self._legs_exact(self.routes[r])
        self._refresh(r)

    # -- whole sorties between drones ------------------------------------------------------------
    def balance(self) -> None:
        """Move or swap whole sorties between drones of one base while that lowers the larger load."""
        for _ in range(4 * len(self.routes)):
            if not self._balance_once():
                return

    def _balance_once(self) -> bool:
        d = max(range(len(self.load)), key=lambda d: self.load[d])
        ld, swap = self.load[d], self.swap_s
        mine = [q for q in self.mine[d] if self.routes[q] and not self.transfer[q]]
        for e in sorted(range(len(self.load)), key=lambda e: self.load[e]):
            if e == d:
                continue
            le = self.load[e]
            for r in sorted(mine, key=lambda r: -self.t[r]):
                tr, at = self.t[r], self.first[r]
                same = [q for q in self.mine[e] if self.first[q] == self.last[q] == at]
                empty = [q for q in same if not self.routes[q]]
                if empty:  # move r to e
                    new_d = ld - tr - (swap if self.cnt[d] > 1 else 0.0)
                    new_e = le + tr + (swap if self.cnt[e] else 0.0)
                    if max(new_d, new_e) < ld - EPS:
                        self._move(r, empty[0])
                        return True
                for q in same:  # swap r and a shorter sortie q of e from the same base
                    if self.routes[q] and self.t[q] < tr - EPS and le - self.t[q] + tr < ld - EPS:
                        self.routes[r], self.routes[q] = self.routes[q], self.routes[r]
                        self._refresh(r)
                        self._refresh(q)
                        return True
        return False

    def _move(self, r: int, q: int) -> None:
        self.routes[q], self.routes[r] = self.routes[r], []
        self._refresh(r)
        self._refresh(q)

    def descend(self, budget: Budget, cells: list[int] | None = None, final_pass: bool = True) -> bool:
        self.balance()
        done = super().descend(budget, cells, final_pass)
        self.balance()
        return done


def _memo(leg_s: Callable[[Any], Any]) -> Callable[[Any], Any]:
    """``leg_s`` remembering the seconds of each length it was asked for alone (legs between cell centres take
    few lengths; a sparse table asks for far legs one at a time, and a real model's run is not cheap)."""
    seen: dict[float, float] = {}

    def leg(length_m: Any) -> Any:
        if isinstance(length_m, float):
            got = seen.get(length_m)
            if got is None:
                got = seen[length_m] = float(leg_s(length_m))
            return got
        return leg_s(length_m)

    return leg


def _home_stations(stations: list[Station], cells: list[int], drones: int) -> list[Station]:
    """The stations nearest to some cell (a base no cell is nearest to gets no drones); with fewer drones
    than that, the ``drones`` of them that leave the farthest cell nearest (a drone per base)."""
    dist = np.stack([s.dist_m[cells] for s in stations])
    used = sorted(set(dist.argmin(axis=0).tolist()))
    if len(used) > drones:
        used = list(min(itertools.combinations(used, drones), key=lambda ks: float(dist[list(ks)].min(axis=0).max())))
    return [stations[k] for k in used]


def campaign_spare_pct(ctx: Context, homes: list[Station], users: int) -> float:
    """The battery a campaign's sortie leaves for the fleet schedule (``assign.spare_pct``): the legs to
    the farthest pad any of ``homes`` gets when at most ``users`` drones share one, and no waits (unless
    ``params.wait_room_s`` asks for room for some: ``--wait-room-s``).

    The schedule lays a base's pads as ``pad_lattice.pad_spots`` does here. No waits: a campaign's sorties
    are full by design, and where one has no battery left for a wait the schedule delays its take-off
    instead (5 x 5 km ArduCopter, seed 0 uncapped: spare 1.42 % -> 0.33 %, 312 -> 304 sorties, 32,857 ->
    32,390 s; the schedule added 25 s, now 68 s).
    """
    p = ctx.params
    spacing = pad_spacing_m(p.separation_m)
    blocked = blocked_by(ctx.nofly)
    reach = max(pad_reach_m(h.x_m, h.y_m, users, spacing, blocked) for h in homes)
    return spare_pct(p, reach_m=reach, wait_s=p.wait_room_s or 0.0)


def improve_campaign(
    ctx: Context,
    stations: list[Station],
    block: Any,
    drones: list[DroneRoute],
    *,
    budget: Budget,
    seed: int = 0,
) -> tuple[list[DroneRoute], dict[str, object]] | None:
    """A campaign better than ``drones`` (several sorties per drone) by the search; None: none found."""
    g, params = ctx.grid, ctx.params
    cells = sorted(g.flat(*c) for d in drones for c in d.cells)  # whatever tour they came from
    if not cells or len(set(cells)) != len(cells):
        return None
    used = _home_stations(stations, cells, len(stations))
    choices: list[tuple[list[Station], Starts]] = [(_home_stations(stations, cells, params.drones), campaign_starts)]
    if len(used) > params.drones:  # some cell may be out of range from one home base per drone: tour the bases
        choices.append((used, tour_starts))
    for homes, starts_of in choices:
        prob = build_problem(ctx, homes, block, cells, detour_s=detour_timer(ctx, block))
        if prob is None:
            return None
        exact_ends(ctx, prob, homes, block)
        prob.leg_s = _memo(prob.leg_s)
        margin = SWEEP_MARGIN_PCT if prob.turn_s_per_rad else 0.0  # the sweep fills sorties to the search's limit
        # each home base gets a drone first (sweep.campaign_starts), so at most drones - homes + 1 share one
        users = params.drones if starts_of is tour_starts else max(1, params.drones - len(homes) + 1)
        while True:
            usable = params.usable_pct - campaign_spare_pct(ctx, homes, users)
            prob.usable_pct = usable
            got = starts_of(
                replace(prob, usable_pct=usable - margin), homes, params.drones, params.swap_s, params.max_sorties
            )
            if got is None or _sharing(got[0]) <= users:
                break
            users = params.drones  # more share a base than counted: room for the pads of all
        if got is not None:
            break
    else:
        return None
    layout, starts = got
    layout = replace(layout, batteries=params.batteries)
    if params.batteries and any(sum(1 for r in s if r) > params.batteries for s in starts):
        return None
    before = max(d.land_s for d in chain_sorties(drones, params.swap_s))
    prob.bound_s = 0.0  # the campaign bound is the experiment's; the search runs to its budget

    def make(pr: Problem, routes: list[list[int]], sd: int) -> Search:
        return CampaignSearch(pr, routes, sd, layout)

    best, best_key, tried, rounds, work = search_routes(prob, starts, budget, seed, make)
    final = CampaignSearch(prob, best, seed, layout)
    built: dict[tuple[int, ...], DroneRoute] = {}
    repaired = 0
    for _ in range(REPAIR_ROUNDS):  # within the battery as the rebuilt waypoints fly (corners the tables miss)
        busy = sum(1 for r in final.routes if r)
        repaired += final.repair()
        if sum(1 for r in final.routes if r) > busy:  # the repair opened a battery: the moves may spread its cells
            spread = Budget(deadline=budget.clock() + SPREAD_S, work=final.work + SPREAD_WORK, clock=budget.clock)
            Search.descend(final, spread, final_pass=False)  # cell moves only: the learnt extras stay with their routes
            repaired += final.repair()
        routes = final.snapshot()
        todo = [r for r in routes if r and tuple(r) not in built]
        built.update(zip((tuple(r) for r in todo), _rebuild(ctx, prob, homes, block, todo), strict=True))
        over = {
            q: built[tuple(r)].metrics.energy_pct - final.energy_pct(r)
            for q, r in enumerate(routes)
            if r and built[tuple(r)].metrics.energy_pct > usable + 1e-6
        }
        if not over:
            break
        for q, gap in over.items():  # what the estimate missed, at least what it missed before
            final.extra_pct[q] = max(final.extra_pct.get(q, 0.0), gap + REPAIR_SLACK_PCT)
    new = chain_sorties(_number(routes, built, layout), params.swap_s)
    after = max(d.land_s for d in new)
    notes: dict[str, object] = {
        "before_s": round(before, 3),
        "after_s": round(after, 3),
        "estimate_s": round(best_key[0], 3),
        "starts_s": tried,
        "rounds": rounds,
        "evaluations": work,
        "sorties": len(new),
        "repaired_cells": repaired,
    }
    if after >= before - 1e-6 or any(d.metrics.energy_pct > usable + 1e-6 for d in new):
        return None
    if not all(_inside(g, d) for d in new):
        return None
    return new, notes


def _sharing(layout: Layout) -> int:
    """The most drones that take off from or land at one base in ``layout``."""
    users: dict[int, set[int]] = {}
    for slot, drone in enumerate(layout.drone_of):
        for b in layout.bases(slot):
            users.setdefault(b, set()).add(drone)
    return max((len(u) for u in users.values()), default=1)


def _number(routes: list[list[int]], built: dict[tuple[int, ...], DroneRoute], layout: Layout) -> list[DroneRoute]:
    """The built sorties numbered by drone (those that fly, in order) and sortie."""
    out: list[DroneRoute] = []
    number = 0
    for d in range(len(layout.home)):
        busy = [routes[q] for q in layout.slots(d) if routes[q]]
        if not busy:
            continue
        number += 1
        out += [replace(built[tuple(r)], drone=number, sortie=k + 1, sorties=len(busy)) for k, r in enumerate(busy)]
    return out
