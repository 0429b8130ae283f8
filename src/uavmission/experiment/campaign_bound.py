"""A lower bound on the makespan of a campaign: several sorties per drone, battery swaps between.

Notation: K free cells, ``r_p`` the straight distance from cell p's centre to
its nearest base, ``r_min`` the smallest, N drones, speed V (no model moves
faster), hover HT at each cell, cell side D, swap W, usable battery U (battery
less reserve), drains SEL (moving) and HTEL (stationary). A sortie's fixed
part (take-off and landing under the flight model; none in the paper's
model) takes ``f_t`` seconds and ``f_e`` % of the battery.

A sortie covering c cells, the farthest of them ``r_far`` from every base,
flies at least ``L >= max(2 r_far, (c - 1) D + r_first + r_last)`` (out to
that cell and back; or out to its first cell, D between distinct cell
centres, back from its last; ``r_first + r_last >= 2 r_min``), so it takes at
least ``f_t + L / V + c HT`` and uses at least ``f_e + SEL L / V + HTEL c HT``.
Under a real model (``flight/``) every hover is a stop: each covered cell
then costs at least its stop's settling and hold and the braking of the run
into it (the least a stop-to-stop run loses against L / V, that of a long
run), and ``HT`` above stands for that.

* Sorties: the battery caps c; the fewest sorties any plan needs, ``S_min``,
  is found by packing the cells farthest first, each sortie taking as many
  as its farthest cell leaves room for (a sortie's capacity depends only on
  its farthest cell and shrinks as that cell is farther, so taking the
  farthest cells together first is optimal).
* Time: with S sorties the fleet flies at least
  ``K HT + S f_t + max(2 R, (K - S) D + 2 Q_S) / V`` and ``S - N`` swaps
  (each drone's sorties less one), where

  - ``R`` is the sum of the farthest cells of the packing above. Any
    sorties, their farthest distances sorted M_1 >= M_2 >= ..., have
    M_j >= m_j, the packing's: were M_(j+1) < m_(j+1), the cells at
    distance >= m_(j+1) (the packing's first j sorties and one more) would
    all lie in the first j sorties, which hold at most as many cells as the
    packing's first j (a sortie's capacity only shrinks as its farthest
    cell is farther, and M_i >= m_i for i <= j). So no sorties have a
    smaller sum of farthest distances; nor any with more sorties. (It is at
    least the sum over groups of ``c_max`` cells, the most any sortie can
    take, which the bound used before.)
  - ``Q_S`` sums the distances of the S cells nearest to a base: a sortie
    flies ``r_first + r_last`` to and from its ends, the ends of different
    sorties are different cells and a one-cell sortie counts its cell
    twice, so the ends of S sorties sum to at least ``2 Q_S`` (it is at
    least ``S r_min``, what the bound used before).

  One drone does at least the N-th part of that:

      LB_swaps = min over S >= S_min of  (that sum + max(0, S - N) W) / N

* The pigeonhole bound of :mod:`.lower_bound` holds too (a drone's share of
  the farthest cells, with the sortie's fixed part added once).

``campaign_lower_bound_s`` is the larger of the two; tests check it against
brute-force optima of tiny instances.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..energy import energy_pct
from ..params import PlanParams
from .lower_bound import nearest_base_desc_m

XY = tuple[float, float]


@dataclass(frozen=True)
class _Costs:
    """What a sortie costs at least beyond its length / V, under the plan's flight model."""

    fixed_s: float  # take-off, landing and the last run's braking
    fixed_pct: float
    cell_s: float  # per covered cell: the hover, and under a real model the stop around it
    cell_pct: float


def _costs(params: PlanParams) -> _Costs:
    p = params
    model = p.flight()
    if model.is_paper:
        return _Costs(fixed_s=0.0, fixed_pct=0.0, cell_s=p.hover_s, cell_pct=p.hover_drain_pct_s * p.hover_s)
    up, down = model.takeoff(p.altitude_m), model.landing(p.altitude_m)
    long_m = 100.0 * max(p.speed_m_s, 1.0) ** 2
    brake_s = float(model.move_s(long_m)) - long_m / p.speed_m_s  # a stop-to-stop run's least loss to braking
    moving, still = up.moving_s + down.moving_s + brake_s, up.stationary_s + down.stationary_s
    if p.hover_s > 0:  # every hover is a stop: the run to it brakes, the stop settles
        cell_moving, cell_still = brake_s, model.stop_s(p.hover_s, 0.0)
    else:
        cell_moving, cell_still = 0.0, 0.0
    return _Costs(
        fixed_s=moving + still,
        fixed_pct=float(energy_pct(p, moving, still)),
        cell_s=cell_moving + cell_still,
        cell_pct=float(energy_pct(p, cell_moving, cell_still)),
    )


