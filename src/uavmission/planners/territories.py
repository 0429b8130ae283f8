"""Fewer sorties and even landings in the campaign's sweep start (:mod:`.sweep`): border cells change base.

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

:func:`balance` evens the bases' landings instead. With two drones per base
the campaign ends when the base with most work is done: on the 5 x 5 km
ArduCopter bench the ring sweep gave the four bases 80, 80, 76 and 79
sorties, so one base's drones would land at best at 33,604 s, another's at
31,938 s (mean 33,048). The cells on the border between two bases are about
as far from either, so they change hands almost for free: the base whose
drones land last gives the lighter neighbour as many border cells as the gap
asks for (by its time per cell), or half as many, both bases are swept
again, and the better is kept when the later of the two lands earlier
(there: 79 sorties each, the latest base 33,197 s, the mean 33,144 s; 2 s).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np
import numpy.typing as npt

from ..search import Station

LEFTOVER_FRAC = 0.5  # a base's last sortie with at most this share of its mean sortie's cells is a leftover
EXTRA_CELLS = 3  # cells handed over beyond the leftover's (the base's other sorties are full)

Sweep = Callable[[int, list[int]], list[list[int]] | None]


def _next_base(
    dist: npt.NDArray[np.float64], b: int, mine: list[int], among: Iterable[int] | None = None
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """For each of base b's cells ``mine``: the nearest other base (of ``among``; default every station) and how
    much farther from it the cell is than from b (inf: no other base). ``dist``: per station, per cell."""
    margin = dist[:, mine].copy()
    margin[b] = np.inf
    if among is not None:
        keep = set(among)
        margin[[s for s in range(dist.shape[0]) if s not in keep]] = np.inf
    other: npt.NDArray[np.int64] = margin.argmin(axis=0)
    detour: npt.NDArray[np.float64] = margin.min(axis=0) - dist[b, mine]
    return other, detour


def _ends_at_home(base_of: list[int], per: dict[int, list[list[int]]]) -> bool:
    """Whether every sortie of each base starts and ends at a cell nearest that base (what the search keeps)."""
    return all(base_of[r[0]] == k and base_of[r[-1]] == k for k, rs in per.items() for r in rs)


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
        other, detour = _next_base(dist, b, mine)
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
        if not _ends_at_home(base_of, new):
            continue
        out.update(new)
        changed = True
    return out if changed else None


BALANCE_ROUNDS = 6  # hand-overs tried between the bases whose drones land last and a lighter neighbour
BALANCE_GAP = 0.004  # ... while the heavier base's drones land this share later than the lighter's
BALANCE_TRIES = 2  # ... as many border cells as the gap asks for, half as many, a quarter: the best of them


def balance(
    base_of: list[int],
    flats: list[int],
    stations: list[Station],
    per: dict[int, list[list[int]]],
    sweep: Sweep,
    time_s: Callable[[list[int]], float],
    swap_s: float,
    drones: dict[int, int],
) -> dict[int, list[list[int]]] | None:
    """``per`` with border cells handed from the base whose drones land last to a neighbour whose drones land
    earlier (the module docstring), at most :data:`BALANCE_ROUNDS` times; None: no hand-over paid.

    A base's drones land, at best, after its sorties and swaps shared evenly among its ``drones[b]``:
    ``(sum of time_s + swap_s (sorties - drones)) / drones``. The search (:mod:`.campaign`) moves cells
    between sorties too, but keeps each sortie's first and last cell nearest its own base, so it shifts work
    between bases slowly; here a hand-over is kept only when every sortie still starts and ends at a cell
    nearest its own base. ``sweep(b, cells)``: base b's sorties of ``cells``."""
    out = {b: [r[:] for r in rs] for b, rs in per.items()}
    if len(out) < 2 or any(drones.get(b, 0) < 1 for b in out):
        return None
    dist = np.stack([s.dist_m[flats] for s in stations])  # per station, per cell

    def landing(b: int, rs: list[list[int]]) -> float:
        return (sum(time_s(r) for r in rs) + swap_s * (len(rs) - drones[b])) / drones[b]

    land = {b: landing(b, rs) for b, rs in out.items()}
    changed = False
    for _ in range(BALANCE_ROUNDS):
        h = max(land, key=lambda b: (land[b], -b))
        mine = [c for r in out[h] for c in r]
        if not mine:
            break
        other, detour = _next_base(dist, h, mine, among=out.keys())
        per_cell_s = (sum(time_s(r) for r in out[h]) + swap_s * len(out[h])) / len(mine)
        moved_any = False
        for o in sorted({int(x) for x in other[np.isfinite(detour)].tolist()}, key=lambda b: (land[b], b)):
            gap = land[h] - land[o]
            if gap <= BALANCE_GAP * land[h]:
                break
            ks = [k for k in np.argsort(detour, kind="stable").tolist() if other[k] == o and np.isfinite(detour[k])]
            want = int(gap / (1.0 / drones[h] + 1.0 / drones[o]) / per_cell_s)
            best: tuple[float, dict[int, list[list[int]]], dict[int, float]] | None = None
            for _ in range(BALANCE_TRIES):  # as many cells as the gap asks for, half as many, ...: the best of them
                if want < 1:
                    break
                gone = {mine[k] for k in ks[:want]}
                trial = {
                    h: sweep(h, [c for c in mine if c not in gone]),
                    o: sweep(o, [c for r in out[o] for c in r] + sorted(gone)),
                }
                want //= 2
                new = {k: v for k, v in trial.items() if v is not None}
                if len(new) < 2 or not _ends_at_home(base_of, new):
                    continue
                after = {k: landing(k, v) for k, v in new.items()}
                if max(after.values()) < land[h] - 1e-6 and (best is None or max(after.values()) < best[0]):
                    best = (max(after.values()), new, after)
            if best is not None:
                out.update(best[1])
                land.update(best[2])
                changed = moved_any = True
            if moved_any:
                break
        if not moved_any:
            break
    return out if changed else None
