"""What every planner shares: the grid, its bases, routes from stretches, the Plan.

A planner is a function ``(LocalField, PlanParams, PlannerOptions) -> Plan``
(the :class:`Planner` protocol); ``PLANNERS`` in ``__init__`` lists them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from ..assign import Assignment
from ..detour import DetouredTour, detour
from ..errors import FieldError, UnreachableError
from ..field import LocalField
from ..grid import PAD, CellState, Grid, build_grid
from ..params import PlanParams
from ..plan import BasePoint, CellCounts, DroneRoute, Plan, Waypoint, chain_sorties, route_metrics
from ..search import Station, descend, make_station
from ..tour import Side, TourBuilder, entry_index, nearest_side, oriented_tour


@dataclass(frozen=True, kw_only=True)
class PlannerOptions:
    base: str | None = None  # the field base `scan` and `single` fly from (default: the first)
    time_limit_s: float | None = None  # `ours`: seconds for the local search (None: a fixed budget; 0: none)
    seed: int = 0  # `ours`: the local search's seed


class Planner(Protocol):
    def __call__(self, lf: LocalField, params: PlanParams, options: PlannerOptions, /) -> Plan: ...


@dataclass(frozen=True, kw_only=True, eq=False)
class Context:
    lf: LocalField
    params: PlanParams
    grid: Grid

    @property
    def nofly(self) -> list[Any]:
        return [p for _, p in self.lf.nofly]


def context(lf: LocalField, params: PlanParams) -> Context:
    grid = build_grid(lf, params.cell_m, max_cells=params.max_cells, margin_m=params.boundary_margin_m)
    return Context(lf=lf, params=params, grid=grid)


def station(ctx: Context, name: str, x_m: float, y_m: float, blockers: Any = None) -> Station:
    """A base at (x, y) joined to the grid; with ``blockers``, any-angle distances (search.make_station)."""
    lon, lat = ctx.lf.frame.to_geodetic([x_m], [y_m])
    return make_station(
        ctx.grid,
        name=name,
        x_m=x_m,
        y_m=y_m,
        lat_deg=float(lat[0]),
        lon_deg=float(lon[0]),
        nofly=ctx.nofly,
        source=ctx.lf.field.source,
        blockers=blockers,
    )


StationMaker = Callable[[Context, str, float, float], Station]


def field_stations(ctx: Context, maker: StationMaker = station) -> list[Station]:
    return [maker(ctx, b.name, b.x_m, b.y_m) for b in ctx.lf.bases]


def pick_field_base(ctx: Context, stations: list[Station], name: str | None) -> Station:
    if name is None:
        return stations[0]
    for s in stations:
        if s.name == name:
            return s
    raise FieldError(
        ctx.lf.field.source,
        f"no base named {name!r}; the field's bases are {', '.join(s.name for s in stations)}",
        feature="--base",
    )


def edge_midpoint(grid: Grid, side: Side, i0: int, i1: int, j0: int, j1: int) -> tuple[float, float]:
    """Half a cell outside the middle of ``side`` of the cell block [i0, i1) x [j0, j1)."""
    d, r = grid.cell_m, grid.radius_m
    xm = grid.x0_m + (i0 + i1) * d / 2
    ym = grid.y0_m + (j0 + j1) * d / 2
    return {
        Side.SOUTH: (xm, grid.y0_m + j0 * d - r),
        Side.NORTH: (xm, grid.y0_m + j1 * d + r),
        Side.WEST: (grid.x0_m + i0 * d - r, ym),
        Side.EAST: (grid.x0_m + i1 * d + r, ym),
    }[side]


def block_tour(
    grid: Grid, st: Station, builder: TourBuilder, i0: int, i1: int, j0: int, j1: int
) -> list[tuple[int, int]]:
    """The base tour of the block [i0, i1) x [j0, j1) from the block's side nearest ``st``."""
    d = grid.cell_m
    bx0, by0 = grid.x0_m + i0 * d, grid.y0_m + j0 * d
    bx1, by1 = grid.x0_m + i1 * d, grid.y0_m + j1 * d
    side = nearest_side(st.x_m, st.y_m, bx0, by0, bx1, by1)
    mb, nb = i1 - i0, j1 - j0
    ci = min(max(int(np.floor((st.x_m - bx0) / d)), 0), mb - 1)
    cj = min(max(int(np.floor((st.y_m - by0) / d)), 0), nb - 1)
    if side in (Side.SOUTH, Side.NORTH) and mb % 2 == 0 and abs((st.x_m - bx0) / d - mb / 2) < 1e-9:
        ci = mb // 2 - 1 if side is Side.SOUTH else mb // 2  # centred base: enter left of the middle
    if side in (Side.WEST, Side.EAST) and nb % 2 == 0 and abs((st.y_m - by0) / d - nb / 2) < 1e-9:
        cj = nb // 2 if side is Side.WEST else nb // 2 - 1
    entry = entry_index(side, mb, nb, ci, cj)
    return [(i0 + i, j0 + j) for i, j in oriented_tour(builder, side, mb, nb, entry)]


