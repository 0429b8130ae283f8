"""``uavmission upload``: upload every drone's mission, verify it, optionally start all.

In a campaign folder (several sorties per drone) it sends one sortie per vehicle: the first, or
``--sortie K``; vehicles, not sorties, are matched to endpoints (``--map drone-01=URL``).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import sys
from collections.abc import Coroutine
from dataclasses import replace
from pathlib import Path
from typing import Any, TypeVar

from ..dispatch import (
    DroneMission,
    Retry,
    dispatch,
    format_table,
    load_missions,
    match,
    parse_map,
    parse_ports,
    port_url,
    vehicles,
)
from ..dispatch.endpoints import check_url
from ..dispatch.logs import command_logging
from ..dispatch.upload import STARTED, VERIFIED
from ..errors import ParameterError


def add_endpoint_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ports", metavar="A-B", help="listen on udpin://HOST:P for each port (PX4: 14540-14547)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on with --ports")
    p.add_argument("--connect", action="append", default=[], metavar="URL",
                   help="a MAVSDK URL (udpin://, udpout://, tcpout://, serial://...); repeatable")  # fmt: skip
    p.add_argument("--timeout-s", type=float, default=10.0, help="wait this long for each autopilot's heartbeat")
    add_log_args(p)


def add_log_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("-v", "--verbose", action="store_true", help="also show MAVSDK's own log lines on stderr")
    p.add_argument("--log", type=Path, metavar="FILE", help="append MAVSDK's log lines (all levels) and ours to FILE")


def endpoints(args: argparse.Namespace, default_count: int) -> list[str]:
    """The endpoints from --ports/--connect; by default 14540.. one per drone."""
    urls = [check_url(u) for u in args.connect]
    if args.ports:
        urls += [port_url(p, args.host) for p in parse_ports(args.ports)]
    if not urls and default_count:
        urls = [port_url(14540 + i, args.host) for i in range(default_count)]
    return urls


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "upload", help="upload the missions of a folder to autopilots, verify, start",
        description="Upload every drone's mission of a folder to its autopilot (MAVSDK), read it back and compare, "
        "and with --start run the pre-flight checks, then arm and start each vehicle at its take-off time.",
    )  # fmt: skip
    p.add_argument("folder", type=Path, help="mission folder written by `uavmission plan`")
    add_endpoint_args(p)
    p.add_argument("--map", action="append", default=[], metavar="DRONE=URL|FILE",
                   help="which drone goes to which endpoint (URL#sysid=N on a shared link); else in order")  # fmt: skip
    p.add_argument("--sortie", type=int, metavar="K",
                   help="campaign folder: send sortie K of every vehicle that has one (default: the first; "
                   "`uavmission fly` flies them all)")  # fmt: skip
    p.add_argument("--start", action="store_true", help="arm and start every vehicle once all verified")
    p.add_argument("--dry-run", action="store_true", help="show the matching, connect to nothing")
    p.add_argument("--retries", type=int, default=3, help="attempts per transfer when the link drops")
    p.add_argument("--arm-timeout-s", type=float, default=90.0,
                   help="keep retrying arming (and waiting for a position) this long, wall seconds")  # fmt: skip
    p.add_argument("--boot-timeout-s", type=float, default=60.0, help="wait this long for a vehicle to leave BOOT")
    p.add_argument("--max-start-offset", type=float, default=10.0, metavar="M",
                   help="pre-flight: each vehicle within M metres of its take-off pad")  # fmt: skip
    p.add_argument("--skip-preflight", action="store_true",
                   help="start without the pre-flight checks (pad, disarmed, on the ground, battery)")  # fmt: skip
    p.add_argument("--speedup", type=float, default=1.0, metavar="K",
                   help="time factor of SITL/emulated vehicles: take-off i at t0 + takeoff_s / K")  # fmt: skip
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    with command_logging(verbose=args.verbose, log_file=args.log):
        return _run(args)


def pick_sortie(
    fleet: list[tuple[str, list[DroneMission]]], pairs: list[tuple[str, str]], sortie: int | None
) -> list[tuple[DroneMission, str]]:
    """Sortie ``sortie`` (default 1) of every vehicle that has one, with its vehicle's endpoint; the take-off
    times counted from the earliest of them. Says what a campaign folder's other sorties need."""
    k = sortie or 1
    if k < 1:
        raise ParameterError("--sortie", f"expected a sortie number >= 1, got {k}")
    url = dict(pairs)
    chosen = [(sorties[k - 1], url[name]) for name, sorties in fleet if len(sorties) >= k]
    if not chosen:
        most = max(len(s) for _, s in fleet)
        raise ParameterError("--sortie", f"no vehicle flies a sortie {k} (at most {most} sorties each)")
    for name, sorties in fleet:
        if len(sorties) < k:
            print(f"{name}: {len(sorties)} sorties, no sortie {k}: nothing sent", flush=True)
        elif sortie is None and len(sorties) > 1:
            print(f"{name}: sortie 1 of {len(sorties)}; use `uavmission fly` for the campaign "
                  "or `upload --sortie K`", flush=True)  # fmt: skip
    base_s = min(m.takeoff_s for m, _ in chosen)
    if base_s > 0:
        print(f"sortie {k}: take-off times counted from the earliest, t={base_s:g} s on the campaign clock", flush=True)
        chosen = [(replace(m, takeoff_s=m.takeoff_s - base_s), u) for m, u in chosen]
    return chosen


