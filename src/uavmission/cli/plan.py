"""``uavmission plan``: a field (file or --rect) to a mission folder."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from rich.console import Console
from rich.table import Table

from ..errors import FieldError, ParameterError
from ..export import write_all
from ..field import Field, auto_heading_deg, load_field, rect_field
from ..params import PlanParams
from ..plan import Plan
from ..planners import PAPER_NAMES, PLANNERS, PlannerOptions, display_name, resolve
from ..solve import solve
from .model_args import add_model_args, model_params


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "plan",
        help="plan coverage missions for N drones",
        description="Decompose a field into cells, plan coverage for N drones, write the mission folder.",
    )
    p.add_argument("field", nargs="?", help="field file (GeoJSON FeatureCollection, roles area/nofly/base)")
    src = p.add_argument_group("paper-style rectangle instead of a file")
    src.add_argument("--rect", metavar="LxW", help="rectangle L (east) x W (north) in metres, e.g. 950x950")
    src.add_argument("--origin", metavar="LAT,LON", help="south-west corner of --rect")
    src.add_argument("--obstacles", type=int, default=0, metavar="K", help="random obstacle cells in --rect")
    src.add_argument("--seed", type=int, default=0, help="seed of the random obstacles")
    d = PlanParams()
    add_model_args(p)
    p.add_argument(
        "--algorithm", "-a", default="ours", help=f"{', '.join(PLANNERS)} or all; paper names accepted (default ours)"
    )
    p.add_argument("--base", help="field base that scan/single fly from (default: the first)")
    p.add_argument("--altitude", type=float, default=d.altitude_m, help="flight altitude above take-off, m")
    p.add_argument(
        "--heading",
        default="0",
        help="grid heading, degrees clockwise from true north, or 'auto' to follow the area's long side",
    )
    p.add_argument("--max-cells", type=int, default=d.max_cells, help="refuse grids with more cells")
    p.add_argument("--allow-partial", action="store_true", help="cover what can be reached, report the rest")
    p.add_argument("--out", type=Path, help="output folder (default missions/<field-name>)")
    p.add_argument("--firmware", choices=("px4", "ardupilot"), default="px4", help="firmwareType of the .plan files")
    p.add_argument("--photo", action="store_true", help="take one picture after each hover")
    p.add_argument("--force", action="store_true", help="write into a folder that holds other files")
    p.set_defaults(run=run)


def _field(args: argparse.Namespace) -> Field:
    if args.rect:
        if args.field:
            raise FieldError(args.field, "give either a field file or --rect, not both")
        try:
            length, width = (float(v) for v in args.rect.lower().split("x"))
        except ValueError:
            raise FieldError("--rect", f"expected LxW in metres like 950x950, got {args.rect!r}") from None
        if not args.origin:
            raise FieldError("--rect", "needs --origin LAT,LON (the south-west corner)")
        try:
            lat, lon = (float(v) for v in args.origin.split(","))
        except ValueError:
            raise FieldError("--origin", f"expected LAT,LON like 37.61,126.99, got {args.origin!r}") from None
        return rect_field(
            length_m=length,
            width_m=width,
            origin_lat_deg=lat,
            origin_lon_deg=lon,
            obstacles=args.obstacles,
            seed=args.seed,
            cell_m=2 * args.radius,
        )
    if not args.field:
        raise FieldError("plan", "give a field file (GeoJSON) or --rect LxW --origin LAT,LON")
    if args.obstacles:
        raise FieldError(args.field, "--obstacles only applies to --rect; draw no-fly zones in the file")
    return load_field(args.field)


def _heading(text: str) -> float | None:
    """Degrees, or None for 'auto'."""
    if text.strip().lower() == "auto":
        return None
    try:
        return float(text)
    except ValueError:
        raise ParameterError("heading_deg", f"expected --heading in degrees or 'auto', got {text!r}") from None


def params_from(args: argparse.Namespace) -> PlanParams:
    return model_params(
        args,
        altitude_m=args.altitude,
        heading_deg=_heading(args.heading) or 0.0,
        max_cells=args.max_cells,
        allow_partial=args.allow_partial,
    )


def drone_table(plan: Plan) -> Table:
    t = Table(title=f"{display_name(plan.algorithm)}: makespan {plan.makespan_s:.1f} s")
    grouped = any(d.group for d in plan.drones)
    cols = ("drone", "group", "from", "to", "cells", "waypoints", "flight s", "hover s", "total s", "energy %")
    for col in cols if grouped else tuple(c for c in cols if c != "group"):
        t.add_column(col, justify="right" if col not in ("from", "to", "group") else "left")
    for d in plan.drones:
        m = d.metrics
        t.add_row(
            f"{d.drone:02d}",
            *((d.group,) if grouped else ()),
            d.start.name,
            d.end.name,
            str(len(d.cells)),
            str(len(d.waypoints)),
            f"{m.flight_s:.1f}",
            f"{m.hover_s:.1f}",
            f"{m.total_s:.1f}",
            f"{m.energy_pct:.1f}",
        )
    return t


def run(args: argparse.Namespace) -> int:
    console = Console()
    params = params_from(args)
    field = _field(args)
    if _heading(args.heading) is None:
        params = replace(params, heading_deg=round(auto_heading_deg(field), 3))
    names = list(PLANNERS) if args.algorithm.strip().lower() == "all" else [resolve(args.algorithm)]
    options = PlannerOptions(base=args.base)
    plans = [solve(field, params, name, options) for name in names]  # plan all before writing any
    out = args.out if args.out is not None else Path("missions") / field.name
    write_all(plans, out, firmware=args.firmware, photo=args.photo, force=args.force)  # all or nothing
    if len(plans) == 1:
        console.print(drone_table(plans[0]))
    c = plans[0].counts
    if len(plans) > 1:
        t = Table(title=f"{field.name}: {params.drones} drones")
        for col in ("algorithm", "paper name", "drones flying", "makespan s", "max energy %", "covered"):
            t.add_column(col)
        for plan in plans:
            t.add_row(
                plan.algorithm,
                PAPER_NAMES[plan.algorithm],
                str(len(plan.drones)),
                f"{plan.makespan_s:.1f}",
                f"{plan.max_energy_pct:.1f}",
                f"{plan.counts.covered}/{plan.counts.free}",
            )
        console.print(t)
    console.print(
        f"cells: {c.free} free, {c.covered} covered, {c.obstacle} obstacle, {c.outside} outside, "
        f"{c.unreachable} unreachable  ->  {out}",
        soft_wrap=True,  # keep the folder on one line, so it can be copied
    )
    return 0
