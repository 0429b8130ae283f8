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

import numpy as np

from ..assign import Assignment, assign
from ..detour import DetouredTour
from ..errors import InfeasibleError, PlanningError
from ..field import LocalField
from ..params import PlanParams
from ..plan import Plan
from ..tour import Side, square_wave
from .base import (
    PlannerOptions,
    check_reachable,
    context,
    edge_midpoint,
    field_stations,
    finish,
    make_tour,
    routes,
    station,
)


def plan_mbs(lf: LocalField, params: PlanParams, options: PlannerOptions) -> Plan:
    ctx = context(lf, params)
    g = ctx.grid
    if lf.bases:
        stations = field_stations(ctx)
    else:
        stations = [
            station(ctx, side.value, *edge_midpoint(g, side, 0, g.m, 0, g.n))
            for side in (Side.SOUTH, Side.NORTH, Side.WEST, Side.EAST)
        ]
    targets, lost = check_reachable(ctx, stations)
    everyone = list(range(len(stations)))
    best: tuple[float, int, DetouredTour, Assignment] | None = None
    errors: list[Exception] = []
    tried: dict[str, float | None] = {}
    for k, st in enumerate(stations):
        if not np.all(np.isfinite(st.dist_m[targets])):
            tried[st.name] = None
            continue
        try:
            tour = make_tour(ctx, st, square_wave, targets)
            asg = assign(tour, stations, start=k, returns=everyone, chain=True, params=params, cell_m=g.cell_m)
        except (InfeasibleError, PlanningError) as exc:
            errors.append(exc)
            tried[st.name] = None
            continue
        tried[st.name] = round(asg.makespan_s, 3)
        if best is None or asg.makespan_s < best[0] - 1e-9:
            best = (asg.makespan_s, k, tour, asg)
    if best is None:
        sized = [e for e in errors if isinstance(e, InfeasibleError) and e.drones_needed is not None]
        if sized:
            raise min(sized, key=lambda e: e.drones_needed or 0)
        if errors:
            raise errors[0]
        raise PlanningError("no base reaches every free cell; use --allow-partial or move the bases")
    _, k, tour, asg = best
    drones = routes(ctx, tour, stations, asg)
    notes: dict[str, object] = {
        "main_base": stations[k].name,
        "makespan_by_main_base_s": tried,
        "tour_positions": len(tour),
        "maxtime_s": round(asg.maxtime_s, 3),
        "budget_s": round(asg.budget_s, 3),
    }
    return finish(ctx, "mbs", stations, drones, lost, notes)
