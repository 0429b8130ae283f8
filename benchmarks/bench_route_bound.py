"""How much of ours' gap to lb_s is the bound's: the route bound (:mod:`uavmission.experiment.route_bound`)
next to lb_s on the paper's work areas.

    python benchmarks/bench_route_bound.py [--trials 2] [--bases one,edges] [--sizes 600x600,...]
                                           [--step-s 0.5] [--iterations N] [--rounds 10]

The instances of ``bench_quality.py``: the paper's 16 work areas (Table 2), 10 random obstacle cells
(``make_instance``, trial t), N = 8, the paper's flight model, field bases ``one`` (half a cell below the
middle of the south edge) or ``edges`` (the four edge centres). Per instance: lb_s, the route bound
(upper value: ours' makespan), ours' makespan, ours / lb_s, ours / route bound and the bound's seconds;
then the medians. A route bound above ours' makespan would be a wrong bound: counted as "invalid" (it
must stay 0). Asserts nothing.

Measured 2026-12-24 (2 cores shared with other jobs, load 2.9-5; three runs side by side, so the seconds
are about 2 x the CPU seconds), one base, all 32 instances: the bound rose 4.08 % over lb_s (median;
1.5-6.2 %, none on 950x900 layout 1 and both 950x950), ours / lb_s median 1.125 -> ours / route bound
median 1.077 (max 1.113); 100 s per bound, CPU 48 s (median 27, max 159: the 900-950 m fields, whose
column generation needs about cells / 5 pricings a makespan to settle; with 40, no bound rose above lb_s
on any of their 8 instances). Never above ours. Four edge bases, the first
15 instances (600x600 to 900x950): +3.93 and +2.44 % on 600x600, none proved above lb_s on the rest (one
was +0.34 % with the old caps), 24 s (CPU 10 s) per bound. Before (the old master, a revised simplex that
stalled on these degenerate LPs): 40-1413 s per bound on the first 5 one-base instances.
"""

from __future__ import annotations

import argparse
import statistics
import time

from bench_pyvrp import with_bases
from uavmission.experiment.instances import make_instance
from uavmission.experiment.lower_bound import grid_lower_bound_s
from uavmission.experiment.presets import DEFAULT_ORIGIN, TABLE_2, parse_sizes
from uavmission.experiment.route_bound import route_bound
from uavmission.params import PlanParams
from uavmission.solve import solve


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=2, help="obstacle layouts per work area")
    ap.add_argument("--bases", default="one", help="one and/or edges")
    ap.add_argument("--sizes", default="", help="work areas LxW,... (default: Table 2's 16)")
    ap.add_argument("--step-s", type=float, default=0.5, help="the DP's time step (legs rounded down to it)")
    ap.add_argument("--iterations", type=int, default=None, help="pricings per makespan (default: the bound's)")
    ap.add_argument("--rounds", type=int, default=10, help="makespans tried")
    args = ap.parse_args()
    p = PlanParams()
    sizes = parse_sizes(args.sizes) if args.sizes else TABLE_2
    print(f"{len(sizes)} work areas x {args.trials} layouts, 10 obstacle cells, N = {p.drones}, paper model; "
          f"step {args.step_s:g} s, {args.iterations or 'max(40, cells / 5)'} pricings x {args.rounds} "
          "makespans")  # fmt: skip
    for which in args.bases.split(","):
        by_lb, by_rb, rise, secs, cpu, invalid, flat = [], [], [], [], [], 0, 0
        print(f"{'area':>9} t  cells   lb_s  route  ours  ours/lb ours/route   rise     s   cpu")
        for size in sizes:
            for trial in range(args.trials):
                inst = make_instance(size, 10, trial, p, origin=DEFAULT_ORIGIN)
                plan = solve(with_bases(inst, which), p, "ours")
                bases = [(b.x_m, b.y_m) for b in plan.bases]
                kw = {"drones": p.drones, "speed_m_s": p.speed_m_s, "hover_s": p.hover_s}
                lb = grid_lower_bound_s(plan.grid, bases, **kw)
                t0, c0 = time.perf_counter(), time.process_time()
                rb = route_bound(
                    plan.grid.points(plan.grid.free_flats()), bases, cell_m=plan.grid.cell_m,
                    upper_s=plan.makespan_s, step_s=args.step_s, iterations=args.iterations, rounds=args.rounds, **kw,
                )  # fmt: skip
                secs.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
                ms = plan.makespan_s
                invalid += rb.bound_s > ms + 1e-6
                flat += rb.bound_s <= lb
                by_lb.append(ms / lb)
                by_rb.append(ms / rb.bound_s)
                rise.append(rb.bound_s / lb - 1)
                print(f"{size[0]:>4}x{size[1]:<4} {trial} {len(plan.grid.free_flats()):>5} {lb:6.1f} {rb.bound_s:6.1f} "
                      f"{ms:6.1f} {ms / lb:7.3f} {ms / rb.bound_s:9.3f} {100 * rise[-1]:+5.2f}% {secs[-1]:5.1f} "
                      f"{cpu[-1]:5.1f}", flush=True)  # fmt: skip
        print(f"{which}: median ours / lb_s {statistics.median(by_lb):.3f} (max {max(by_lb):.3f}), ours / route "
              f"bound {statistics.median(by_rb):.3f} (max {max(by_rb):.3f}); the bound rose by "
              f"{100 * statistics.median(rise):.2f} % (median; {100 * min(rise):.2f}-{100 * max(rise):.2f} %), "
              f"{statistics.fmean(secs):.1f} s per bound (max {max(secs):.1f}; CPU {statistics.fmean(cpu):.1f} s, max "
              f"{max(cpu):.1f}); not above lb_s on {flat}, "
              f"invalid (above ours) on {invalid}")  # fmt: skip


if __name__ == "__main__":
    main()
