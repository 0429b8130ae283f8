"""What one sortie costs at least beyond its length / V, under the plan's flight model: the lower bounds'
per-sortie and per-cell parts (:mod:`.campaign_bound`'s notation: ``f_t``, ``f_e``, ``h_t``, ``h_e``).

In the paper's model a sortie costs its hover per cell and nothing fixed. Under a real model (``flight/``)
every hover is a stop, so a sortie of c cells flies c + 1 stop-to-stop runs: c - 1 between cells (each at
least D long) and two ends (at least ``r_min``); a run of length l takes ``move_s(l) = l / V + loss(l)``,
and :func:`least_loss_s` is the least loss over runs at least so long. Take-off and landing are the fixed
part's; turns, corners and waits only add.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..energy import energy_pct
from ..flight import FlightModel
from ..params import PlanParams


@dataclass(frozen=True)
class SortieCost:
    """What a sortie costs at least beyond its length / V, under the plan's flight model."""

    fixed_s: float  # take-off, landing, and the two end runs' loss less one cell run's
    fixed_pct: float
    cell_s: float  # per covered cell: the hover, and under a real model its stop and one run's loss
    cell_pct: float


def least_loss_s(model: FlightModel, from_m: float) -> float:
    """The least ``move_s(l) - l / V`` over runs ``l >= from_m`` (seconds; 0 in the paper's model).

    The loss rises from 0, peaks at runs too short to reach V and settles to the long run's once the
    run reaches V; the minimum over ``[from_m, that length]`` on a fine grid and the long run's."""
    if model.is_paper:
        return 0.0
    v = model.speed_m_s
    long_m = max(100.0 * max(v, 1.0) ** 2, 2.0 * from_m)
    long_loss = float(model.move_s(long_m)) - long_m / v
    grid = np.linspace(max(from_m, 0.0), long_m, 20001)
    loss = np.asarray(model.move_s(grid), dtype=np.float64) - grid / v
    return max(0.0, min(long_loss, float(loss.min())))


@lru_cache(maxsize=256)
def sortie_cost(params: PlanParams, r_min: float, cell_m: float) -> SortieCost:
    p = params
    model = p.flight()
    if model.is_paper:
        return SortieCost(fixed_s=0.0, fixed_pct=0.0, cell_s=p.hover_s, cell_pct=p.hover_drain_pct_s * p.hover_s)
    up, down = model.takeoff(p.altitude_m), model.landing(p.altitude_m)
    end_s = least_loss_s(model, r_min)  # the run from the pad to the first cell, and from the last to the land point
    moving, still = up.moving_s + down.moving_s, up.stationary_s + down.stationary_s
    if p.hover_s > 0:  # every hover is a stop: c - 1 runs between cells (>= D), two ends
        inner_s = least_loss_s(model, cell_m)
        moving += 2.0 * end_s - inner_s
        cell_moving, cell_still = inner_s, model.stop_s(p.hover_s, 0.0)
    else:  # the last waypoint is a stop: two runs at least
        moving += 2.0 * end_s
        cell_moving, cell_still = 0.0, 0.0
    return SortieCost(
        fixed_s=moving + still,
        fixed_pct=float(energy_pct(p, moving, still)),
        cell_s=cell_moving + cell_still,
        cell_pct=float(energy_pct(p, cell_moving, cell_still)),
    )
