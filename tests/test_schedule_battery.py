"""The fleet schedule never spends more battery on waits than a route has room for, also where a wait makes the
vehicle stop at a waypoint it flew through (braking, settling and accelerating again cost more than the wait's
seconds of hovering: a 5 x 5 km ArduCopter campaign once ended a sortie at 80.6 % of an 80 % usable battery)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from uavmission.plan import BasePoint
from uavmission.replan.rebuild import rebuild
from uavmission.schedule import moving_weight_of, placed_of, route_timeline, with_waits
from uavmission.schedule.stagger import place


@pytest.mark.parametrize("room_s", [8.0, 15.0, 30.0])
def test_waits_at_fly_through_waypoints_stay_within_the_battery_room(campaign_folder: Path, room_s: float) -> None:
    """drone-01-s1's waypoints flown through (no hover) by another drone from a pad 40 m off, at the same take-off,
    behind drone-01-s1 itself: with room for `room_s` seconds of waiting, the waits `place` picks cost at most
    that much battery (the route's flown energy with them, against without), and at least one of the cases
    waits at a waypoint the route flies through (so the extra cost of the stop is what is measured)."""
    rb = rebuild(campaign_folder)
    p = rb.ctx.params
    lead = next(r for r in rb.plan.drones if r.drone == 1 and r.sortie == 1)
    pad = lead.launch
    off = BasePoint(name="x pad", x_m=pad.x_m, y_m=pad.y_m + 40.0, lat_deg=pad.lat_deg, lon_deg=pad.lon_deg)
    through = tuple(replace(w, hover_s=0.0) for w in lead.waypoints)
    cand = replace(lead, drone=3, sortie=4, sorties=4, start_pad=off, end_pad=off, waypoints=through)
    plain = route_timeline(cand, p)
    slot = place(len(through), lambda waits, layer: route_timeline(with_waits(cand, waits), p), drone=3,
                 fixed=[placed_of(lead, p)], earliest_s=lead.takeoff_s, horizontal_m=p.separation_m,
                 vertical_m=p.vertical_separation_m, max_wait_s=lambda layer: room_s if layer == 0 else -1.0,
                 layers=0, moving_weight=moving_weight_of(p))  # fmt: skip
    waited = route_timeline(with_waits(cand, slot.waits_s), p)
    extra_pct = p.flight_drain_pct_s * (waited.moving_s - plain.moving_s) + p.hover_drain_pct_s * (
        waited.stationary_s - plain.stationary_s
    )
    assert extra_pct <= room_s * p.hover_drain_pct_s + 1e-9, (slot, extra_pct)
    if room_s == 30.0:
        assert any(w > 0 for w in slot.waits_s), "the case waits at a fly-through waypoint"
