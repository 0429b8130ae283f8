"""How close ``ours`` comes to the lower bound: makespan / lb_s on the paper's work areas.

    python benchmarks/bench_quality.py [--trials 2] [--bases edges,one] [--time-limit default|S] [--route-bound]

The paper's 16 work areas (Table 2), 10 random obstacle cells (``make_instance``, trial t), N = 8,
the paper's flight model, with field bases: ``edges`` = the four edge centres half a cell outside,
``one`` = one base half a cell below the middle of the south edge. Prints, per base set, the median
and largest makespan / lb_s of the best of the paper's four planners, of ``ours`` without its local
search (``--time-limit 0``) and of ``ours`` as asked, and the seconds ``ours`` took; with ``--route-bound``
also ours / max(lb_s, the route bound) (:mod:`uavmission.experiment.route_bound`, seconds per instance; its
upper value ours' makespan). Asserts nothing.
Targets (issue 11): medians <= 1.06 (edges) and <= 1.08 (one base), never worse than the paper's four.

Measured 2026-12-24 20:57 UTC (2 cores shared, load 3-3.5): edges ours 1.045 (max 1.100), one base 1.117
(max 1.159), 1.2 s per plan (0.77 CPU s; the cap counts CPU seconds), best of the paper's four 1.322 /
1.481, never worse than them. With ``--route-bound``, one base, the 32 instances split over two processes
(``--sizes``; 20:44-21:10 UTC, load 1.3-7): ours / max(lb_s, route bound) median 1.070 (max 1.110), the
route bound 60-100 s per instance (wall, under that load).
"""

from __future__ import annotations

import argparse
import statistics
import time

from bench_pyvrp import with_bases
from uavmission.experiment.instances import make_instance
from uavmission.experiment.lower_bound import grid_lower_bound_s
from uavmission.experiment.presets import DEFAULT_ORIGIN, TABLE_2, parse_sizes
from uavmission.experiment.route_bound import route_lower_bound_s
from uavmission.params import PlanParams
from uavmission.planners import PlannerOptions
from uavmission.solve import solve

PAPER = ("scan", "single", "mbs", "areas")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=2, help="obstacle layouts per work area")
    ap.add_argument("--bases", default="edges,one", help="edges and/or one")
    ap.add_argument("--time-limit", default="default", help="ours' --time-limit (default: its default budget)")
    ap.add_argument("--route-bound", action="store_true", help="also ours / max(lb_s, the route bound)")
    ap.add_argument("--sizes", default="", help="work areas LxW,... (default: Table 2's 16)")
    args = ap.parse_args()
    p = PlanParams()
    limit = None if args.time_limit == "default" else float(args.time_limit)
    sizes = parse_sizes(args.sizes) if args.sizes else TABLE_2
    print(f"{len(sizes)} work areas x {args.trials} layouts, 10 obstacle cells, N = {p.drones}, paper model; "
          f"ours --time-limit {args.time_limit}")  # fmt: skip
    for which in args.bases.split(","):
        best4, plain, ours, secs, worse, by_route, route_s = [], [], [], [], 0, [], []
        for size in sizes:
            for trial in range(args.trials):
                inst = make_instance(size, 10, trial, p, origin=DEFAULT_ORIGIN)
                fld = with_bases(inst, which)
                t0 = time.perf_counter()
                plan = solve(fld, p, "ours", PlannerOptions(time_limit_s=limit))
                secs.append(time.perf_counter() - t0)
                bases = [(b.x_m, b.y_m) for b in plan.bases]
                lb = grid_lower_bound_s(plan.grid, bases, drones=p.drones, speed_m_s=p.speed_m_s, hover_s=p.hover_s)
                theirs = min(solve(fld, p, a).makespan_s for a in PAPER)
                worse += plan.makespan_s > theirs + 1e-6
                ours.append(plan.makespan_s / lb)
                best4.append(theirs / lb)
                plain.append(solve(fld, p, "ours", PlannerOptions(time_limit_s=0)).makespan_s / lb)
                if args.route_bound:
                    t0 = time.perf_counter()
                    rb_s = route_lower_bound_s(  # at least lb_s
                        plan.grid, bases, drones=p.drones, speed_m_s=p.speed_m_s, hover_s=p.hover_s,
                        upper_s=plan.makespan_s,
                    )  # fmt: skip
                    route_s.append(time.perf_counter() - t0)
                    by_route.append(plan.makespan_s / rb_s)
                    print(f"{which} {size[0]}x{size[1]} {trial}: ours {plan.makespan_s:.1f} s, lb_s {lb:.1f}, route "
                          f"bound {rb_s:.1f} ({route_s[-1]:.0f} s), ours / bound {by_route[-1]:.3f}",
                          flush=True)  # fmt: skip
        print(f"{which}: makespan / lb_s median (max) over {len(ours)} instances: best of the paper's four "
              f"{statistics.median(best4):.3f} ({max(best4):.3f}), ours without the search "
              f"{statistics.median(plain):.3f} ({max(plain):.3f}), ours {statistics.median(ours):.3f} "
              f"({max(ours):.3f}); ours {statistics.fmean(secs):.2f} s per plan (max {max(secs):.2f}); "
              f"worse than the paper's four on {worse}")  # fmt: skip
        if by_route:
            print(f"{which}: ours / max(lb_s, route bound) median {statistics.median(by_route):.3f} (max "
                  f"{max(by_route):.3f}); the route bound {statistics.fmean(route_s):.1f} s per instance (max "
                  f"{max(route_s):.1f})")  # fmt: skip


if __name__ == "__main__":
    main()
