"""``uavmission fly``: fly a campaign folder, every vehicle's sorties in order with battery swaps between them.

In a terminal a live table (vehicle, sortie k/K, progress, battery, state, next start) with the events
printed above it; with ``--plain`` or when stdout is not a terminal, one line per event. The policies
(start on time, ready after a swap, per-vehicle failures, stop, resume, ``--replan``) are in
:mod:`uavmission.dispatch.campaign`; the replanning itself in :mod:`uavmission.replan`.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import signal
import sys
from pathlib import Path
from typing import Any, TextIO

from rich.console import Console
from rich.live import Live
from rich.progress_bar import ProgressBar
from rich.table import Table

from ..dispatch import Retry, load_missions, match, parse_map, vehicles
from ..dispatch.campaign import Campaign, CampaignOptions, CampaignReport, Replanner, VehicleRun
from ..dispatch.campaign_state import CAMPAIGN, LANDED, CampaignState
from ..dispatch.logs import command_logging
from ..errors import MissionFileError, ParameterError
from ..manifest import MANIFEST, read_manifest
from ..replan import Dropped, ReplanResult, replanned_sorties
from .upload import add_endpoint_args, endpoints

DEFAULT_SWAP_S = 120.0


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "fly", help="fly a campaign: every vehicle's sorties in order, with battery swaps",
        description="Upload and start every vehicle's first sortie (pre-flight checks as upload --start), watch, "
        "and when a vehicle has landed and reports a fresh battery, upload its next sortie and start it at its "
        f"planned take-off time. Ctrl-C starts no new sortie (the vehicles in the air fly on); {CAMPAIGN} in the "
        "folder records what has flown, and a rerun resumes from there. With --replan, the cells a vehicle that "
        "drops out leaves unflown are moved onto new sorties of the others (written into the folder).",
    )  # fmt: skip
    p.add_argument("folder", type=Path, help="mission folder written by `uavmission plan`")
    add_endpoint_args(p)
    p.add_argument("--map", action="append", default=[], metavar="DRONE=URL|FILE",
                   help="which vehicle (drone-01) is on which endpoint; else in order")  # fmt: skip
    p.add_argument("--speedup", type=float, default=1.0, metavar="K",
                   help="time factor of SITL/emulated vehicles: the campaign clock runs K times faster")  # fmt: skip
    p.add_argument("--swap-s", type=float, metavar="S",
                   help="a vehicle whose battery reading does not drop in flight is ready S plan seconds after "
                   "landing (default: plan.json's swap_s, else 120)")  # fmt: skip
    p.add_argument("--lost-after-s", type=float, default=10.0,
                   help="a vehicle without a heartbeat this long in the air fails (wall seconds)")  # fmt: skip
    p.add_argument("--swap-timeout-s", type=float, default=600.0,
                   help="a landed vehicle may be silent (switched off for the swap) this long, wall s")  # fmt: skip
    p.add_argument("--takeoff-timeout-s", type=float, default=30.0,
                   help="a started vehicle must be in the air within this long (wall seconds)")  # fmt: skip
    p.add_argument("--retries", type=int, default=3, help="attempts per transfer when the link drops")
    p.add_argument("--arm-timeout-s", type=float, default=90.0,
                   help="keep retrying arming (and waiting for a position) this long, wall seconds")  # fmt: skip
    p.add_argument("--boot-timeout-s", type=float, default=60.0, help="wait this long for a vehicle to leave BOOT")
    p.add_argument("--max-start-offset", type=float, default=10.0, metavar="M",
                   help="pre-flight: each vehicle within M metres of its sortie's take-off pad")  # fmt: skip
    p.add_argument("--refly", action="append", default=[], metavar="SORTIE",
                   help=f"fly SORTIE (e.g. drone-02-s2) again although {CAMPAIGN} counts it as flown")  # fmt: skip
    p.add_argument("--replan", action="store_true",
                   help="when a vehicle drops out mid-campaign, move the cells it has not flown onto new sorties of "
                   "the vehicles still flying (within battery minus reserve, apart from every other sortie), write "
                   "them into the folder (plan.json: replanned) and fly them")  # fmt: skip
    p.add_argument("--restart", action="store_true", help=f"forget {CAMPAIGN}: fly every sortie from the first")
    p.add_argument("--plain", action="store_true", help="one line per event (default when not a terminal)")
    p.add_argument("--dry-run", action="store_true", help="show the vehicles and the sorties left, connect to nothing")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    with command_logging(verbose=args.verbose, log_file=args.log):
        return _run(args)


def _check(args: argparse.Namespace) -> None:
    for opt in ("speedup", "lost_after_s", "swap_timeout_s", "takeoff_timeout_s", "arm_timeout_s",
                "boot_timeout_s", "max_start_offset", "timeout_s"):  # fmt: skip
        if not getattr(args, opt) > 0:
            raise ParameterError(f"--{opt.replace('_', '-')}", f"expected > 0, got {getattr(args, opt):g}")
    if args.swap_s is not None and not args.swap_s >= 0:
        raise ParameterError("--swap-s", f"expected >= 0 s, got {args.swap_s:g}")


def _plan_swap_s(folder: Path) -> float:
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        v = (doc.get("params") or {}).get("swap_s")
    except (OSError, ValueError, AttributeError):
        return DEFAULT_SWAP_S
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) and v >= 0 else DEFAULT_SWAP_S


def _run(args: argparse.Namespace) -> int:
    _check(args)
    missions = load_missions(args.folder)
    if not (args.folder / MANIFEST).is_file():
        raise MissionFileError(f"{args.folder}: no {MANIFEST}; fly needs the one `uavmission plan` writes")
    if args.replan:
        from ..replan.stage import check_replannable  # the planning stack: only with --replan

        check_replannable(args.folder)
    replanned = replanned_sorties(read_manifest(args.folder))
    fleet = vehicles(missions)
    explicit = parse_map(args.map)
    eps = endpoints(args, 0 if explicit else len(fleet))
    pairs = dict(match([name for name, _ in fleet], eps, explicit))
    names = {m.name for m in missions}
    unknown = [n for n in args.refly if n not in names]
    if unknown:
        have = f"have e.g. {missions[0].name}"
        raise ParameterError("--refly", f"no sortie {', '.join(unknown)} in {args.folder} ({have})")
    state = CampaignState.open(args.folder, restart=args.restart)
    left = {
        name: [m for m in ms if (state.status(m.name) != LANDED and m.name not in replanned) or m.name in args.refly]
        for name, ms in fleet
    }
    total = len(missions)
    flown = total - sum(len(v) for v in left.values())
    swap_s = args.swap_s if args.swap_s is not None else _plan_swap_s(args.folder)
    width = max(len(name) for name, _ in fleet)
    out = sys.stdout
    print(f"campaign: {len(fleet)} vehicles, {total} sorties" + (f" ({flown} flown before)" if flown else "")
          + f"; speedup {args.speedup:g}, swap {swap_s:g} s", file=out, flush=True)  # fmt: skip
    if args.dry_run:
        for name, ms in fleet:
            todo = ", ".join(f"{m.name} at t={m.takeoff_s:g} s" for m in left[name]) or "all flown"
            moved = [m.name for m in ms if m.name in replanned and m.name not in args.refly]
            extra = f"; replanned: {', '.join(moved)}" if moved else ""
            print(f"{name.ljust(width)}  -> {pairs[name]}  {len(ms)} sorties; left: {todo}{extra}", file=out)
        print("dry run: nothing sent", file=out)
        return 0
    options = CampaignOptions(
        speedup=args.speedup, swap_s=swap_s, connect_timeout_s=args.timeout_s,
        retry=Retry(attempts=max(1, args.retries), arm_timeout_s=args.arm_timeout_s,
                    boot_timeout_s=args.boot_timeout_s),
        max_start_offset_m=args.max_start_offset, lost_after_s=args.lost_after_s,
        swap_timeout_s=args.swap_timeout_s, takeoff_timeout_s=args.takeoff_timeout_s,
    )  # fmt: skip
    use_plain = args.plain or not out.isatty()
    printer = _Printer(out, width)
    campaign = Campaign([(name, pairs[name], ms) for name, ms in fleet], state, options, progress=printer.event,
                        refly=args.refly, replan=_replanner(args.folder) if args.replan else None,
                        replanned=replanned)  # fmt: skip
    printer.campaign = campaign
    report = asyncio.run(_fly(campaign, printer, use_plain))
    _summary(report, out)
    for v in report.vehicles:
        if v.error:
            print(f"uavmission fly: error: {v.name} at {v.endpoint}: {v.error}", file=sys.stderr)
    if report.ok:
        return 0
    return 130 if report.stopped or report.quit else 1


def _replanner(folder: Path) -> Replanner:
    from ..replan.stage import replan_folder

    def replan(dropped: Dropped, left: list[str], not_before_s: float) -> ReplanResult:
        return replan_folder(folder, dropped, left, not_before_s=not_before_s)

    return replan


class _Printer:
    """Event lines: above the live table in a terminal, else plain lines with the campaign clock."""

    def __init__(self, out: TextIO, width: int) -> None:
        self.out, self.width = out, width
        self.live: Live | None = None
        self.campaign: Campaign | None = None

    def event(self, vehicle: str, line: str) -> None:
        clock = self.campaign.clock_s() if self.campaign is not None else None
        stamp = f"t={clock:7.1f}s" if clock is not None else "t=      -"
        text = f"{stamp}  {vehicle.ljust(self.width)}  {line}" if vehicle else f"{stamp}  {line}"
        if self.live is not None:
            self.live.console.print(text, markup=False, highlight=False)
        else:
            print(text, file=self.out, flush=True)


async def _fly(campaign: Campaign, printer: _Printer, use_plain: bool) -> CampaignReport:
    loop = asyncio.get_running_loop()
    task = asyncio.create_task(campaign.run())

    def interrupt() -> None:
        if not campaign.stop.is_set():
            campaign.request_stop()
        else:
            printer.event("", "quitting now: the vehicles in the air fly their missions on")
            campaign.quit.set()
            task.cancel()

    with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
        loop.add_signal_handler(signal.SIGINT, interrupt)
    try:
        if use_plain:
            return await task
        with Live(table(campaign), console=Console(file=printer.out), refresh_per_second=4) as live:
            printer.live = live
            while not task.done():
                await asyncio.wait([task], timeout=0.25)
                live.update(table(campaign))
            printer.live = None
        return task.result()
    finally:
        with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
            loop.remove_signal_handler(signal.SIGINT)


COLUMNS = ("vehicle", "sortie", "progress", "items", "battery", "state", "next start")


def _cells(v: VehicleRun, clock_s: float | None) -> list[str]:
    items = f"{v.done_items}/{v.items}" if v.current is not None else "-"
    bat = f"{v.battery_pct:.0f}%" if v.battery_pct is not None else "-"
    state = v.state + (f": {v.error}" if v.error else f" ({v.detail})" if v.detail else "")
    nxt = "-"
    if v.next_start_s is not None:
        nxt = f"t={v.next_start_s:g} s"
        if clock_s is not None:
            ahead = v.next_start_s - clock_s
            nxt += f" (in {ahead:.0f} s)" if ahead >= 0 else f" ({-ahead:.0f} s late)"
    return [v.name, v.sortie_label, items, bat, state, nxt]


def table(c: Campaign) -> Table:
    clock = c.clock_s()
    landed = sum(len(v.flown) for v in c.vehicles)
    title = "uavmission fly" + (f": t={clock:.0f} s" if clock is not None else ": connecting")
    t = Table(title=f"{title}, {landed} sorties landed in this run", box=None, pad_edge=False)
    for col in COLUMNS:
        t.add_column(col, no_wrap=col != "state")
    for v in c.vehicles:
        cells = _cells(v, clock)
        bar = ProgressBar(total=max(1, v.items), completed=v.done_items, width=12)
        t.add_row(cells[0], cells[1], bar, *cells[2:])
    return t


def _summary(report: CampaignReport, out: TextIO) -> None:
    head = ("sortie", "vehicle", "result", "late", "note")
    body = [
        (o.name, o.vehicle, o.result, f"{o.late_s:.1f} s" if o.late_s is not None and o.flown else "-", o.reason)
        for o in report.outcomes
    ]
    widths = [max(len(row[k]) for row in [head, *body]) for k in range(len(head))]
    for row in [head, *body]:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip(), file=out)
    flown = sum(1 for o in report.outcomes if o.flown)
    now = sum(1 for o in report.outcomes if o.result == "landed")
    line = f"{flown}/{len(report.outcomes)} sorties flown ({now} in this run) in {report.elapsed_s:.1f} s"
    moved = [o.name for o in report.outcomes if o.result == "replanned"]
    if moved:
        line += "; replanned (their cells flown by other sorties): " + ", ".join(moved)
    missing = [o.name for o in report.outcomes if not o.done]
    if missing:
        line += "; not flown: " + ", ".join(missing)
    if not missing and not now:
        line += f"; every sortie had flown before ({CAMPAIGN}; --restart flies them again)"
    if not report.started and missing:
        line += " (nothing was started)"
    elif report.stopped and missing:
        line += f"; run `uavmission fly` again to resume ({CAMPAIGN} records what has flown)"
    print(line, file=out, flush=True)
