"""The campaign lower bound (experiment/campaign_bound.py): never above an optimum, never above a plan."""

from __future__ import annotations

import itertools
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmission.experiment.campaign_bound import campaign_lower_bound_s, min_sorties
from uavmission.field import rect_field
from uavmission.params import PlanParams
from uavmission.schedule import schedule
from uavmission.solve import solve

D = 50.0


def _relaxed_optimum_s(cells: list[tuple[float, float]], bases: list[tuple[float, float]], p: PlanParams) -> float:
    """Brute force over every order of the cells, every cut into sorties and every split between the drones.

    Each sortie flies straight lines from the base nearest its first cell to the base nearest its
    last (no chaining of bases between a drone's sorties: that only relaxes the problem, so the
    optimum found is at most the true one).
    """
    v, ht = p.speed_m_s, p.hover_s

    def near(c: tuple[float, float]) -> float:
        return min(math.dist(c, b) for b in bases)

    best = math.inf
    k = len(cells)
    for order in itertools.permutations(range(k)):
        pts = [cells[i] for i in order]
        legs = [math.dist(a, b) for a, b in itertools.pairwise(pts)]
        for cuts in itertools.product((False, True), repeat=k - 1):
            sorties: list[float] = []
            start = 0
            ok = True
            for e in [*(i + 1 for i, c in enumerate(cuts) if c), k]:
                dist = near(pts[start]) + sum(legs[start : e - 1]) + near(pts[e - 1])
                t = dist / v + (e - start) * ht
                energy = p.flight_drain_pct_s * dist / v + p.hover_drain_pct_s * (e - start) * ht
                if energy > p.usable_pct + 1e-9:
                    ok = False
                    break
                sorties.append(t)
                start = e
            if not ok:
                continue
            for split in range(len(sorties) + 1) if p.drones == 2 else (len(sorties),):
                spans = [sorties[:split], sorties[split:]] if p.drones == 2 else [sorties]
                span = max(sum(s) + max(0, len(s) - 1) * p.swap_s for s in spans if s)
                best = min(best, span)
    return best


@given(
    cells=st.lists(st.tuples(st.integers(0, 3), st.integers(0, 2)), min_size=2, max_size=5, unique=True),
    drones=st.sampled_from([1, 2]),
    battery=st.sampled_from([8.0, 12.0, 20.0, 40.0]),
    swap_s=st.sampled_from([0.0, 30.0, 120.0]),
    base_x=st.floats(-60.0, 200.0),
)
def test_bound_never_exceeds_the_brute_force_optimum_on_tiny_fields(
    cells: list[tuple[int, int]], drones: int, battery: float, swap_s: float, base_x: float
) -> None:
    """On up to 5 cells, 1-2 drones and small batteries (several sorties), the bound is at most the optimum."""
    p = PlanParams(drones=drones, battery_pct=battery, swap_s=swap_s, max_sorties=0)
    xy = [(D * (i + 0.5), D * (j + 0.5)) for i, j in cells]
    bases = [(base_x, -D / 2)]
    opt = _relaxed_optimum_s(xy, bases, p)
    lb = campaign_lower_bound_s(xy, bases, p, cell_m=D)
    if math.isinf(opt):
        return  # no plan: any bound holds
    assert lb <= opt + 1e-6


def test_bound_counts_the_swaps_a_small_battery_forces() -> None:
    """Halving the battery forces more sorties: the bound grows by at least the extra swaps' share."""
    xy = [(D * (i + 0.5), D * (j + 0.5)) for i in range(10) for j in range(10)]
    bases = [(250.0, -25.0)]
    big = PlanParams(drones=2, battery_pct=100.0, swap_s=120.0, max_sorties=0)
    small = PlanParams(drones=2, battery_pct=35.0, swap_s=120.0, max_sorties=0)
    r = np.sort([min(math.dist(c, b) for b in bases) for c in xy])[::-1]
    s_big = min_sorties(np.asarray(r), float(r[-1]), big, D)
    s_small = min_sorties(np.asarray(r), float(r[-1]), small, D)
    assert s_big is not None and s_small is not None and s_small > s_big
    lb_big = campaign_lower_bound_s(xy, bases, big, cell_m=D)
    lb_small = campaign_lower_bound_s(xy, bases, small, cell_m=D)
    assert lb_small >= lb_big + (s_small - max(s_big, 2)) * 120.0 / 2 - 1e-6


@given(size=st.sampled_from([400.0, 600.0]), drones=st.integers(1, 3), battery=st.sampled_from([40.0, 60.0]),
       model=st.sampled_from(["paper", "ardupilot"]))  # fmt: skip
