"""``preview.png``: the plan in one picture, drawn from the manifest alone.

Rendered from the ``plan.json`` dict (not from a :class:`~uavmission.plan.Plan`),
so ``uavmission show`` can redraw it from the folder. Headless: a bare
:class:`matplotlib.figure.Figure` on the Agg canvas, no pyplot state.

What a reader sees, north up whatever the grid's heading (metres east /
north of the field's centre; a turned grid is drawn turned): cells as light
squares tinted with the colour of the drone that covers them, obstacle cells
dark, outside cells faint, unreachable cells orange, no-fly zones outlined
in red, bases as labelled triangles (filled when used), each drone's pad as
a square in its colour numbered by its place in the take-off order, its
route from pad to pad with a legend line ``drone 01 · up 0 s · 412 s``
(take-off time, flight time; lines are shifted by up to an eighth of a cell
so that routes sharing a corridor stay visible), and the algorithm, its
paper name and the makespan in the title.

After ``fly --replan`` (plan.json's ``replanned`` records), the sorties a dropped vehicle did not fly
are drawn thin and grey from the waypoint it had reached on (its flown part stays in its colour),
their bars in the timeline hatched grey with a red cross where it dropped out, the new sorties as
any other, cells no vehicle left could fly in red, and the subtitle says what was replanned.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.patches import Polygon as MplPolygon
from matplotlib.transforms import Affine2D

from ..geo import LocalFrame
from ..manifest import title_of
from .palette import drone_colour
from .replans import Replans

FREE = "#e4ebf2"
OBSTACLE = "#3d2626"
OUTSIDE = "#f6f6f6"
UNREACHABLE = "#f5b041"
NOT_FLOWN = "#9e9e9e"  # sorties a dropped vehicle did not fly (``replanned``)
UNCOVERED = "#e57373"  # cells no vehicle left could fly after a replan
NOFLY = "#d62728"
AREA = "#1b5e20"
MAX_LEGEND_DRONES = 16
GRID_LINES_UP_TO = 90  # cells per side; beyond, the lines would be a grey blur


def _tint(colour: str, white: float = 0.72) -> tuple[float, float, float, float]:
    r, g, b, _ = to_rgba(colour)
    return (r + (1 - r) * white, g + (1 - g) * white, b + (1 - b) * white, 1.0)


def cell_image(manifest: dict[str, Any]) -> np.ndarray:
    """RGBA image of the grid, shape (n, m, 4), row 0 (south) first."""
    grid = manifest["grid"]
    m, n = int(grid["m"]), int(grid["n"])
    codes = np.frombuffer("".join(grid["states"]).encode("ascii"), dtype=np.uint8).reshape(n, m) - ord("0")
    table = np.array([to_rgba(c) for c in (FREE, FREE, OBSTACLE, OUTSIDE)])  # by state 0..3
    img = table[np.clip(codes, 0, 3)]
    for d in manifest["drones"]:
        tint = _tint(drone_colour(int(d["drone"])))
        for w in d["waypoints"]:
            if w["covers"]:
                i, j = w["cell"]
                img[j, i] = tint
    for u in manifest.get("unreachable", []):
        i, j = u["cell"]
        img[j, i] = to_rgba(UNREACHABLE)
    for i, j in Replans.of(manifest.get("replanned")).uncovered:
        img[j, i] = to_rgba(UNCOVERED)
    return img


def _nofly_local(manifest: dict[str, Any]) -> list[np.ndarray]:
    return _rings_local(manifest, [zone["polygon"] for zone in manifest.get("nofly", [])])


def _area_local(manifest: dict[str, Any]) -> list[np.ndarray]:
    return _rings_local(manifest, manifest.get("area", []))


def _rings_local(manifest: dict[str, Any], rings_latlon: list[Any]) -> list[np.ndarray]:
    proj = manifest["projection"]
    frame = LocalFrame(
        lat0_deg=float(proj["lat0_deg"]),
        lon0_deg=float(proj["lon0_deg"]),
    )  # heading 0: east / north, the frame the picture is drawn in
    rings = []
    for ring in rings_latlon:
        latlon = np.asarray(ring, dtype=float)
        if len(latlon) < 3:
            continue
        x, y = frame.to_local(latlon[:, 1], latlon[:, 0])
        rings.append(np.column_stack([x, y]))
    return rings


def _offset(k: int, count: int, cell_m: float) -> float:
    """A small diagonal shift of drone k's line, so routes sharing a corridor stay visible side by side."""
    if count < 2:
        return 0.0
    return (k / (count - 1) - 0.5) * 0.24 * cell_m