def reachable_free(grid: Grid, stations: Sequence[Station]) -> npt.NDArray[np.bool_]:
    free = grid.state.ravel() == CellState.FREE
    reach = np.zeros_like(free)
    for s in stations:
        reach |= np.isfinite(s.dist_m)
    out: npt.NDArray[np.bool_] = free & reach
    return out


def check_reachable(ctx: Context, stations: Sequence[Station]) -> tuple[npt.NDArray[np.bool_], list[tuple[int, int]]]:
    """Targets reachable from the stations; raise if some are not, unless --allow-partial."""
    grid = ctx.grid
    reach = reachable_free(grid, stations)
    free = grid.state.ravel() == CellState.FREE
    flats = np.flatnonzero(free & ~reach)
    lost = [grid.ij(int(f)) for f in flats]
    if lost and not ctx.params.allow_partial:
        xy = grid.centres(flats[:5])
        lon, lat = ctx.lf.frame.to_geodetic(xy[:, 0], xy[:, 1])
        shown = ", ".join(f"{c} at {la:.6f},{lo:.6f}" for c, la, lo in zip(lost[:5], lat, lon, strict=False)) + (
            " ..." if len(lost) > 5 else ""
        )
        raise UnreachableError(
            f"{len(lost)} free cells cannot be reached from any base without crossing a no-fly "
            f"zone or leaving the area (cells {shown}); let routes leave the area by --boundary-margin M, "
            "cover the rest with --allow-partial, or move a base",
            cells=lost,
        )
    return reach, lost


def make_tour(
    ctx: Context,
    st: Station,
    builder: TourBuilder,
    targets: npt.NDArray[np.bool_],
    block: tuple[int, int, int, int] | None = None,
) -> DetouredTour:
    g = ctx.grid
    i0, i1, j0, j1 = block if block is not None else (0, g.m, 0, g.n)
    return detour(g, block_tour(g, st, builder, i0, i1, j0, j1), targets)


def base_point(s: Station) -> BasePoint:
    return BasePoint(name=s.name, x_m=s.x_m, y_m=s.y_m, lat_deg=s.lat_deg, lon_deg=s.lon_deg)


def _simplify(flats: list[int], covers: list[bool], grid: Grid) -> tuple[list[int], list[bool]]:
    """Drop transit points that lie straight between their neighbours (the flown line unchanged)."""
    if len(flats) < 3:
        return flats, covers
    xy = grid.points(flats)
    keep_f, keep_c = [flats[0]], [covers[0]]
    tol = 1e-9 * grid.cell_m * grid.cell_m
    for k in range(1, len(flats) - 1):
        if not covers[k]:
            a, b, c = flats[k - 1], flats[k], flats[k + 1]
            (ax, ay), (bx, by), (cx, cy) = xy[k - 1], xy[k], xy[k + 1]
            cross = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
            ahead = (bx - ax) * (cx - bx) + (by - ay) * (cy - by) > 0
            if (b - a == c - b and abs(cross) <= tol and ahead) or a == b:
                continue
        keep_f.append(flats[k])
        keep_c.append(covers[k])
    keep_f.append(flats[-1])
    keep_c.append(covers[-1])
    return keep_f, keep_c


