"""The campaign lower bound (experiment/campaign_bound.py): never above an optimum, never above a plan."""

from __future__ import annotations

import functools
import itertools
import json
import math
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavmission.energy import energy_pct
from uavmission.errors import InfeasibleError
from uavmission.experiment import campaign_bound, campaign_price
from uavmission.experiment.campaign_bound import campaign_lower_bound_s, min_sorties
from uavmission.experiment.campaign_price import priced_bound_s
from uavmission.experiment.lower_bound import nearest_base_desc_m
from uavmission.experiment.sortie_cost import least_loss_s, sortie_cost
from uavmission.export import write_outputs
from uavmission.field import rect_field
from uavmission.flight.timeline import sortie_timeline
from uavmission.params import PlanParams
from uavmission.schedule import schedule
from uavmission.solve import solve

D = 50.0
LIMITS = [(0, 0), (1, 0), (2, 0), (0, 3), (2, 3)]  # (max_sorties, batteries); 0: no limit


def _assert_below(xy: list[tuple[float, float]], bases: list[tuple[float, float]], p: PlanParams, opt_s: float) -> None:
    """The bound, and the priced term alone (no sortie limit), at most the brute-force optimum."""
    r = nearest_base_desc_m(xy, bases)
    assert priced_bound_s(r, p, D, drones=p.drones, most_sorties=r.size) <= opt_s + 1e-6
    assert campaign_lower_bound_s(xy, bases, p, cell_m=D) <= opt_s + 1e-6


def _relaxed_optimum_s(cells: list[tuple[float, float]], bases: list[tuple[float, float]], p: PlanParams) -> float:
    """Brute force over every order of the cells, every cut into sorties and every split between the drones
    (at most ``p.max_sorties`` a drone and ``p.batteries`` in all, when set).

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
            if p.batteries and len(sorties) > p.batteries:
                continue
            for split in range(len(sorties) + 1) if p.drones == 2 else (len(sorties),):
                spans = [sorties[:split], sorties[split:]] if p.drones == 2 else [sorties]
                if p.max_sorties and max(len(s) for s in spans) > p.max_sorties:
                    continue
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
    if math.isinf(opt):
        return  # no plan: any bound holds
    _assert_below(xy, bases, p, opt)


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
    limits=st.sampled_from(LIMITS),
)
def test_tightened_terms_stay_below_the_brute_force_optimum(
    cells: list[tuple[int, int]],
    drones: int,
    battery: float,
    swap_s: float,
    bases_x: list[float],
    limits: tuple[int, int],
) -> None:
    """With batteries small enough for one to four cells a sortie, one or two bases (the regime where the
    packing's farthest cells, the sorties' nearest ends and the prices decide the bound) and --max-sorties /
    --batteries limits, the bound is at most the optimum of the plans within the limits."""
    p = PlanParams(drones=drones, battery_pct=battery, swap_s=swap_s, max_sorties=limits[0], batteries=limits[1])
    xy = [(D * (i + 0.5), D * (j + 0.5)) for i, j in cells]
    bases = [(x, -D / 2) for x in bases_x]
    opt = _relaxed_optimum_s(xy, bases, p)
    if math.isinf(opt):
        return
    _assert_below(xy, bases, p, opt)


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


XY = tuple[float, float]
Sortie = Callable[[tuple[XY, ...]], tuple[float, float]]  # the cells in order -> (seconds, battery %)


def _model_sortie(bases: list[XY], p: PlanParams) -> Sortie:
    """A sortie's least time over its take-off and landing bases (among those its battery allows), timed
    by the flight model's own timeline (``flight/timeline.py``): take-off, stop-to-stop runs, a stop with
    the hover at each cell, the landing."""
    model = p.flight()

    @functools.cache
    def timed(cells: tuple[XY, ...]) -> tuple[float, float]:
        best = (math.inf, math.inf)
        for a, b in itertools.product(bases, repeat=2):
            tl = sortie_timeline(model, [a, *cells, b], [p.hover_s] * len(cells), p.altitude_m)
            pct = float(energy_pct(p, tl.moving_s, tl.stationary_s))
            if pct <= p.usable_pct + 1e-9 and tl.total_s < best[0]:
                best = (tl.total_s, pct)
        return best

    return timed


def _optimum_s(cells: list[XY], sortie: Sortie, p: PlanParams) -> float:
    """Brute force over every order of the cells, every cut into sorties and every split between (at most
    two) drones (at most ``p.max_sorties`` a drone and ``p.batteries`` in all, when set); each sortie from
    and to its best bases (no chaining of bases between a drone's sorties: that only relaxes the problem, so
    the optimum found is at most the true one)."""
    best = math.inf
    k = len(cells)
    for order in itertools.permutations(cells):
        for cuts in itertools.product((False, True), repeat=k - 1):
            ends = [*(i + 1 for i, c in enumerate(cuts) if c), k]
            times = [sortie(tuple(order[a:e]))[0] for a, e in itertools.pairwise([0, *ends])]
            if math.isinf(max(times)) or (p.batteries and len(times) > p.batteries):
                continue
            for mask in itertools.product(range(p.drones), repeat=len(times)) if p.drones > 1 else [(0,) * len(times)]:
                spans = [[t for t, m in zip(times, mask, strict=True) if m == q] for q in range(p.drones)]
                if p.max_sorties and max(len(s) for s in spans) > p.max_sorties:
                    continue
                best = min(best, max(sum(s) + max(0, len(s) - 1) * p.swap_s for s in spans if s))
    return best


@settings(max_examples=30)
@given(
    cells=st.lists(st.tuples(st.integers(0, 3), st.integers(0, 2)), min_size=2, max_size=4, unique=True),
    drones=st.sampled_from([1, 2]),
    battery=st.sampled_from([10.0, 13.0, 18.0, 30.0]),
    swap_s=st.sampled_from([0.0, 60.0]),
    speed=st.sampled_from([5.0, 10.0]),
    bases=st.lists(st.tuples(st.floats(-150.0, 300.0), st.floats(-150.0, -25.0)), min_size=1, max_size=2),
    limits=st.sampled_from(LIMITS),
)
def test_bound_stays_below_the_brute_force_optimum_under_ardupilot(
    cells: list[tuple[int, int]],
    drones: int,
    battery: float,
    swap_s: float,
    speed: float,
    bases: list[XY],
    limits: tuple[int, int],
) -> None:
    """Under ArduCopter's model (every hover a stop: take-off, landing, S-curve runs, settling), on up to
    4 cells, 1-2 drones, batteries for one to four cells a sortie, one or two bases up to 330 m away and
    --max-sorties / --batteries limits, at 5 and 10 m/s (where a run between neighbours does not reach full
    speed), the bound is at most the optimum of sorties timed by the model's own timeline."""
    p = PlanParams(drones=drones, battery_pct=battery, swap_s=swap_s, max_sorties=limits[0], batteries=limits[1],
                   flight_model="ardupilot", speed_m_s=speed)  # fmt: skip
    xy = [(D * (i + 0.5), D * (j + 0.5)) for i, j in cells]
    opt = _optimum_s(xy, _model_sortie(bases, p), p)
    if math.isinf(opt):
        return
    _assert_below(xy, bases, p, opt)


