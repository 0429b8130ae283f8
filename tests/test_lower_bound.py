"""The makespan lower bound: never above the exact optimum (brute force), tight where it must be."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from uavmission.experiment.lower_bound import (
    default_bases,
    lower_bound_s,
    nearest_base_desc_m,
    pigeonhole_bound_s,
)
from uavmission.field import rect_field
from uavmission.params import PlanParams
from uavmission.solve import solve

XY = tuple[float, float]


def _subset_costs(cells: list[XY], bases: list[XY], speed: float, hover: float) -> list[float]:
    """Exact shortest sortie time for every subset of cells (Held-Karp): base -> cells -> any base."""
    k = len(cells)
    dist = [[math.dist(a, b) for b in cells] for a in cells]
    near = [min(math.dist(c, b) for b in bases) for c in cells]
    inf = math.inf
    dp = [[inf] * k for _ in range(1 << k)]
    for i in range(k):
        dp[1 << i][i] = near[i]
    for mask in range(1, 1 << k):
        for last in range(k):
            d = dp[mask][last]
            if d == inf:
                continue
            for nxt in range(k):
                if not mask >> nxt & 1:
                    m2 = mask | 1 << nxt
                    cand = d + dist[last][nxt]
                    if cand < dp[m2][nxt]:
                        dp[m2][nxt] = cand
    cost = [0.0] * (1 << k)
    for mask in range(1, 1 << k):
        best = min(dp[mask][i] + near[i] for i in range(k) if mask >> i & 1)
        cost[mask] = best / speed + hover * bin(mask).count("1")
    return cost


def exact_makespan(cells: list[XY], bases: list[XY], drones: int, speed: float, hover: float) -> float:
    """Min over all splits of the cells among the drones (and all orders) of the latest landing."""
    cost = _subset_costs(cells, bases, speed, hover)
    full = (1 << len(cells)) - 1
    best = {0: 0.0}  # best[mask]: min makespan covering mask with the drones used so far
    for _ in range(drones):
        nxt: dict[int, float] = {}
        for mask, span in best.items():
            rest = full ^ mask
            sub = rest
            while True:
                m2 = mask | sub
                v = max(span, cost[sub])
                if v < nxt.get(m2, math.inf):
                    nxt[m2] = v
                if sub == 0:
                    break
                sub = (sub - 1) & rest
        best = nxt
    return best[full]


def _cells(m: int, n: int, d: float, holes: frozenset[int]) -> list[XY]:
    return [((i + 0.5) * d, (j + 0.5) * d) for i, j in itertools.product(range(m), range(n)) if i * n + j not in holes]


coord = st.floats(min_value=-120.0, max_value=220.0, allow_nan=False)


@given(
    m=st.integers(1, 3),
    n=st.integers(1, 3),
    d=st.sampled_from([10.0, 50.0, 80.0]),
    holes=st.frozensets(st.integers(0, 8), max_size=3),
    bases=st.lists(st.tuples(coord, coord), min_size=1, max_size=2),
    drones=st.integers(1, 3),
    speed=st.sampled_from([1.0, 5.0, 20.0]),
    hover=st.sampled_from([0.0, 1.0, 7.5]),
)
def test_lower_bound_never_exceeds_brute_force_optimum(
    m: int, n: int, d: float, holes: frozenset[int], bases: list[XY], drones: int, speed: float, hover: float
) -> None:
    """On random tiny grids, bases and fleets, LB <= the exact optimal makespan."""
    cells = _cells(m, n, d, holes)
    lb = lower_bound_s(cells, bases, drones=drones, speed_m_s=speed, hover_s=hover, cell_m=d)
    opt = exact_makespan(cells, bases, drones, speed, hover)
    assert lb <= opt + 1e-9 * max(1.0, opt)


@pytest.mark.parametrize("drones", [1, 2])
@pytest.mark.parametrize("shape", [(2, 2), (3, 2), (3, 3)])
def test_lower_bound_below_optimum_paper_style_base(shape: tuple[int, int], drones: int) -> None:
    """2x2..3x3 cells of 50 m, a base half a cell below the south edge, HT = 1 s: LB <= optimum."""
    m, n = shape
    cells = _cells(m, n, 50.0, frozenset())
    base = [(m * 25.0, -25.0)]
    lb = lower_bound_s(cells, base, drones=drones, speed_m_s=5.0, hover_s=1.0, cell_m=50.0)
    opt = exact_makespan(cells, base, drones, 5.0, 1.0)
    assert 0 < lb <= opt + 1e-9


def test_lower_bound_is_exact_for_one_cell_per_drone() -> None:
    """One cell per drone: out, hover, back is both the bound and the optimum (nearest base counts)."""
    cells = [(0.0, 100.0), (300.0, 0.0)]
    bases = [(0.0, 0.0), (300.0, 60.0)]
    lb = lower_bound_s(cells, bases, drones=2, speed_m_s=5.0, hover_s=2.0, cell_m=50.0)
    assert lb == pytest.approx(2 * 100 / 5 + 2)
    assert lb == pytest.approx(exact_makespan(cells, bases, 2, 5.0, 2.0))


def test_more_drones_never_raise_the_bound() -> None:
    """LB is non-increasing in N and grows with the hover time."""
    cells = _cells(3, 3, 50.0, frozenset())
    lbs = [
        lower_bound_s(cells, [(75.0, -25.0)], drones=k, speed_m_s=5.0, hover_s=1.0, cell_m=50.0) for k in range(1, 6)
    ]
    assert lbs == sorted(lbs, reverse=True) and lbs[0] > lbs[-1]
    slow = lower_bound_s(cells, [(75.0, -25.0)], drones=2, speed_m_s=5.0, hover_s=3.0, cell_m=50.0)
    assert slow > lbs[1]


@pytest.mark.parametrize("algorithm", ["scan", "single", "mbs", "areas"])
@pytest.mark.parametrize("size", [(250.0, 200.0), (300.0, 350.0)])
def test_planner_makespans_respect_the_bound_and_default_bases_match(algorithm: str, size: tuple[float, float]) -> None:
    """Each paper planner's makespan >= LB of its bases, and default_bases() equals plan.bases."""
    fld = rect_field(
        length_m=size[0], width_m=size[1], origin_lat_deg=37.61, origin_lon_deg=126.99, obstacles=2, seed=4
    )
    params = PlanParams(drones=4)
    plan = solve(fld, params, algorithm)
    got = sorted((round(b.x_m, 6), round(b.y_m, 6)) for b in plan.bases)
    mine = default_bases(plan.grid, algorithm)
    assert mine is not None and sorted((round(x, 6), round(y, 6)) for x, y in mine) == got
    centres = plan.grid.centres(plan.grid.free_flats())
    lb = lower_bound_s(
        centres, [(b.x_m, b.y_m) for b in plan.bases], drones=4, speed_m_s=5.0, hover_s=1.0, cell_m=plan.grid.cell_m
    )
    assert 0 < lb <= plan.makespan_s + 1e-6


