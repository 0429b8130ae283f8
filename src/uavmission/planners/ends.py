"""The base legs of the campaign search's tables as the rebuilt waypoints fly them (real flight models).

:func:`.improve.build_problem` times the leg between a cell and its base as
one stop-to-stop run of the base's distance (``Problem.e``, the same both
ways). That is what the rebuild flies when the straight leg is clear. When a
no-fly zone is in the way, the rebuilt sortie flies round it through transit
waypoints (the fly-in down the base's distance field, pulled taut:
``base.route_flats``, ``smooth.taut_indices``), and under a real model those
cost more than their length:

* on the way out, each transit waypoint is passed through (``corner_s``);
* on the way home, the last transit waypoint is the last waypoint before the
  landing, where the autopilot stops (``flight/timeline.py``): the run home
  is two runs, each with its S-curve, and a stop that settles and turns.

On the 5 x 5 km ArduCopter bench 1,345 of the 9,980 cells are behind a zone
from their base; a sortie ending at one of them needed 0.75-0.85 % more
battery than the tables said (0.06-0.1 % for one starting at one), 21 of
318 sorties were over their battery after the search on seed 0, and the
repair opened new batteries for their cells. Here those cells' base legs are
timed from the rebuilt geometry, separately each way (``e`` from the base,
``e_out`` to it), the stop's stationary seconds counted at the battery's
exchange rate (hover drain / flight drain seconds of flight), so the battery
test is exact and the time a fraction of a second short. What is left is the
turn at the cell itself (timed from the base, not from the transit point
before it) and the corners of detours between two cells.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import shapely

from ..flight import turn_rad
from ..search import Station
from ..smooth import taut_indices
from .base import Context, _simplify, route_flats
from .improve import Problem

Point = tuple[float, float]


def end_paths(ctx: Context, st: Station, flat: int, block: Any) -> tuple[list[Point], list[Point]]:
    """The transit points the rebuild flies from ``st`` to cell ``flat`` and from the cell back to ``st``."""
    g = ctx.grid
    flats, covers = route_flats(g, st, st, [flat], [True])
    base = (st.x_m, st.y_m)
    pts: list[Point] = [base, *((float(x), float(y)) for x, y in g.points(flats).tolist()), base]
    keep = [True, *covers, True]
    idx = taut_indices(pts, keep, block, g.flight)
    at = idx.index(covers.index(True) + 1)
    return [pts[k] for k in idx[1:at]], [pts[k] for k in idx[at + 1 : -1]]


def _length_m(pts: list[Point]) -> float:
    return math.fsum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(pts))


def detour_timer(ctx: Context, block: Any) -> Callable[[list[int]], float] | None:
    """The seconds of a detour between two covered cells as the rebuild flies its grid path (straight runs
    merged, pulled taut, each transit point passed through: a corner); None under the paper's model, where
    the path's length is an upper bound of the time."""
    model = ctx.params.flight()
    if model.is_paper:
        return None
    g = ctx.grid

    def detour_s(path: list[int]) -> float:
        flats, covers = _simplify(list(path), [True, *[False] * (len(path) - 2), True], g)
        pts: list[Point] = [(float(x), float(y)) for x, y in g.points(flats).tolist()]
        idx = taut_indices(pts, covers, block, g.flight)
        return float(model.move_s(_length_m([pts[k] for k in idx]))) + model.corner_s * (len(idx) - 2)

    return detour_s


def exact_ends(ctx: Context, prob: Problem, stations: list[Station], block: Any) -> int:
    """Retime the base legs of the cells whose straight leg to their base is not flown straight (the module
    docstring), in place; how many cells that were."""
    model = ctx.params.flight()
    if model.is_paper or block is None or prob.base_xy is None:
        return 0  # the paper's model: a transit costs its length only, which the distance field counts
    g = ctx.grid
    bxy = np.asarray(prob.base_xy, dtype=np.float64)
    lines = shapely.linestrings(np.stack([bxy, prob.xy], axis=1))
    hit = shapely.intersects(lines, block)
    inside = [g.flight.covers_leg((s.x_m, s.y_m), (s.x_m, s.y_m)) for s in stations]
    if any(inside):  # a base inside the area: its legs must also stay inside
        mine = np.asarray([inside[b] for b in prob.base_of])
        hit |= mine & shapely.intersects(lines, g.flight.outside)
    cells = np.flatnonzero(hit).tolist()
    if not cells:
        return 0
    rate = prob.hover_drain / prob.flight_drain  # a stationary second's battery, in seconds of flight
    e_in, e_out = list(prob.e), list(prob.e if prob.e_out is None else prob.e_out)
    for a in cells:
        st = stations[prob.base_of[a]]
        base, here = (st.x_m, st.y_m), prob.xy_list[a]
        into, home = end_paths(ctx, st, prob.cells[a], block)
        e_in[a] = float(model.move_s(_length_m([base, *into, here]))) + model.corner_s * len(into)
        if home:  # two runs, a stop at the last transit point between them
            last = home[-1]
            before = home[-2] if len(home) > 1 else here
            runs = float(model.move_s(_length_m([here, *home]))) + float(model.move_s(_length_m([last, base])))
            stop = model.stop_s(0.0, turn_rad(*before, *last, *base))
            e_out[a] = runs + model.corner_s * (len(home) - 1) + rate * stop
        else:
            e_out[a] = float(model.move_s(_length_m([here, base])))
    prob.e, prob.e_out = e_in, e_out
    w = prob.w
    for a in cells:
        w[-1][a] = e_in[a]
        w[a][-1] = e_out[a]
    if prob.w_np is not None:
        prob.w_np[-1, :-1] = e_in
        prob.w_np[:-1, -1] = e_out
    return len(cells)
