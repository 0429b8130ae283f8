"""``uavmission plan``: a field (file or --rect) to a mission folder."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

from ..check import check_folder
from ..coverage import plan_coverage
from ..errors import FieldError, ParameterError, PlanningError
from ..export import write_all
from ..field import Field, load_field, rect_field
from ..field_info import field_warnings, summary_line
from ..flight import FLIGHT_MODELS
from ..heading import best_heading
from ..params import LEGAL_CEILING_M, PlanParams
from ..plan import Plan
from ..planners import PAPER_NAMES, PLANNERS, PlannerOptions, display_name, resolve
from ..schedule import schedule
from ..solve import solve
from .camera_args import add_camera_args, camera_fields, check_footprint
from .model_args import add_model_args, model_params


class _DefaultsFormatter(argparse.HelpFormatter):
    """Every option's default in its help, unless the help already names it (or there is none)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if "default" in text or action.default in (None, False, argparse.SUPPRESS) or not action.option_strings:
            return text
        return f"{text} (default: %(default)s)"


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "plan",
        help="plan coverage missions for N drones",
        description="Decompose a field into cells, plan coverage for N drones, write the mission folder. "
        "The field is a GeoJSON file (features with role area/nofly/base), a KML/KMZ file (placemarks or folders "
        "named area/nofly/base), a QGroundControl .plan (inclusion geofence or Survey = area, exclusion "
        "polygons/circles = no-fly zones, rally points = bases), or --rect.",
        formatter_class=_DefaultsFormatter,
    )
    p.add_argument(
        "field",
        nargs="?",
        help="field file: GeoJSON FeatureCollection (roles area/nofly/base), KML/KMZ or QGroundControl .plan",
    )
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
    p.add_argument(
        "--time-limit",
        type=float,
        metavar="S",
        help="ours: seconds of local search after the tour split, stopping early within 1 %% of the lower bound; "
        "0 = none (default: a fixed budget of moves, the same plan every run, capped at 0.75 CPU seconds from "
        "the planner's start: where the cap ends the search first, a slow CPU or many bases, two runs can "
        "differ slightly; a campaign gets 1-14 CPU s by its cells; single-sortie fields of more than 1,200 "
        "cells are searched only with a limit)",
    )
    p.add_argument("--altitude", type=float, default=d.altitude_m, help="flight altitude above take-off, m")
    p.add_argument(
        "--heading",
        default="auto",
        help="grid heading, degrees clockwise from true north (0: north-up), or 'auto': the heading of a few "
        "candidates (0, the area's long side, + 90, its convex hull's longest edges) with the smallest makespan",
    )
    p.add_argument(
        "--boundary-margin",
        type=float,
        default=d.boundary_margin_m,
        metavar="M",
        help="routes stay inside the area grown by M metres (legs to a base outside the area aside)",
    )
    p.add_argument("--max-cells", type=int, default=d.max_cells, help="refuse grids with more cells")
    p.add_argument("--allow-partial", action="store_true", help="cover what can be reached, report the rest")
    p.add_argument("--out", type=Path, help="output folder (default missions/<field-name>)")
    p.add_argument("--firmware", choices=("px4", "ardupilot"), default="px4", help="firmwareType of the .plan files")
    fleet = p.add_argument_group("the real fleet: flight model, battery reserve, separation")
    fleet.add_argument(
        "--flight-model",
        choices=FLIGHT_MODELS,
        default=None,
        help="time and energy model: ardupilot, px4 (measured on SITL) or paper (length/V + hovers); "
        "default: the one of --firmware",
    )
    fleet.add_argument(
        "--model-param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a flight-model parameter, e.g. WPNAV_JERK=2 (firmware units); repeatable",
    )
    fleet.add_argument(
        "--reserve-pct",
        type=float,
        default=None,
        help="battery kept free in every sortie, %% (default 20 with a real model, 0 with paper)",
    )
    fleet.add_argument(
        "--separation",
        type=float,
        default=d.separation_m,
        help=f"minimum horizontal distance between drones, m (default {d.separation_m:g})",
    )
    fleet.add_argument(
        "--vertical-separation",
        type=float,
        default=d.vertical_separation_m,
        help=f"... while closer than this vertically, m (default {d.vertical_separation_m:g})",
    )
    camp = p.add_argument_group("several sorties per drone, with battery swaps at the bases")
    camp.add_argument(
        "--max-sorties",
        type=int,
        default=0,
        metavar="K",
        help="sorties per drone at most; 0: as many as the field needs, 1: one battery per drone (default 0)",
    )
    camp.add_argument(
        "--swap-s",
        type=float,
        default=d.swap_s,
        help=f"time a landed drone needs before its next take-off (battery swap), s (default {d.swap_s:g})",
    )
    camp.add_argument(
        "--wait-room-s",
        type=float,
        default=None,
        metavar="S",
        help="seconds of waiting every sortie keeps battery for, so the fleet schedule can hold a drone in the air "
        "rather than delay its take-off (default: 10 s; 0 for a campaign's sorties, which fill their batteries)",
    )
    camp.add_argument(
        "--batteries",
        type=int,
        default=0,
        metavar="B",
        help="charged batteries in all, one per sortie (default 0: no limit)",
    )
    add_camera_args(p)
    p.add_argument("--photo", action="store_true", help="take one picture after each hover (--capture hover)")
    p.add_argument("--force", action="store_true", help="write into a folder that holds other files")
    p.set_defaults(run=run)