def _run(args: argparse.Namespace) -> int:
    missions = load_missions(args.folder)
    fleet = vehicles(missions)
    explicit = parse_map(args.map)
    eps = endpoints(args, 0 if explicit else len(fleet))
    chosen = pick_sortie(fleet, match([name for name, _ in fleet], eps, explicit), args.sortie)
    pairs = [(m.name, url) for m, url in chosen]
    by_name = {m.name: m for m, _ in chosen}
    if args.dry_run:
        for name, url in pairs:
            print(f"{name}  {by_name[name].path.name}  {len(by_name[name].items)} items  -> {url}")
        print("dry run: nothing sent")
        return 0
    for name, value in (
        ("--speedup", args.speedup),
        ("--max-start-offset", args.max_start_offset),
        ("--arm-timeout-s", args.arm_timeout_s),
        ("--boot-timeout-s", args.boot_timeout_s),
    ):
        if not value > 0:
            raise ParameterError(name, f"expected > 0, got {value:g}")  # fmt: skip
    retry = Retry(attempts=max(1, args.retries), arm_timeout_s=args.arm_timeout_s, boot_timeout_s=args.boot_timeout_s)
    width = max(len(n) for n, _ in pairs)

    sent: dict[str, list[str]] = {n: [] for n, _ in pairs}  # what each vehicle got, for an interrupted upload

    def progress(drone: str, line: str) -> None:
        if line.startswith((VERIFIED, STARTED)):
            sent[drone].append(line)
        print(f"{drone.ljust(width)}  {line}", flush=True)

    print(f"waiting for {len(pairs)} autopilot heartbeats (up to {args.timeout_s:g} s)", flush=True)
    try:
        report = asyncio.run(
            until_interrupted(
                dispatch([(by_name[n], url) for n, url in pairs], start=args.start, connect_timeout_s=args.timeout_s,
                         retry=retry, check=not args.skip_preflight, max_start_offset_m=args.max_start_offset,
                         speedup=args.speedup, progress=progress)
            )
        )  # fmt: skip
    except KeyboardInterrupt:
        print("interrupted; what the vehicles already have:", flush=True)
        for name, url in pairs:
            print(f"  {name.ljust(width)}  {url}  {'; '.join(sent[name]) or 'no verified mission'}", flush=True)
        raise
    print(format_table(report))
    good = sum(1 for v in report.vehicles if v.verified)
    line = f"{good}/{len(report.vehicles)} verified in {report.elapsed_s:.2f} s"
    if args.start:
        started = sum(1 for v in report.vehicles if v.started)
        if good != len(report.vehicles):
            line += "; nothing started (not all verified)"
        elif report.preflight_failed:
            line += f"; nothing started (pre-flight failed: {', '.join(report.preflight_failed)})"
        else:
            line += f"; {started} started"
    print(line)
    for v in report.vehicles:
        if v.error:
            print(f"uavmission upload: error: {v.drone} at {v.endpoint}: {v.error}", file=sys.stderr)
    return 0 if report.ok else 1


T = TypeVar("T")


async def until_interrupted(work: Coroutine[Any, Any, T]) -> T:
    """``work``, cancelled by Ctrl-C, which then raises KeyboardInterrupt here once ``work`` has cleaned up
    (closed its links). The event loop's own SIGINT handler hears the signal through its wakeup descriptor,
    whichever thread the system delivers it to (MAVSDK runs several); a second Ctrl-C interrupts at once."""
    loop = asyncio.get_running_loop()
    task = asyncio.ensure_future(work)
    interrupted = False

    def interrupt() -> None:
        nonlocal interrupted
        interrupted = True
        task.cancel()
        with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
            loop.remove_signal_handler(signal.SIGINT)  # the next Ctrl-C: Python's KeyboardInterrupt

    with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):  # no signals here: Python's
        loop.add_signal_handler(signal.SIGINT, interrupt)
    try:
        return await task
    except asyncio.CancelledError:
        if interrupted:
            raise KeyboardInterrupt from None
        raise
    finally:
        with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
            loop.remove_signal_handler(signal.SIGINT)
