"""The route bound: never above the exact optimum (brute force), never below lb_s, its DP an upper bound on
every real walk's prize."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from test_lower_bound import _cells, exact_makespan
from uavmission.experiment.lower_bound import lower_bound_s
from uavmission.experiment.route_bound import best_by_budget, best_walks, legs, predecessors, route_bound, walk_dp

XY = tuple[float, float]


def _cases() -> list[tuple[int, int, float, frozenset[int], list[XY], int, float, float]]:
    """Tiny fields (2x3..3x4 cells), one or two bases, 1-3 drones, several flight models; seeded."""
    rng = np.random.default_rng(11)
    out = []
    for m, n in [(2, 3), (3, 2), (3, 3), (2, 4), (3, 4)]:
        for _ in range(4):
            d = float(rng.choice([10.0, 50.0, 80.0]))
            holes = frozenset(int(h) for h in rng.choice(m * n, size=int(rng.integers(0, 3)), replace=False))
            nb = int(rng.integers(1, 3))
            bases = [(float(x), float(y)) for x, y in rng.uniform(-1.5 * d, (max(m, n) + 1) * d, size=(nb, 2))]
            cells = m * n - len(holes)
            drones = int(rng.integers(1, 3 if cells > 9 else 4))
            out.append(
                (m, n, d, holes, bases, drones, float(rng.choice([1.0, 5.0, 20.0])), float(rng.choice([0.0, 1.0, 7.5])))
            )
    # paper style: 50 m cells, the base half a cell below the south edge, 5 m/s, 1 s hover
    for m, n, drones in [(3, 3, 1), (3, 3, 2), (3, 4, 2), (2, 4, 1)]:
        out.append((m, n, 50.0, frozenset(), [(m * 25.0, -25.0)], drones, 5.0, 1.0))
    return out


CASES = _cases()


def _bound(cells: list[XY], bases: list[XY], drones: int, speed: float, hover: float, d: float) -> tuple[float, float]:
    lb = lower_bound_s(cells, bases, drones=drones, speed_m_s=speed, hover_s=hover, cell_m=d)
    rb = route_bound(cells, bases, drones=drones, speed_m_s=speed, hover_s=hover, cell_m=d, step_s=0.25)
    return lb, rb.bound_s


@pytest.mark.parametrize(("m", "n", "d", "holes", "bases", "drones", "speed", "hover"), CASES)
def test_route_bound_between_lb_and_brute_force_optimum(
    m: int, n: int, d: float, holes: frozenset[int], bases: list[XY], drones: int, speed: float, hover: float
) -> None:
    """lb_s <= the route bound <= the exact optimal makespan (every split of the cells, every order)."""
    cells = _cells(m, n, d, holes)
    lb, rb = _bound(cells, bases, drones, speed, hover, d)
    opt = exact_makespan(cells, bases, drones, speed, hover)
    assert lb <= rb <= opt + 1e-9 * max(1.0, opt)


def test_route_bound_rises_above_lb_on_paper_style_fields() -> None:
    """With one base below the field and the paper's model, walks must move sideways to collect cells:
    the route bound is above lb_s on most of the paper-style cases (and below the optimum, above)."""
    paper = [c for c in CASES if c[2] == 50.0 and c[6] == 5.0 and c[7] == 1.0 and len(c[4]) == 1]
    rose = 0
    for m, n, d, holes, bases, drones, speed, hover in paper:
        lb, rb = _bound(_cells(m, n, d, holes), bases, drones, speed, hover, d)
        rose += rb > lb * 1.001
    assert rose >= len(paper) // 2


def _walk_buckets(lg_weight: np.ndarray, end: np.ndarray, k: int, walk: tuple[int, ...]) -> int:
    legs_in = int(lg_weight[k, walk[0]]) + sum(int(lg_weight[a, b]) for a, b in itertools.pairwise(walk))
    return legs_in + int(end[walk[-1]])


@pytest.mark.parametrize("two_cycles", [True, False])
@pytest.mark.parametrize("near_cells", [1.0, 1.5, 10.0])
def test_walk_dp_collects_at_least_every_real_walk(two_cycles: bool, near_cells: float) -> None:
    """On 7 cells with random prices, the DP's most collected by budget is >= the prize of every walk
    without repeats (all orders of all subsets) whose true time fits the budget, and each walk it returns
    collects what it says in the buckets it says."""
    rng = np.random.default_rng(3)
    cells = np.array(_cells(3, 3, 50.0, frozenset({2, 6})))
    bases = [(75.0, -25.0)]
    speed, hover = 5.0, 1.0
    k = len(cells)
    pi = rng.random(k)
    lg = legs(cells, bases, speed_m_s=speed, hover_s=hover, step_s=0.5)
    horizon = 200
    lab = walk_dp(pi, lg, predecessors(lg, near_cells * 50.0, far=True), horizon, two_cycles=two_cycles)
    best = best_by_budget(lab, lg, horizon)
    r = [min(math.dist(c, b) for b in bases) for c in cells]
    for size in range(1, 6):
        for walk in itertools.permutations(range(k), size):
            length = r[walk[0]] + r[walk[-1]] + sum(math.dist(cells[a], cells[b]) for a, b in itertools.pairwise(walk))
            t = length / speed + hover * size
            c = math.floor(t / lg.step_s + 1e-9)
            if c <= horizon:
                assert best[c] >= float(pi[list(walk)].sum()) - 1e-9
    for value, walk, buckets in best_walks(lab, lg, horizon, 5):
        assert value == pytest.approx(float(pi[walk].sum()))
        assert buckets == _walk_buckets(lg.weight, lg.end, k, tuple(walk))
        if two_cycles and near_cells > 5:
            assert all(walk[i] != walk[i + 2] for i in range(len(walk) - 2))


def test_two_cycle_elimination_tightens_and_near_split_relaxes() -> None:
    """Forbidding i -> j -> i lowers the most collected; forbidding it on near legs only lies in between."""
    rng = np.random.default_rng(5)
    cells = np.array(_cells(4, 4, 50.0, frozenset()))
    lg = legs(cells, [(100.0, -25.0)], speed_m_s=5.0, hover_s=1.0, step_s=0.5)
    pi = rng.random(len(cells))
    horizon = 300

    def most(near_cells: float, two: bool) -> float:
        lab = walk_dp(pi, lg, predecessors(lg, near_cells * 50.0, far=True), horizon, two_cycles=two)
        return float(best_by_budget(lab, lg, horizon)[-1])

    full, split, none = most(10.0, True), most(1.5, True), most(1.5, False)
    assert full <= split <= none
    assert full < none
