"""``--heading auto``: the grid heading under which the chosen planner lands its last drone first.

The grid follows the frame, so its heading decides how many cells the area
needs, how the edge cells fall and how long the sweeps are. The planner
is run once per candidate heading (degrees clockwise from true north, in
[0, 180)) and its makespan (before the fleet schedule, which only adds
delays) picks the winner (with the schedule, the winner and north-up are
both scheduled and the earlier landing kept):

* 0 (north-up), always first, so ``auto`` is never worse than ``--heading 0``
  (a tie keeps north);
* the long side of the area's minimum-area bounding rectangle, and that + 90;
* the directions of the longest edges of the area's convex hull,

at most :data:`MAX_CANDIDATES` of them (:data:`BIG_CANDIDATES` on fields of
more than :data:`BIG_CELLS` cells, where one plan takes seconds), none
within :data:`SAME_DEG` of another. Each candidate is a plan, so ``auto``
plans 2-4 times (the README has figures); the choice depends on the field
and the parameters only, never on timing, so it is deterministic. On two
cores every other candidate is planned by a forked child
(:class:`~uavmission.check_fork.Forked`), and the winner's and north-up's
schedules run side by side: each plan has its own CPU budget, so the plans
are the same as one after the other, in about half the time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from functools import partial

import numpy as np
import shapely

from .check_fork import Forked
from .errors import UavMissionError
from .field import Field, auto_heading_deg, grid_count, localize
from .params import PlanParams
from .plan import Plan
from .planners import PlannerOptions
from .solve import solve

MAX_CANDIDATES = 4
BIG_CELLS = 20_000
BIG_CANDIDATES = 2
SAME_DEG = 2.0


def _same(a: float, b: float) -> bool:
    d = abs(a - b) % 180.0
    return min(d, 180.0 - d) < SAME_DEG


def candidate_headings(fld: Field, limit: int = MAX_CANDIDATES) -> list[float]:
    """0, the long side of the minimum rotated rectangle, + 90, then the longest convex-hull edges."""
    out = [0.0]
    long_side = auto_heading_deg(fld)
    wanted = [long_side, (long_side + 90.0) % 180.0]
    hull = shapely.convex_hull(localize(fld).area)
    if hull.geom_type == "Polygon":
        xy = np.asarray(hull.exterior.coords)
        d = np.diff(xy, axis=0)
        for k in np.argsort(-np.hypot(d[:, 0], d[:, 1]), kind="stable"):
            wanted.append(float(np.degrees(np.arctan2(d[k, 0], d[k, 1])) % 180.0))
    for h in wanted:
        if len(out) >= limit:
            break
        if not any(_same(h, o) for o in out):
            out.append(round(h, 3))
    return out


def _sendable(result: Plan | UavMissionError) -> Plan | None:
    """A child's result as it goes through the pipe: a planner's error as None (only north-up's, planned in
    the parent, is ever raised)."""
    return result if isinstance(result, Plan) else None


def best_heading(
    fld: Field,
    params: PlanParams,
    algorithm: str,
    options: PlannerOptions | None = None,
    *,
    finish: Callable[[Plan], Plan] | None = None,
) -> tuple[Plan, dict[str, float | None]]:
    """The plan of the candidate heading with the smallest makespan, and every candidate's makespan (None:
    the planner failed there). Raises the north-up error when every heading fails.

    With ``finish`` (the fleet schedule, which adds take-off delays and waits), the winner and the north-up
    plan are both finished and the one that lands first is kept, so ``auto`` is never worse than
    ``--heading 0`` in the makespan the files carry either.
    """
    lf = localize(fld)
    minx, miny, maxx, maxy = lf.area.bounds
    cells = grid_count(maxx - minx, params.cell_m) * grid_count(maxy - miny, params.cell_m)
    headings = candidate_headings(fld, MAX_CANDIDATES if cells <= BIG_CELLS else BIG_CANDIDATES)

    def plan_at(h: float) -> Plan | UavMissionError:
        try:
            return solve(fld, replace(params, heading_deg=h), algorithm, options)
        except UavMissionError as exc:  # a heading whose grid a base cannot join, or too many cells
            return exc

    # every other candidate is planned by a child on the other core (each its own CPU budget: the same plans)
    theirs = headings[1::2]
    child = Forked(lambda: [_sendable(plan_at(h)) for h in theirs]) if theirs else None
    try:
        planned: dict[float, Plan | UavMissionError | None] = {h: plan_at(h) for h in headings[0::2]}
        if child is not None:
            planned.update(zip(theirs, child.result(), strict=True))
    finally:
        if child is not None:
            child.stop()
    tried: dict[str, float | None] = {}
    best: Plan | None = None
    north: Plan | None = None
    first_error: UavMissionError | None = None
    for h in headings:  # in the candidates' order, so a tie keeps the earlier one
        plan = planned[h]
        if not isinstance(plan, Plan):
            first_error = first_error or plan  # north-up's (from this process) when it failed
            tried[f"{h:g}"] = None
            continue
        tried[f"{h:g}"] = round(plan.makespan_s, 3)
        north = plan if h == 0.0 else north
        if best is None or plan.makespan_s < best.makespan_s - 1e-9:
            best = plan
    if best is None:
        assert first_error is not None
        raise first_error
    finished: dict[str, float] = {}
    if finish is not None:
        other = north if north is not None and north is not best else None
        job = Forked(partial(finish, other)) if other is not None else None  # the two schedules side by side
        try:
            done = finish(best)
            finished[f"{best.params.heading_deg:g}"] = round(done.makespan_s, 3)
            if job is not None:
                done_north = job.result()
                finished["0"] = round(done_north.makespan_s, 3)
                if done_north.makespan_s < done.makespan_s - 1e-9:
                    done = done_north
        finally:
            if job is not None:
                job.stop()
        best = done
    notes = dict(best.notes)
    notes["heading"] = {"chosen_deg": best.params.heading_deg, "makespan_by_heading_s": tried}
    if finished:
        notes["heading"]["scheduled_makespan_s"] = finished
    return replace(best, notes=notes), tried