SORTIE_STYLES: tuple[Any, ...] = ("-", "--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 3)))


def _timeline_strip(ax: Any, drones: list[dict[str, Any]], swap_s: float, replans: Replans) -> None:
    """A Gantt strip: one row per drone, a bar per sortie in its colour, the swap after it in grey; sorties a
    dropped vehicle did not fly hatched grey, a red cross where it dropped out."""
    rows = sorted({int(d["drone"]) for d in drones})
    row = {v: k for k, v in enumerate(rows)}
    last = {v: max(float(d["land_s"]) for d in drones if int(d["drone"]) == v) for v in rows}
    for d in drones:
        v = int(d["drone"])
        t0, t1 = float(d.get("takeoff_s", 0.0)), float(d["land_s"])
        if str(d["name"]) in replans.reached:  # flown up to where its vehicle dropped out, hatched after
            cut = min(max(replans.dropped.get(v, t0), t0), t1)
            ax.barh(row[v], cut - t0, left=t0, height=0.7, color=drone_colour(v), edgecolor="none")
            ax.barh(row[v], t1 - cut, left=cut, height=0.7, color="white", edgecolor=NOT_FLOWN, hatch="////",
                    linewidth=0.3)  # fmt: skip
        else:
            ax.barh(row[v], t1 - t0, left=t0, height=0.7, color=drone_colour(v), edgecolor="black", linewidth=0.3)
        if t1 < last[v] - 1e-6 and swap_s > 0 and str(d["name"]) not in replans.reached:
            ax.barh(row[v], swap_s, left=t1, height=0.7, color="#c8c8c8", edgecolor="none")
    for v, at_s in replans.dropped.items():
        if v in row:
            ax.plot(at_s, row[v], marker="X", markersize=8, color=NOFLY, markeredgecolor="black", zorder=4)
    ax.set_yticks(range(len(rows)), [f"{v:02d}" for v in rows], fontsize=6 if len(rows) > 12 else 8)
    ax.invert_yaxis()
    ax.set_xlabel("seconds after the common start (bars: sorties; grey: battery swaps)", fontsize=8)
    ax.tick_params(axis="x", labelsize=8)
    ax.set_xlim(0, max(last.values(), default=1.0) * 1.01)


def north_up(heading_deg: float) -> Affine2D:
    """Frame metres of a grid turned by ``heading_deg`` to metres east / north (the inverse turn)."""
    return Affine2D().rotate_deg(-heading_deg)


def render_preview(manifest: dict[str, Any], path: Path) -> None:
    """Draw ``manifest`` (a plan.json dict) into the PNG file ``path``, north up."""
    grid = manifest["grid"]
    m, n, cell = int(grid["m"]), int(grid["n"]), float(grid["cell_m"])
    x0, y0 = float(grid["origin_x_m"]), float(grid["origin_y_m"])
    x1, y1 = x0 + m * cell, y0 + n * cell
    heading = float(manifest["projection"].get("heading_deg", 0.0))
    turn = north_up(heading)

    def en(xy: Any) -> np.ndarray:  # frame metres -> east / north, shape (k, 2)
        out: np.ndarray = turn.transform(np.asarray(xy, dtype=float).reshape(-1, 2))
        return out

    bases = {b["name"]: b for b in manifest["bases"]}
    base_en = {name: en([float(b["x_m"]), float(b["y_m"])])[0] for name, b in bases.items()}
    corners = en([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    every = np.vstack([corners, *base_en.values()]) if base_en else corners
    lo_x, hi_x = float(every[:, 0].min()) - cell, float(every[:, 0].max()) + cell
    lo_y, hi_y = float(every[:, 1].min()) - cell, float(every[:, 1].max()) + cell
    aspect = (hi_y - lo_y) / max(hi_x - lo_x, 1e-9)
    fig = Figure(figsize=(10.0, float(np.clip(7.0 * aspect + 1.6, 4.5, 11.0))), dpi=100)
    FigureCanvasAgg(fig)
    drones = manifest["drones"]
    multi = any(int(d.get("sorties", 1)) > 1 for d in drones)
    replans = Replans.of(manifest.get("replanned"))
    ax = fig.add_axes((0.07, 0.30, 0.66, 0.62) if multi else (0.07, 0.08, 0.66, 0.80))
    if multi:
        swap_s = float(manifest["params"].get("swap_s", 0.0))
        _timeline_strip(fig.add_axes((0.07, 0.05, 0.66, 0.17)), drones, swap_s, replans)
    on_map = turn + ax.transData
    ax.imshow(cell_image(manifest), origin="lower", extent=(x0, x1, y0, y1), interpolation="nearest", zorder=0,
              transform=on_map)  # fmt: skip
    if max(m, n) <= GRID_LINES_UP_TO:
        ax.vlines(x0 + cell * np.arange(m + 1), y0, y1, colors="white", linewidth=0.6, zorder=1, transform=on_map)
        ax.hlines(y0 + cell * np.arange(n + 1), x0, x1, colors="white", linewidth=0.6, zorder=1, transform=on_map)
    for ring in _area_local(manifest):
        ax.add_patch(MplPolygon(ring, closed=True, fill=False, edgecolor=AREA, linewidth=1.4, zorder=2))
    for ring in _nofly_local(manifest):
        ax.add_patch(MplPolygon(ring, closed=True, fill=False, edgecolor=NOFLY, linewidth=1.6, hatch="///", zorder=2))
    handles: list[Any] = []
    order = sorted(range(len(drones)), key=lambda q: (float(drones[q].get("takeoff_s", 0.0)), q))
    order = [q for q in order if int(drones[q].get("sortie", 1)) == 1]  # pads numbered by first take-off
    rank = {q: r + 1 for r, q in enumerate(order)}
    for k, d in enumerate(drones):
        colour = drone_colour(int(d["drone"]))
        pads = d.get("pads") or {}
        s = pads.get("takeoff") or bases[d["start_base"]]  # its own pad, where the plan has pads
        e = pads.get("land") or bases[d["end_base"]]
        off = _offset(k, len(drones), cell)
        route = en(
            [
                (float(s["x_m"]), float(s["y_m"])),
                *((float(w["x_m"]), float(w["y_m"])) for w in d["waypoints"]),
                (float(e["x_m"]), float(e["y_m"])),
            ]
        )
        route[1:-1] += off
        sx, sy = float(route[0, 0]), float(route[0, 1])
        sortie, sorties = int(d.get("sortie", 1)), int(d.get("sorties", 1))
        label = f"drone {int(d['drone']):02d} · up {float(d.get('takeoff_s', 0.0)):.0f} s · {float(d['total_s']):.0f} s"
        if sorties > 1:
            mine = [q for q in drones if q["drone"] == d["drone"]]
            landed_s = max(float(q["land_s"]) for q in mine)
            label = f"drone {int(d['drone']):02d} · {sorties} sorties · landed {landed_s:.0f} s"
        if int(d["drone"]) in replans.dropped:
            label = f"drone {int(d['drone']):02d} · dropped out at {replans.dropped[int(d['drone'])]:.0f} s"
        flown = replans.reached.get(str(d["name"]), len(route))  # waypoints flown: the route up to route[flown]
        (line,) = ax.plot(
            route[: flown + 1, 0],
            route[: flown + 1, 1],
            color=colour,
            linewidth=1.8,
            linestyle=SORTIE_STYLES[(sortie - 1) % len(SORTIE_STYLES)],
            solid_joinstyle="round",
            zorder=3,
            label=label,
        )
        if flown < len(route) - 1:
            ax.plot(route[flown:, 0], route[flown:, 1], color=NOT_FLOWN, linewidth=0.9, linestyle=":", zorder=2)
        if pads and k in rank:  # the pad, with the drone's place in the take-off order
            ax.plot(sx, sy, marker="s", markersize=7, markerfacecolor=colour,
                    markeredgecolor="black", linestyle="none", zorder=6)  # fmt: skip
            ax.annotate(str(rank[k]), (sx, sy), ha="center", va="center", fontsize=5.5,
                        color="white", fontweight="bold", zorder=7)  # fmt: skip
        hover = np.array([w["covers"] for w in d["waypoints"]], dtype=bool)
        done = np.arange(hover.size) < flown
        ax.plot(route[1:-1][hover & done, 0], route[1:-1][hover & done, 1], linestyle="none", marker="o",
                markersize=2.8, color=colour, zorder=3)  # fmt: skip
        if sortie == 1 and len(handles) < MAX_LEGEND_DRONES:
            handles.append(line)
    vehicles = len({int(d["drone"]) for d in drones})
    if vehicles > MAX_LEGEND_DRONES:
        handles.append(Line2D([], [], linestyle="none", label=f"+ {vehicles - MAX_LEGEND_DRONES} more drones"))
    if multi:
        handles.append(Line2D([], [], color="black", linestyle="--", label="line style: sortie 1, 2, 3 ..."))
    if replans.dropped:
        handles.append(Line2D([], [], color=NOT_FLOWN, linestyle=":", label="not flown (vehicle dropped out)"))
    if replans.uncovered:
        handles.append(Patch(facecolor=UNCOVERED, label="cell not flown after the replan"))
    used = set(manifest.get("bases_used", []))
    for name in bases:
        filled = name in used
        bxy = (float(base_en[name][0]), float(base_en[name][1]))
        ax.plot(
            *bxy,
            marker="^",
            markersize=11,
            markeredgecolor="black",
            markerfacecolor="black" if filled else "white",
            linestyle="none",
            zorder=5,
        )
        ax.annotate(
            name,
            bxy,
            xytext=(7, -12),
            textcoords="offset points",
            fontsize=8,
            zorder=6,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
        )
    handles.append(Patch(facecolor=FREE, edgecolor="#b0b8c0", label="cell (tinted: covered by)"))
    if manifest.get("area"):
        handles.append(Patch(facecolor="none", edgecolor=AREA, label="work area"))
    if any("2" in row for row in grid["states"]):
        handles.append(Patch(facecolor=OBSTACLE, label="obstacle cell"))
    if manifest.get("nofly"):
        handles.append(Patch(facecolor="none", edgecolor=NOFLY, hatch="///", label="no-fly zone"))
    handles.append(
        Line2D([], [], marker="^", color="black", linestyle="none", markersize=9, label="base (filled: used)")
    )
    if manifest.get("unreachable"):
        handles.append(Patch(facecolor=UNREACHABLE, label="unreachable cell"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9, frameon=False)
    ax.set_xlim(lo_x, hi_x)
    ax.set_ylim(lo_y, hi_y)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("east, m" if heading % 360.0 == 0.0 else f"east, m (grid turned {heading:.1f}° clockwise from north)")
    ax.set_ylabel("north, m")
    ax.tick_params(labelsize=8)
    cells = manifest["cells"]
    params = manifest["params"]
    ax.set_title(title_of(manifest), fontsize=14, fontweight="bold", loc="left", pad=20)
    field = manifest.get("field", {}).get("name", "")
    ax.text(
        0.0,
        1.01,
        f"{field}: {vehicles} of {params['drones']} drones flying"
        + (f" {len(drones)} sorties" if multi else "")
        + f", {cells['covered']}/{cells['free']} cells "
        f"covered, cell {cell:g} m, {params['speed_m_s']:g} m/s, hover {params['hover_s']:g} s" + replans.line(),
        transform=ax.transAxes,
        fontsize=9,
        color="#444444",
        va="bottom",
    )
    fig.savefig(path, format="png", bbox_inches="tight", pad_inches=0.15, metadata={"Software": None})
