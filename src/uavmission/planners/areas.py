"""``areas`` — MUAV-CCPPAFOA-AS (paper Algorithm 3): four sub-areas.

The grid is cut into quadrants by eq. 7: ``cm = m // 2`` columns and
``rm = n // 2`` rows (a: SW, b: SE, c: NW, d: NE; with odd m or n the east /
north quadrants get the extra column / row). Each quadrant has two bases
half a cell outside the centres of its two outer edges (or, with field
bases, the two field bases nearest to the quadrant's centre), its own
square-wave tour from each, and is planned with Algorithm 1 from one base
(drones take off and land there). Detours may cross other quadrants but
cover only their own quadrant's cells.

How the N drones are split (the paper leaves it open): every quadrant with
cells to cover first gets the fewest drones its battery allows; then each
remaining drone goes, one at a time, to the quadrant whose makespan is the
largest. Each quadrant's makespan does not grow with more drones, so this
greedy split minimises the largest quadrant makespan; the overall makespan
is that maximum. For each quadrant and drone count, the better of its two
bases is used. The pseudo-code's "if t_min >= t_max: append" would drop
quadrants; we read it as keeping every quadrant's best plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..assign import Assignment, assign, min_drones, tables
from ..detour import DetouredTour
from ..errors import InfeasibleError
from ..field import LocalField
from ..params import PlanParams
from ..plan import DroneRoute, Plan
from ..search import Station
from ..tour import Side, square_wave
from .base import (
    Context,
    PlannerOptions,
    StationMaker,
    check_reachable,
    context,
    edge_midpoint,
    field_stations,
    finish,
    make_tour,
    routes,
)
from .base import station as make_station

QUADRANTS = ("a", "b", "c", "d")


@dataclass(eq=False)
class _Option:
    station: Station
    tour: DetouredTour
    need: int | None
    cache: dict[int, Assignment]

    def solve(self, ctx: Context, k: int) -> Assignment | None:
        if self.need is None or k < self.need:
            return None
        if k not in self.cache:
            self.cache[k] = assign(
                self.tour,
                [self.station],
                start=0,
                returns=[0],
                chain=False,
                params=ctx.params,
                cell_m=ctx.grid.cell_m,
                drones=k,
            )
        return self.cache[k]


def quadrant_blocks(m: int, n: int) -> dict[str, tuple[int, int, int, int]]:
    cm, rm = m // 2, n // 2
    return {"a": (0, cm, 0, rm), "b": (cm, m, 0, rm), "c": (0, cm, rm, n), "d": (cm, m, rm, n)}


OUTER_SIDES = {  # the outer sides of each quadrant: where its two bases stand
    "a": (Side.SOUTH, Side.WEST),
    "b": (Side.SOUTH, Side.EAST),
    "c": (Side.NORTH, Side.WEST),
    "d": (Side.NORTH, Side.EAST),
}


def _quadrant_stations(
    ctx: Context, q: str, block: tuple[int, int, int, int], given: list[Station], maker: StationMaker
) -> list[Station]:
    g = ctx.grid
    i0, i1, j0, j1 = block
    if given:
        cx = g.x0_m + (i0 + i1) * g.cell_m / 2
        cy = g.y0_m + (j0 + j1) * g.cell_m / 2
        return sorted(given, key=lambda s: (s.x_m - cx) ** 2 + (s.y_m - cy) ** 2)[:2]
    return [maker(ctx, f"{q}-{side.value}", *edge_midpoint(g, side, i0, i1, j0, j1)) for side in OUTER_SIDES[q]]


def plan_areas(lf: LocalField, params: PlanParams, options: PlannerOptions) -> Plan:
    ctx = context(lf, params)
    drones, every, lost, notes = split_quadrants(ctx, make_station)
    return finish(ctx, "areas", every, drones, lost, notes)


def split_quadrants(
    ctx: Context, maker: StationMaker
) -> tuple[list[DroneRoute], list[Station], list[tuple[int, int]], dict[str, object]]:
    """Algorithm 3 on ``ctx``: the routes, the bases considered, the unreachable cells, notes."""
    params = ctx.params
    g = ctx.grid
    given = field_stations(ctx, maker) if ctx.lf.bases else []
    blocks = quadrant_blocks(g.m, g.n)
    per_q = {q: _quadrant_stations(ctx, q, blocks[q], given, maker) for q in QUADRANTS}
    every = list({id(s): s for q in QUADRANTS for s in per_q[q]}.values())
    targets, lost = check_reachable(ctx, every)
    ii, jj = np.divmod(np.arange(targets.size), g.stride)
    ii, jj = ii - 2, jj - 2

    options_by_q: dict[str, list[_Option]] = {}
    for q in QUADRANTS:
        i0, i1, j0, j1 = blocks[q]
        mine = targets & (ii >= i0) & (ii < i1) & (jj >= j0) & (jj < j1)
        if not mine.any():
            continue
        opts = []
        for st in per_q[q]:
            if not np.all(np.isfinite(st.dist_m[mine])):
                continue
            tour = make_tour(ctx, st, square_wave, mine, blocks[q])
            t = tables(tour, [st], [0], params, g.cell_m)
            opts.append(_Option(station=st, tour=tour, need=min_drones(t, 0, False), cache={}))
        if not any(o.need is not None for o in opts):
            raise InfeasibleError(
                f"sub-area {q}: no base of its own reaches all its cells within one battery; "
                "use --algorithm mbs or add bases"
            )
        options_by_q[q] = opts

    alloc = {q: min(o.need for o in opts if o.need is not None) for q, opts in options_by_q.items()}
    if sum(alloc.values()) > params.drones:
        need = sum(alloc.values())
        raise InfeasibleError(
            f"the {len(alloc)} sub-areas need at least {need} drones together "
            f"({', '.join(f'{q}: {k}' for q, k in alloc.items())}), {params.drones} given; "
            f"use --drones {need}",
            drones_needed=need,
        )

    def best(q: str, k: int) -> tuple[float, _Option, Assignment]:
        cands = [(a.makespan_s, o, a) for o in options_by_q[q] if (a := o.solve(ctx, k)) is not None]
        return min(cands, key=lambda c: c[0])

    chosen = {q: best(q, k) for q, k in alloc.items()}
    for _ in range(params.drones - sum(alloc.values())):
        worst = max(chosen, key=lambda q: chosen[q][0])
        alloc[worst] += 1
        chosen[worst] = best(worst, alloc[worst])

    drones: list[DroneRoute] = []
    notes: dict[str, object] = {"quadrants": {}}
    for q in QUADRANTS:
        if q not in chosen:
            continue
        span, opt, asg = chosen[q]
        drones += routes(ctx, opt.tour, [opt.station], asg, first_drone=len(drones) + 1, group=q)
        i0, i1, j0, j1 = blocks[q]
        notes["quadrants"][q] = {  # type: ignore[index]
            "columns": [i0, i1 - 1],
            "rows": [j0, j1 - 1],
            "base": opt.station.name,
            "drones_allotted": alloc[q],
            "drones_flying": len(asg.stretches),
            "makespan_s": round(span, 3),
        }
    return drones, every, lost, notes
