"""Planner speed: ms per plan on the paper's 950x950 instance, s per plan on 200 x 200 cells, and
``plan`` end to end (planning, schedule, writing and checking the files) on 200 x 200 cells.

    python benchmarks/bench_plan.py [--runs 5] [--big-runs 1] [--profile] [--e2e 8,64]
    python benchmarks/bench_plan.py --e2e-only --e2e 8,64 --e2e-detail [--e2e-unscheduled] [--e2e-km 10]

Prints figures, asserts nothing. Targets: <= 50 ms per paper plan for the paper's planners and
<= 1 s for ``ours`` (its local search has a budget of move evaluations capped at 0.75 s), <= 2 s
for 40,000 cells. Instances and timing come from the experiment runner
(:mod:`uavmission.experiment.instances`), so the benchmark plans exactly what ``uavmission
experiment`` plans. ``--profile`` runs cProfile on each planner that misses its target and
prints the top functions. ``--e2e N,..`` times ``ours`` on a square of ``--e2e-km`` (default the
40,000-cell field) with N drones through every stage ``uavmission plan`` runs: solve, schedule (pads,
take-off delays, waits), write the folder (which checks the files it is about to write). Such fields
are more than the default local search takes (``improve.DENSE_MAX``), so ``ours`` is its tour split
there. The schedule took 2.0, 7.1 and 33 s on 3, 5 and 10 km with 8 drones, now 0.3, 0.5 and 2.0 s (README);
``--e2e-unscheduled`` leaves it out (the check then fails separation: every drone takes off at 0 s, but it runs
every stage), ``--e2e-detail`` prints the seconds of each file and of each stage of the check (the check's
area stages run in a forked child, at the same time as the others). Each line ends with the CPU seconds of this
process and of the forked children (the write's and the check's: ``check_fork.py``).

End to end on 40,000 cells, 8 / 64 drones, measured 2026-12-18 back to back with the code before (2 cores
shared with three other workers, load 2-3.5; the fastest of 3-4 runs, figures move by up to 2x between runs):
9.0 / 16.8 s, was 11.0 / 18.4 s (solve 1.8 / 2.7 s, schedule 2.1 / 7.1 s, write 2.4 / 3.2 s, was 3.9 / 5.0 s,
check 2.7 / 3.7 s, was 2.9 / 4.3 s; CPU seconds 8.7 / 14.8, were 10.6 / 17.3). 5 km (10,000 cells): 2.7 / 8.6 s,
was 3.2 / 9.4 s; 3 km (3,600 cells): 1.4 (CPU) / 5.2 s, was 1.5 / 5.4 s. Doubling the cells: x 1.8 (8 drones),
x 1.4 (64); 8 -> 64 drones: x 1.9.

After the schedule's shared ground tracks (a route on its transit layers is, under the paper's model, the same
x, y: its near pairs are found once for every layer), placed flights' stretches kept and, above 16 drones,
layers tried upwards only while each beats the best (the same schedules), measured 2026-12-18 back to back with
the code before, three runs (18:00 at load 6.3 -> 4.3, 18:04 at 2-2.3, 18:14 at 1.5-1.8, the last with every
change): 64 drones 19.7 / 19.7 / 15.1 -> 14.8 / 12.5 / 12.4 s end to end, schedule 6.9 / 7.2 / 6.3 -> 5.4 / 3.8 /
3.4 s (alone on the pickled plan: 11.5-12.2 -> 3.5 s); 8 drones 9.4-12.0 s either way (schedule 1.8-2.0 s).
64 drones still misses 10 s: solve 2.6 + write 3.0 + check 3.4 s leave about 1 s for a schedule; what is left
of it is the layer 1 and 2 tries of the 47 layered drones (near pairs, rounds) and their timelines.

Writing and checking on two processes (a forked child writes a share of plan.json and the .plan files, then the
picture, GeoJSON and .waypoints while the parent checks; the check forks its area stages and part of the tracks;
the closest pair a block at a time), measured 2026-12-24 back to back with the code before, two rounds each
(12:21-12:23, load 1.6-2.4 with two other CPU-bound processes on the 2 cores, so the children shared a core):
"CPU here" (this process: what the wall time is when the second core is free) 64 drones 11.8 / 13.1 -> 10.4 /
9.4 s, plus 2.7 / 2.6 s in the children; 8 drones 8.4 / 10.0 -> 6.9 / 7.1 s, plus 2.2 / 2.2 s; wall 64 drones
11.9 / 18.1 -> 13.1 / 12.6 s, 8 drones 8.4 / 10.0 -> 9.1 / 10.8 s (the children had no core of their own).
Write + check alone on the pickled 64-drone plan (load 4): this process 6.8-9.0 -> 3.8-4.5 s of CPU, the
children 2.7-3.3 s. With the child that writes the picture, GeoJSON and .waypoints at nice 10 once its share of
the checked files is in (the check and its child go first), at 12:34-12:35 with both cores free for one round
(two CPU-bound processes took 1.08 s together, as long as one alone): 64 drones 9.32 s end to end (solve 2.45,
schedule 3.11, write 1.16, check 2.60 s) and 8 drones 7.11 s, main in the round before (one core taken by
another job) 12.07 / 9.42 s and 11.0-12.1 / 8.5-8.9 s in other rounds; without the nice, both cores free,
10.42 s (write 1.52, check 3.77 s). The schedule's layer tries were measured too: skipping a try whose first
round already cannot land earlier, and resuming the quick layer-0 try for the last one instead of starting it
again, gave the same schedules and no measurable time (the repeated rounds reuse the near pairs found).
"""

