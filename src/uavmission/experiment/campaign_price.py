"""The priced term of the campaign bound (:mod:`.campaign_bound`, whose notation and facts (a), (b) it uses).

Price each cell by its level, ``h_t + σ(r_p)`` with ``σ >= 0`` nondecreasing. If no single sortie's cells
are priced above its cost ``f_t + W + c h_t + L / V`` (W: its share of a
swap), any plan pays at least the sum of the prices: drone d, flying q_d
sorties, lands last at ``T >= its sorties' times + (q_d - 1) W``, so
``N (T + W) >= Σ over the sorties of (time + W) >= K h_t + Σ_p σ(r_p)``.
The check, on a relaxation of every sortie: cut the levels into J zones
(equal widths up to the farthest cell), ``ρ_j`` cells in zone j, the least
of them at ``ℓ_j``. A sortie whose farthest cell is in zone t and which
covers ``m_j`` cells of zone j (``m_t >= 1``, ``m_j <= ρ_j``) has
``L >= 2 ℓ_t`` by (a) and ``L >= 2 ℓ_j + (C_j - 1) D`` by (b) at
``x = ℓ_j``, ``C_j = m_j + ... + m_t`` its cells at ``ℓ_j`` or beyond, and
``f_e + h_e C_0 + SEL L / V <= U``; let the m be reals. For a given L the
most it collects is greedy from the top zone down (σ grows with the
level; every constraint caps a C_j): ``C_j(L) = min(L / D + a_j, E(L),
ρ_j + ... + ρ_t)``, ``a_j`` the least over k in j..t of ``1 - 2 ℓ_k / D +
ρ_j + ... + ρ_(k-1)``, ``E(L) = (U - f_e - SEL L / V) / h_e``. The prices
collected less ``L / V`` are concave in L (each C_j is a least of lines,
the σ-steps are >= 0) with kinks only where a C_j's three lines cross, so
checking those lengths and the two ends, at most ``3 J + 2`` per top zone,
checks every sortie. The prices: the duals of the covering programme over
these patterns (``min Σ cost y`` with ``Σ m y >= ρ``; columns ``e_j -
e_(j+1)`` of cost 0 keep them nondecreasing), from a dual simplex that
keeps them feasible; whatever it returns, they are scaled down until the
check passes, so the bound rests on the check alone. With at most
``S_max`` sorties (``--max-sorties``, ``--batteries``), one more price ``μ >= 0`` per sortie: if every
pattern's prices are at most its cost + μ, the S sorties of a plan cost
at least ``Σ_p σ(r_p) - μ S >= Σ_p σ(r_p) - μ S_max``, so

    LB_priced = (K h_t + Σ_p σ(r_p) - μ S_max) / N - W

This is the fluid picture of a campaign: far sorties pick cells up on
their way out (up to two cells per D of the levels they cross, at no
extra length) until their battery is full, and the far levels, dense
with cells, pay D a cell; the far cells' high prices count that the
sorties that reach them are short of battery at every level at once (the
5 x 5 km ArduCopter square: +3.5 % over the bound's other terms). Only sorties
that cover a cell need counting against μ, at most K of them.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from ..params import PlanParams
from .sortie_cost import SortieCost, sortie_cost

FloatArray = npt.NDArray[np.float64]

# the priced bound's zones of levels: more raise it a little (5 x 5 km ArduCopter: +0.07 % from 32 to 64) and
# cost more (the patterns grow as J^2, the simplex's steps as J)
ZONES = 64


def _zones(r_desc: FloatArray, zones: int) -> tuple[FloatArray, FloatArray]:
    """The cells per zone of levels (``zones`` equal widths up to the farthest cell) and each zone's least
    cell level, for the zones holding a cell, nearest first."""
    asc = r_desc[::-1]
    edges = np.linspace(0.0, float(asc[-1]), zones + 1)[1:-1]
    zone = np.searchsorted(edges, asc, side="right")
    first = np.flatnonzero(np.diff(np.concatenate([[-1], zone])))  # asc is sorted: each zone's first cell
    count = np.diff(np.concatenate([first, [asc.size]])).astype(np.float64)
    least: FloatArray = asc[first]
    return count, least


def _patterns(
    count: FloatArray, least: FloatArray, params: PlanParams, cell_m: float, cost: SortieCost
) -> tuple[FloatArray, FloatArray] | None:
    """The relaxed sorties the prices are checked on (the module docstring): per top zone t and kink L,
    the cells taken per zone (rows) and the sortie's cost ``f_t + W + L / V``; None: a zone's cells fit
    no sortie."""
    p, d = params, cell_m
    sel_v = p.flight_drain_pct_s / p.speed_m_s
    room, h_e = p.usable_pct - cost.fixed_pct, cost.cell_pct
    longest = (room - h_e) / sel_v  # the top cell alone uses the rest
    rows: list[FloatArray] = []
    costs: list[FloatArray] = []
    for t in range(count.size):
        if 2.0 * least[t] > longest:
            return None
        below = np.concatenate([[0.0], np.cumsum(count[: t + 1])])  # below[j]: the cells of zones < j
        # C_j(L) = min(L / D + a_j, E(L), c_j): the most cells at zones >= j
        a = np.minimum.accumulate((1.0 - 2.0 * least[: t + 1] / d + below[: t + 1])[::-1])[::-1] - below[: t + 1]
        c = below[t + 1] - below[: t + 1]
        if h_e > 0:
            kinks = [(room / h_e - a) / (1.0 / d + sel_v / h_e), d * (c - a), (room - h_e * c) / sel_v]
        else:
            kinks = [d * (c - a)]
        length = np.unique(np.clip(np.concatenate([*kinks, [2.0 * least[t], longest]]), 2.0 * least[t], longest))
        most = np.minimum(length[:, None] / d + a[None, :], c[None, :])
        if h_e > 0:
            most = np.minimum(most, ((room - sel_v * length) / h_e)[:, None])
        taken = np.zeros((length.size, count.size))
        taken[:, : t + 1] = most - np.concatenate([most[:, 1:], np.zeros((length.size, 1))], axis=1)
        rows.append(taken)
        costs.append(cost.fixed_s + p.swap_s + length / p.speed_m_s)
    return np.vstack(rows), np.concatenate(costs)


def _covering_duals(a: FloatArray, cost: FloatArray, need: FloatArray, iterations: int) -> FloatArray:
    """Duals ``y >= 0`` with ``a^T y <= cost`` (nearly) and ``need . y`` large, for ``min cost . x`` over
    ``a x >= need, x >= 0`` (``cost >= 0``): the dual simplex from the surplus basis, which keeps the duals
    feasible at every step; callers check them anyway."""
    rows, n = a.shape
    g = np.hstack([-a, np.eye(rows)])
    c = np.concatenate([cost, np.zeros(rows)])
    basis = np.arange(n, n + rows)
    binv = np.eye(rows)
    reduced = c.copy()
    tol = 1e-9 * max(1.0, float(np.abs(need).max()))
    slack = 1e-9 * max(1.0, float(np.abs(c).max()))
    for step_no in range(iterations):
        if step_no % 64 == 63:  # afresh now and then: the updates below drift
            try:
                binv = np.linalg.inv(g[:, basis])
            except np.linalg.LinAlgError:
                break
            reduced = c - (c[basis] @ binv) @ g
        x = binv @ -need
        r = int(np.argmin(x))
        if x[r] >= -tol:
            break
        row = binv[r] @ g
        neg = row < -1e-9 * max(1.0, float(np.abs(row).max()))
        neg[basis] = False
        if not neg.any():
            break
        # Harris's ratio test: of the columns within a small tolerance of the least ratio, the largest pivot
        ok = np.maximum(reduced, 0.0)
        step = float(np.min(np.where(neg, (ok + slack) / np.where(neg, -row, 1.0), np.inf)))
        e = int(np.argmax(np.where(neg & (ok <= step * -row), -row, 0.0)))
        col = binv @ g[:, e]
        if abs(col[r]) < 1e-12:
            break
        reduced = reduced - (reduced[e] / row[e]) * row  # the leaving column's row entry is 1: it gets the step
        reduced[e] = 0.0
        binv[r] /= col[r]
        binv -= np.outer(np.where(np.arange(rows) == r, 0.0, col), binv[r])
        basis[r] = e
    out: FloatArray = -(c[basis] @ binv)
    return out


def priced_bound_s(
    r_desc: FloatArray, params: PlanParams, cell_m: float, *, drones: int, most_sorties: int, zones: int = ZONES
) -> float:
    """The priced bound of the module docstring (seconds) for cells at levels ``r_desc`` (descending) and a
    finite battery (0 without); ``most_sorties``: the most sorties a plan may fly; inf: some cell fits no
    sortie."""
    p = params
    k = r_desc.size
    if k == 0 or not math.isfinite(p.usable_pct):
        return 0.0
    cost = sortie_cost(p, float(r_desc[-1]), cell_m)
    count, least = _zones(r_desc, zones)
    found = _patterns(count, least, p, cell_m, cost)
    if found is None:
        return math.inf
    taken, sortie_s = found
    j = count.size
    # the prices per zone, nondecreasing (columns e_i - e_(i+1) of cost 0), and the price of a sortie when
    # their number is limited (a row -1 per pattern, need -most_sorties)
    steps = np.zeros((j, j - 1))
    steps[np.arange(j - 1), np.arange(j - 1)], steps[np.arange(1, j), np.arange(j - 1)] = 1.0, -1.0
    a = np.hstack([taken.T, steps])
    c = np.concatenate([sortie_s, np.zeros(j - 1)])
    need = count
    if most_sorties < k:
        a = np.vstack([a, np.concatenate([-np.ones(taken.shape[0]), np.zeros(j - 1)])])
        need = np.concatenate([count, [-float(most_sorties)]])
    y = np.maximum(_covering_duals(a, c, need, iterations=20 * j + 100), 0.0)
    price = np.minimum.accumulate(y[:j][::-1])[::-1]  # nondecreasing, at most the duals
    per_sortie = float(y[j]) if y.size > j else 0.0
    # the check: every relaxed sortie's prices at most its cost (+ the sortie's price); else scale them down
    collected = taken @ price
    scale = min(1.0, float(np.min((sortie_s + per_sortie) / np.maximum(collected, 1e-300))))
    value = scale * float(count @ price) - per_sortie * min(most_sorties, k)
    return max(0.0, (k * cost.cell_s + value) / drones - p.swap_s)
