"""Separation between drones over time: the closest approach and conflicts.

Two drones *conflict* at a moment when they are closer than ``horizontal_m``
horizontally while closer than ``vertical_m`` vertically. The check
compares every pair at every sample, on the ground too (before take-off on
the pad, after landing on the landing pad).

With ``window_s`` the check is robust to timing: drone i at time t is
compared with drone j at every time within ``window_s(t)`` of t. The
scheduler uses that to keep its promise when the real vehicle runs a few
seconds ahead of or behind the model; ``check`` uses the plain definition.

How :class:`Conflicts` finds the first conflict without comparing every
sample with every moment of its window (on a 10 km field, 8 drones flying
15 hours each, a window of +-9 minutes): which sample of one flight is ever
near which of the other's is found once per pair of base tracks
(``spatial.py``), whatever the delays and waits; a delay or a wait only moves
where those samples are on the common clock (``tracks.Flight``). A sample of
the candidate at g (or a stretch it stays put, from g0 to g1) near a sample
of the other at j (or a stretch from j0 to j1) conflicts at the first g at
which the window ``[g - S(g), g + S(g)]`` reaches the other's stretch, S(g)
the window in whole samples; as ``g + S(g)`` grows and ``g - S(g)`` never
falls (the window grows slower than time), that first g is found by one
binary search. Exactly the definition (tests/test_schedule_separation.py
compares it with a brute-force search).

Told the candidate's earliest take-off E, the index keeps of a flight that
landed before E - S(E) (``g - S(g)`` never falls) only where it landed, a
point there for ever: a campaign's sortie is then compared in time with the
few flights in the air around it, not with every earlier sortie (5 x 5 km,
ArduCopter, 320 sorties: schedule 20 -> 4 s, the same schedule).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .spatial import FloatArray, IntArray, Positions
from .tracks import Flight, Placed, Track

CHUNK = 2048  # near pairs looked at first for a conflict; then twice as many each time
INF = np.int64(1) << 62  # a stretch at either end of a flight: it stays there for ever (positions clip)


@dataclass(frozen=True, kw_only=True)
class Approach:
    """The closest two drones come horizontally while within the vertical band."""

    drone_a: int
    drone_b: int
    t_s: float
    horizontal_m: float
    vertical_m: float
    x_m: float  # where: the midpoint, frame metres
    y_m: float


def _horizon(tracks: Sequence[Track], delays: Sequence[int]) -> int:
    return max((len(t.xyz) + d for t, d in zip(tracks, delays, strict=True)), default=0)


def closest_approach(tracks: Sequence[Track], delays: Sequence[int], *, vertical_m: float) -> Approach | None:
    """The pair and moment of the smallest horizontal distance among moments within ``vertical_m``
    vertically (None with fewer than two drones, or when no two are ever that close vertically)."""
    n = len(tracks)
    if n < 2:
        return None
    g = np.arange(_horizon(tracks, delays))
    pos = np.stack([t.at(g, d) for t, d in zip(tracks, delays, strict=True)])  # (n, G, 3)
    best: Approach | None = None
    for a in range(n - 1):
        dxy = pos[a + 1 :, :, :2] - pos[a, :, :2]
        h = np.hypot(dxy[..., 0], dxy[..., 1])
        dz = np.abs(pos[a + 1 :, :, 2] - pos[a, :, 2])
        h = np.where(dz < vertical_m, h, np.inf)
        k = int(np.argmin(h))
        b_off, gi = divmod(k, h.shape[1])
        hv = float(h[b_off, gi])
        if np.isfinite(hv) and (best is None or hv < best.horizontal_m):
            b = a + 1 + b_off
            mid = (pos[a, gi] + pos[b, gi]) / 2
            best = Approach(
                drone_a=tracks[a].drone,
                drone_b=tracks[b].drone,
                t_s=gi * tracks[a].dt_s,
                horizontal_m=hv,
                vertical_m=float(dz[b_off, gi]),
                x_m=float(mid[0]),
                y_m=float(mid[1]),
            )
    return best


def conflicts_with(
    cand: Track,
    delay: int,
    others: Sequence[Placed | Flight],
    *,
    horizontal_m: float,
    vertical_m: float,
    window_s: Callable[[np.ndarray], np.ndarray] | None = None,
    from_g: int = 0,
    until_g: int | None = None,
    clock: int = 0,
) -> int | None:
    """The first global sample at which ``cand`` (started ``delay`` samples late) conflicts with any of
    ``others`` (tracks already placed on the common clock, or flights), or None. ``window_s(t)`` widens the
    comparison in time (see the module docstring). Samples before ``from_g`` are taken as checked
    already, and none from ``until_g`` on are checked. A pair's timing drift counts from the earlier
    of their ``clock`` samples (the common start, or a later sortie's own take-off: each sortie is
    started on time). (:class:`Conflicts` with every track as a flight without holds.)"""
    if not others or horizontal_m <= 0 or vertical_m <= 0:
        return None
    # a Flight (placed_of) is indexed already (on cells of at least the separation): every index on its cells
    cell = next((o.base.cell_m for o in others if isinstance(o, Flight)), horizontal_m)
    flights = [o if isinstance(o, Flight) else Flight(base=Positions(o.xyz, cell), clock=o.clock) for o in others]
    index = Conflicts(flights, horizontal_m=horizontal_m, vertical_m=vertical_m, window_s=window_s, dt_s=cand.dt_s)
    return index.first(Flight(base=Positions(cand.xyz, cell), delay=delay, clock=clock), from_g, until_g)


class Conflicts:
    """Flights placed on the common clock, and where a candidate flight first conflicts with any of them.

    Built once for the flights placed so far; each candidate base track is compared with them once
    (and each place it holds at, once), and every delay and wait of it is then a few passes over the
    pairs of samples that are near, in the order of the candidate's samples, ``chunk`` of them first and
    twice as many each time, until the first conflict. The flights' bases must be indexed on cells of at
    least ``horizontal_m``."""

    def __init__(
        self,
        others: Sequence[Flight],
        *,
        horizontal_m: float,
        vertical_m: float,
        window_s: Callable[[np.ndarray], np.ndarray] | None,
        dt_s: float,
        chunk: int = CHUNK,
        earliest_g: int = 0,
    ) -> None:
        self.chunk = chunk
        self.horizontal_m, self.vertical_m = horizontal_m, vertical_m
        self.window_s, self.dt_s = window_s, dt_s
        self.active = horizontal_m > 0 and vertical_m > 0
        self._window = np.zeros(0, dtype=np.int64)  # S(x): the window x samples after the clock, in samples
        self._reach = np.zeros(0, dtype=np.int64)  # x + S(x)
        self.earliest_g = max(earliest_g, 0)
        self.horizon = max((o.horizon for o in others), default=0)
        # a flight that has landed before the earliest moment any sample from earliest_g on is compared with
        # (g - S(g) never falls, and S counted from a later clock is smaller) is only ever seen where it landed
        self._grow(self.earliest_g + 1)
        seen_from = self.earliest_g - int(self._window[self.earliest_g])
        self.others = [o for o in others if o.horizon - 1 >= seen_from]
        landed = {o.final.tobytes(): o.final for o in others if o.horizon - 1 < seen_from}
        self._landed: list[FloatArray] = list(landed.values())  # positions of the landed: there for ever
        # every other flight's samples on the common clock, as stretches [j0, j1] (its ends: for ever)
        self._bases: list[tuple[IntArray, IntArray]] = []
        self._runs: list[list[tuple[int, int, FloatArray]]] = []
        for o in self.others:
            bases, runs = _stretches(o)
            self._bases.append(bases)
            self._runs.append(runs)
        self._by_base: dict[int, tuple[IntArray, IntArray, IntArray, IntArray]] = {}
        self._by_point: dict[bytes, tuple[IntArray, IntArray, IntArray]] = {}

    def first(self, cand: Flight, from_g: int = 0, until_g: int | None = None) -> int | None:
        """The first global sample from ``from_g`` (and before ``until_g``) at which ``cand`` conflicts with
        one of the placed flights, or None."""
        if not (self.others or self._landed) or not self.active:
            return None
        horizon = max(self.horizon, cand.horizon)
        if until_g is not None:
            horizon = min(horizon, until_g)
        lo_g = max(from_g, self.earliest_g)
        if lo_g >= horizon:
            return None
        self._grow(horizon + 1)
        best = INF
        for a, b, p in cand.runs():  # the pad and the holds: a handful
            lo, hi = max(a, lo_g), min(b if b < cand.horizon - 1 else int(INF), horizon - 1)
            if lo > hi:
                continue
            j0, j1, clocks = self._near_point(p)
            if j0.size:
                n = j0.size
                best = min(best, self._earliest(np.full(n, lo), np.full(n, hi), j0, j1, np.minimum(clocks, cand.clock)))
        # the base samples: the pairs in the order of the candidate's samples, so in the order of their times (a
        # base sample's conflict is at its own time, the last one's at or after it): the first chunk that
        # conflicts holds the first conflict, and none before from_g (or after one found already) is looked at
        i, j0, j1, clocks = self._near_base(cand.base)
        held = cand.length - len(cand.base)
        at = int(np.searchsorted(i, lo_g - cand.delay - held, side="left"))  # no sample before it is at lo_g or later
        size = self.chunk
        while at < i.size:
            sel = slice(at, at + size)
            g = cand.base_samples(i[sel])
            if int(g[0]) >= best:
                break
            g1 = np.where(g >= cand.horizon - 1, INF, g)
            hit = self._earliest(np.maximum(g, lo_g), np.minimum(g1, horizon - 1), j0[sel], j1[sel],
                                 np.minimum(clocks[sel], cand.clock))  # fmt: skip
            best = min(best, hit)
            if hit < INF:
                break
            at += size
            size *= 2
        return None if best >= INF else int(best)

    def _near_base(self, base: Positions) -> tuple[IntArray, IntArray, IntArray, IntArray]:
        """Every pair of a sample of ``base`` and a stretch of a placed flight that are near: the sample, the
        stretch's ends and the flight's clock."""
        if base.uid not in self._by_base:
            i_s: list[IntArray] = []
            j0_s: list[IntArray] = []
            j1_s: list[IntArray] = []
            c_s: list[IntArray] = []
            h, v = self.horizontal_m, self.vertical_m
            for o, (bj0, bj1), runs in zip(self.others, self._bases, self._runs, strict=True):
                i, j = base.near(o.base, h, v)
                i_s.append(i)
                j0_s.append(bj0[j])
                j1_s.append(bj1[j])
                count = i.size
                for a, b, p in runs:
                    k = base.near_point(p, h, v)
                    i_s.append(k)
                    j0_s.append(np.full(k.size, a, dtype=np.int64))
                    j1_s.append(np.full(k.size, b, dtype=np.int64))
                    count += k.size
                c_s.append(np.full(count, o.clock, dtype=np.int64))
            for p in self._landed:  # there at every moment compared: one stretch for ever (any clock)
                k = base.near_point(p, h, v)
                i_s.append(k)
                j0_s.append(np.full(k.size, -INF, dtype=np.int64))
                j1_s.append(np.full(k.size, INF, dtype=np.int64))
                c_s.append(np.zeros(k.size, dtype=np.int64))
            i, j0, j1, c = _cat(i_s), _cat(j0_s), _cat(j1_s), _cat(c_s)
            order = np.argsort(i, kind="stable")
            self._by_base[base.uid] = (i[order], j0[order], j1[order], c[order])
        return self._by_base[base.uid]

    def _near_point(self, point: FloatArray) -> tuple[IntArray, IntArray, IntArray]:
        """Every stretch of a placed flight near ``point``: its ends and the flight's clock."""
        key = point.tobytes()
        if key not in self._by_point:
            j0_s: list[IntArray] = []
            j1_s: list[IntArray] = []
            c_s: list[IntArray] = []
            h, v = self.horizontal_m, self.vertical_m
            for o, (bj0, bj1), runs in zip(self.others, self._bases, self._runs, strict=True):
                j = o.base.near_point(point, h, v)
                j0_s += [bj0[j]]
                j1_s += [bj1[j]]
                count = j.size
                for a, b, p in runs:
                    if math.hypot(point[0] - p[0], point[1] - p[1]) < h and abs(point[2] - p[2]) < v:
                        j0_s.append(np.array([a], dtype=np.int64))
                        j1_s.append(np.array([b], dtype=np.int64))
                        count += 1
                c_s.append(np.full(count, o.clock, dtype=np.int64))
            for p in self._landed:
                if math.hypot(point[0] - p[0], point[1] - p[1]) < h and abs(point[2] - p[2]) < v:
                    j0_s.append(np.array([-INF], dtype=np.int64))
                    j1_s.append(np.array([INF], dtype=np.int64))
                    c_s.append(np.zeros(1, dtype=np.int64))
            self._by_point[key] = (_cat(j0_s), _cat(j1_s), _cat(c_s))
        return self._by_point[key]

    def _grow(self, n: int) -> None:
        """The window table for at least ``n`` samples after a clock (shared by every index of that window)."""
        if self._window.size >= n:
            return
        key = (self.window_s, self.dt_s)
        have = _WINDOWS.get(key)
        if have is None or have[0].size < n:
            have = _window_table(self.window_s, self.dt_s, max(n, 2 * (have[0].size if have else 0)))
            _WINDOWS[key] = have
        self._window, self._reach = have

    def _earliest(self, lo: IntArray, hi: IntArray, j0: IntArray, j1: IntArray, since: IntArray) -> np.int64:
        """The first g in [lo, hi] (per pair) whose window [g - S, g + S] (S counted from ``since``) reaches
        [j0, j1]; the smallest over the pairs (INF: none)."""
        ok = lo <= hi
        if not ok.all():
            lo, hi, j0, j1, since = lo[ok], hi[ok], j0[ok], j1[ok], since[ok]
        if lo.size == 0:
            return INF
        s0 = self._window[0]
        early = np.maximum(lo, j0 - s0)  # the window's start before the clock: S(g) = S(0)
        x = np.searchsorted(self._reach, j0 - since, side="left")
        g = np.where(early <= since, early, np.maximum(lo, since + x))
        s = self._window[np.clip(g - since, 0, self._window.size - 1)]
        hit = (g <= hi) & (g - s <= j1)
        return np.int64(g[hit].min()) if hit.any() else INF


