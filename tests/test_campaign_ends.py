"""The campaign tables' base legs and detours as the rebuild flies them (planners/ends.py): a sortie behind a
no-fly zone needs what its rebuilt waypoints need; the paper's model and clear legs are left as they were."""

from __future__ import annotations

import math

import numpy as np

from uavmission.field import localize, rect_field
from uavmission.params import PlanParams
from uavmission.planners.base import Context, context
from uavmission.planners.candidates import edge_stations
from uavmission.planners.ends import detour_timer, exact_ends
from uavmission.planners.improve import Problem, _fly, _rebuild, build_problem
from uavmission.planners.ours import _maker
from uavmission.search import Station
from uavmission.smooth import blockers

ARDU = PlanParams(drones=4, max_sorties=0, speed_m_s=10.0, flight_model="ardupilot", reserve_pct=20.0)


def _setup(p: PlanParams, exact: bool) -> tuple[Context, Problem, list[Station], object]:
    f = rect_field(length_m=1500.0, width_m=1500.0, origin_lat_deg=52.0, origin_lon_deg=5.0, obstacles=12, seed=3,
                   cell_m=50.0)  # fmt: skip
    ctx = context(localize(f), p)
    block = blockers(ctx.nofly, ctx.grid.radius_m / 2)
    stations = edge_stations(ctx, _maker(block))
    cells = ctx.grid.free_flats().tolist()
    prob = build_problem(ctx, stations, block, cells, detour_s=detour_timer(ctx, block) if exact else None)
    assert prob is not None
    if exact:
        exact_ends(ctx, prob, stations, block)
    return ctx, prob, stations, block


def _table_pct(prob: Problem, route: list[int]) -> float:
    """The battery the tables give ``route``, each stop's turn timed from the cell centres and the bases."""
    assert prob.base_xy is not None
    xy = prob.xy_list
    pts = [prob.base_xy[route[0]], *(xy[c] for c in route), prob.base_xy[route[-1]]]
    turns = sum(
        abs(math.atan2(
            (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]),
            (b[0] - a[0]) * (c[0] - b[0]) + (b[1] - a[1]) * (c[1] - b[1]),
        ))
        for a, b, c in zip(pts, pts[1:], pts[2:], strict=False)
    )  # fmt: skip
    still = prob.hover_s * len(route) + prob.fixed_stop_s + prob.turn_s_per_rad * (turns - len(route) * math.pi / 4)
    return prob.flight_drain * _fly(prob, route) + prob.hover_drain * still


def _routes(kind: str) -> list[list[int]]:
    """One-cell sorties on the cells whose legs to their base the exact tables retimed ("ends"), or two-cell
    sorties whose leg between them is a detour and whose ends are clear ("detours")."""
    _, prob, _, _ = _setup(ARDU, True)
    assert prob.e_out is not None
    e_in, e_out, k = prob.e, prob.e_out, len(prob.cells)
    plain = _setup(ARDU, False)[1].e
    behind = [e_in[a] != plain[a] or e_out[a] != plain[a] for a in range(k)]
    if kind == "ends":
        return [[a] for a in range(k) if behind[a]]
    pairs = [[a, b] for a in range(k) for b in prob.neighbours[a] if a < b and a * k + b not in prob.clear]
    return [r for r in pairs if not any(behind[c] for c in r)]


def _gaps(exact: bool, routes: list[list[int]]) -> list[float]:
    """Per route: the rebuilt waypoints' battery less the tables' (with or without planners/ends.py)."""
    ctx, prob, stations, block = _setup(ARDU, exact)
    assert routes
    built = _rebuild(ctx, prob, stations, block, routes)
    return [d.metrics.energy_pct - _table_pct(prob, r) for d, r in zip(built, routes, strict=True)]


def test_sorties_ending_behind_a_zone_need_what_the_tables_say() -> None:
    """With exact ends, every one-cell sortie behind a zone is within 0.1 % of its rebuilt energy (the turn at
    the cell is timed from the base); without, some needed > 0.5 % more than the tables said."""
    routes = _routes("ends")
    before, after = _gaps(False, routes), _gaps(True, routes)
    assert max(before) > 0.5
    assert max(abs(g) for g in after) < 0.1


def test_detours_between_cells_are_timed_with_their_corners() -> None:
    """A two-cell sortie round a zone: within 0.1 % of its rebuilt energy with the detour timer, and the
    timer changes the table (it counts the corners, not the grid path's length)."""
    routes = _routes("detours")
    before, after = _gaps(False, routes), _gaps(True, routes)
    assert max(abs(g) for g in after) < 0.1
    assert not np.allclose(before, after)


def test_paper_model_and_clear_legs_unchanged() -> None:
    """The paper's model gets no detour timer and no retimed legs; a real model's clear legs keep their time."""
    paper = PlanParams(drones=4, max_sorties=0, speed_m_s=10.0)
    ctx, prob, stations, block = _setup(paper, False)
    assert detour_timer(ctx, block) is None
    assert exact_ends(ctx, prob, stations, block) == 0 and prob.e_out is None
    _, plain, _, _ = _setup(ARDU, False)
    _, exact, _, _ = _setup(ARDU, True)
    assert exact.e_out is not None
    changed = [a for a in range(len(plain.cells)) if exact.e[a] != plain.e[a] or exact.e_out[a] != plain.e[a]]
    assert changed and len(changed) < len(plain.cells) // 2
    assert all(exact.w[a][-1] == exact.e_out[a] and exact.w[-1][a] == exact.e[a] for a in changed)
