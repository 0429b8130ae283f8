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
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from .schedule import Approach, Track, closest_approach

SLACK = 1e-9  # relative and absolute room on the x window (hypot(dx, dy) >= |dx| to within an ulp)

FloatArray = npt.NDArray[np.float64]


def _positions(tracks: Sequence[Track]) -> FloatArray:
    """(n, G, 3): each track at every sample of the longest, held at its last position after its end."""
    horizon = max(len(t.xyz) for t in tracks)
    g = np.arange(horizon)
    return np.stack([t.xyz[np.minimum(g, len(t.xyz) - 1)] for t in tracks])


def closest_pair(tracks: Sequence[Track], *, vertical_m: float) -> Approach | None:
    """``closest_approach(tracks, [0] * len(tracks), vertical_m=vertical_m)``, measuring only the pairs near in x.

    Distances are measured on the vehicles sorted by x at each sample: ``hypot`` and ``abs`` of a difference do
    not depend on its sign, so they are the very numbers the pair (a < b) gives."""
    n = len(tracks)
    if n < 2:
        return None
    pos = _positions(tracks)
    order = np.argsort(pos[:, :, 0].T, axis=1, kind="stable")  # (G, n)
    xs, ys, zs = (np.take_along_axis(pos[:, :, c].T, order, axis=1) for c in range(3))
    h = np.hypot(xs[:, 1:] - xs[:, :-1], ys[:, 1:] - ys[:, :-1])  # neighbours in x
    h[~(np.abs(zs[:, 1:] - zs[:, :-1]) < vertical_m)] = np.inf
    bound = float(h.min())
    if not np.isfinite(bound):  # no neighbours in x ever within the vertical band: measure every pair
        return closest_approach(tracks, [0] * n, vertical_m=vertical_m)
    window = bound * (1 + SLACK) + SLACK  # hypot(dx, dy) <= bound needs |dx| <= bound
    best: tuple[float, int, int, int] | None = None  # (horizontal, a, b, sample)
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
        found = (low, int(a[first]), int(b[first]), int(gi[tie][first]))
        if best is None or found < best:
            best = found
    if best is None:  # cannot happen: the bound is one of the distances measured
        return closest_approach(tracks, [0] * n, vertical_m=vertical_m)
    hv, a0, b0, g0 = best
    mid = (pos[a0, g0] + pos[b0, g0]) / 2
    return Approach(
        drone_a=tracks[a0].drone,
        drone_b=tracks[b0].drone,
        t_s=g0 * tracks[a0].dt_s,
        horizontal_m=hv,
        vertical_m=float(np.abs(pos[b0, g0, 2] - pos[a0, g0, 2])),
        x_m=float(mid[0]),
        y_m=float(mid[1]),
    )
