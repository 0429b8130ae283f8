"""The sweep start's territories (planners/territories.py): a base's leftover sortie handed to a neighbour,
and border cells handed over until the bases' drones land about together."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from uavmission.planners.territories import EXTRA_CELLS, balance, rebalance
from uavmission.search import Station

CAP = 10  # cells per sortie of the fake sweep


def _station(name: str, dist: list[float]) -> Station:
    return Station(name=name, x_m=0.0, y_m=0.0, lat_deg=0.0, lon_deg=0.0, access=0, access_m=0.0,
                   dist_m=np.asarray(dist, dtype=np.float64))  # fmt: skip


def _case(own_b: int) -> tuple[list[int], list[int], list[Station]]:
    """Base 0: cells 0..20 (cell c is 1 + c from it, 100 - 2c from base 1: the last ones on the border);
    base 1: ``own_b`` cells after them, 1, 2, ... from it and 200 from base 0."""
    k = 21 + own_b
    d0 = [1.0 + c for c in range(21)] + [200.0] * own_b
    d1 = [100.0 - 2 * c for c in range(21)] + [1.0 + c for c in range(own_b)]
    base_of = [0 if a < b else 1 for a, b in zip(d0, d1, strict=True)]
    return base_of, list(range(k)), [_station("A", d0), _station("B", d1)]


def _sweep(stations: list[Station]) -> Callable[[int, list[int]], list[list[int]]]:
    """A fake sweep: the cells nearest first, CAP to a sortie, each out along every other one and back."""

    def sweep(b: int, cells: list[int]) -> list[list[int]]:
        order = sorted(cells, key=lambda c: (float(stations[b].dist_m[c]), c))
        chunks = [order[i : i + CAP] for i in range(0, len(order), CAP)]
        return [ch[0::2] + ch[1::2][::-1] for ch in chunks]

    return sweep


def test_leftover_goes_to_the_neighbour_with_room() -> None:
    """Base 0's 21 cells fly 10 + 10 + 1, base 1's 12 fly 10 + 2: the border cells (least detour to base 1)
    move there, one sortie fewer in all, every cell once, every sortie starting and ending at its own cells."""
    base_of, flats, stations = _case(12)
    sweep = _sweep(stations)
    per = {0: sweep(0, [c for c in flats if base_of[c] == 0]), 1: sweep(1, [c for c in flats if base_of[c] == 1])}
    assert [len(r) for r in per[0]] == [10, 10, 1] and [len(r) for r in per[1]] == [10, 2]
    got = rebalance(base_of, flats, stations, per, sweep)
    assert got is not None
    assert sum(len(rs) for rs in got.values()) == 4
    assert sorted(c for rs in got.values() for r in rs for c in r) == flats
    moved = {c for r in got[1] for c in r if base_of[c] == 0}
    assert moved == set(range(21 - 1 - EXTRA_CELLS, 21))  # the leftover's and EXTRA_CELLS more, from the border
    assert all(base_of[r[0]] == b and base_of[r[-1]] == b for b, rs in got.items() for r in rs)


def test_no_room_no_change() -> None:
    """When the neighbour's last sortie is full (base 1: 10 + 10 cells), nothing is handed over: None."""
    base_of, flats, stations = _case(20)
    sweep = _sweep(stations)
    per = {0: sweep(0, [c for c in flats if base_of[c] == 0]), 1: sweep(1, [c for c in flats if base_of[c] == 1])}
    assert rebalance(base_of, flats, stations, per, sweep) is None


def _time_s(route: list[int]) -> float:
    """A fake sortie time: 100 s fixed and 10 s per cell."""
    return 100.0 + 10.0 * len(route)


def _landing(rs: list[list[int]]) -> float:
    return sum(_time_s(r) for r in rs)  # one drone per base, no swap time


def test_balance_hands_border_cells_to_the_base_that_lands_earlier() -> None:
    """Base 0's 21 cells fly 10 + 10 + 1 (510 s), base 1's 4 fly one sortie (140 s): border cells move to base
    1, the later base lands earlier, every cell once, the cells moved are the ones nearest the border, and
    every sortie still starts and ends at a cell of its own base."""
    base_of, flats, stations = _case(4)
    sweep = _sweep(stations)
    per = {0: sweep(0, [c for c in flats if base_of[c] == 0]), 1: sweep(1, [c for c in flats if base_of[c] == 1])}
    before = max(_landing(rs) for rs in per.values())
    got = balance(base_of, flats, stations, per, sweep, _time_s, 0.0, {0: 1, 1: 1})
    assert got is not None
    assert max(_landing(rs) for rs in got.values()) < before
    assert sorted(c for rs in got.values() for r in rs for c in r) == flats
    moved = {c for r in got[1] for c in r if base_of[c] == 0}
    kept = {c for r in got[0] for c in r}
    detour = stations[1].dist_m - stations[0].dist_m
    assert moved and max(detour[c] for c in moved) <= min(detour[c] for c in kept)
    assert all(base_of[r[0]] == b and base_of[r[-1]] == b for b, rs in got.items() for r in rs)


def test_balance_leaves_even_bases_alone() -> None:
    """Two bases of 21 cells each land together: nothing to hand over, None."""
    base_of, flats, stations = _case(21)
    sweep = _sweep(stations)
    per = {b: sweep(b, [c for c in flats if base_of[c] == b]) for b in (0, 1)}
    assert _landing(per[0]) == _landing(per[1])
    assert balance(base_of, flats, stations, per, sweep, _time_s, 0.0, {0: 1, 1: 1}) is None
