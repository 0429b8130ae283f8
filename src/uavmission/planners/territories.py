"""Fewer sorties in the campaign's sweep start (:mod:`.sweep`): border cells handed to a neighbouring base.

Each base sweeps the cells nearest to it, each sortie filled to the battery
in angle order, so its last sortie takes what is left. On the 2 x 2 km bench
(ArduCopter, 8 drones, 4 edge bases) the north base's 413 cells needed a
thirteenth sortie for 3 cells, its drones flying 7 and 6 sorties, while the
west and east bases' last sorties had 14 and 16 cells (room for about 20
more each): the plan flew 49 sorties where 48 fit.

:func:`rebalance` takes such a leftover: a base whose last sortie has at most
:data:`LEFTOVER_FRAC` of its mean sortie's cells gives the cells with the
least detour to their second-nearest base (the border) to that base, as many
as the leftover and :data:`EXTRA_CELLS` more, while that base's last sortie
has room; both are swept again, and the change is kept when the two bases
fly fewer sorties in all and every sortie still starts and ends at a cell
nearest its own base (the search ties a sortie's ends to its home base; its
other cells may be anywhere).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..search import Station

LEFTOVER_FRAC = 0.5  # a base's last sortie with at most this share of its mean sortie's cells is a leftover
EXTRA_CELLS = 3  # cells handed over beyond the leftover's (the base's other sorties are full)

Sweep = Callable[[int, list[int]], list[list[int]] | None]


def rebalance(
    base_of: list[int], flats: list[int], stations: list[Station], per: dict[int, list[list[int]]], sweep: Sweep
) -> dict[int, list[list[int]]] | None:
    """``per`` (each base's swept sorties) with leftovers handed over (the module docstring); None: no change
    paid. ``flats``: the grid cell of each problem cell; ``sweep(b, cells)``: base b's sorties of ``cells``."""
    out = {b: [r[:] for r in rs] for b, rs in per.items()}
    changed = False
    dist = np.stack([s.dist_m[flats] for s in stations])  # per station, per cell
    for b in sorted(out, key=lambda b: (len(out[b][-1]) if out[b] else 0, b)):
        rs = out[b]
        if len(rs) < 2:
            continue
        mean = sum(len(r) for r in rs) / len(rs)
        if len(rs[-1]) > LEFTOVER_FRAC * mean:
            continue
        room = {o: int(sum(len(r) for r in os_) / len(os_)) - len(os_[-1]) for o, os_ in out.items() if o != b and os_}
        mine = [c for r in rs for c in r]
        margin = dist[:, mine].copy()
        margin[b] = np.inf
        other = margin.argmin(axis=0)
        detour = margin.min(axis=0) - dist[b, mine]
        want = len(rs[-1]) + EXTRA_CELLS
        moved: dict[int, list[int]] = {}
        for k in np.argsort(detour, kind="stable").tolist():
            o = int(other[k])
            if not np.isfinite(detour[k]) or room.get(o, 0) <= 0:
                continue
            moved.setdefault(o, []).append(mine[k])
            room[o] -= 1
            want -= 1
            if want == 0:
                break
        if want:
            continue
        gone = {c for cs in moved.values() for c in cs}
        trial = {b: sweep(b, [c for c in mine if c not in gone])}
        for o, cs in moved.items():
            trial[o] = sweep(o, [c for r in out[o] for c in r] + cs)
        if any(got is None for got in trial.values()):
            continue
        new = {k: v for k, v in trial.items() if v is not None}
        if sum(len(v) for v in new.values()) >= sum(len(out[k]) for k in new):
            continue
        if any(base_of[r[0]] != k or base_of[r[-1]] != k for k, v in new.items() for r in v):
            continue
        out.update(new)
        changed = True
    return out if changed else None
