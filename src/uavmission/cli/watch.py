"""``uavmission watch``: live progress bar, position, battery and state of every vehicle."""

from __future__ import annotations

import argparse
import asyncio
import time
from typing import Any

from rich.console import Console
from rich.live import Live
from rich.progress_bar import ProgressBar
from rich.table import Table

from ..dispatch.watch import VehicleStatus, Watcher
from ..errors import ParameterError
from .upload import add_endpoint_args, endpoints, setup_logging


def add_parser(sub: Any) -> None:
    p = sub.add_parser("watch", help="live progress of every vehicle")
    add_endpoint_args(p)
    p.add_argument("--interval-s", type=float, default=0.5, help="refresh period")
    p.add_argument("--duration-s", type=float, help="stop after this long")
    p.add_argument("--until-done", action="store_true", help="stop when every vehicle flew and disarmed")
    p.add_argument("--plain", action="store_true", help="print lines instead of a live table")
    p.set_defaults(run=run)


def _row(s: VehicleStatus) -> list[Any]:
    where = s.endpoint.split("://", 1)[-1]
    if s.error:
        return [where, "-", "", "-", "-", "-", s.error]
    pos = f"{s.lat_deg:.6f},{s.lon_deg:.6f} {s.alt_rel_m:.1f}m" if s.lat_deg is not None else "-"
    bat = f"{s.battery_pct:.1f}%" if s.battery_pct is not None else "-"
    bar = ProgressBar(total=max(1, s.mission_total), completed=s.mission_current, width=12)
    armed = "-" if s.armed is None else ("ARMED" if s.armed else "disarmed")
    state = f"{s.flight_mode} {armed} {s.landed_state.lower().replace('_', ' ')}"
    return [where, f"{s.system_id} {s.autopilot}", bar, f"{s.mission_current}/{s.mission_total}", pos, bat, state]


def table(w: Watcher) -> Table:
    t = Table(title="uavmission watch", box=None, pad_edge=False)
    for col in ("endpoint", "vehicle", "progress", "item", "position", "battery", "state"):
        t.add_column(col, no_wrap=True)
    for s in w.status.values():
        t.add_row(*_row(s))
    return t


def plain(s: VehicleStatus) -> str:
    r = _row(s)
    return "  ".join(str(c) for c in (r[0], r[1], r[3], r[4], r[5], r[6]))


async def _watch(args: argparse.Namespace, eps: list[str]) -> int:
    end = time.monotonic() + args.duration_s if args.duration_s else None
    console = Console()
    async with Watcher(eps, connect_timeout_s=args.timeout_s) as w:
        if args.plain:
            while not (end and time.monotonic() >= end) and not (args.until_done and w.all_done):
                await asyncio.sleep(args.interval_s)
                for s in w.status.values():
                    print(plain(s), flush=True)
        else:
            with Live(table(w), console=console, refresh_per_second=4) as live:
                while not (end and time.monotonic() >= end) and not (args.until_done and w.all_done):
                    await asyncio.sleep(args.interval_s)
                    live.update(table(w))
        return 0 if all(s.error is None for s in w.status.values()) else 1


def run(args: argparse.Namespace) -> int:
    setup_logging(args.verbose)
    eps = endpoints(args, 8)
    if not eps:
        raise ParameterError("--ports", "give --ports A-B or --connect URL")
    return asyncio.run(_watch(args, eps))
