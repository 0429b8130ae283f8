"""Pad spots (pad_lattice.py): the pads the fleet schedule hands out are the ones the planners leave room for."""

from __future__ import annotations

import math

import pytest
from shapely.geometry import LineString, Polygon

from uavmission.pad_lattice import blocked_by, lattice, pad_reach_m, pad_spacing_m, pad_spots


@pytest.mark.parametrize("count", [1, 2, 7, 8, 19, 20])
def test_the_reach_is_the_farthest_of_the_nearest_spots(count: int) -> None:
    """With no zone, a base's ``count`` pads are the lattice's ``count`` nearest spots (its own first), and the
    reach is the farthest of them: 0 for one drone, one spacing up to 7, sqrt(3) spacings for 8."""
    spacing = pad_spacing_m(10.0)
    spots = pad_spots(100.0, 50.0, count, spacing, None)
    assert len(spots) == count and spots[0] == (100.0, 50.0)
    offsets = sorted(math.hypot(dx, dy) for dx, dy in lattice(spacing, count))[:count]
    assert sorted(math.hypot(x - 100.0, y - 50.0) for x, y in spots) == pytest.approx(offsets)
    assert pad_reach_m(100.0, 50.0, count, spacing, None) == pytest.approx(offsets[-1])
    assert pad_reach_m(0.0, 0.0, 2, spacing, None) == pytest.approx(spacing)
    assert pad_reach_m(0.0, 0.0, 8, spacing, None) == pytest.approx(spacing * math.sqrt(3))


def test_a_zone_beside_the_base_pushes_the_pads_out() -> None:
    """A no-fly zone covering the ring east of the base: its spots (and spots behind it) are skipped, so two
    pads of a base with three ring spots left still reach one spacing, seven reach farther, and no pad lies in
    the zone or behind it as seen from the base."""
    spacing = 15.0
    zone = Polygon([(8.0, -20.0), (40.0, -20.0), (40.0, 20.0), (8.0, 20.0)])
    blocked = blocked_by([zone])
    spots = pad_spots(0.0, 0.0, 7, spacing, blocked)
    assert len(spots) == 7
    assert not any(blocked.intersects(LineString([(0.0, 0.0), (x, y)])) for x, y in spots[1:])
    assert pad_reach_m(0.0, 0.0, 2, spacing, blocked) == pytest.approx(spacing)
    assert pad_reach_m(0.0, 0.0, 7, spacing, blocked) > pad_reach_m(0.0, 0.0, 7, spacing, None) + 1.0