def test_bound_is_below_every_planned_campaign(size: float, drones: int, battery: float, model: str) -> None:
    """The bound (bases and pads as take-off points) is at most the makespan of every multi-sortie plan."""
    f = rect_field(length_m=size, width_m=size, origin_lat_deg=52.0, origin_lon_deg=5.0, obstacles=0, cell_m=D)
    reserve = 0.0 if model == "paper" else 10.0
    p = PlanParams(drones=drones, battery_pct=battery, max_sorties=0, flight_model=model, reserve_pct=reserve)
    plan = schedule(solve(f, p, "ours"))
    g = plan.grid
    points = [(b.x_m, b.y_m) for b in plan.bases] + [(d.launch.x_m, d.launch.y_m) for d in plan.drones]
    lb = campaign_lower_bound_s(g.centres(g.free_flats()), points, p, cell_m=g.cell_m)
    assert 0 < lb <= plan.makespan_s + 1e-6


@settings(max_examples=80)
@given(
    cells=st.lists(st.tuples(st.integers(0, 4), st.integers(0, 3)), min_size=3, max_size=5, unique=True),
    drones=st.sampled_from([1, 2]),
    battery=st.sampled_from([6.0, 9.0, 14.0, 25.0]),
    swap_s=st.sampled_from([0.0, 60.0]),
    bases_x=st.lists(st.floats(-60.0, 260.0), min_size=1, max_size=2),
)
def test_tightened_terms_stay_below_the_brute_force_optimum(
    cells: list[tuple[int, int]], drones: int, battery: float, swap_s: float, bases_x: list[float]
) -> None:
    """With batteries small enough for one to four cells a sortie and one or two bases (the regime where the
    packing's farthest cells and the sorties' nearest ends decide the bound), the bound is at most the optimum."""
    p = PlanParams(drones=drones, battery_pct=battery, swap_s=swap_s, max_sorties=0)
    xy = [(D * (i + 0.5), D * (j + 0.5)) for i, j in cells]
    bases = [(x, -D / 2) for x in bases_x]
    opt = _relaxed_optimum_s(xy, bases, p)
    if math.isinf(opt):
        return
    assert campaign_lower_bound_s(xy, bases, p, cell_m=D) <= opt + 1e-6


def _previous_bound_s(xy: list[tuple[float, float]], bases: list[tuple[float, float]], p: PlanParams) -> float:
    """The paper-model bound as it was before the packing's R and the nearest ends' Q_S (2 S r_min)."""
    r = np.sort([min(math.dist(c, b) for b in bases) for c in xy])[::-1]
    k, n, v, ht = r.size, p.drones, p.speed_m_s, p.hover_s
    j = np.arange(1, k + 1)
    pigeon = float(np.max((ht + D / v) * (-(-j // n)) + (2.0 * r - D) / v))
    s_min = min_sorties(r, float(r[-1]), p, D)
    assert s_min is not None
    sel_v = p.flight_drain_pct_s / v
    spread = sel_v * D + p.hover_drain_pct_s * ht
    c_cap = max(1, min(math.floor((p.usable_pct - sel_v * (2 * r[-1] - D)) / spread + 1e-9), k))
    s = np.arange(s_min, k + 1, dtype=np.float64)
    work = k * ht + np.maximum(2.0 * float(r[::c_cap].sum()), (k - s) * D + 2.0 * s * r[-1]) / v
    return max(pigeon, float(np.min(work + np.maximum(0.0, s - n) * p.swap_s)) / n)


def test_bound_is_never_below_the_previous_one_and_above_it_on_a_campaign() -> None:
    """On 10 x 10 cells from one or two bases with batteries forcing 2-20 sorties, the bound is at least the
    previous formula's, and strictly above it on the small batteries (the terms do something)."""
    xy = [(D * (i + 0.5), D * (j + 0.5)) for i in range(10) for j in range(10)]
    above = 0
    for bases in ([(250.0, -25.0)], [(250.0, -25.0), (-25.0, 250.0)]):
        for battery in (25.0, 40.0, 70.0, 100.0):
            p = PlanParams(drones=2, battery_pct=battery, swap_s=120.0, max_sorties=0)
            new, old = campaign_lower_bound_s(xy, bases, p, cell_m=D), _previous_bound_s(xy, bases, p)
            assert new >= old - 1e-6, (bases, battery, new, old)
            above += new > old * 1.01
    assert above >= 2
