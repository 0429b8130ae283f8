"""One colour per drone, shared by ``preview.png`` and ``routes.geojson``.

matplotlib's tab10, then tab20's light half, without the reds (red means
a no-fly zone) and greys (grey means an outside cell). More drones than colours cycle.
"""

from __future__ import annotations

PALETTE = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#bcbd22",
    "#17becf",
    "#aec7e8",
    "#ffbb78",
    "#98df8a",
    "#c5b0d5",
    "#c49c94",
    "#f7b6d2",
    "#dbdb8d",
    "#9edae5",
)


def drone_colour(drone: int) -> str:
    """The colour of drone number ``drone`` (1-based), as ``#rrggbb``."""
    return PALETTE[(drone - 1) % len(PALETTE)]