def _field(args: argparse.Namespace, cell_m: float) -> Field:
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
            cell_m=cell_m,
        )
    if not args.field:
        raise FieldError("plan", "give a field file (GeoJSON, KML/KMZ, .plan) or --rect LxW --origin LAT,LON")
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


def _overrides(values: list[str]) -> tuple[tuple[str, float], ...]:
    out = []
    for v in values:
        name, sep, num = v.partition("=")
        try:
            if not sep or not name.strip():
                raise ValueError
            out.append((name.strip(), float(num)))
        except ValueError:
            raise ParameterError(
                "model-param", f"expected --model-param NAME=VALUE like WPNAV_JERK=2, got {v!r}"
            ) from None
    return tuple(sorted(out))


def params_from(args: argparse.Namespace) -> PlanParams:
    model = args.flight_model or args.firmware
    reserve = args.reserve_pct if args.reserve_pct is not None else (0.0 if model == "paper" else 20.0)
    return model_params(
        args,
        altitude_m=args.altitude,
        heading_deg=_heading(args.heading) or 0.0,
        max_cells=args.max_cells,
        allow_partial=args.allow_partial,
        flight_model=model,
        reserve_pct=reserve,
        model_params=_overrides(args.model_param),
        separation_m=args.separation,
        vertical_separation_m=args.vertical_separation,
        swap_s=args.swap_s,
        max_sorties=args.max_sorties,
        batteries=args.batteries,
        wait_room_s=args.wait_room_s,
        **camera_fields(args),
        boundary_margin_m=args.boundary_margin,
    )


SURVEY_SPEED_M_S = 15.0  # survey multirotors map at 5-15 m/s (the paper flies 5); faster blurs the pictures and
# is beyond the default speed limits of ArduCopter (WPNAV_SPEED 10 m/s) and PX4 (MPC_XY_VEL_MAX 12 m/s)


def schedule_line(plan: Plan) -> str:
    """What the fleet schedule did to keep drones apart: delays, waits, transit layers ('' when nothing)."""
    notes = plan.notes.get("schedule")
    if not notes:
        return ""
    layered = sorted({d.cruise_alt_m for d in plan.drones if d.cruise_alt_m is not None})

    def n_of(count: int, one: str, many: str) -> str:
        return f"{count} {one if count == 1 else many}"

    parts = [
        f"{n_of(notes['delayed_takeoffs'], 'take-off', 'take-offs')} delayed",
        f"{notes['wait_s']:g} s of waits at {n_of(notes['waits'], 'waypoint', 'waypoints')}",
    ]
    if layered:
        alts = ", ".join(f"{a:g}" for a in layered)
        count = sum(1 for d in plan.drones if d.cruise_alt_m is not None)
        parts.append(f"{n_of(count, 'sortie', 'sorties')} on transit layers ({alts} m)")
    return (
        f"schedule: {'; '.join(parts)}; makespan {plan.makespan_s:.1f} s "
        f"(without separation {notes['unscheduled_makespan_s']:.1f} s)"
    )


def plausibility_warnings(params: PlanParams) -> list[str]:
    """One line each for a legal but implausible parameter (the plan is still written)."""
    out = []
    if params.altitude_m > LEGAL_CEILING_M:
        out.append(
            f"--altitude {params.altitude_m:g} m is above {LEGAL_CEILING_M:g} m, the common legal ceiling for drones "
            "(EU, UK, US: 120 m / 400 ft above ground); check that you are allowed to fly there"
        )
    if params.speed_m_s > SURVEY_SPEED_M_S:
        out.append(
            f"--speed {params.speed_m_s:g} m/s is above {SURVEY_SPEED_M_S:g} m/s, faster than survey multirotors fly "
            "(ArduCopter's and PX4's default limits are 10 and 12 m/s); the pictures may blur"
        )
    return out


def _verify(stage: Path) -> None:
    """Refuse to write a plan that fails the check recomputed from its own files."""
    report = check_folder(stage)
    if not report.ok:
        raise PlanningError("the plan fails its own check, so nothing was written: " + "; ".join(report.failures))