def routes(
    ctx: Context, tour: DetouredTour, stations: list[Station], asg: Assignment, *, first_drone: int = 1, group: str = ""
) -> list[DroneRoute]:
    """Waypoints of each stretch: fly-in path, the stretch, the path home."""
    out = []
    for s, (k, sortie, sorties) in zip(asg.stretches, asg.owners(), strict=True):
        a, b = s.first, s.last
        flats: list[int] = tour.cells[a : b + 1].tolist()
        covers: list[bool] = tour.hover[a : b + 1].tolist()
        st_in, st_out = stations[s.start], stations[s.end]
        route = make_route(ctx, st_in, st_out, flats, covers, drone=first_drone + k, group=group, sortie=sortie,
                           sorties=sorties)  # fmt: skip
        out.append(route)
    return out


def route_flats(
    g: Grid, st_in: Station, st_out: Station, flats: list[int], covers: list[bool]
) -> tuple[list[int], list[bool]]:
    """The cells :func:`make_route` flies through (and which it covers): the fly-in down ``st_in``'s
    distance field, ``flats``, the way down ``st_out``'s, straight runs of transit cells merged."""
    into: list[int] = list(reversed(descend(g, st_in.dist_m, int(flats[0]))))[:-1]
    back = descend(g, st_out.dist_m, int(flats[-1]))[1:]
    flats = into + list(flats) + back
    covers = [False] * len(into) + list(covers) + [False] * len(back)
    return _simplify(flats, covers, g)


def make_route(
    ctx: Context,
    st_in: Station,
    st_out: Station,
    flats: list[int],
    covers: list[bool],
    *,
    drone: int,
    group: str = "",
    sortie: int = 1,
    sorties: int = 1,
) -> DroneRoute:
    """One sortie: the path from ``st_in`` down its distance field, the cells ``flats`` (hovering
    where ``covers``; consecutive cells 4-adjacent or a clear straight leg), the path to ``st_out``."""
    g, p = ctx.grid, ctx.params
    flats, covers = route_flats(g, st_in, st_out, flats, covers)
    xy = g.points(flats)
    lon, lat = ctx.lf.frame.to_geodetic(xy[:, 0], xy[:, 1])
    wps = tuple(
        Waypoint(
            x_m=float(xy[q, 0]),
            y_m=float(xy[q, 1]),
            lat_deg=float(lat[q]),
            lon_deg=float(lon[q]),
            hover_s=p.hover_s if covers[q] else 0.0,
            covers=bool(covers[q]),
            cell=g.ij(flats[q]),
        )
        for q in range(len(flats))
    )
    start, end = base_point(st_in), base_point(st_out)
    return DroneRoute(
        drone=drone,
        start=start,
        end=end,
        waypoints=wps,
        metrics=route_metrics(start, wps, end, p),
        group=group,
        sortie=sortie,
        sorties=sorties,
    )


def finish(
    ctx: Context,
    algorithm: str,
    stations: Sequence[Station],
    drones: list[DroneRoute],
    lost: list[tuple[int, int]],
    notes: dict[str, object] | None = None,
) -> Plan:
    g = ctx.grid
    drones = chain_sorties(drones, ctx.params.swap_s)
    inner = g.state[PAD : PAD + g.m, PAD : PAD + g.n]
    covered = sum(sum(1 for w in d.waypoints if w.covers) for d in drones)
    used: list[str] = []
    for d in drones:
        for n in (d.start.name, d.end.name):
            if n not in used:
                used.append(n)
    counts = CellCounts(
        total=g.m * g.n,
        free=int(np.count_nonzero(inner == CellState.FREE)),
        covered=covered,
        unreachable=len(lost),
        obstacle=int(np.count_nonzero(inner == CellState.OBSTACLE)),
        outside=int(np.count_nonzero(inner == CellState.OUTSIDE)),
    )
    return Plan(
        algorithm=algorithm,
        params=ctx.params,
        local=ctx.lf,
        grid=g,
        bases=tuple(base_point(s) for s in stations),
        bases_used=tuple(used),
        drones=tuple(drones),
        counts=counts,
        unreachable=tuple(lost),
        notes=dict(notes or {}),
    )