from __future__ import annotations

import argparse
import cProfile
import math
import pstats
import resource
import shutil
import statistics
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from uavmission.check import CheckReport, check_folder
from uavmission.cli.plan import _verify
from uavmission.experiment.instances import Instance, make_instance, timed_solve
from uavmission.experiment.presets import DEFAULT_ORIGIN
from uavmission.export import routes, write_all
from uavmission.export.missionfiles import drone_items, plan_file, waypoints_file
from uavmission.export.preview import render_preview
from uavmission.manifest import dumps as manifest_dumps
from uavmission.manifest import to_manifest
from uavmission.params import PlanParams
from uavmission.plan import Plan
from uavmission.planners import PLANNERS
from uavmission.qgcplan import dumps as plan_dumps
from uavmission.schedule import schedule
from uavmission.solve import solve

PAPER_TARGET_S = 0.050
OURS_TARGET_S = 1.0
BIG_TARGET_S = 2.0


def bench(inst: Instance, params: PlanParams, name: str, runs: int) -> tuple[float, bool]:
    """Mean seconds of ``runs`` plans (after one warm-up) and whether the planner found a plan."""
    first = timed_solve(inst.field, params, name)
    times = [timed_solve(inst.field, params, name).seconds for _ in range(runs)]
    return statistics.fmean(times), first.plan is not None


def peak_mib(fn: Callable[[], object]) -> float:
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def profile(inst: Instance, params: PlanParams, name: str, top: int = 12) -> None:
    prof = cProfile.Profile()
    prof.runcall(timed_solve, inst.field, params, name)
    print(f"\n--- cProfile: {name} (top {top} by cumulative time) ---")
    pstats.Stats(prof).sort_stats("cumulative").print_stats(top)
    pstats.Stats(prof).sort_stats("tottime").print_stats(top)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="timed runs per planner on the paper instance")
    ap.add_argument("--big-runs", type=int, default=1, help="timed runs per planner on 200 x 200 cells")
    ap.add_argument("--profile", action="store_true", help="cProfile the planners that miss a target")
    ap.add_argument("--e2e", default="", metavar="N,..", help="plan end to end with N drones (see --e2e-km)")
    ap.add_argument("--e2e-km", type=float, default=10.0, help="side of the square for --e2e, km (10: 40,000 cells)")
    ap.add_argument("--e2e-detail", action="store_true", help="--e2e: seconds of each file and each check stage")
    ap.add_argument(
        "--e2e-unscheduled",
        action="store_true",
        help="--e2e: write and check the plan without its schedule (minutes on 40,000 cells); the check then fails",
    )
    ap.add_argument("--e2e-only", action="store_true", help="only the --e2e figures, not the planners' speed")
    args = ap.parse_args()

    big_params = PlanParams(battery_pct=math.inf, max_cells=10**6)
    big = make_instance((10_000.0, 10_000.0), 0, 0, big_params, origin=DEFAULT_ORIGIN)
    if not args.e2e_only:
        planners(args, big, big_params)
    if args.e2e.strip():
        side = 1000.0 * args.e2e_km
        field = big if side == 10_000.0 else make_instance((side, side), 0, 0, big_params, origin=DEFAULT_ORIGIN)
        print(f"\nplan end to end, {args.e2e_km:g} km square, {len(field.grid.free_flats()):,} cells:")
        for n in [int(v) for v in args.e2e.split(",") if v.strip()]:
            end_to_end(field, replace(big_params, drones=n), scheduled=not args.e2e_unscheduled, detail=args.e2e_detail)