# tiny fields where the crossing bound is above the pigeonhole one: (m, n, D, holes, bases, N, V, HT)
CROSSING_ACTIVE = [
    (1, 4, 50.0, frozenset({1, 2}), [(-68.9, -93.8)], 1, 20.0, 7.5),
    (2, 4, 10.0, frozenset(), [(27.7, 1.6)], 2, 5.0, 1.0),
    (2, 4, 50.0, frozenset(), [(15.2, -298.9), (6.2, 53.4)], 2, 20.0, 1.0),
    (3, 2, 80.0, frozenset({0, 3}), [(218.2, 34.6)], 2, 20.0, 7.5),
    (2, 4, 80.0, frozenset({7}), [(171.5, 6.1)], 3, 20.0, 7.5),
    (1, 3, 80.0, frozenset(), [(4.9, -200.6), (40.4, -143.7)], 1, 20.0, 30.0),
]


@pytest.mark.parametrize(("m", "n", "d", "holes", "bases", "drones", "speed", "hover"), CROSSING_ACTIVE)
def test_crossing_bound_rises_above_pigeonhole_and_stays_below_optimum(
    m: int, n: int, d: float, holes: frozenset[int], bases: list[XY], drones: int, speed: float, hover: float
) -> None:
    """Where a far drone cannot cover cells all the way out and back, LB rises above LB_1, never above the optimum."""
    cells = _cells(m, n, d, holes)
    lb = lower_bound_s(cells, bases, drones=drones, speed_m_s=speed, hover_s=hover, cell_m=d)
    first = pigeonhole_bound_s(
        nearest_base_desc_m(cells, bases), drones=drones, speed_m_s=speed, hover_s=hover, cell_m=d
    )
    opt = exact_makespan(cells, bases, drones, speed, hover)
    assert first * 1.01 < lb <= opt + 1e-9 * opt


def test_crossing_bound_is_tighter_with_one_base_on_a_paper_field() -> None:
    """12 x 12 cells of 50 m, one base half a cell below the south edge, 8 drones, the paper's model:
    too few cells near the base for every drone to cover on its way, so LB > LB_1; four bases do not raise it."""
    cells = _cells(12, 12, 50.0, frozenset())
    one = [(300.0, -25.0)]
    four = [(300.0, -25.0), (300.0, 625.0), (-25.0, 300.0), (625.0, 300.0)]
    for bases, rises in ((one, True), (four, False)):
        lb = lower_bound_s(cells, bases, drones=8, speed_m_s=5.0, hover_s=1.0, cell_m=50.0)
        first = pigeonhole_bound_s(nearest_base_desc_m(cells, bases), drones=8, speed_m_s=5.0, hover_s=1.0, cell_m=50.0)
        assert lb >= first
        assert (lb > first * 1.005) is rises
