"""``mbs`` — MBS-MUCCPPAFOA (paper Algorithm 2): four bases, chained sorties.

Bases: the four edge centres of the grid, half a cell outside (S, N, W, E),
or all the field's bases. For each base as the *main* base: the square-wave
tour starts from the main base's side; the first drone takes off at the
main base; every drone lands at the base nearest (shortest safe path) to
its last cell, and the next drone takes off from where the previous one
landed (our reading of "the second UAV then starts from the base station
returned by the previous UAV"). The binary search on the time budget runs
per main base; the main base with the smallest makespan wins.

A main base that cannot reach every reachable free cell (the no-fly zones
cut the grid in parts) is skipped.
"""

from __future__ import annotations

from ..field import LocalField
from ..params import PlanParams
from ..plan import Plan
from ..tour import square_wave
from .base import (
    PlannerOptions,
    check_reachable,
    context,
    finish,
    routes,
)
from .candidates import best_tour, edge_stations, most_helpful


def plan_mbs(lf: LocalField, params: PlanParams, options: PlannerOptions) -> Plan:
    ctx = context(lf, params)
    stations = edge_stations(ctx)
    targets, lost = check_reachable(ctx, stations)
    errors: list[Exception] = []
    tried: dict[str, float | None] = {}
    candidates = [(st.name, k, square_wave) for k, st in enumerate(stations)]
    best = best_tour(ctx, stations, targets, candidates, chain=True, free_start=False, errors=errors, tried=tried)
    if best is None:
        raise most_helpful(errors)
    asg = best.assignment
    drones = routes(ctx, best.tour, stations, asg)
    notes: dict[str, object] = {
        "main_base": stations[best.station].name,
        "makespan_by_main_base_s": tried,
        "tour_positions": len(best.tour),
        "maxtime_s": round(asg.maxtime_s, 3),
        "budget_s": round(asg.budget_s, 3),
    }
    return finish(ctx, "mbs", stations, drones, lost, notes)