def min_sorties(r_desc: npt.NDArray[np.float64], r_min: float, params: PlanParams, cell_m: float) -> int | None:
    """The fewest sorties that can cover cells at distances ``r_desc`` (sorted descending); None: none can."""
    groups = packing_m(r_desc, r_min, params, cell_m)
    return None if groups is None else len(groups)


def packing_m(r_desc: npt.NDArray[np.float64], r_min: float, params: PlanParams, cell_m: float) -> list[float] | None:
    """The farthest cell of each sortie of the packing (the module docstring), farthest first; None: a cell
    does not fit any sortie."""
    p = params
    cost = _costs(p)
    usable = p.usable_pct - cost.fixed_pct
    k = r_desc.size
    per_cell = cost.cell_pct
    sel_v = p.flight_drain_pct_s / p.speed_m_s
    out: list[float] = []
    a = 0
    while a < k:
        r_far = float(r_desc[a])
        room = usable - sel_v * 2 * r_far
        if room < per_cell - 1e-12:
            return None
        # the most cells c with SEL (c - 1) D / V + SEL 2 r_min / V + HTEL c HT <= usable (and room for r_far)
        by_far = math.floor(room / per_cell + 1e-9) if per_cell > 0 else k
        spread = sel_v * cell_m + per_cell
        by_len = math.floor((usable - sel_v * (2 * r_min - cell_m)) / spread + 1e-9) if spread > 0 else k
        c = max(1, min(by_far, by_len, k - a))
        out.append(r_far)
        a += c
    return out


def campaign_lower_bound_s(
    centres: npt.ArrayLike, bases: Sequence[XY], params: PlanParams, *, cell_m: float, drones: int | None = None
) -> float:
    """The bound (seconds) of the module docstring for the cells at ``centres`` (K x 2 metres)."""
    p = params
    n = p.drones if drones is None else drones
    r = nearest_base_desc_m(centres, bases)
    if r.size == 0:
        return 0.0
    k = r.size
    r_min = float(r[-1])
    cost = _costs(p)
    f_t, ht = cost.fixed_s, cost.cell_s
    v, d = p.speed_m_s, cell_m
    # pigeonhole: some drone covers ceil(j / N) of the j farthest cells
    j = np.arange(1, k + 1)
    per = -(-j // n)
    pigeon = float(np.max((ht + d / v) * per + (2.0 * r - d) / v + f_t))
    packed = packing_m(r, r_min, p, d) if math.isfinite(p.usable_pct) else [float(r[0])]
    if packed is None:
        return math.inf
    s_min = len(packed)
    c_cap = _most_cells(r_min, p, d, k)
    s = np.arange(max(s_min, 1), k + 1, dtype=np.int64)
    far = max(float(r[:: max(c_cap, 1)].sum()), math.fsum(packed))  # the least sum of the sorties' farthest cells
    near = np.cumsum(r[::-1])[s - 1]  # the s nearest cells' distances: the least sum of the sorties' ends, halved
    work = k * ht + s * f_t + np.maximum(2.0 * far, (k - s) * d + 2.0 * near) / v
    swaps = np.maximum(0.0, s - n) * p.swap_s
    spread = float(np.min(work + swaps)) / n
    return max(0.0, pigeon, spread)


def _most_cells(r_min: float, params: PlanParams, cell_m: float, k: int) -> int:
    """The most cells one sortie can cover (its cells at least ``r_min`` from the bases)."""
    p = params
    if not math.isfinite(p.usable_pct):
        return k
    cost = _costs(p)
    sel_v = p.flight_drain_pct_s / p.speed_m_s
    spread = sel_v * cell_m + cost.cell_pct
    if spread <= 0:
        return k
    c = math.floor((p.usable_pct - cost.fixed_pct - sel_v * (2 * r_min - cell_m)) / spread + 1e-9)
    return max(1, min(c, k))
