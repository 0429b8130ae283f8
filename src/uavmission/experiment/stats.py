"""Grouping rows: per (size, obstacle count) the makespans of each planner, and simple statistics."""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass

from ..planners import PAPER_NAMES
from .presets import Size
from .results import Row

Group = tuple[Size, int]  # (size, obstacle count)


@dataclass(frozen=True, kw_only=True)
class Cell:
    """One planner on one (size, obstacle count): its trials."""

    makespans: list[float]  # feasible trials only
    trials: int
    ratios: list[float]
    by_trial: dict[int, float]  # trial -> makespan, inf when infeasible

    @property
    def feasible(self) -> int:
        return len(self.makespans)

    @property
    def mean(self) -> float | None:
        return statistics.fmean(self.makespans) if self.makespans else None

    @property
    def median(self) -> float | None:
        return statistics.median(self.makespans) if self.makespans else None

    @property
    def mean_all(self) -> float:
        """Mean over every trial, an infeasible trial counting as infinitely long."""
        return self.mean if self.mean is not None and self.feasible == self.trials else math.inf

    def spread(self, lo: float = 5.0, hi: float = 90.0) -> float | None:
        """Distance between the lo-th and hi-th percentiles (the paper's box-plot whiskers)."""
        if len(self.makespans) < 2:
            return None
        return percentile(self.makespans, hi) - percentile(self.makespans, lo)


def percentile(values: Sequence[float], q: float) -> float:
    """Linear-interpolation percentile, as numpy's default (and matplotlib's whiskers)."""
    v = sorted(values)
    pos = (len(v) - 1) * q / 100.0
    a = math.floor(pos)
    b = min(a + 1, len(v) - 1)
    return v[a] + (v[b] - v[a]) * (pos - a)


def label(planner: str) -> str:
    """The name in tables and legends: the paper's name, else the registry name (with its note)."""
    name = PAPER_NAMES.get(planner, "")
    if not name or name == planner:
        return planner
    return f"{planner} {name}" if name.startswith("(") else name


def planners_of(rows: Sequence[Row]) -> list[str]:
    return list(dict.fromkeys(r.planner for r in rows))


def groups_of(rows: Sequence[Row]) -> list[Group]:
    return list(dict.fromkeys((r.size, r.obstacles) for r in rows))


def table(rows: Sequence[Row]) -> dict[Group, dict[str, Cell]]:
    """group -> planner -> Cell, in the rows' order."""
    out: dict[Group, dict[str, Cell]] = {}
    for g in groups_of(rows):
        out[g] = {}
    for p in planners_of(rows):
        for g in out:
            mine = [r for r in rows if r.planner == p and (r.size, r.obstacles) == g]
            if not mine:
                continue
            out[g][p] = Cell(
                makespans=[r.makespan_s for r in mine if r.feasible and r.makespan_s is not None],
                trials=len(mine),
                ratios=[r.ratio for r in mine if r.ratio is not None],
                by_trial={r.trial: r.makespan_s if r.makespan_s is not None else math.inf for r in mine},
            )
    return out
