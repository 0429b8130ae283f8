"""The least budget a greedy split fits in, by bisection (the tour split and the wedges use it)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def least_budget(
    fits: Callable[[float], T | None], lo: float, hi: float, best: T, *, rel: float, floor: float, rounds: int
) -> T:
    """Bisect the budget between ``lo`` (``fits`` finds nothing) and ``hi`` (it found ``best``) down to
    ``rel * max(floor, hi)`` or ``rounds`` halvings; what ``fits`` found at the least budget that fitted."""
    for _ in range(rounds):
        if hi - lo <= rel * max(floor, hi):
            break
        mid = 0.5 * (lo + hi)
        got = fits(mid)
        if got is None:
            lo = mid
        else:
            hi, best = mid, got
    return best
