"""Campaign starts when drones are fewer than the bases they need: each drone tours several bases.

With fewer drones than bases, giving each drone one home base leaves some
cell out of range when only a base near it reaches it within a battery. Here
a drone instead flies the sorties of a run of neighbouring bases (in order of
angle around the field): all its sorties from the first base (taking off and
landing there), then a *transfer* sortie that takes off there and lands at
the next base, that base's sorties, and so on. A transfer starts as two
neighbouring cells on the border of the two bases' territories (the pair
whose legs from the one base and to the other are shortest), taken out of the
sweep's sorties; the search (:mod:`.campaign`) grows it like any other
sortie but never empties it, since the drone must get to the next base.

The bases are cut into as many runs as there are drones, the cut (and where
around the circle it starts) that leaves the most work on one drone least.
"""

from __future__ import annotations

import itertools
import math

from ..search import Station
from .improve import Problem
from .sweep import SPARE_SLOTS, Layout, _time, sweep_sorties


def _runs(order: list[int], work: dict[int, float], drones: int) -> list[list[int]]:
    """``order`` (bases around a circle) cut into ``drones`` runs of neighbours, the most work on one run least."""
    n = len(order)
    best: tuple[float, list[list[int]]] | None = None
    for rot in range(n):
        ring = order[rot:] + order[:rot]
        for cuts in itertools.combinations(range(1, n), drones - 1):
            bounds = (0, *cuts, n)
            runs = [ring[a:b] for a, b in itertools.pairwise(bounds)]
            most = max(sum(work[b] for b in run) for run in runs)
            if best is None or most < best[0] - 1e-9:
                best = (most, runs)
    assert best is not None
    return best[1]


def _transfer(p: Problem, a: int, b: int, taken: set[int]) -> list[int] | None:
    """Two neighbouring cells, the first nearest base a, the second nearest base b, whose sortie from a to b
    is shortest and fits the battery; None: no such pair."""
    best: tuple[float, int, int] | None = None
    w, base = p.w, p.base_of
    for c in range(len(p.cells)):
        if base[c] != a or c in taken:
            continue
        for v in p.neighbours[c]:
            if base[v] != b or v in taken:
                continue
            fly = w[-1][c] + w[c][v] + w[v][-1] + p.fixed_fly_s
            if p.energy_ok(fly, 2) and (best is None or fly < best[0]):
                best = (fly, c, v)
    return None if best is None else [best[1], best[2]]


def tour_starts(
    p: Problem, stations: list[Station], drones: int, swap_s: float, max_sorties: int
) -> tuple[Layout, list[list[list[int]]]] | None:
    """One start (the module docstring) and its layout; None when a base's sweep does not fit the battery, two
    bases of a run have no neighbouring cells for a transfer, or a drone would fly more than ``max_sorties``."""
    used = sorted(set(p.base_of))
    per: dict[int, list[list[int]]] = {}
    for b in used:
        got = sweep_sorties(p, stations[b], [c for c in range(len(p.cells)) if p.base_of[c] == b], False)
        if got is None:
            return None
        per[b] = got
    cx, cy = float(p.xy[:, 0].mean()), float(p.xy[:, 1].mean())
    order = sorted(used, key=lambda b: math.atan2(stations[b].y_m - cy, stations[b].x_m - cx))
    work = {b: sum(_time(p, r) + swap_s for r in rs) for b, rs in per.items()}
    runs = _runs(order, work, min(drones, len(order)))
    taken: set[int] = set()
    transfers: dict[tuple[int, int], list[int]] = {}
    for run in runs:
        for a, b in itertools.pairwise(run):
            pair = _transfer(p, a, b, taken)
            if pair is None:
                return None
            transfers[a, b] = pair
            taken.update(pair)
    drone_of: list[int] = []
    ends: list[tuple[int, int]] = []
    start: list[list[int]] = []
    spare = 0 if max_sorties else SPARE_SLOTS  # a sortie limit: no empty slots to open new batteries in
    for d, run in enumerate(runs):
        flown = 0
        for k, b in enumerate(run):
            mine = [s for s in ([c for c in r if c not in taken] for r in per[b]) if s]
            flown += len(mine) + (1 if k + 1 < len(run) else 0)
            start += mine + [[] for _ in range(spare)]
            ends += [(b, b)] * (len(mine) + spare)
            if k + 1 < len(run):
                start.append(transfers[b, run[k + 1]])
                ends.append((b, run[k + 1]))
        if max_sorties and flown > max_sorties:
            return None
        drone_of += [d] * (len(start) - len(drone_of))
    home = tuple(run[0] for run in runs)
    return Layout(drone_of=tuple(drone_of), home=home, swap_s=swap_s, ends=tuple(ends)), [start]
