"""``ours`` — beyond the paper: nearest bases, any-angle transit, the best tour.

Same bases as ``mbs`` (the four edge centres, or all the field's bases), but:

* every drone takes off from the base nearest to its stretch and lands at the
  base nearest to its last cell: drones are placed at the bases before the
  mission, so nothing forces the paper's chaining (each sortie's start and end
  are free, and the greedy split stays optimal for each budget);
* distances are *any-angle*: a drone flies straight from a base to any cell it
  sees past the no-fly zones (grown by ``R / 2`` of clearance), and the
  assignment knows it; after planning, every transit run (fly-in, detours,
  fly-home) is pulled taut (``smooth.py``);
* the tour is the best of the square wave from each base's side and the
  lawnmower along both axes, or the paper's four sub-areas (Algorithm 3) with
  these distances, whichever lands last drone first. On a field of more than
  ``improve.DENSE_MAX`` cells whose first tour already needs several sorties
  per drone (a campaign), the campaign search (``campaign.py``) starts from
  its own sweep whatever the tour and runs first; the other tours are built
  only if it finds nothing better than the first (about 1.3 s of the 5 s on
  the 2 x 2 km ArduCopter bench go to the search instead, where it beats the
  tours by 14 %). There the plan is never worse than the first tour, not
  every tour; smaller fields try every tour first, as before.

With the same bases, each choice is at least as good as the paper planner it
extends (nearest bases and straight legs never lengthen a stretch, and the
split stays optimal per tour), so ``ours`` is never worse than ``scan``,
``single``, ``mbs`` or ``areas``; the tests check it on random fields.

The grid and its 4-connected detours between covered cells are the paper's.
"""

from __future__ import annotations

import time

import numpy as np
import numpy.typing as npt
import shapely

from ..errors import InfeasibleError, PlanningError
from ..field import LocalField
from ..params import PlanParams
from ..plan import DroneRoute, Plan, chain_sorties
from ..search import Station
from ..smooth import blockers, taut_route
from ..tour import Side, TourBuilder, lawnmower, nearest_side, square_wave
from .areas import split_quadrants
from .base import (
    Context,
    PlannerOptions,
    StationMaker,
    check_reachable,
    context,
    finish,
    routes,
    station,
)
from .campaign import campaign_budget, improve_campaign
from .candidates import TourChoice, best_tour, edge_stations, most_helpful
from .improve import (
    DEFAULT_CAP_S,
    DEFAULT_STALL,
    DEFAULT_WORK,
    DEFAULT_WORK_PER_CELL,
    DENSE_MAX,
    Budget,
    improve_routes,
)


def _maker(block: object) -> StationMaker:
    """Stations with any-angle distance fields past ``block`` (None: nothing blocks a leg)."""
    seen_past = block if block is not None else shapely.Point()  # an empty geometry blocks nothing
    return lambda ctx, name, x_m, y_m: station(ctx, name, x_m, y_m, blockers=seen_past)


