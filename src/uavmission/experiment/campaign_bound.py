"""A lower bound on the makespan of a campaign: several sorties per drone, battery swaps between.

Notation: K free cells, ``r_p`` the straight distance from cell p's centre to
its nearest base (every point a sortie may take off from or land at),
``r_(1) >= ... >= r_(K)`` sorted, ``r_min = r_(K)``, ``K_x`` the number of
cells with ``r_p >= x``, N drones, speed V (no model moves faster), cell side
D, swap W, usable battery U (battery less reserve), drains SEL (moving) and
HTEL (stationary). A sortie is a path from a base through its cells' centres
(distinct centres are at least D apart) to a base; ``r`` is 1-Lipschitz along
it and 0 at both ends.

Per sortie, what it costs beyond ``L / V`` (L its horizontal length): a fixed
part ``f_t`` seconds and ``f_e`` % of the battery, and per covered cell (:mod:`.sortie_cost`)
``h_t`` and ``h_e``. In the paper's model ``f = 0`` and ``h`` is the hover.
Under a real model (``flight/``) every hover is a stop, so a sortie of c cells
flies c + 1 stop-to-stop runs: c - 1 between cells (each at least D long) and
two ends (at least ``r_min``); a run of length l takes ``move_s(l) = l / V +
loss(l)`` with ``loss(l) >= loss_D = min over l' >= D of loss(l')`` between
cells and ``>= loss_r = min over l' >= r_min`` at the ends (the S-curve's
loss peaks at short runs and settles to the long run's; :func:`least_loss_s`
takes the minimum over a fine grid and the long run). So ``h = stop + loss_D``
and ``f`` = take-off + landing ``+ 2 loss_r - loss_D``; turns, corners and
waits only add.

Three facts about one sortie S, its farthest cell ``r_far``:

(a) ``L >= (c - 1) D + r_first + r_last`` and ``L >= 2 r_far`` (the bound
    used before).
(b) For every level x, if S covers ``c_x >= 1`` cells with ``r_p >= x``:
    ``L >= 2 max(x, r_min) + (c_x - 1) D``. Before the first of them it climbs
    from r = 0 to at least x, after the last it comes back, and in between
    it visits all ``c_x``, D apart. Its battery then holds at most
    ``cap(x)`` such cells: the most c with
    ``f_e + SEL (2 max(x, r_min) + (c - 1) D) / V + h_e c <= U``.
(c) The open discs of radius D/2 around distinct cell centres are disjoint;
    the path passes through each of its centres from outside the disc (a
    base is at least ``r_p >= D/2`` away), so it runs at least D inside each
    disc, at levels within ``r_p +- D/2``. And by the coarea formula it runs
    at least ``2 |[a, b) cut [0, r_far)|`` at levels in ``[a, b)``.

* Sorties reaching x: let ``n(x)`` count the sorties with ``r_far >= x``.
  By (b) ``n(x) >= ceil(K_y / cap(y))`` for every ``y >= x``; and
  ``n(x) >= #{j : m_j >= x}`` for the packing below. ``n*(x)``, the larger,
  is a step function; ``S_min = n*(0+)`` is the fewest sorties of any plan.
  The packing (the bound used before, still a bound): the cells farthest
  first, each sortie taking as many as (a) leaves room for with its
  farthest cell; any sorties' farthest cells sorted ``M_j >= m_j``, the
  packing's (a sortie's room shrinks as its farthest cell is farther).
* Length, bands: cut the levels at ``0 = t_0 < t_1 < ...`` into bands
  ``[t_a, t_b)``. Summed over all sorties, the length at levels in a band
  is at least ``max(2 * integral of n* over it, D * #{p : t_a + D/2 <= r_p
  <= t_b - D/2})`` by (c): near the bases every sortie crosses a band with
  few cells, far out the cells outnumber the crossings. Any cut gives a
  bound; a dynamic programme over cuts every D/4 (or every thousandth of
  the farthest level) takes the largest, ``Λ``.
  It is at least ``2 R``, R the integral of n* (which is at least the sum
  of the packing's farthest cells). With S sorties also
  ``Σ L >= (K - S) D + 2 Q_S`` by (a), ``Q_S`` the S smallest ``r_p`` (the
  ends of different sorties are different cells).
* Length, (d) the battery of the sorties reaching a level: take the
  ``k_x`` farthest cells (all at ``r_p >= x >= r_min``) and the n sorties
  holding any of them; their ``B`` other cells are near ones. Sortie s of
  them, with ``c_s`` far and ``b_s`` near cells, flies
  ``L_s >= 2 x + (c_s - 1) D + (b_s D - 2 x)^+``: before its first far cell
  it climbs to x while visiting some near cells (at least ``max(x, b D)``),
  after its last likewise, in between it visits its far cells and any other
  near ones, D apart. Summed (the positive part is convex):
  ``2 x n + (k_x - n) D + (B D - 2 x n)^+``. Their batteries hold
  ``n (U - f_e) >= h_e (k_x + B) + SEL (2 x n + (k_x - n) D) / V``, so
  ``B <= slack(n) / h_e`` with ``slack(n) = n (U - f_e - SEL (2 x - D) / V)
  - k_x (h_e + SEL D / V)``, and ``n >= ceil(k_x / cap(x))`` with
  ``slack(n) >= 0``. The other ``S - n`` sorties fly at least
  ``(c - 1) D + 2 r_min`` each by (a). So with S sorties
  ``Σ L >= (K - S) D + 2 (S - n) r_min + (2 x n - D min(K - k_x,
  slack(n) / h_e))^+`` for the least admissible ``n <= S`` (the right side
  is convex in n: the least is at a corner), at 256 levels x. Sorties near
  their battery's end cannot pick up the near cells they pass, and pay
  their transit in full.
* Time: with S sorties the fleet flies at least
  ``K h_t + S f_t + max(Λ, (K - S) D + 2 Q_S, (d)) / V`` and ``S - N``
  swaps (each drone's sorties less one), and S is possible only if S
  batteries hold that: ``S (U - f_e) >= K h_e + SEL * that length / V``.
  One drone does at least the N-th part:

      LB_swaps = min over possible S_min <= S <= S_max of  (that sum + max(0, S - N) W) / N

* Pigeonhole, one drone: some drone covers ``c = ceil(j / N)`` of the j
  farthest cells, all at ``r_p >= x = r_(j)``; by (b) it needs
  ``q >= ceil(c / cap(x))`` sorties for them and, each flying
  ``2 x + (its share - 1) D``, at least
  ``q f_t + c h_t + (2 x q + (c - q) D) / V + (q - 1) W`` (linear in q: the
  least over the q it may fly). With q = 1 this is :mod:`.lower_bound`'s
  ``lb_s`` with the sortie's fixed part added once.

* Prices (:mod:`.campaign_price`): price each cell by its level; if no single sortie's cells
  are priced above its cost, any plan pays at least the sum of the prices (argued there).
* Limits: ``--max-sorties M`` and ``--batteries B`` allow at most ``S_max =
  min(N M, B, K)`` sorties (the least S above is taken up to S_max, none:
  no plan), and the pigeonhole's drone at most M.

``campaign_lower_bound_s`` is the largest of ``LB_swaps``, the pigeonhole
bound and ``LB_priced``; tests check it against brute-force optima of tiny
instances under the paper's and ArduCopter's models, and against planned
campaigns.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ..params import PlanParams
from .campaign_price import priced_bound_s
from .lower_bound import nearest_base_desc_m
from .sortie_cost import sortie_cost

XY = tuple[float, float]
FloatArray = npt.NDArray[np.float64]


def min_sorties(r_desc: npt.NDArray[np.float64], r_min: float, params: PlanParams, cell_m: float) -> int | None:
    """The fewest sorties that can cover cells at distances ``r_desc`` (sorted descending); None: none can."""
    if r_desc.size == 0:
        return 0
    prof = reach_profile(r_desc, r_min, params, cell_m)
    return None if prof is None else int(prof[-1])


def packing_m(r_desc: npt.NDArray[np.float64], r_min: float, params: PlanParams, cell_m: float) -> list[float] | None:
    """The farthest cell of each sortie of the packing (the module docstring), farthest first; None: a cell
    does not fit any sortie."""
    p = params
    cost = sortie_cost(p, r_min, cell_m)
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


def capacity(x_m: npt.ArrayLike, r_min: float, params: PlanParams, cell_m: float) -> npt.NDArray[np.float64]:
    """cap(x) of fact (b): the most cells at ``r_p >= x`` one sortie's battery holds (inf: no battery limit;
    below 1: none fits)."""
    p = params
    x = np.maximum(np.asarray(x_m, dtype=np.float64), r_min)
    if not math.isfinite(p.usable_pct):
        return np.full(x.shape, np.inf)
    cost = sortie_cost(p, r_min, cell_m)
    sel_v = p.flight_drain_pct_s / p.speed_m_s
    spread = sel_v * cell_m + cost.cell_pct  # > 0: SEL is
    room = p.usable_pct - cost.fixed_pct - sel_v * (2.0 * x - cell_m)
    out: FloatArray = np.floor(room / spread + 1e-9)
    return out


def reach_profile(
    r_desc: npt.NDArray[np.float64], r_min: float, params: PlanParams, cell_m: float
) -> npt.NDArray[np.int64] | None:
    """``n*`` of the module docstring at each cell's level: entry i (0-based) is at least the number of
    sorties whose farthest cell is at ``r_(i+1)`` or farther, in any plan; None: some cell fits no sortie."""
    k = r_desc.size
    if k == 0:
        return np.zeros(0, dtype=np.int64)
    packed = packing_m(r_desc, r_min, params, cell_m) if math.isfinite(params.usable_pct) else [float(r_desc[0])]
    if packed is None:
        return None
    cap = capacity(r_desc, r_min, params, cell_m)
    if np.any(cap < 1):
        return None
    i = np.arange(1, k + 1, dtype=np.float64)
    by_cap = np.maximum.accumulate(np.where(np.isinf(cap), 1.0, np.ceil(i / np.where(np.isinf(cap), 1.0, cap))))
    m = np.asarray(packed, dtype=np.float64)  # descending
    by_pack = np.searchsorted(-m, -r_desc, side="right")  # #{j : m_j >= r_(i)}
    out: npt.NDArray[np.int64] = np.maximum(by_cap, by_pack).astype(np.int64)
    return out


def band_length_m(r_desc: npt.NDArray[np.float64], reach: npt.NDArray[np.int64], cell_m: float) -> float:
    """Λ of the module docstring: the most, over cuts of the levels every D/4, of the bands' sums of
    ``max(2 * integral of n*, D * cells whose disc lies in the band)``."""
    k = r_desc.size
    if k == 0:
        return 0.0
    d = cell_m
    asc = r_desc[::-1]
    # n*(x) = reach[i] on (r_(i+2), r_(i+1)] (1-based r): its integral at the cells' levels, ascending
    lo = np.concatenate([[0.0], asc[:-1]])
    integral = np.concatenate([[0.0], np.cumsum(reach[::-1] * (asc - lo))])
    levels = np.concatenate([[0.0], asc])
    step = max(d / 4.0, float(asc[-1]) / 1000.0)  # at most ~1,000 cuts: the programme is quadratic in them
    t = np.arange(0.0, float(asc[-1]) + d + step, step)
    big_i = np.interp(t, levels, integral)
    below = np.searchsorted(asc, t - d / 2.0, side="right")  # cells with r_p <= t - D/2
    above = np.searchsorted(asc, t + d / 2.0, side="left")  # cells with r_p < t + D/2
    best = np.full(t.size, -np.inf)
    best[0] = 0.0
    for b in range(1, t.size):
        cross = 2.0 * (big_i[b] - big_i[:b])
        discs = d * np.maximum(0, below[b] - above[:b])
        best[b] = float(np.max(best[:b] + np.maximum(cross, discs)))
    return float(best[-1])


def coupled_length_m(
    r_desc: npt.NDArray[np.float64], s: npt.NDArray[np.int64], params: PlanParams, cell_m: float, levels: int = 256
) -> npt.NDArray[np.float64]:
    """Fact (d) of the module docstring: per number of sorties ``s``, the least total length of sorties
    covering the cells at ``r_desc`` when the sorties reaching a level pay for the near cells they pick
    up (0 where no level says more; inf where ``s`` sorties cannot hold the far cells)."""
    p = params
    out = np.zeros(s.size)
    k = r_desc.size
    if k == 0 or not math.isfinite(p.usable_pct):
        return out
    d = cell_m
    r_min = float(r_desc[-1])
    cost = sortie_cost(p, r_min, d)
    sel_v = p.flight_drain_pct_s / p.speed_m_s
    h_e = cost.cell_pct
    sf = s.astype(np.float64)
    for i in np.unique(np.linspace(0, k - 1, min(levels, k)).round().astype(np.int64)).tolist():
        x, k_x = max(float(r_desc[i]), r_min), i + 1  # the k_x farthest cells, all at x or farther
        near = float(k - k_x)
        # n sorties holding them have slack(n) = slope n + const of battery left for other cells
        slope = p.usable_pct - cost.fixed_pct - sel_v * (2.0 * x - d)
        const = -k_x * (h_e + sel_v * d)
        cap = float(capacity(np.asarray([x]), r_min, p, d)[0])
        if slope <= 0 or cap < 1:
            return np.full(s.size, np.inf)  # a cell there fits no sortie
        lo = max(1, math.ceil(k_x / cap - 1e-9), math.ceil(-const / slope - 1e-9))

        def g(
            n: npt.NDArray[np.float64], x: float = x, near: float = near, slope: float = slope, const: float = const
        ) -> npt.NDArray[np.float64]:
            picked = np.full(n.shape, near) if h_e <= 0 else np.minimum(near, (slope * n + const) / h_e)
            out: npt.NDArray[np.float64] = np.maximum(0.0, 2.0 * x * n - d * picked) - 2.0 * r_min * n
            return out

        # g is convex (a maximum of lines, less one): its least over the integers >= lo is at lo or next to
        # a corner
        corners = [d * near / (2.0 * x)] if x > 0 else []
        if h_e > 0:
            corners.append((near * h_e - const) / slope)
            if 2.0 * x * h_e != d * slope:
                corners.append(d * const / (2.0 * x * h_e - d * slope))
        ns = {lo} | {c for b in corners if math.isfinite(b) for c in (math.floor(b), math.ceil(b)) if c > lo}
        cand = np.array(sorted(ns), dtype=np.float64)
        n_opt = float(cand[int(np.argmin(g(cand)))])
        g_s = g(np.minimum(n_opt, sf))  # below n_opt, g decreases: the least is at s itself
        out = np.maximum(out, np.where(sf < lo, np.inf, (k - sf) * d + 2.0 * sf * r_min + g_s))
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
    cost = sortie_cost(p, r_min, cell_m)
    f_t, h_t = cost.fixed_s, cost.cell_s
    v, d = p.speed_m_s, cell_m
    reach = reach_profile(r, r_min, p, d)
    if reach is None:
        return math.inf
    # pigeonhole: some drone covers c = ceil(j / N) of the j farthest cells, in q sorties or more
    j = np.arange(1, k + 1)
    c = -(-j // n)
    cap = capacity(r, r_min, p, d)
    q_min = np.where(np.isinf(cap), 1.0, np.ceil(c / np.where(np.isinf(cap), 1.0, cap)))
    s_cap = _most_sorties(p, n, k)
    if q_min.max() > (p.max_sorties or math.inf):
        return math.inf  # the pigeonhole's drone needs more sorties than it may fly
    q_cap = float(p.max_sorties) if p.max_sorties else math.inf
    q_hi = np.minimum(np.maximum(q_min, c.astype(np.float64)), q_cap)

    def drone_s(q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        out: npt.NDArray[np.float64] = q * f_t + c * h_t + (2.0 * r * q + (c - q) * d) / v + (q - 1.0) * p.swap_s
        return out

    pigeon = float(np.max(np.minimum(drone_s(q_min), drone_s(q_hi))))
    # the fleet's work over S sorties, spread over the drones
    s_min = int(reach[-1])
    s = np.arange(max(s_min, 1), min(k, s_cap) + 1, dtype=np.int64)
    c_cap = _most_cells(r_min, p, d, k)
    packed = packing_m(r, r_min, p, d) if math.isfinite(p.usable_pct) else None
    far = max(float(r[:: max(c_cap, 1)].sum()), math.fsum(packed or [float(r[0])]))
    length = max(band_length_m(r, reach, d), 2.0 * far)
    near = np.cumsum(r[::-1])[s - 1]  # the s nearest cells' distances: the least sum of the sorties' ends, halved
    flown = np.maximum(np.maximum(length, (k - s) * d + 2.0 * near), coupled_length_m(r, s, p, d))
    s, flown = s[np.isfinite(flown)], flown[np.isfinite(flown)]
    if s.size == 0:
        return math.inf
    if math.isfinite(p.usable_pct):  # S batteries hold what S sorties use at least
        enough = s * (p.usable_pct - cost.fixed_pct) >= k * cost.cell_pct + p.flight_drain_pct_s * flown / v - 1e-9
        if not enough.any():
            return math.inf
        s, flown = s[enough], flown[enough]
    work = k * h_t + s * f_t + flown / v
    swaps = np.maximum(0.0, s - n) * p.swap_s
    spread = float(np.min(work + swaps)) / n
    # with a limit, its price may stop short when the limit leaves no plan: both
    priced = max(priced_bound_s(r, p, d, drones=n, most_sorties=m) for m in {k, s_cap})
    return max(0.0, pigeon, spread, priced)


def _most_sorties(params: PlanParams, drones: int, k: int) -> int:
    """The most sorties a plan may fly: ``--max-sorties`` per drone, ``--batteries`` in all, one per cell."""
    out = k
    if params.max_sorties:
        out = min(out, params.max_sorties * drones)
    if params.batteries:
        out = min(out, params.batteries)
    return out


def _most_cells(r_min: float, params: PlanParams, cell_m: float, k: int) -> int:
    """The most cells one sortie can cover (its cells at least ``r_min`` from the bases)."""
    cap = float(capacity(np.asarray([r_min]), r_min, params, cell_m)[0])
    return k if math.isinf(cap) else max(1, min(int(cap), k))
