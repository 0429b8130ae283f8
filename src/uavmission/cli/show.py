"""``uavmission show FOLDER``: the per-drone table again, from plan.json, and a fresh preview.png.

Reads only ``plan.json`` (so it works on a folder copied without the field
file). A folder written with ``-a all`` holds one sub-folder per planner:
each is shown in turn, then a side-by-side summary.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from ..errors import MissionFileError, OutputError
from ..export import PREVIEW, draw_preview
from ..manifest import MANIFEST, read_manifest, title_of


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "show",
        help="print a mission folder's per-drone table and redraw its preview.png",
        description="Print the per-drone table from plan.json and re-render preview.png from it.",
    )
    p.add_argument("folder", type=Path, help="mission folder (holding plan.json, or planner sub-folders)")
    p.add_argument("--no-picture", action="store_true", help="only print, do not re-render preview.png")
    p.set_defaults(run=run)


def manifest_table(doc: dict[str, Any]) -> Table:
    """The per-drone table of a plan.json dict (same columns as `plan` prints)."""
    t = Table(title=title_of(doc))
    cols = ("drone", "sortie", "group", "from", "to", "cells", "waypoints", "take-off s", "flight s", "hover s",
            "total s", "landed s", "energy %")  # fmt: skip
    for col in cols:
        t.add_column(col, justify="left" if col in ("from", "to", "group") else "right")
    for d in doc["drones"]:
        t.add_row(
            f"{int(d['drone']):02d}",
            f"{int(d.get('sortie', 1))}/{int(d.get('sorties', 1))}",
            str(d.get("group", "")),
            str(d["start_base"]),
            str(d["end_base"]),
            str(d["cells"]),
            str(len(d["waypoints"])),
            f"{float(d.get('takeoff_s', 0.0)):.0f}",
            f"{float(d['flight_s']):.1f}",
            f"{float(d['hover_s']):.1f}",
            f"{float(d['total_s']):.1f}",
            f"{float(d.get('land_s', d['total_s'])):.1f}",
            f"{float(d['energy_pct']):.1f}",
        )
    return t


def redraw(doc: dict[str, Any], folder: Path) -> Path:
    """Re-render ``folder/preview.png`` from ``doc``, replacing the old picture atomically."""
    target = folder / PREVIEW
    try:
        fd, tmp = tempfile.mkstemp(prefix=".preview-", suffix=".png", dir=folder)
    except OSError as exc:  # an unwritable folder
        raise OutputError(
            f"{target}: cannot write the picture ({exc.strerror}); pass --no-picture to only print"
        ) from None
    os.close(fd)
    try:
        draw_preview(doc, Path(tmp))
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except OSError as exc:
        raise OutputError(f"{target}: cannot write the picture ({exc.strerror})") from None
    finally:
        Path(tmp).unlink(missing_ok=True)
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _folders(folder: Path) -> list[Path]:
    if (folder / MANIFEST).is_file() or not folder.is_dir():
        return [folder]
    subs = sorted(p for p in folder.iterdir() if (p / MANIFEST).is_file())
    if not subs:
        raise MissionFileError(f"{folder}: no plan.json here or in its sub-folders; run `uavmission plan` first")
    return subs


def run(args: argparse.Namespace) -> int:
    console = Console() if Console().is_terminal else Console(width=200)  # a file or a pipe: never cut a table
    docs = []
    for folder in _folders(args.folder):
        doc = read_manifest(folder)
        docs.append((folder, doc))
        console.print(manifest_table(doc))
        c = doc["cells"]
        line = (
            f"cells: {c['free']} free, {c['covered']} covered, {c['obstacle']} obstacle, "
            f"{c['outside']} outside, {c['unreachable']} unreachable"
        )
        if not args.no_picture:
            line += f"  ->  {redraw(doc, folder)}"
        console.print(line)
    if len(docs) > 1:
        t = Table(title=f"{args.folder}: {len(docs)} plans")
        for col in ("algorithm", "drones flying", "makespan s", "max energy %", "covered"):
            t.add_column(col)
        for _, doc in docs:
            t.add_row(
                str(doc["algorithm"]),
                str(len({int(d["drone"]) for d in doc["drones"]})),
                f"{float(doc['makespan_s']):.1f}",
                f"{float(doc['max_energy_pct']):.1f}",
                f"{doc['cells']['covered']}/{doc['cells']['free']}",
            )
        console.print(t)
    return 0