@settings(max_examples=40)
@given(
    cells=st.lists(st.tuples(st.integers(0, 4), st.integers(0, 3)), min_size=3, max_size=5, unique=True),
    drones=st.sampled_from([1, 2]),
    battery=st.sampled_from([8.0, 12.0, 16.0, 25.0]),
    swap_s=st.sampled_from([0.0, 60.0]),
    base=st.tuples(st.floats(-250.0, 400.0), st.floats(-250.0, -25.0)),
)
def test_bound_stays_below_the_brute_force_optimum_with_far_bases(
    cells: list[tuple[int, int]], drones: int, battery: float, swap_s: float, base: XY
) -> None:
    """In the paper's model with the base up to 400 m from the cells and batteries that leave room for a few
    cells after the transit (the regime of the capacity per level, the bands and the pigeonhole's sorties),
    the bound is at most the brute-force optimum."""
    p = PlanParams(drones=drones, battery_pct=battery, swap_s=swap_s, max_sorties=0)
    xy = [(D * (i + 0.5), D * (j + 0.5)) for i, j in cells]
    opt = _relaxed_optimum_s(xy, [base], p)
    if math.isinf(opt):
        return
    _assert_below(xy, [base], p, opt)


@given(speed=st.sampled_from([3.0, 5.0, 8.0, 10.0, 15.0]), from_m=st.floats(0.0, 120.0), extra=st.floats(0.0, 1.0))
def test_least_loss_is_the_least_a_run_loses(speed: float, from_m: float, extra: float) -> None:
    """No stop-to-stop run at least ``from_m`` long takes less than its length / V plus ``least_loss_s``
    (ArduCopter's S-curve, at speeds where a 50 m run does and does not reach V)."""
    model = PlanParams(flight_model="ardupilot", speed_m_s=speed).flight()
    loss = least_loss_s(model, from_m)
    lengths = from_m + np.concatenate([np.geomspace(1e-3, 400.0, 400), [extra * 100.0, 5000.0]])
    assert np.all(np.asarray(model.move_s(lengths)) - lengths / speed >= loss - 1e-9)
    assert least_loss_s(PlanParams().flight(), from_m) == 0.0


