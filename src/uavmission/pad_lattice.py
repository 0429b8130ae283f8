"""Where a base's pads lie: the hexagonal lattice around it, nearest first, clear of the no-fly zones.

The fleet schedule (``schedule/pads.py``) puts every drone on a pad of its own; a planner that fills a
sortie's battery must leave room for the legs a pad adds (``assign.spare_pct``). Both ask this module,
so the room a planner leaves is the reach of the very pads the schedule will hand out.
"""

from __future__ import annotations

import math
from typing import Any

import shapely
from shapely.geometry import LineString, Point

PAD_MARGIN_M = 5.0  # pads are the horizontal separation plus this apart
NOFLY_CLEARANCE_M = 2.0  # a pad keeps this far from a no-fly zone


def pad_spacing_m(separation_m: float) -> float:
    """The distance between two neighbouring pads."""
    return separation_m + PAD_MARGIN_M


def rings_for(count: int) -> int:
    """The fewest rings of a hexagonal lattice around its centre that hold ``count`` spots."""
    rings = 0
    while 1 + 3 * rings * (rings + 1) < count:
        rings += 1
    return rings


def lattice(spacing_m: float, count: int) -> list[tuple[float, float]]:
    """At least ``count`` offsets of a hexagonal lattice, nearest to (0, 0) first."""
    rings = rings_for(count) + 1  # spare spots for the ones a no-fly zone takes
    pts: list[tuple[float, float]] = []
    for a in range(-rings, rings + 1):
        for b in range(-rings, rings + 1):
            if abs(a + b) <= rings:
                pts.append((spacing_m * (a + b / 2), spacing_m * b * math.sqrt(3) / 2))
    pts.sort(key=lambda p: (round(math.hypot(*p), 6), math.atan2(p[1], p[0])))
    return pts


def blocked_by(nofly: list[Any]) -> Any:
    """The ground no pad may touch: the no-fly zones grown by :data:`NOFLY_CLEARANCE_M` (None: no zones)."""
    return shapely.union_all([p.buffer(NOFLY_CLEARANCE_M) for p in nofly]) if nofly else None


def spot_clear(x_m: float, y_m: float, base_x_m: float, base_y_m: float, blocked: Any) -> bool:
    """A pad at (x, y) is neither in ``blocked`` nor behind it as seen from its base."""
    return blocked is None or not (
        blocked.intersects(Point(x_m, y_m)) or blocked.intersects(LineString([(x_m, y_m), (base_x_m, base_y_m)]))
    )


def pad_spots(x_m: float, y_m: float, count: int, spacing_m: float, blocked: Any) -> list[tuple[float, float]]:
    """The ``count`` pads of a base at (x, y) (fewer if the zones leave fewer): the nearest lattice spots,
    the base's own spot always, the others neither in ``blocked`` nor behind it as seen from the base."""
    spots: list[tuple[float, float]] = []
    for k, (dx, dy) in enumerate(lattice(spacing_m, 3 * count)):
        x, y = x_m + dx, y_m + dy
        if k and not spot_clear(x, y, x_m, y_m, blocked):
            continue
        spots.append((x, y))
        if len(spots) == count:
            break
    return spots


def pad_reach_m(x_m: float, y_m: float, count: int, spacing_m: float, blocked: Any) -> float:
    """How far from the base the farthest of its ``count`` pads lies (:func:`pad_spots`); with fewer spots
    than ``count`` the lattice's outermost ring, which holds them all."""
    spots = pad_spots(x_m, y_m, count, spacing_m, blocked)
    if len(spots) < count:
        return max(math.hypot(dx, dy) for dx, dy in lattice(spacing_m, 3 * count))
    return max(math.hypot(x - x_m, y - y_m) for x, y in spots)
