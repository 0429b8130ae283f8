"""``single`` — MUAV-CCPPAFOA (paper Algorithm 1) and ``scan`` — MUSCPP (the baseline).

One base S, by default half a cell below the middle of row 0 (the paper's
"directly below C((m-1)/2, 0)"); with field bases, the one named by
``--base`` (default: the first). Every drone takes off from S and lands at
S. ``single`` follows the square-wave tour, ``scan`` the lawnmower tour;
both use the same detours and the same assignment (binary search on the
per-drone time budget).
"""

from __future__ import annotations

from ..assign import assign
from ..field import LocalField
from ..params import PlanParams
from ..plan import Plan
from ..search import Station
from ..tour import Side, TourBuilder, lawnmower, square_wave
from .base import (
    Context,
    PlannerOptions,
    check_reachable,
    context,
    edge_midpoint,
    field_stations,
    finish,
    make_tour,
    pick_field_base,
    routes,
    station,
)


def _one_base(ctx: Context, options: PlannerOptions) -> Station:
    if ctx.lf.bases:
        return pick_field_base(ctx, field_stations(ctx), options.base)
    g = ctx.grid
    x, y = edge_midpoint(g, Side.SOUTH, 0, g.m, 0, g.n)
    return station(ctx, "S", x, y)


def _plan_one_base(
    name: str, builder: TourBuilder, lf: LocalField, params: PlanParams, options: PlannerOptions
) -> Plan:
    ctx = context(lf, params)
    st = _one_base(ctx, options)
    targets, lost = check_reachable(ctx, [st])
    tour = make_tour(ctx, st, builder, targets)
    asg = assign(tour, [st], start=0, returns=[0], chain=False, params=params, cell_m=ctx.grid.cell_m)
    drones = routes(ctx, tour, [st], asg)
    notes: dict[str, object] = {
        "tour_positions": len(tour),
        "maxtime_s": round(asg.maxtime_s, 3),
        "budget_s": round(asg.budget_s, 3),
    }
    return finish(ctx, name, [st], drones, lost, notes)


def plan_single(lf: LocalField, params: PlanParams, options: PlannerOptions) -> Plan:
    """MUAV-CCPPAFOA: square-wave tour from one base."""
    return _plan_one_base("single", square_wave, lf, params, options)


def plan_scan(lf: LocalField, params: PlanParams, options: PlannerOptions) -> Plan:
    """MUSCPP: lawnmower tour from one base (the paper's baseline)."""
    return _plan_one_base("scan", lawnmower, lf, params, options)
