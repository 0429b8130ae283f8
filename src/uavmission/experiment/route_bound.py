"""A route-based lower bound on the makespan: a covering LP over walks, certified by a dual check.

Benchmark and analysis use only (10 s to 2.5 min of CPU per paper instance); ``plan`` never calls it.

*Walks.* A walk leaves a base, hovers at a sequence of free cells (repeats allowed, except, with
``two_cycles``, a step straight back ``i -> j -> i`` along a near leg) and lands at a base (any base); its
time is the sum over its legs of the straight length / V plus HT per hover. Every drone of every plan flies
such a walk or a longer one: list the cells it covers in the order it covers them; its real legs (detours
round no-fly zones, stops at a base between sorties, the battery) are at least the straight ones, and it
hovers HT at each of them. Such a list never repeats a cell, so forbidding a step straight back loses no
plan.

*Rounding.* Each leg's time, hover included, is rounded DOWN to a multiple of the step ``delta``
(``w_ij = floor((d_ij / V + HT) / delta)``, from the nearest base to the first cell and from the last
cell to the nearest base likewise), and a walk's rounded time is the sum of its legs'. A sum of
values rounded down is at most the sum of the values, so every walk flying in time ``<= T`` has rounded
time ``<= floor(T / delta)`` buckets: the rounded walks with at most that many buckets include every
real one, and the most they collect is at least the most a real one does. (The floor is taken with a
``1e-9`` slack so that 10.999999999 s stays 11 s; the bound returned is lowered by that slack times the
most legs a walk can have.)

*Certificate.* Give each cell a price ``pi_i >= 0`` and let ``P(pi, T)`` be the most a rounded walk
of at most ``floor(T / delta)`` buckets collects, each visit paying its cell's price. Any plan of N
drones landing by T is N walks covering every cell, so ``N P(pi, T) >= sum(pi)``: if ``sum(pi) > N
P(pi, T)``, no plan lands by T. P is computed exactly by a DP over (bucket, last cell) on the complete
graph of the cells and the base (the best and the second best label with another predecessor, so that
no step goes straight back); it yields P for every budget at once, so one set of prices proves the
bound for the whole range of T below the first budget where ``N P >= sum(pi)``. The bound rests on this
check alone, in whatever way the prices were found.

*Prices.* Column generation on ``min sum x_r`` over walks r of at most ``floor(T / delta)`` buckets,
``sum_r a_ir x_r >= 1`` (``a_ir``: visits of cell i): the restricted master's duals (:mod:`.route_master`, HiGHS),
smoothed, priced first by the same DP on a sparse graph (legs of up to ``pricing_cells`` cells: fast,
heuristic) and, when that finds no column or the prices look able to prove T, on the complete one (exact:
the check). Between makespans the columns are kept (those of more buckets than the new budget masked). The
makespan T is chosen by a search from the pigeonhole/crossing bound ``lb_s`` up to an upper value: up from
the last proved value, by a growing step, while prices prove it; by bisection once a T was not proved
(the master's LP fell to N, or the pricings ran out).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..grid import Grid
from .lower_bound import lower_bound_s, nearest_base_m
from .route_master import Master

XY = tuple[float, float]
FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

_FLOOR_SLACK = 1e-9  # see the module docstring: 10.999999999 s of legs is 11 s
_NEG = -np.inf


@dataclass(frozen=True)
class Legs:
    """The rounded walks' graph: nodes 0..K-1 the cells, K the base (start), K+1 a dummy that never holds
    a walk. ``weight[i, j]``: buckets of the leg i -> j with the hover at j (row K: from the nearest base);
    ``end[j]``: buckets of the leg from j to the nearest base; ``dist_m[i, j]``: the straight length of the
    leg between cells i and j."""

    step_s: float
    weight: IntArray
    end: IntArray
    dist_m: FloatArray

    @property
    def cells(self) -> int:
        return int(self.end.size)


def legs(centres: FloatArray, bases: Sequence[XY], *, speed_m_s: float, hover_s: float, step_s: float) -> Legs:
    """Each leg's time rounded down to buckets of ``step_s`` (shrunk, if need be, so that a leg between two
    cells takes at least one bucket)."""
    xy = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    k = xy.shape[0]
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    r = nearest_base_m(xy, bases)
    off = np.where(np.eye(k, dtype=bool), np.inf, d)
    least_s = float(off.min()) / speed_m_s + hover_s if k > 1 else math.inf
    step = min(step_s, least_s) if math.isfinite(least_s) else step_s
    weight = np.zeros((k + 2, k), dtype=np.int64)
    with np.errstate(invalid="ignore"):
        weight[:k] = np.floor((d / speed_m_s + hover_s) / step + _FLOOR_SLACK).astype(np.int64)
    weight[k] = np.floor((r / speed_m_s + hover_s) / step + _FLOOR_SLACK).astype(np.int64)
    end = np.floor(r / speed_m_s / step + _FLOOR_SLACK).astype(np.int64)
    return Legs(step_s=step, weight=weight, end=end, dist_m=d)


def predecessors(lg: Legs, near_m: float, *, far: bool) -> tuple[IntArray, IntArray]:
    """``(near, far)``: ``near[q, j]`` the q-th node a walk may come to cell j from, the base and the cells
    within ``near_m`` of j (a symmetric relation); ``far[q, j]`` the other cells (none if not ``far``: the
    sparse graph of the heuristic pricing). Short columns are padded with the dummy node."""
    k = lg.cells
    close = lg.dist_m <= near_m * (1 + 1e-9)
    np.fill_diagonal(close, False)
    other = ~close
    np.fill_diagonal(other, False)

    def pack(mask: npt.NDArray[np.bool_], lead: int | None) -> IntArray:
        lists = [np.flatnonzero(mask[:, j]) for j in range(k)]
        if lead is not None:
            lists = [np.r_[lead, c] for c in lists]
        rows = max((c.size for c in lists), default=0)
        out = np.full((max(rows, 1), k), k + 1, dtype=np.int64)
        for j, c in enumerate(lists):
            out[: c.size, j] = c
        return out

    return pack(close, k), pack(other if far else np.zeros_like(other), None)


@dataclass
class Labels:
    """The DP's labels: ``v1[pad + b, j]`` the most a rounded walk ending with a hover at j after exactly b
    buckets collects, ``p1`` its last leg's start; ``v2``/``p2`` the best with another start (two-cycle
    elimination; None without it)."""

    pad: int
    v1: FloatArray
    p1: IntArray
    v2: FloatArray | None
    p2: IntArray | None
    near: npt.NDArray[np.bool_]  # near[i, j]: the leg i -> j is near (its two-cycles are forbidden)


def walk_dp(pi: FloatArray, lg: Legs, preds: tuple[IntArray, IntArray], horizon: int, *, two_cycles: bool) -> Labels:
    """Labels for every bucket up to ``horizon``, vectorised over blocks of buckets shorter than the
    shortest leg between two cells (a block depends only on the buckets before it).

    Two-cycle elimination on the near legs only: a walk may come back at once along a far leg (a few more
    walks, so P only grows: still a bound). Near being symmetric, a label whose last leg is far is never
    extended back along it by a near leg, so its second label is never read; a label whose last leg is
    near gets, as its second, the best of the near ones with another start and of all the far ones."""
    k = lg.cells
    nodes = k + 2
    near, far = preds
    cols = np.arange(k)[None, :]

    def weights(p: IntArray) -> IntArray:
        w = lg.weight[np.minimum(p, k), cols].copy()
        w[p == k + 1] = 0
        return w

    wn, wf = weights(near), weights(far)
    cell_leg = np.r_[wn[near < k], wf[far < k]]
    block = max(1, int(cell_leg.min())) if cell_leg.size else horizon + 1
    pad = int(max(wn.max(), wf.max(), lg.end.max(), 1))
    rows = pad + horizon + 1
    v1 = np.full((rows, nodes), _NEG)
    p1 = np.full((rows, nodes), -1, dtype=np.int64)
    v1[pad, k] = 0.0  # at the base at time 0
    v2 = np.full((rows, nodes), _NEG) if two_cycles else None
    p2 = np.full((rows, nodes), -1, dtype=np.int64) if two_cycles else None
    f1, fp1 = v1.reshape(-1), p1.reshape(-1)
    f2 = v2.reshape(-1) if v2 is not None else None
    # (target, predecessor) layout: the reductions run along the last, contiguous axis
    nt, ft = np.ascontiguousarray(near.T), np.ascontiguousarray(far.T)
    lin_n = nt - np.ascontiguousarray(wn.T) * nodes  # flat index less (pad + b) * nodes
    lin_f = ft - np.ascontiguousarray(wf.T) * nodes
    target = np.arange(k)[None, :, None]
    jj = np.arange(k)[None, :]
    has_far = bool((far < k).any())

    def pick(values: FloatArray, at: IntArray) -> FloatArray:
        nb, kk, q = values.shape
        out: FloatArray = values.reshape(-1, q)[np.arange(nb * kk), at.reshape(-1)].reshape(nb, kk)
        return out

    for b0 in range(0, horizon + 1, block):
        r = pad + np.arange(b0, min(b0 + block, horizon + 1))
        base = r[:, None, None] * nodes
        flat = base + lin_n[None]
        cand = f1[flat]
        if f2 is not None:
            cand = np.where(fp1[flat] == target, f2[flat], cand)
        a1 = cand.argmax(axis=2)
        m1 = pick(cand, a1)
        q1 = nt[jj, a1]
        if has_far:
            cf = f1[base + lin_f[None]]
            af = cf.argmax(axis=2)
            mf = pick(cf, af)
            qf = ft[jj, af]
        else:
            mf = np.full_like(m1, _NEG)
            qf = q1
        top_far = mf > m1
        best = np.where(top_far, mf, m1)
        v1[r, :k] = best + pi[None, :]
        p1[r, :k] = np.where(np.isfinite(best), np.where(top_far, qf, q1), -1)
        if v2 is not None and p2 is not None:
            np.put_along_axis(cand, a1[:, :, None], _NEG, axis=2)
            a2 = cand.argmax(axis=2)
            m2 = pick(cand, a2)
            q2 = nt[jj, a2]
            # the best start but p1's: the far best if p1 is near (m1 and the near second), else m1
            sec_far = mf > m2
            second = np.where(top_far, m1, np.where(sec_far, mf, m2))
            qs = np.where(top_far, q1, np.where(sec_far, qf, q2))
            v2[r, :k] = second + pi[None, :]
            p2[r, :k] = np.where(np.isfinite(second), qs, -1)
    close = np.zeros((nodes, k), dtype=bool)
    close[near, np.broadcast_to(cols, near.shape)] = True
    return Labels(pad=pad, v1=v1, p1=p1, v2=v2, p2=p2, near=close)


def best_by_budget(lab: Labels, lg: Legs, horizon: int) -> FloatArray:
    """``P[c]``: the most a rounded walk of at most c buckets (landing included) collects, c = 0..horizon."""
    k = lg.cells
    c = np.arange(horizon + 1)
    src = c[:, None] - lg.end[None, :]
    ok = src >= 0
    got = np.where(ok, lab.v1[lab.pad + np.where(ok, src, 0), np.arange(k)[None, :]], _NEG)
    best: FloatArray = np.maximum.accumulate(got.max(axis=1))
    return best


def certified_s(pi: FloatArray, best: FloatArray, drones: int, step_s: float) -> float:
    """The largest makespan these prices prove (module docstring): every T below ``c * step`` with c the
    first budget where ``N P[c] >= sum(pi)``; the slack of the floors taken off."""
    total = float(pi.sum())
    if total <= 0:
        return 0.0
    enough = drones * best * (1 + 1e-12) >= total * (1 - 1e-12)
    c = int(np.argmax(enough)) if enough.any() else best.size
    return max(0.0, c * step_s - best.size * _FLOOR_SLACK * step_s)


def extract(lab: Labels, lg: Legs, end_bucket: int, cell: int) -> list[int]:
    """The walk of label 1 at (``end_bucket``, ``cell``), its cells in order."""
    k = lg.cells
    out: list[int] = []
    b, j, second = end_bucket, cell, False
    while True:
        out.append(j)
        p = lab.p2 if second and lab.p2 is not None else lab.p1
        i = int(p[lab.pad + b, j])
        if i == k or i < 0:
            break
        prev = b - int(lg.weight[i, j])
        second = lab.p2 is not None and bool(lab.near[i, j]) and int(lab.p1[lab.pad + prev, i]) == j
        b, j = prev, i
    out.reverse()
    return out


def best_walks(lab: Labels, lg: Legs, budget: int, most: int) -> list[tuple[float, list[int], int]]:
    """Up to ``most`` walks of at most ``budget`` buckets, the best ending at each of the best end cells:
    (collected, cells, rounded buckets)."""
    k = lg.cells
    last = budget - lg.end
    out: list[tuple[float, list[int], int]] = []
    vals = np.full(k, _NEG)
    at = np.zeros(k, dtype=np.int64)
    for j in np.flatnonzero(last >= 0):
        col = lab.v1[lab.pad : lab.pad + int(last[j]) + 1, j]
        b = int(np.argmax(col))
        vals[j], at[j] = col[b], b
    for j in np.argsort(-vals)[:most]:
        if not np.isfinite(vals[j]):
            break
        cells = extract(lab, lg, int(at[j]), int(j))
        out.append((float(vals[j]), cells, int(at[j] + lg.end[j])))
    return out


@dataclass
class RouteBound:
    """The bound and how it was found."""

    bound_s: float
    lb_s: float
    step_s: float
    makespans_tried: list[float] = field(default_factory=list)
    pricings: int = 0
    exact_pricings: int = 0
    columns: int = 0


@dataclass
class _Columns:
    """The walks found so far, in the master and by rounded buckets."""

    master: Master
    buckets: list[int]
    seen: set[tuple[int, ...]]

    def add(self, found: list[tuple[float, list[int], int]], k: int) -> int:
        """Add the walks not yet among the columns; how many were new."""
        new: list[IntArray] = []
        for _, cells, buckets in found:
            key = tuple(cells)
            if key in self.seen:
                continue
            self.seen.add(key)
            new.append(np.bincount(cells, minlength=k))
            self.buckets.append(buckets)
        if new:
            self.master.add(np.stack(new, axis=1).astype(np.float64))
        return len(new)


def route_bound(
    centres: npt.ArrayLike,
    bases: Sequence[XY],
    *,
    drones: int,
    speed_m_s: float,
    hover_s: float,
    cell_m: float,
    upper_s: float | None = None,
    step_s: float = 0.5,
    two_cycles: bool = True,
    near_cells: float = 3.0,
    pricing_cells: float = 3.0,
    columns_per_pricing: int = 96,
    rounds: int = 10,
    iterations: int | None = None,
    rel: float = 4e-3,
    first_step: float = 0.01,
    smooth: float = 0.8,
) -> RouteBound:
    """The route bound (module docstring) of the cells at ``centres`` (K x 2, metres) and its record.

    ``upper_s``: a makespan some plan achieves (default 1.3 lb_s): the DP's horizon and the search's top;
    ``near_cells``: the radius, in cells, of the legs whose two-cycles the exact DP forbids;
    ``pricing_cells``: the radius of the legs of the heuristic pricing's walks; ``rounds``: makespans
    tried; ``iterations``: pricings per makespan (default max(40, cells / 5): column generation takes
    about that many to settle at the lowest makespans; with 40, no price proved lb_s on 900 x 900 m);
    ``rel``: the search stops when the bracket is this narrow; ``first_step``: the search's first step up
    (relative, doubling while prices prove T); ``smooth``: the weight of the best prices so far in the
    prices priced (:func:`_price`)."""
    xy = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    lb = lower_bound_s(xy, bases, drones=drones, speed_m_s=speed_m_s, hover_s=hover_s, cell_m=cell_m)
    out = RouteBound(bound_s=lb, lb_s=lb, step_s=step_s)
    k = xy.shape[0]
    if k == 0 or drones < 1:
        return out
    lg = legs(xy, bases, speed_m_s=speed_m_s, hover_s=hover_s, step_s=step_s)
    out.step_s = lg.step_s
    top = (1.3 * lb if upper_s is None else max(upper_s, lb)) + lg.step_s
    horizon = math.floor(top / lg.step_s) + 1
    exact = predecessors(lg, near_cells * cell_m, far=True)
    sparse = predecessors(lg, pricing_cells * cell_m, far=False)
    pricings = max(40, k // 5) if iterations is None else iterations
    cols = _Columns(master=Master(k), buckets=[], seen=set())
    cols.add([(0.0, [j], int(lg.weight[k, j] + lg.end[j])) for j in range(k)], k)
    lo, hi = lb, math.inf
    t, grow = lb, first_step
    for _ in range(rounds):
        out.makespans_tried.append(t)
        budget = math.floor(t / lg.step_s + _FLOOR_SLACK)
        # no prices prove a makespan at or above hi (the LP there fell to N, or the search will not go there)
        reach = horizon if math.isinf(hi) else min(horizon, math.floor(hi / lg.step_s + _FLOOR_SLACK) + 1)
        proved = _price(
            lg, cols, budget, reach, drones, (exact, sparse), two_cycles, columns_per_pricing, pricings, out, smooth
        )
        lo = max(lo, proved)
        if proved <= t:  # the LP fell to N, or no proof within the pricings: look lower
            hi = min(hi, t)
        if lo >= top - lg.step_s or hi - lo <= rel * lo:
            break
        if math.isfinite(hi):
            t = 0.5 * (lo + hi)
        else:
            t, grow = lo * (1 + grow) + lg.step_s, 2 * grow
        t = min(t, top)
    out.bound_s = max(lb, lo)
    out.columns = cols.master.columns
    return out


def _price(
    lg: Legs,
    cols: _Columns,
    budget: int,
    horizon: int,
    drones: int,
    graphs: tuple[tuple[IntArray, IntArray], tuple[IntArray, IntArray]],
    two_cycles: bool,
    per_pricing: int,
    iterations: int,
    rec: RouteBound,
    smooth: float,
) -> float:
    """Column generation at ``budget`` buckets: the most any prices found proved (at most the budget if
    the master's LP fell to N, then no prices prove it, or the pricings ran out).

    Prices are smoothed (Wentges): the pricing runs at ``smooth`` x the best prices so far (by the
    sparse pricing's Farley ratio ``sum(pi) / P``) + the rest x the master's duals, which damps the
    duals' swings that make column generation tail off; when that finds no column the master's own
    duals are priced. The exact DP runs on the best prices once their sparse ratio exceeds N (it can
    then prove the budget) and on the master's duals when the sparse pricing finds nothing."""
    k = lg.cells
    exact, sparse = graphs
    proved = 0.0
    cols.master.allow(np.asarray(cols.buckets) <= budget)
    centre: FloatArray | None = None
    best_ratio, checked = 0.0, -1.0
    for _ in range(iterations):
        duals, value = cols.master.solve()
        if value <= drones * (1 + 1e-9):
            return proved
        tries = [duals] if centre is None else [smooth * centre + (1 - smooth) * duals, duals]
        fresh = 0
        for pi in tries:
            rec.pricings += 1
            lab = walk_dp(pi, lg, sparse, budget, two_cycles=two_cycles)
            found = best_walks(lab, lg, budget, per_pricing)
            if found and found[0][0] > 0:
                ratio = float(pi.sum()) / found[0][0]
                if ratio > best_ratio:
                    centre, best_ratio = pi, ratio
            fresh = cols.add([w for w in found if float(duals[w[1]].sum()) > 1 + 1e-7], k)
            if fresh:
                break
        if centre is not None and best_ratio > drones and best_ratio > checked:
            checked = best_ratio
            rec.exact_pricings += 1
            lab = walk_dp(centre, lg, exact, horizon, two_cycles=two_cycles)
            proved = max(proved, certified_s(centre, best_by_budget(lab, lg, horizon), drones, lg.step_s))
            if proved > budget * lg.step_s:
                return proved
        if not fresh and cols.master.complete:
            rec.exact_pricings += 1
            lab = walk_dp(duals, lg, exact, horizon, two_cycles=two_cycles)
            proved = max(proved, certified_s(duals, best_by_budget(lab, lg, horizon), drones, lg.step_s))
            if proved > budget * lg.step_s:
                return proved
            found = [w for w in best_walks(lab, lg, budget, per_pricing) if w[0] > 1 + 1e-7]
            if not cols.add(found, k):
                return proved
    return proved


def route_lower_bound_s(
    grid: Grid,
    bases: Sequence[XY],
    *,
    drones: int,
    speed_m_s: float,
    hover_s: float,
    upper_s: float | None = None,
    step_s: float = 0.5,
    two_cycles: bool = True,
) -> float:
    """The route bound (seconds) for the free cells of ``grid``, at least :func:`grid_lower_bound_s`."""
    return route_bound(
        grid.points(grid.free_flats()),
        bases,
        drones=drones,
        speed_m_s=speed_m_s,
        hover_s=hover_s,
        cell_m=grid.cell_m,
        upper_s=upper_s,
        step_s=step_s,
        two_cycles=two_cycles,
    ).bound_s
