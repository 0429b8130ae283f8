"""What the real fleet costs: makespan before and after pads and separation, and the seconds it takes.

    python benchmarks/bench_schedule.py [--model ardupilot]

For each case (the bundled fields, one shared-base rectangle and a large one) prints the planner's
makespan under the flight model, the makespan of the scheduled plan (own pads, take-off delays,
waits), how many drones were delayed or wait, the closest approach that `check` would report, and
the planning and scheduling seconds. Prints figures, asserts nothing.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

from uavmission.field import Base, Field, load_field, rect_field
from uavmission.geo import offset_deg
from uavmission.params import PlanParams
from uavmission.schedule import closest_approach, route_timeline, sample, schedule
from uavmission.solve import solve

ROOT = Path(__file__).resolve().parent.parent


def _one_base_rect() -> Field:
    f = rect_field(length_m=400, width_m=300, origin_lat_deg=37.61, origin_lon_deg=126.99, cell_m=40.0)
    lat, lon = offset_deg(37.61, 126.99, 200.0, -20.0)
    return replace(f, bases=(Base(name="south", lat_deg=lat, lon_deg=lon),))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="ardupilot", choices=("ardupilot", "px4", "paper"))
    args = ap.parse_args()
    reserve = 0.0 if args.model == "paper" else 20.0
    cases = [
        ("example, 8 drones", load_field(ROOT / "missions/example/field.geojson"), 8, 25.0, 100.0),
        ("example, 4 drones", load_field(ROOT / "missions/example/field.geojson"), 4, 25.0, 100.0),
        ("pennovation R=10, 8 drones, 1 base", load_field(ROOT / "missions/pennovation/field.geojson"), 8, 10.0, 100.0),
        ("pennovation R=10, 4 drones, 1 base", load_field(ROOT / "missions/pennovation/field.geojson"), 4, 10.0, 100.0),
        ("400x300 R=20, 6 drones, 1 base", _one_base_rect(), 6, 20.0, 100.0),
        ("2000x2000 R=25, 16 drones, 4 bases", rect_field(length_m=2000, width_m=2000, origin_lat_deg=37.61,
                                                          origin_lon_deg=126.99, cell_m=50.0), 16, 25.0, float("inf")),
    ]  # fmt: skip
    print(f"flight model {args.model}, reserve {reserve:g} %, separation 10 m / 5 m")
    head = ("case", "planned s", "scheduled s", "cost %", "delayed", "waits", "closest m", "plan s", "schedule s")
    print(" | ".join(head))
    for name, field, drones, r, battery in cases:
        p = PlanParams(drones=drones, radius_m=r, battery_pct=battery, flight_model=args.model, reserve_pct=reserve)
        t0 = time.perf_counter()
        plan = solve(field, p, "ours")
        t1 = time.perf_counter()
        s = schedule(plan)
        t2 = time.perf_counter()
        tracks = [sample(route_timeline(d, p), d.drone, 0.1) for d in s.drones]
        ca = closest_approach(tracks, [round(d.takeoff_s / 0.1) for d in s.drones], vertical_m=p.vertical_separation_m)
        delayed = sum(1 for d in s.drones if d.takeoff_s > 0)
        waits = sum(1 for d in s.drones for w in d.waypoints if w.wait_s > 0)
        closest = f"{ca.horizontal_m:.1f}" if ca else "-"
        cost = 100.0 * (s.makespan_s / plan.makespan_s - 1.0)
        print(f"{name} | {plan.makespan_s:.1f} | {s.makespan_s:.1f} | {cost:+.1f} | {delayed} | {waits} | {closest} | "
              f"{t1 - t0:.2f} | {t2 - t1:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
