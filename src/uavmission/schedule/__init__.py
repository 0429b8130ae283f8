"""The fleet schedule: pads, take-off order and separation (plan -> schedule -> files).

:func:`schedule` takes a planner's :class:`~uavmission.plan.Plan` (routes
from base points, everyone taking off at once) and returns the plan a real
fleet flies: every drone on its own pad (``pads.py``; on a small fleet, of
the few pad choices the one whose schedule lands first), its metrics
recomputed for the legs the pads add, and a take-off time, waits and,
where waiting alone would hold it up, a transit layer (``layers.py``) that
keep it apart from every other drone (``stagger.py``). A drone flying several
sorties lands each on its pad at that base and takes off from there again
at least ``swap_s`` later. The makespan counts the delays and the swaps.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from ..flight import Timeline
from ..pad_lattice import pad_spacing_m
from ..params import PlanParams
from ..plan import DroneRoute, Plan, chain_sorties
from .layers import layer_alts_m, on_layer
from .pads import pad_choices, with_pads
from .separation import Approach, closest_approach, conflicts_with
from .spatial import Positions, index_cell_m
from .stagger import BUFFER_M, DT_S, Slot, place, stagger
from .tracks import Flight, Placed, Track, route_points, route_timeline, sample


def schedule(plan: Plan) -> Plan:
    """``plan`` with pads, take-off times, transit layers and the metrics of the routes as flown.

    Every pad choice of ``pads.pad_choices`` (one in a large fleet) is scheduled and the one that lands the
    fleet first is kept, unless it leaves a sortie over its battery that another does not (the first
    choice, the least-length matching, wins a tie).
    """
    p = plan.params
    if not plan.drones:
        return plan
    spacing = pad_spacing_m(p.separation_m)
    best: tuple[tuple[int, float], list[DroneRoute], dict[str, Any]] | None = None
    for pads in pad_choices(plan, spacing):
        give_up_s = best[0][1] if best is not None and best[0][0] == 0 else math.inf  # it must land first
        routes = with_pads(plan, spacing, pads)
        unscheduled = max(
            d.land_s
            for d in chain_sorties([replace(r, takeoff_s=0.0, metrics=r.flown_metrics(p)) for r in routes], p.swap_s)
        )
        if unscheduled >= give_up_s - 1e-9:
            continue  # delays, waits and layers only add: it cannot land first
        done = _scheduled(routes, p, unscheduled, give_up_s)
        if done is None:
            continue
        out, notes = done
        over = sum(1 for d in out if d.metrics.energy_pct > p.usable_pct + 1e-9)
        key = (over, max(d.land_s for d in out))
        if best is None or key < (best[0][0], best[0][1] - 1e-9):
            best = (key, out, notes)
    assert best is not None
    notes = dict(plan.notes)
    notes["schedule"] = {"pad_spacing_m": spacing, **best[2]}
    return replace(plan, drones=tuple(best[1]), notes=notes)


def _scheduled(
    routes: list[DroneRoute], p: PlanParams, unscheduled_s: float, give_up_s: float = math.inf
) -> tuple[list[DroneRoute], dict[str, Any]] | None:
    """``routes`` (the plan's, on their pads, landing by ``unscheduled_s`` all taking off at once) with take-off
    times, waits and transit layers, their metrics as flown, and what the schedule's note says of them (None:
    the fleet could not land before ``give_up_s``)."""
    alts = layer_alts_m(p, BUFFER_M)
    variants: dict[tuple[int, int], DroneRoute] = {}

    def route_on(k: int, layer: int) -> DroneRoute:
        if (k, layer) not in variants:
            variants[k, layer] = routes[k] if layer == 0 else on_layer(routes[k], alts[layer - 1])
        return variants[k, layer]

    def timeline_of(k: int, waits: tuple[float, ...], layer: int) -> Timeline:
        return route_timeline(with_waits(route_on(k, layer), waits), p)

    rooms: dict[tuple[int, int], float] = {}

    def wait_room_s(k: int, layer: int) -> float:  # asked at every placement: a timeline each, so kept
        if (k, layer) not in rooms:
            room = _wait_room_s(route_on(k, layer), p)
            rooms[k, layer] = max(0.0, room) if layer == 0 else room
        return rooms[k, layer]

    index = {(r.drone, r.sortie): k for k, r in enumerate(routes)}
    after = [(index[r.drone, r.sortie - 1], p.swap_s) if r.sortie > 1 else None for r in routes]
    slots = stagger(
        [len(r.waypoints) for r in routes],
        timeline_of,
        drones=[r.drone for r in routes],
        horizontal_m=p.separation_m,
        vertical_m=p.vertical_separation_m,
        after=after,
        max_wait_s=wait_room_s,
        layers=len(alts),
        moving_weight=moving_weight_of(p),
        give_up_s=give_up_s,
    )
    if slots is None:
        return None
    out = []
    for k, slot in enumerate(slots):
        r = with_waits(route_on(k, slot.layer), slot.waits_s)
        out.append(replace(r, takeoff_s=slot.takeoff_s, metrics=r.flown_metrics(p)))
    notes: dict[str, Any] = {
        "delayed_takeoffs": sum(1 for s in slots if s.takeoff_s > 0),
        "waits": sum(1 for s in slots for w in s.waits_s if w > 0),
        "wait_s": round(sum(sum(s.waits_s) for s in slots), 3),
        "unscheduled_makespan_s": round(unscheduled_s, 3),
        "transit_layers": sum(1 for s in slots if s.layer),
        "layer_alts_m": [round(a, 3) for a in alts],
    }
    return out, notes


def placed_of(route: DroneRoute, params: PlanParams) -> Flight:
    """A scheduled sortie's flight on the common clock, as the scheduler placed it (a later sortie's timing
    drift counted from its own take-off)."""
    delay = round(route.takeoff_s / DT_S)
    track = sample(route_timeline(route, params), route.drone, DT_S)
    base = Positions(track.xyz, index_cell_m(params.separation_m + BUFFER_M))  # the cells stagger indexes with
    return Flight(base=base, delay=delay, clock=delay if route.sortie > 1 else 0)


def insert_route(route: DroneRoute, params: PlanParams, fixed: Sequence[Flight], earliest_s: float) -> DroneRoute:
    """``route`` (a drone's next sortie, on its pads) scheduled clear of ``fixed`` (:func:`placed_of` of every
    other drone's sorties), taking off no earlier than ``earliest_s``: its take-off time, waits and transit
    layer as :func:`schedule` chooses them, and its metrics as flown."""
    alts = layer_alts_m(params, BUFFER_M)
    variants = [route] + [on_layer(route, a) for a in alts]

    def room_s(layer: int) -> float:
        room = _wait_room_s(variants[layer], params)
        return max(0.0, room) if layer == 0 else room

    slot = place(
        len(route.waypoints),
        lambda waits, layer: route_timeline(with_waits(variants[layer], waits), params),
        drone=route.drone,
        fixed=fixed,
        earliest_s=earliest_s,
        horizontal_m=params.separation_m,
        vertical_m=params.vertical_separation_m,
        max_wait_s=room_s,
        layers=len(alts),
        moving_weight=moving_weight_of(params),
    )
    r = with_waits(variants[slot.layer], slot.waits_s)
    return replace(r, takeoff_s=slot.takeoff_s, metrics=r.flown_metrics(params))


def moving_weight_of(params: PlanParams) -> float:
    """Seconds of waiting (stationary) a second of moving costs the battery: what a wait that makes the vehicle
    stop where it flew through costs beyond its seconds (braking, settling, accelerating again)."""
    return params.flight_drain_pct_s / params.hover_drain_pct_s if params.hover_drain_pct_s > 0 else 1.0


def _wait_room_s(route: DroneRoute, params: PlanParams) -> float:
    """Seconds of waiting the route's battery still has room for (from its pads, at its altitudes;
    negative: the route is over its battery already)."""
    used = route.flown_metrics(params).energy_pct
    return (params.usable_pct - used) / params.hover_drain_pct_s


def with_waits(route: DroneRoute, waits: tuple[float, ...]) -> DroneRoute:
    """``route`` with extra waits at its waypoints (on top of any it has)."""
    if not any(waits):
        return route
    wps = tuple(replace(w, wait_s=w.wait_s + x) if x else w for w, x in zip(route.waypoints, waits, strict=True))
    return replace(route, waypoints=wps)


__all__ = [
    "Approach",
    "Flight",
    "Placed",
    "Slot",
    "Track",
    "closest_approach",
    "conflicts_with",
    "insert_route",
    "placed_of",
    "route_points",
    "route_timeline",
    "sample",
    "schedule",
    "with_waits",
]
