"""``fly --replan`` (issue 10, "Beyond"): how long the replanning stage takes and what it costs the campaign.

    python benchmarks/bench_replan.py

A 1 x 1 km square (400 cells), 4 drones on a 60 % battery (20 % reserve, px4 model): 7 sorties each.
drone-02 drops out in its sortie 2 (5 waypoints reached) at t = 1000 s; the stage rebuilds the plan
from plan.json, moves its cells left onto the three others and writes the folder. Printed: the stage's
seconds, the cells moved, the new sorties, the makespan before -> after against an even share (the
others' last landing plus a third of the dropped sorties' total_s and swaps: a yardstick, not a bound,
as new sorties start from other pads), and whether the folder passes ``check``. Timings on a shared machine are noisy.
"""

from __future__ import annotations

import json
import platform
import tempfile
import time
from pathlib import Path

from uavmission.check import check_folder
from uavmission.cli import main as cli
from uavmission.replan import Dropped
from uavmission.replan.stage import replan_folder

PLAN = ["--rect", "1000x1000", "--origin", "51.788,4.26", "--drones", "4", "--battery", "60", "--swap-s", "120"]


def main() -> None:
    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "m"
        assert cli(["plan", *PLAN, "--out", str(folder)]) == 0
        doc = json.loads((folder / "plan.json").read_text())
        by = {v["name"]: v["sorties"] for v in doc["campaign"]["by_vehicle"]}
        entries = {d["name"]: d for d in doc["drones"]}
        dropped = Dropped(vehicle="drone-02", sorties=tuple(by["drone-02"][1:]), reached=5, at_s=1000.0)
        t0 = time.perf_counter()
        res = replan_folder(folder, dropped, list(by), not_before_s=1010.0)
        took_s = time.perf_counter() - t0
        after = json.loads((folder / "plan.json").read_text())
        rep = check_folder(folder)
    others = max(entries[n]["land_s"] for v, ns in by.items() if v != "drone-02" for n in ns)
    work = sum(entries[n]["total_s"] + doc["params"]["swap_s"] for n in dropped.sorties)
    print(f"replan: {took_s:.2f} s, {len(res.moved)} cells moved onto {len(res.new)} new sorties, "
          f"{len(res.uncovered)} not flown")  # fmt: skip
    print(f"makespan {doc['makespan_s']:.0f} -> {after['makespan_s']:.0f} s "
          f"(even share {others + work / 3:.0f} s); check {'OK' if rep.ok else rep.failures}")  # fmt: skip


if __name__ == "__main__":
    main()