def _ends(a: IntArray, b: IntArray, horizon: int) -> tuple[IntArray, IntArray]:
    return np.where(a <= 0, -INF, a), np.where(b >= horizon - 1, INF, b)


def _stretches(o: Flight) -> tuple[tuple[IntArray, IntArray], list[tuple[int, int, FloatArray]]]:
    """A placed flight's base samples and its runs (pad, holds) on the common clock as stretches [j0, j1] (its
    ends: for ever), kept with the flight (it is placed once and compared with every later one)."""
    if o.stretches is None:
        g = o.base_samples(np.arange(len(o.base), dtype=np.int64))
        runs = []
        for a, b, p in o.runs():
            j0, j1 = _ends(np.array([a]), np.array([b]), o.horizon)
            runs.append((int(j0[0]), int(j1[0]), p))
        object.__setattr__(o, "stretches", (_ends(g, g, o.horizon), runs))
    assert o.stretches is not None
    return o.stretches


_WINDOWS: dict[tuple[Callable[[np.ndarray], np.ndarray] | None, float], tuple[IntArray, IntArray]] = {}


def _window_table(
    window_s: Callable[[np.ndarray], np.ndarray] | None, dt_s: float, n: int
) -> tuple[IntArray, IntArray]:
    """S(x), the window x samples after a clock in whole samples, and x + S(x), for x < ``n``."""
    x = np.arange(n, dtype=np.int64)
    if window_s is None:
        s = np.zeros(n, dtype=np.int64)
    else:
        w = np.asarray(window_s(x * dt_s), dtype=np.float64) + 1e-9
        s = np.floor(w / dt_s).astype(np.int64)
        s += ((s + 1) * dt_s <= w).astype(np.int64)  # the largest s with s * dt <= w + 1e-9
        s -= (s * dt_s > w).astype(np.int64)
        d = np.diff(s)
        if s[0] < 0 or (d < 0).any() or (d > 1).any():
            raise ValueError("expected a timing window that never shrinks and grows slower than time")
    return s, x + s


def _cat(parts: list[IntArray]) -> IntArray:
    out: IntArray = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
    return out.astype(np.int64, copy=False)