def drone_table(plan: Plan) -> Table:
    multi = any(d.sorties > 1 for d in plan.drones)
    title = f"{display_name(plan.algorithm)}: makespan {plan.makespan_s:.1f} s"
    if multi:
        drones = f"{plan.fleet} drone" + ("s" if plan.fleet != 1 else "")
        title += f", {len(plan.drones)} sorties by {drones} (battery swap {plan.params.swap_s:g} s)"
    t = Table(title=title)
    grouped = any(d.group for d in plan.drones)
    cols = ("drone", "sortie", "group", "from", "to", "cells", "waypoints", "take-off s", "flight s", "hover s",
            "total s", "landed s", "energy %")  # fmt: skip
    for col in cols:
        if (col == "group" and not grouped) or (col == "sortie" and not multi):
            continue
        t.add_column(col, justify="right" if col not in ("from", "to", "group") else "left")
    for d in plan.drones:
        m = d.metrics
        t.add_row(
            f"{d.drone:02d}",
            *((f"{d.sortie}/{d.sorties}",) if multi else ()),
            *((d.group,) if grouped else ()),
            d.start.name,
            d.end.name,
            str(len(d.cells)),
            str(len(d.waypoints)),
            f"{d.takeoff_s:.0f}",
            f"{m.flight_s:.1f}",
            f"{m.hover_s:.1f}",
            f"{m.total_s:.1f}",
            f"{d.land_s:.1f}",
            f"{m.energy_pct:.1f}",
        )
    return t


def plan_from(args: argparse.Namespace, field: Field, params: PlanParams, algorithm: str) -> Plan:
    """The scheduled plan ``plan`` writes for ``algorithm``: at the given heading, or the best candidate (auto)."""
    options = PlannerOptions(base=args.base, time_limit_s=args.time_limit)
    if _heading(args.heading) is None:
        return best_heading(field, params, algorithm, options, finish=schedule)[0]
    return schedule(solve(field, params, algorithm, options))


def heading_line(plan: Plan) -> str:
    """The grid heading, and with --heading auto the makespan of every candidate."""
    h = plan.params.heading_deg
    notes = plan.notes.get("heading") or {}
    tried = notes.get("makespan_by_heading_s")
    if not tried:
        return f"grid heading {h:g}° (clockwise from north)"
    shown = ", ".join(f"{k}°: {'failed' if v is None else f'{v:.1f} s'}" for k, v in tried.items())
    both = notes.get("scheduled_makespan_s") or {}
    kept = f"; scheduled {', '.join(f'{k}°: {v:.1f} s' for k, v in both.items())}" if len(both) > 1 else ""
    return f"grid heading {h:g}° (auto; planned makespan {shown}{kept})"


def seen_line(plan: Plan) -> str:
    """The seen fraction as the table's footnote: what the cameras see of the area outside the no-fly zones."""
    cov = plan_coverage(plan)
    return (
        f"seen: {100 * cov.seen_fraction:.2f} % of the area outside the no-fly zones "
        f"({cov.seen_m2 / 1e4:.2f} of {cov.flyable_m2 / 1e4:.2f} ha, footprint {cov.footprint_w_m:g} x "
        f"{cov.footprint_h_m:g} m), routes inside the area + {plan.params.boundary_margin_m:g} m"
    )


def run(args: argparse.Namespace) -> int:
    console = Console() if Console().is_terminal else Console(width=200)
    params = params_from(args)
    field = _field(args, params.cell_m)
    check_footprint(params, field)
    console.print(summary_line(field), soft_wrap=True)  # where and how big: swapped coordinates show at once
    for line in [*field_warnings(field), *plausibility_warnings(params)]:
        print(f"uavmission plan: warning: {line}", file=sys.stderr)
    names = list(PLANNERS) if args.algorithm.strip().lower() == "all" else [resolve(args.algorithm)]
    if args.time_limit is not None and not (0 <= args.time_limit < math.inf):
        raise ParameterError("time_limit_s", f"expected --time-limit S with 0 <= S < inf, got {args.time_limit}")
    plans = [plan_from(args, field, params, name) for name in names]  # plan all before writing any
    if not field.bases:
        shown = ", ".join(f"{b.name} ({b.lat_deg:.6f}, {b.lon_deg:.6f})" for b in plans[0].bases)
        console.print(f"the field has no base: assumed take-off points {shown}", soft_wrap=True)
    out = args.out if args.out is not None else Path("missions") / field.name
    write_all(plans, out, firmware=args.firmware, photo=args.photo, force=args.force, verify=_verify)  # all or nothing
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
                str(plan.fleet),
                f"{plan.makespan_s:.1f}",
                f"{plan.max_energy_pct:.1f}",
                f"{plan.counts.covered}/{plan.counts.free}",
            )
        console.print(t)
    p = plans[0].params
    if p.camera is not None:
        console.print(p.camera.describe(), soft_wrap=True)
    if p.capture == "distance":
        console.print(
            f"capture distance: flown through, camera triggered every {p.trigger_distance_m:.2f} m", soft_wrap=True
        )
    console.print(
        f"flight model {p.flight_model}, reserve {p.reserve_pct:g} %, separation {p.separation_m:g} m "
        f"horizontally within {p.vertical_separation_m:g} m vertically",
        soft_wrap=True,
    )
    sched = schedule_line(plans[0])
    if sched:
        console.print(sched, soft_wrap=True)
    console.print(heading_line(plans[0]), soft_wrap=True)
    console.print(seen_line(plans[0]), soft_wrap=True)
    console.print(
        f"cells: {c.free} free, {c.covered} covered, {c.obstacle} obstacle, {c.outside} outside, "
        f"{c.unreachable} unreachable  ->  {out}",
        soft_wrap=True,  # keep the folder on one line, so it can be copied
    )
    return 0