def planners(args: argparse.Namespace, big: Instance, big_params: PlanParams) -> None:
    """Every planner on the paper's instance and on the big field (and cProfile the slow ones with --profile)."""
    paper = PlanParams()
    inst = make_instance((950.0, 950.0), 10, 0, paper, origin=DEFAULT_ORIGIN)
    free = len(inst.grid.free_flats())
    print(
        f"paper instance 950x950, 10 obstacles (seed {inst.seed}), N = {paper.drones}: "
        f"{inst.grid.m} x {inst.grid.n} cells, {free} free; {args.runs} runs each"
    )
    slow: list[tuple[Instance, PlanParams, str]] = []
    for name in PLANNERS:
        mean_s, ok = bench(inst, paper, name, args.runs)
        target = OURS_TARGET_S if name == "ours" else PAPER_TARGET_S
        flag = "" if mean_s <= target else f"  MISSES {target * 1000:.0f} ms"
        print(
            f"  {name:8s} {mean_s * 1000:8.1f} ms/plan  {free / mean_s:10,.0f} cells/s"
            f"{'' if ok else '  (no plan)'}{flag}"
        )
        if flag:
            slow.append((inst, paper, name))

    free = len(big.grid.free_flats())
    print(
        f"\nbig field 10 km x 10 km, R = 25 m, battery inf, N = {big_params.drones}: "
        f"{big.grid.m} x {big.grid.n} = {free:,} free cells; {args.big_runs} runs each (+ 1 warm-up)"
    )
    for name in PLANNERS:
        mean_s, ok = bench(big, big_params, name, args.big_runs)
        mib = peak_mib(lambda name=name: timed_solve(big.field, big_params, name))  # type: ignore[misc]
        flag = "" if mean_s <= BIG_TARGET_S else f"  MISSES {BIG_TARGET_S:g} s"
        print(
            f"  {name:8s} {mean_s:8.2f} s/plan  {free / mean_s:10,.0f} cells/s  peak {mib:7.1f} MiB"
            f"{'' if ok else '  (no plan)'}{flag}"
        )
        if flag:
            slow.append((big, big_params, name))

    if args.profile:
        for i, p, name in slow:
            profile(i, p, name)


def end_to_end(inst: Instance, params: PlanParams, *, scheduled: bool = True, detail: bool = False) -> None:
    """``ours`` through every stage of ``uavmission plan``: solve, schedule, write and check the files.

    The check runs on the staged folder, as in ``plan``; its seconds are taken out of the writing's. Without
    ``scheduled`` the plan is written and checked unscheduled (every drone leaves its base at 0 s: the check then
    fails separation, but runs every stage in full, and the report says so instead of refusing the files)."""
    out = Path(tempfile.mkdtemp(prefix="bench-plan-"))
    stages: dict[str, float] = {}
    found: list[CheckReport] = []

    def verify(stage: Path) -> None:
        t = time.perf_counter()
        report = check_folder(stage, timings=stages)
        stages["check"] = time.perf_counter() - t
        found.append(report)
        if scheduled and not report.ok:
            _verify(stage)  # raises, as plan does

    cpu0, kids0 = time.process_time(), _children_cpu_s()
    try:
        t0 = time.perf_counter()
        plan = solve(inst.field, params, "ours")
        t1 = time.perf_counter()
        plan = schedule(plan) if scheduled else plan
        t2 = time.perf_counter()
        write_all([plan], out, firmware="px4", photo=False, force=True, verify=verify)
        t3 = time.perf_counter()
        cpu, kids = time.process_time() - cpu0, _children_cpu_s() - kids0
        files = _file_seconds(plan) if detail else {}
    finally:
        shutil.rmtree(out, ignore_errors=True)
    check_s = stages.pop("check")
    sched = f"schedule {t2 - t1:.2f} s" if scheduled else "not scheduled"
    verdict = "" if found[0].ok else f"  (check fails: {len(found[0].failures)} failures)"
    print(
        f"  {params.drones} drones: solve {t1 - t0:.2f} s, {sched}, write {t3 - t2 - check_s:.2f} s, "
        f"check {check_s:.2f} s, total {t3 - t0:.2f} s (makespan {plan.makespan_s:,.0f} s){verdict}; "
        f"CPU {cpu:.2f} s here + {kids:.2f} s in forked children"
    )
    if detail:
        print("    write: " + ", ".join(f"{k} {v:.2f} s" for k, v in files.items()))
        print("    check: " + ", ".join(f"{k} {v:.2f} s" for k, v in stages.items()))


def _children_cpu_s() -> float:
    """CPU seconds of the children waited for so far (the write's and the check's forked parts)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _file_seconds(plan: Plan) -> dict[str, float]:
    """Seconds to build each kind of file of ``plan`` (each timed on its own, outside the write above)."""
    out: dict[str, float] = {}

    def timed(name: str, fn: Callable[[], Any]) -> Any:
        t = time.perf_counter()
        got = fn()
        out[name] = time.perf_counter() - t
        return got

    manifest = timed("plan.json dict", lambda: to_manifest(plan))
    timed("plan.json text", lambda: manifest_dumps(manifest))
    fence = [(float(a), float(b)) for a, b in manifest["geofence"]["inclusion"]]
    items = timed("mission items", lambda: [drone_items(plan, r) for r in plan.drones])
    pairs = list(zip(plan.drones, items, strict=True))
    timed(".plan", lambda: [plan_dumps(plan_file(plan, r, fence=fence, items=i)) for r, i in pairs])
    timed(".waypoints", lambda: [waypoints_file(plan, r, items=i) for r, i in pairs])
    timed("routes.geojson", lambda: routes.routes_text(plan))
    with tempfile.TemporaryDirectory() as tmp:
        timed("preview.png", lambda: render_preview(manifest, Path(tmp) / "preview.png"))
    return out


if __name__ == "__main__":
    main()