def plan_ours(lf: LocalField, params: PlanParams, options: PlannerOptions) -> Plan:
    t0, cpu0 = time.perf_counter(), time.process_time()  # --time-limit counts the first, the default budget the second
    ctx = context(lf, params)
    g = ctx.grid
    block = blockers(ctx.nofly, g.radius_m / 2)
    maker = _maker(block)
    stations = edge_stations(ctx, maker)
    targets, lost = check_reachable(ctx, stations)
    candidates: list[tuple[str, int, TourBuilder]] = [
        (f"square-wave from {s.name}", k, square_wave) for k, s in enumerate(stations)
    ]
    firsts: dict[bool, int] = {}  # one lawnmower per axis: from the first base on a S/N side and on a W/E side
    box = (g.x0_m, g.y0_m, g.x0_m + g.m * g.cell_m, g.y0_m + g.n * g.cell_m)
    for k, s in enumerate(stations):
        firsts.setdefault(nearest_side(s.x_m, s.y_m, *box) in (Side.SOUTH, Side.NORTH), k)
    candidates += [(f"lawnmower from {stations[k].name}", k, lawnmower) for k in firsts.values()]
    errors: list[Exception] = []
    tried: dict[str, float | None] = {}
    limit = options.time_limit_s
    searched = limit is None or limit > 0
    best = best_tour(ctx, stations, targets, candidates[:1], chain=False, free_start=True, errors=errors, tried=tried)
    first = _drones(ctx, best, stations, block)
    if searched and first is not None and any(d.sorties > 1 for d in first) and int(targets.sum()) > DENSE_MAX:
        # a campaign: the search starts from its own sweep, whatever the tour; the other tours only after it failed
        got = _campaign(ctx, stations, block, first, targets, options, t0)
        if got is not None:
            drones, report = got
            assert best is not None
            found: dict[str, object] = {
                "tour": f"{best.label} + campaign search",
                "assigned_makespan_s": round(best.assignment.makespan_s, 3),
                "campaign_search": report,
                "makespan_by_tour_s": tried,
                "clearance_m": g.radius_m / 2,
            }
            return finish(ctx, "ours", stations, drones, lost, found)
    rest = best_tour(ctx, stations, targets, candidates[1:], chain=False, free_start=True, errors=errors, tried=tried)
    if rest is not None and (best is None or rest.assignment.makespan_s < best.assignment.makespan_s - 1e-9):
        best = rest
    choices: list[tuple[float, list[DroneRoute], list[Station], list[tuple[int, int]], dict[str, object]]] = []
    if best is not None:
        drones = (first if best is not rest else None) or _drones(ctx, best, stations, block) or []
        notes: dict[str, object] = {"tour": best.label, "assigned_makespan_s": round(best.assignment.makespan_s, 3)}
        choices.append((_span(drones, params.swap_s), drones, stations, lost, notes))
    q_stations: list[Station] = []
    try:  # the paper's quadrant split (Algorithm 3), with our distances and taut legs
        q_drones, q_stations, q_lost, q_notes = split_quadrants(ctx, maker)
    except (InfeasibleError, PlanningError) as exc:
        if params.max_sorties == 1 or not errors:  # with several sorties its "drones needed" is beside the point
            errors.append(exc)
        tried["quadrants"] = None
    else:
        q_drones = [taut_route(d, block, params, g.flight) for d in q_drones]
        tried["quadrants"] = round(_span(q_drones, params.swap_s), 3)
        choices.append((_span(q_drones, params.swap_s), q_drones, q_stations, q_lost, {**q_notes, "tour": "quadrants"}))
    if not choices:
        raise most_helpful(errors)
    _, drones, considered, lost, notes = min(choices, key=lambda o: o[0])
    notes.update(makespan_by_tour_s=tried, clearance_m=g.radius_m / 2)
    if any(d.sorties > 1 for d in drones) and searched:  # a campaign: battery swaps
        better = _campaign(ctx, stations, block, drones, targets, options, t0)
        if better is not None:
            drones, notes["campaign_search"] = better
            considered = stations
            notes["tour"] = f"{notes['tour']} + campaign search"
    elif (limit is None and int(targets.sum()) <= DENSE_MAX) or (limit is not None and limit > 0):
        work = min(DEFAULT_WORK, DEFAULT_WORK_PER_CELL * int(targets.sum()))
        budget = (
            Budget(deadline=cpu0 + DEFAULT_CAP_S, work=work, stall=DEFAULT_STALL, clock=time.process_time)
            if limit is None
            else Budget(deadline=t0 + limit, work=1 << 62)
        )
        every = _union(stations, q_stations)
        better = improve_routes(ctx, every, block, drones, budget=budget, seed=options.seed)
        if better is not None:
            drones, notes["local_search"] = better
            considered = every
            notes["tour"] = f"{notes['tour']} + local search"
    return finish(ctx, "ours", considered, drones, lost, notes)


def _drones(ctx: Context, best: TourChoice | None, stations: list[Station], block: object) -> list[DroneRoute] | None:
    """The taut sorties of a chosen tour; None: no tour."""
    if best is None:
        return None
    g = ctx.grid
    return [taut_route(d, block, ctx.params, g.flight) for d in routes(ctx, best.tour, stations, best.assignment)]


def _campaign(
    ctx: Context,
    stations: list[Station],
    block: object,
    drones: list[DroneRoute],
    targets: npt.NDArray[np.bool_],
    options: PlannerOptions,
    t0: float,
) -> tuple[list[DroneRoute], dict[str, object]] | None:
    """The campaign search (planners/campaign.py) from ``drones``; None: it found nothing better."""
    limit = options.time_limit_s
    budget = campaign_budget(int(targets.sum())) if limit is None else Budget(deadline=t0 + limit, work=1 << 62)
    return improve_campaign(ctx, stations, block, drones, budget=budget, seed=options.seed)


def _union(*groups: list[Station]) -> list[Station]:
    """The stations of every group, once each (by name and position)."""
    out: dict[tuple[str, float, float], Station] = {}
    for group in groups:
        for s in group:
            out.setdefault((s.name, round(s.x_m, 6), round(s.y_m, 6)), s)
    return list(out.values())


def _span(drones: list[DroneRoute], swap_s: float) -> float:
    """The latest landing with each drone's sorties back to back."""
    return max((d.land_s for d in chain_sorties(drones, swap_s)), default=0.0)
