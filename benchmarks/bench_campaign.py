"""Multi-sortie campaigns (issue 10): planning time, sorties, makespan against the campaign bound.

    python benchmarks/bench_campaign.py

Cases: a 2 x 2 km square with 20 obstacle cells and 8 drones from the four edge-centre
bases (target: a valid plan in <= 5 s), and a 5 x 5 km square (10,000 cells, 8 drones;
target: planned in <= 30 s). At 5 m/s the centre of the 5 km square is 2.5 km from every
edge base, 110 % of a battery there and back, so that case flies at 10 m/s (ArduCopter's
default WPNAV_SPEED). "valid" = the written folder passes ``uavmission check``.

Measured 2026-12-18 18:06-18:11 UTC, load average 1.2-2.8 (four helpers on 2 cores: times noisy), lead
(86f6047) -> campaign3 in the same minutes, sorties / makespan / bound / plan s + schedule s:

* 2 x 2 km, paper: 24 / 1.060 / 1.79 + 0.11 -> 24 / 1.063 / 1.80 + 0.13;
* 2 x 2 km, ardupilot: 49 / 1.163 / 2.92 + 0.95 -> 48 / 1.140 / 2.81 + 0.91 (seeds 1-4, uncapped:
  1.137-1.144, 48 sorties each; lead 1.140-1.171);
* 5 x 5 km, paper, 10 m/s: 80 / 1.096 / 7.85 + 0.62 -> 80 / 1.101 / 6.16 + 0.62;
* 5 x 5 km, ardupilot, 10 m/s: 320 / 1.224 / 12.24 + 13.87 -> 318 / 1.221 / 8.80 + 14.57.

Without the cap (``planners.campaign.CAMPAIGN_CAP_S = (1e9, 1e9)``, the same plan at any load):
1.060 -> 1.063, 1.163 -> 1.140 (49 -> 48 sorties), 1.096 -> 1.101, 1.224 -> 1.221 (320 -> 318 sorties).
What did it on 2 km: the sweep's second start hands the north base's 3-cell thirteenth sortie's
border cells to the west and east bases (48 sorties from the start), and the repair after the
rebuild pushes a cell into a full neighbour instead of opening a 49th battery.
"""

from __future__ import annotations

import platform
import tempfile
import time
from pathlib import Path

from uavmission.check import check_folder
from uavmission.experiment.campaign_bound import campaign_lower_bound_s
from uavmission.export import write_outputs
from uavmission.field import rect_field
from uavmission.params import PlanParams
from uavmission.schedule import schedule
from uavmission.solve import solve

CASES = [
    ("2x2 km, paper", 2000.0, PlanParams(drones=8, max_sorties=0)),
    ("2x2 km, ardupilot", 2000.0, PlanParams(drones=8, max_sorties=0, flight_model="ardupilot", reserve_pct=20.0)),
    ("5x5 km, paper, 10 m/s", 5000.0, PlanParams(drones=8, max_sorties=0, speed_m_s=10.0)),
    (
        "5x5 km, ardupilot, 10 m/s",
        5000.0,
        PlanParams(drones=8, max_sorties=0, speed_m_s=10.0, flight_model="ardupilot", reserve_pct=20.0),
    ),
]


def main() -> None:
    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    print(f"{'case':28} {'cells':>6} {'sorties':>7} {'plan s':>7} {'sched s':>7} {'write+check s':>13} "
          f"{'makespan s':>10} {'bound s':>8} {'ratio':>6} check")  # fmt: skip
    for label, size, params in CASES:
        f = rect_field(length_m=size, width_m=size, origin_lat_deg=37.61, origin_lon_deg=126.99, obstacles=20, seed=0,
                       cell_m=params.cell_m)  # fmt: skip
        t0 = time.perf_counter()
        planned = solve(f, params, "ours")
        t1 = time.perf_counter()
        plan = schedule(planned)
        t2 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            write_outputs(plan, Path(tmp) / "m", firmware="ardupilot")
            ok = check_folder(Path(tmp) / "m").ok
        t3 = time.perf_counter()
        g = plan.grid
        points = [(b.x_m, b.y_m) for b in plan.bases] + [(d.launch.x_m, d.launch.y_m) for d in plan.drones]
        lb = campaign_lower_bound_s(g.centres(g.free_flats()), points, params, cell_m=g.cell_m)
        print(f"{label:28} {plan.counts.free:>6} {len(plan.drones):>7} {t1 - t0:>7.2f} {t2 - t1:>7.2f} "
              f"{t3 - t2:>13.2f} {plan.makespan_s:>10.0f} {lb:>8.0f} {plan.makespan_s / lb:>6.3f} "
              f"{'OK' if ok else 'FAILED'}")  # fmt: skip


if __name__ == "__main__":
    main()
