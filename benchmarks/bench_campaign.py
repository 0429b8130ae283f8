"""Multi-sortie campaigns (issue 10): planning time, sorties, makespan against the campaign bound.

    python benchmarks/bench_campaign.py

Cases: a 2 x 2 km square with 20 obstacle cells and 8 drones from the four edge-centre
bases (target: a valid plan in <= 5 s), and a 5 x 5 km square (10,000 cells, 8 drones;
target: planned in <= 30 s). At 5 m/s the centre of the 5 km square is 2.5 km from every
edge base, 110 % of a battery there and back, so that case flies at 10 m/s (ArduCopter's
default WPNAV_SPEED). "valid" = the written folder passes ``uavmission check``.

Measured 2026-12-24 12:14-12:16 UTC, load average 2.7-3.0 (other helpers on 2 cores), main (fa34bf5) ->
radial in the same minutes, ratio to the bound (sorties, plan s):

* 2 x 2 km, paper: 1.063 (24, 2.67) -> 1.067 (24, 2.89): the same plan uncapped (1.063); here the 2.5 s cap
  bit;
* 2 x 2 km, ardupilot: 1.140 (48, 2.76) -> 1.140 (48, 3.08), the same plan (its rings have no small core,
  the balance below needs >= 10 sorties a drone, the larger budget > 1,600 cells);
* 5 x 5 km, paper, 10 m/s: 1.101 (80, 6.88) -> 1.083 (76, 7.55);
* 5 x 5 km, ardupilot, 10 m/s: 1.221 (318, 9.10) -> 1.215 (316, 18.12).

Without the cap (``planners.campaign.CAMPAIGN_CAP_S = (1e9, 1e9)``, the same plan at any load), seed 0:
1.063 -> 1.063, 1.140 -> 1.140, 1.101 -> 1.083 (80 -> 76 sorties), 1.221 -> 1.217 (318 -> 318); the 5 km
ArduCopter case over seeds 0-4 (``PlannerOptions(seed=k)``): 1.221 1.241 1.247 1.239 1.215 (mean 1.233) ->
1.217 1.210 1.218 1.220 1.216 (mean 1.216). What did it: the sweep start evens the bases' landings
(``territories.balance``: one base 33,604 s at best, another 31,938 s -> 79 sorties each, the latest
33,197 s), a small core ring is swept with the ring around it (317 -> 315 sorties in the start), and the
search's budget on large fields is 160,000 move evaluations and a 14 s cap (was 80,000 and 7 s; the
budget alone, main seeds 0-2: 1.221 1.241 1.247 -> 1.213 1.235 1.236).

Why 1.15 is still far on 5 km ArduCopter: every covered cell is a stop (1.42 % of the battery with its
50 m hop, against 0.55 % for flying over it), so a sortie reaching R from the base covers about
(72.2 - 0.022 R) / 0.87 cells whatever its shape (lane pair, single lane, fan), if all its cells lie on
its way out and back: 18-20 at the far corners (2,500 m), 36-38 at 1,770 m. A per-direction idealisation of the ring
sweep (fractional sorties, full batteries, every hop one cell) needs 281 sorties with radial lanes, 292
with lanes along the grid's diagonals where they are off-axis, 299 with staircases (what polish makes);
the start has 315, 95 % of each sortie's cap at its entry radius (the rest: diagonal hops, 1.2 % of a
battery left per sortie, half-empty ring ends).

Measured 2026-12-24 12:20-12:55 UTC, load average 0.9-2.4, lead (ab70edc) -> corners, against the tightened
bound (``experiment/campaign_bound.py`` of ab70edc): the rebuilt waypoints needed up to 0.8 % more battery than
the tables (a fly-home round a no-fly zone stops at its last transit point: 1,345 of the 9,980 cells), 21
sorties were over on seed 0 and the repair's new batteries cost ~300 s. With those legs and the detours timed
as flown (``planners/ends.py``) and every move taken timed with exact turns (margins 0.3 % -> 0.15 / 0.07 /
0.1 %), uncapped: 5 x 5 km ArduCopter seeds 0-5 33,448 33,264 33,494 33,551 33,440 33,669 s (mean 1.176) ->
32,941 32,921 32,932 33,093 32,878 32,852 s (mean 1.157; seed 0 318 -> 313 sorties, 43 -> 1 repaired cells);
2 x 2 km ArduCopter seeds 0-2 1.140 1.137 1.137 -> 1.138 1.136 1.133; the paper cases the same plans (the
change is for real models only). Capped, seed 0, back to back: 5 x 5 km ArduCopter 14.05 -> 14.49 s and
13.23 -> 13.79 s of planning (load 1.4-1.9), the same plans as uncapped.

Then (13:05-13:10 UTC, load 2-3, lead after the merge) the moves' margin back to 0.3 % (0.15 % planned the
example field's 2-drone campaign on SITL's drain with 7 sorties, 1,407.6 s, where 0.3 % plans 6, 1,185.8 s):
5 x 5 km ArduCopter seeds 0-2 uncapped 32,941 32,921 32,932 -> 32,857 32,893 32,911 s (1.155-1.156; 312
sorties each); 2 x 2 km ArduCopter seed 0 4,843.5 -> 4,852.2 s (1.138 -> 1.140).

Measured 2026-12-24 14:33 UTC (load 1.1), after the campaign's sorties keep only the legs to their pads
(``campaign.campaign_spare_pct``: 1.42 % -> 0.33 % of the battery on the 5 km squares, no room for waits):
1.065 (24 sorties, 1.5 s), 1.139 (48, 2.7 s), 1.068 (75, 7.1 s), 1.138 (304, 12.3 s); uncapped, 5 km
ArduCopter seeds 0-2: 1.138 1.136 1.134 (304 sorties each; with 0.4 % or 0.8 % more kept per sortie, seed 0:
1.152 / 1.155, 309 / 312 sorties).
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
