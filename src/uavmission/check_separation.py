"""The closest approach of the vehicles, for ``check``, without comparing every pair at every sample.

:func:`closest_pair` is what :func:`uavmission.schedule.closest_approach` gives for tracks on one
clock (no delays): the smallest horizontal distance between two vehicles at one sample while they
are within ``vertical_m`` vertically, ties going to the first pair (a < b) and the earliest sample;
the same distance, pair, moment and midpoint, computed by the same floating-point expressions. That
compares n (n - 1) / 2 pairs at every 0.1 s of the day (64 drones, 8,000 s: 1.6e8 distances, 15 s).
Here each sample's vehicles are sorted by x, and the neighbours in that order give a distance ``U``
that the closest approach cannot exceed; a pair can only come within ``U`` when its x are within
``U``, so only pairs that near in x (a few neighbours in the sorted order, found an offset at a
time until none is, and at each offset only at the samples that had one at the offset before) are measured.

The samples are taken :data:`BLOCK` at a time, each block with its own ``U`` (its neighbours' closest): the
closest pair of the day is the closest of a block whose ``U`` is at least its distance, so it and every pair
as close are measured there, and the first of them is the first of the blocks' (distance, a, b, sample)
minima. A block is a few MB, sorted and measured in the cache, instead of arrays of the whole day (64 drones,
8,400 s: 0.7 -> 0.3 s of CPU, and no 1 GB of fresh memory). A block with no neighbours in x ever within the
vertical band (no ``U``) is measured afterwards within the closest distance the others found.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from .schedule import Approach, Track, closest_approach

SLACK = 1e-9  # relative and absolute room on the x window (hypot(dx, dy) >= |dx| to within an ulp)
BLOCK = 65536  # samples measured together

FloatArray = npt.NDArray[np.float64]
Found = tuple[float, int, int, int]  # (horizontal, a, b, sample): the closest pair of some samples


def _columns(tracks: Sequence[Track], g0: int, g1: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """x, y and z at samples g0 .. g1 - 1 as (g1 - g0, n) arrays, track k in column k (held at its last position
    after its end): a row is a sample, contiguous, so that sorting and gathering it are cheap."""
    cols = [np.empty((g1 - g0, len(tracks))) for _ in range(3)]
    for k, t in enumerate(tracks):
        size = min(max(len(t.xyz) - g0, 0), g1 - g0)
        for c, col in enumerate(cols):
            col[:size, k] = t.xyz[g0 : g0 + size, c]
            col[size:, k] = t.xyz[-1, c]
    return cols[0], cols[1], cols[2]


def _gather(values: FloatArray, order: npt.NDArray[np.intp]) -> FloatArray:
    """``np.take_along_axis(values, order, axis=1)`` for a C-contiguous (G, n) ``values``, by one flat take."""
    g, n = values.shape
    flat = order + (np.arange(g, dtype=np.intp) * n)[:, None]
    out: FloatArray = np.take(values.ravel(), flat)
    return out


def closest_pair(tracks: Sequence[Track], *, vertical_m: float) -> Approach | None:
    """``closest_approach(tracks, [0] * len(tracks), vertical_m=vertical_m)``, measuring only the pairs near in x.

    Distances are measured on the vehicles sorted by x at each sample: ``hypot`` and ``abs`` of a difference do
    not depend on its sign, so they are the very numbers the pair (a < b) gives."""
    n = len(tracks)
    if n < 2:
        return None
    horizon = max(len(t.xyz) for t in tracks)
    best: Found | None = None
    unbounded: list[int] = []  # blocks without a neighbour pair in the vertical band
    for g0 in range(0, horizon, BLOCK):
        found = _block(tracks, g0, min(g0 + BLOCK, horizon), vertical_m, None)
        if found is None:
            unbounded.append(g0)
        elif best is None or found < best:
            best = found
    if best is None:  # no neighbours in x ever within the vertical band: measure every pair
        return closest_approach(tracks, [0] * n, vertical_m=vertical_m)
    for g0 in unbounded:
        found = _block(tracks, g0, min(g0 + BLOCK, horizon), vertical_m, best[0])
        if found is not None and found < best:
            best = found
    hv, a0, b0, g0 = best
    x, y, z = _columns(tracks, g0, g0 + 1)
    return Approach(
        drone_a=tracks[a0].drone,
        drone_b=tracks[b0].drone,
        t_s=g0 * tracks[a0].dt_s,
        horizontal_m=hv,
        vertical_m=float(np.abs(z[0, b0] - z[0, a0])),
        x_m=float((x[0, a0] + x[0, b0]) / 2),  # the midpoint, as (pos[a] + pos[b]) / 2 gave it
        y_m=float((y[0, a0] + y[0, b0]) / 2),
    )


def _block(tracks: Sequence[Track], g0: int, g1: int, vertical_m: float, within: float | None) -> Found | None:
    """The closest pair at samples g0 .. g1 - 1 (None: none in the vertical band), measuring the pairs whose x are
    within its neighbours' closest distance, or within ``within`` when given (then None: none that close)."""
    n = len(tracks)
    x, y, z = _columns(tracks, g0, g1)
    order = np.argsort(x, axis=1, kind="stable")  # (G, n)
    xs, ys, zs = (_gather(c, order) for c in (x, y, z))
    if within is None:
        h = np.hypot(xs[:, 1:] - xs[:, :-1], ys[:, 1:] - ys[:, :-1])  # neighbours in x
        h[~(np.abs(zs[:, 1:] - zs[:, :-1]) < vertical_m)] = np.inf
        within = float(h.min())
        if not math.isfinite(within):
            return None
    window = within * (1 + SLACK) + SLACK  # hypot(dx, dy) <= bound needs |dx| <= bound
    best: Found | None = None
    rows = np.arange(xs.shape[0])  # the samples that still have a pair near in x
    for k in range(1, n):
        near = xs[rows, k:] - xs[rows, :-k] <= window  # sorted by x: the gap only grows with k
        if not near.any():
            break
        gr, i = np.nonzero(near)
        gi, j = rows[gr], i + k
        rows = rows[near.any(axis=1)]  # a sample with no pair near at offset k has none further apart either
        h = np.hypot(xs[gi, j] - xs[gi, i], ys[gi, j] - ys[gi, i])
        h[~(np.abs(zs[gi, j] - zs[gi, i]) < vertical_m)] = np.inf
        low = float(h.min())
        if not np.isfinite(low) or (best is not None and low > best[0]):
            continue
        tie = np.flatnonzero(h == low)
        p, q = order[gi[tie], i[tie]], order[gi[tie], j[tie]]
        a, b = np.minimum(p, q), np.maximum(p, q)
        first = np.lexsort((gi[tie], b, a))[0]  # the first pair, then the earliest sample
        found = (low, int(a[first]), int(b[first]), g0 + int(gi[tie][first]))
        if best is None or found < best:
            best = found
    return best
