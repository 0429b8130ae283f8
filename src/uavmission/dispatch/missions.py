"""The drone missions of a mission folder (plan.json's order, else ``drone-*.plan`` sorted)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ..errors import MissionFileError
from ..mission import MissionItem
from ..qgcplan import read_plan
from .items import Home


@dataclass(frozen=True, kw_only=True)
class DroneMission:
    """One drone's mission as written by ``uavmission plan``: items without a home item."""

    name: str
    path: Path
    items: list[MissionItem]
    home: Home


def load_missions(folder: Path) -> list[DroneMission]:
    """Every drone mission of ``folder``; :class:`MissionFileError` if there is none."""
    if not folder.is_dir():
        raise MissionFileError(f"{folder}: no such mission folder")
    manifest = folder / "plan.json"
    paths: list[tuple[str, Path]] = []
    if manifest.is_file():
        try:
            doc = json.loads(manifest.read_text(encoding="utf-8"))
            for d in doc["drones"]:
                paths.append((str(d["name"]), folder / str(d["files"]["plan"])))
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise MissionFileError(f"{manifest}: cannot read the drone list ({exc})") from None
    else:
        paths = [(p.stem, p) for p in sorted(folder.glob("drone-*.plan"))]
    if not paths:
        raise MissionFileError(f"{folder}: no drone-*.plan files")
    out = []
    for name, path in paths:
        qgc = read_plan(path)
        out.append(
            DroneMission(
                name=name,
                path=path,
                items=qgc.items,
                home=Home(lat_deg=qgc.home_lat_deg, lon_deg=qgc.home_lon_deg, alt_amsl_m=qgc.home_alt_amsl_m),
            )
        )
    return out