def _bound_at_1a6d4a4_s(xy: npt.NDArray[np.float64], points: list[XY], p: PlanParams, d: float) -> float:
    """The bound as it was at commit 1a6d4a4 (the packing's farthest cells, the S nearest ends, every run
    charged a long run's braking), for the comparison."""
    model = p.flight()
    if model.is_paper:
        f_t = f_e = 0.0
        h_t, h_e = p.hover_s, p.hover_drain_pct_s * p.hover_s
    else:
        up, down = model.takeoff(p.altitude_m), model.landing(p.altitude_m)
        long_m = 100.0 * max(p.speed_m_s, 1.0) ** 2
        brake = float(model.move_s(long_m)) - long_m / p.speed_m_s
        mv, st_ = up.moving_s + down.moving_s + brake, up.stationary_s + down.stationary_s
        cm, cs = (brake, model.stop_s(p.hover_s, 0.0)) if p.hover_s > 0 else (0.0, 0.0)
        f_t, f_e, h_t, h_e = mv + st_, float(energy_pct(p, mv, st_)), cm + cs, float(energy_pct(p, cm, cs))
    r = nearest_base_desc_m(xy, points)
    k, n, v, r_min = r.size, p.drones, p.speed_m_s, float(r[-1])
    j = np.arange(1, k + 1)
    pigeon = float(np.max((h_t + d / v) * (-(-j // n)) + (2.0 * r - d) / v + f_t))
    sel_v, usable = p.flight_drain_pct_s / v, p.usable_pct - f_e
    spread_pct = sel_v * d + h_e
    by_len = math.floor((usable - sel_v * (2 * r_min - d)) / spread_pct + 1e-9)
    packed: list[float] = []
    a = 0
    while a < k:
        room = usable - sel_v * 2 * float(r[a])
        assert room >= h_e - 1e-12
        packed.append(float(r[a]))
        a += max(1, min(math.floor(room / h_e + 1e-9), by_len, k - a))
    far = max(float(r[:: max(1, min(by_len, k))].sum()), math.fsum(packed))
    s = np.arange(len(packed), k + 1)
    near = np.cumsum(r[::-1])[s - 1]
    work = k * h_t + s * f_t + np.maximum(2.0 * far, (k - s) * d + 2.0 * near) / v
    return max(0.0, pigeon, float(np.min(work + np.maximum(0.0, s - n) * p.swap_s)) / n)


@settings(max_examples=12)
@given(
    size=st.sampled_from([(400.0, 300.0), (500.0, 500.0), (650.0, 450.0)]),
    drones=st.integers(1, 3),
    battery=st.sampled_from([35.0, 50.0, 70.0]),
    model=st.sampled_from(["paper", "ardupilot"]),
    seed=st.integers(0, 3),
    limits=st.sampled_from([(0, 0), (0, 0), (4, 0), (0, 14)]),
)
def test_bound_between_the_previous_bound_and_the_written_plan(
    size: tuple[float, float], drones: int, battery: float, model: str, seed: int, limits: tuple[int, int]
) -> None:
    """On small random campaigns (2-6 obstacle cells, several sorties a drone, both models, with and without
    --max-sorties / --batteries) planned by ``ours`` and written to a folder: the previous bound <= the
    bound <= plan.json's makespan (the bound from the bases and every pad a sortie takes off from or lands
    on)."""
    f = rect_field(length_m=size[0], width_m=size[1], origin_lat_deg=52.0, origin_lon_deg=5.0,
                   obstacles=2 + seed, seed=seed, cell_m=D)  # fmt: skip
    reserve = 0.0 if model == "paper" else 10.0
    p = PlanParams(drones=drones, battery_pct=battery, max_sorties=limits[0], batteries=limits[1],
                   flight_model=model, reserve_pct=reserve)  # fmt: skip
    try:
        plan = schedule(solve(f, p, "ours"))
    except InfeasibleError:
        return  # no plan within the limits: nothing to compare
    with tempfile.TemporaryDirectory() as tmp:
        write_outputs(plan, Path(tmp) / "m", firmware="ardupilot")
        makespan_s = float(json.loads((Path(tmp) / "m" / "plan.json").read_text())["makespan_s"])
    g = plan.grid
    points = [(b.x_m, b.y_m) for b in plan.bases]
    points += [(q.x_m, q.y_m) for d in plan.drones for q in (d.launch, d.touchdown)]
    xy = g.centres(g.free_flats())
    lb = campaign_lower_bound_s(xy, points, p, cell_m=g.cell_m)
    assert _bound_at_1a6d4a4_s(xy, points, p, g.cell_m) <= lb + 1e-6
    assert 0 < lb <= makespan_s + 1e-3  # plan.json rounds to the millisecond


def test_bound_rises_above_the_previous_one_where_sorties_fly_far() -> None:
    """A 2 x 2 km square from its four edge centres under ArduCopter (20 % reserve), and 5 x 5 km at
    10 m/s in the paper's model: the far cells' capacity, the bands and the energy of S sorties raise the
    bound by more than 3 % over the previous formula."""
    for size, p in (
        (2000.0, PlanParams(drones=8, max_sorties=0, flight_model="ardupilot", reserve_pct=20.0)),
        (5000.0, PlanParams(drones=8, max_sorties=0, speed_m_s=10.0)),
    ):
        xs = np.arange(D / 2, size, D) - size / 2
        xy = np.array([(x, y) for x in xs for y in xs])
        h = size / 2 + D / 2
        bases = [(0.0, -h), (0.0, h), (-h, 0.0), (h, 0.0)]
        new, old = campaign_lower_bound_s(xy, bases, p, cell_m=D), _bound_at_1a6d4a4_s(xy, bases, p, D)
        assert new > 1.03 * old, (size, new, old)


def _most_collected_s(count: npt.NDArray[np.float64], least: npt.NDArray[np.float64], price: npt.NDArray[np.float64],
                      p: PlanParams, lengths: npt.NDArray[np.float64]) -> float:  # fmt: skip
    """The most a relaxed sortie (the module docstring) collects beyond its cost, over the given lengths,
    by the greedy from the top zone written out zone by zone: C_j = min(cap_j(L), E(L), C_(j+1) + count_j)."""
    model = p.flight()
    assert model.is_paper
    h_e, sel_v = p.hover_drain_pct_s * p.hover_s, p.flight_drain_pct_s / p.speed_m_s
    best = -math.inf
    for t in range(count.size):
        for length in lengths[lengths >= 2.0 * least[t]]:
            most = (p.usable_pct - sel_v * length) / h_e
            if most < 1.0:
                continue
            above, got = 0.0, 0.0
            for j in range(t, -1, -1):
                c_j = min(1.0 + (length - 2.0 * least[j]) / D, most, above + count[j])
                got += price[j] * (c_j - above)
                above = c_j
            best = max(best, got - p.swap_s - length / p.speed_m_s)
    return best


@settings(max_examples=25)
@given(
    levels=st.lists(st.floats(30.0, 900.0), min_size=1, max_size=40),
    steps=st.lists(st.floats(0.0, 40.0), min_size=64, max_size=64),
    battery=st.sampled_from([10.0, 25.0, 60.0]),
    swap_s=st.sampled_from([0.0, 120.0]),
)
def test_the_checked_patterns_hold_the_most_any_relaxed_sortie_collects(
    levels: list[float], steps: list[float], battery: float, swap_s: float
) -> None:
    """For any nondecreasing prices, the patterns the priced bound checks (each top zone's kinks in L) are
    worth as much as the best relaxed sortie over a fine grid of lengths: the check covers every sortie."""
    p = PlanParams(drones=1, battery_pct=battery, swap_s=swap_s, max_sorties=0)
    r = np.sort(np.asarray(levels))[::-1]
    count, least = campaign_price._zones(r, campaign_price.ZONES)
    cost = sortie_cost(p, float(r[-1]), D)
    found = campaign_price._patterns(count, least, p, D, cost)
    if found is None:
        assert 2.0 * least[-1] > (p.usable_pct - cost.cell_pct) / (p.flight_drain_pct_s / p.speed_m_s)
        return
    taken, sortie_s = found
    price = np.cumsum(np.asarray(steps[: count.size]))
    grid = np.linspace(0.0, 2.0 * float(r[0]) + 40.0 * D, 4001)
    checked = float(np.max(taken @ price - sortie_s))
    assert checked >= _most_collected_s(count, least, price, p, grid) - 1e-6


def test_limits_only_raise_the_bound() -> None:
    """--max-sorties and --batteries never lower the bound, and a limit below the fewest sorties that hold
    the cells (10 x 10 cells, 2 drones, batteries for a quarter of them) leaves no plan: an infinite bound."""
    xy = [(D * (i + 0.5), D * (j + 0.5)) for i in range(10) for j in range(10)]
    bases = [(250.0, -25.0)]
    for model in ("paper", "ardupilot"):
        free = PlanParams(drones=2, battery_pct=35.0, swap_s=60.0, max_sorties=0, flight_model=model)
        lb = campaign_lower_bound_s(xy, bases, free, cell_m=D)
        r = nearest_base_desc_m(xy, bases)
        fewest = min_sorties(r, float(r[-1]), free, D)
        assert fewest is not None and fewest > 2
        for limits in ((1, 0), (2, 0), (3, 0), (8, 0), (0, 2), (0, fewest), (0, 2 * fewest), (3, fewest + 1)):
            capped = PlanParams(drones=2, battery_pct=35.0, swap_s=60.0, max_sorties=limits[0], batteries=limits[1],
                                flight_model=model)  # fmt: skip
            assert campaign_lower_bound_s(xy, bases, capped, cell_m=D) >= lb - 1e-9, (model, limits)
        capped = PlanParams(drones=2, battery_pct=35.0, swap_s=60.0, max_sorties=1, flight_model=model)
        assert math.isinf(campaign_lower_bound_s(xy, bases, capped, cell_m=D))


def test_prices_raise_the_bound_where_far_sorties_run_short_of_battery(monkeypatch: pytest.MonkeyPatch) -> None:
    """The 5 x 5 km square from its four edge centres under ArduCopter at 10 m/s (20 % reserve; the far
    sorties spend most of their battery getting there): the priced term lifts the bound by more than 2 %
    over the other terms, and is what the bound returns."""
    size = 5000.0
    xs = np.arange(D / 2, size, D) - size / 2
    xy = np.array([(x, y) for x in xs for y in xs])
    h = size / 2 + D / 2
    bases = [(0.0, -h), (0.0, h), (-h, 0.0), (h, 0.0)]
    p = PlanParams(drones=8, max_sorties=0, speed_m_s=10.0, flight_model="ardupilot", reserve_pct=20.0)
    lb = campaign_lower_bound_s(xy, bases, p, cell_m=D)
    r = nearest_base_desc_m(xy, bases)
    assert lb == priced_bound_s(r, p, D, drones=8, most_sorties=r.size)
    monkeypatch.setattr(campaign_bound, "priced_bound_s", lambda *args, **kwargs: 0.0)
    others = campaign_lower_bound_s(xy, bases, p, cell_m=D)
    assert lb > 1.02 * others, (lb, others)


@pytest.mark.parametrize("model", ["paper", "ardupilot"])
def test_limits_that_leave_a_plan_leave_the_bound_below_it(model: str) -> None:
    """Four cells a battery covers one at a time (each 283 m from the base, 400 m apart), 2 drones: with
    --max-sorties 2 (2 x 2 sorties) or --batteries 4, just enough, the bound stays finite and at most the
    brute-force optimum within the limits; one sortie fewer (--max-sorties 1 or --batteries 3) leaves no
    plan, and the bound says so."""
    xy = [(D * (i + 0.5), D * (j + 0.5)) for i in (0, 8) for j in (0, 8)]  # a square's corners, the base amid
    bases = [(225.0, 225.0)]
    big = _model_sortie(bases, PlanParams(drones=2, battery_pct=100.0, max_sorties=0, flight_model=model))
    battery = max(big((c,))[1] for c in xy) + 0.01  # the farthest cell alone, just
    assert min(big(pair)[1] for pair in itertools.permutations(xy, 2)) > battery  # no two cells in a battery
    for (most, batteries), plan_exists in (((2, 0), True), ((0, 4), True), ((1, 0), False), ((0, 3), False)):
        capped = PlanParams(drones=2, battery_pct=battery, swap_s=60.0, max_sorties=most, batteries=batteries,
                            flight_model=model)  # fmt: skip
        opt = _optimum_s(xy, _model_sortie(bases, capped), capped)
        lb = campaign_lower_bound_s(xy, bases, capped, cell_m=D)
        assert math.isfinite(opt) == plan_exists
        assert lb <= opt + 1e-6 if plan_exists else math.isinf(lb), (most, batteries, lb, opt)
