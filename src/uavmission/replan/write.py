"""The new sorties into the folder: their files (the ``plan`` writers) and ``plan.json`` extended.

Each new sortie gets ``drone-NN-sK.plan`` / ``.waypoints`` from the writers ``plan`` uses
(:mod:`uavmission.export.missionfiles`: the same items, the plan's inclusion fence and no-fly
exclusions, the rally points of the folder's other sorties), and a ``drones[]`` entry as ``plan``
writes it (:func:`uavmission.manifest.drone_entry`). ``plan.json`` only gains: the new entries, the
taking-over vehicles' ``sorties`` counts, ``campaign``, ``makespan_s`` and ``max_energy_pct``
recomputed, and one more record in ``replanned`` (a key of its own; see the README):

    replanned[{from_sha256, at_s, vehicle, reason,
               sorties[{name, reached_waypoints, cells[[i, j], ...]}],
               new[{name, vehicle, sortie, cells[[i, j], ...], from[name], takeoff_s, land_s, energy_pct}],
               uncovered[[i, j], ...]}]

``routes.geojson`` and ``preview.png`` are drawn again for the campaign as it now stands (the new
sorties in, the dropped vehicle's unflown sorties marked: :func:`uavmission.export.routes.with_replans`,
:mod:`uavmission.export.preview`).

``from_sha256`` is the digest of the plan.json it extended, so ``fly``'s ``campaign.json`` (which
names its plan.json by digest) recognises the folder as the same campaign. Every file is written
to a temporary name and moved in (:func:`os.replace`), ``plan.json`` last: it never names a file
that is not there.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..errors import OutputError
from ..export import PREVIEW, ROUTES, draw_preview, routes
from ..export.missionfiles import drone_items, plan_file, waypoints_file
from ..manifest import MANIFEST, drone_entry, dumps
from ..plan import drone_name
from ..qgcplan import dumps as plan_dumps
from .cover import Covered, Piece
from .rebuild import Rebuilt
from .request import Dropped, NewSortie


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8", newline="\n")
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write it ({exc.strerror})") from None


def _draw(path: Path, doc: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        draw_preview(doc, tmp)
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write it ({exc.strerror})") from None


def _rally(rb: Rebuilt) -> Any:
    """The rally points of the folder's first sortie (every sortie carries the same)."""
    first = rb.doc["drones"][0]["files"]["plan"]
    try:
        return json.loads((rb.folder / first).read_text(encoding="utf-8"))["rallyPoints"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def write_new(rb: Rebuilt, covered: Covered, dropped: Dropped, pieces: list[Piece]) -> list[NewSortie]:
    """Write the sortie files and plan.json (see the module docstring); the new sorties."""
    plan, doc = rb.plan, rb.doc
    before = hashlib.sha256((rb.folder / MANIFEST).read_bytes()).hexdigest()
    fence = [(float(a), float(b)) for a, b in doc["geofence"]["inclusion"]]
    rally = _rally(rb)
    counts = {r.drone: r.sorties for r in covered.routes}
    entries = []
    for route in covered.routes:
        items = drone_items(plan, route, photo=rb.photo)
        qgc = plan_file(plan, route, firmware=rb.firmware, fence=fence, items=items)
        if rally is not None:
            qgc["rallyPoints"] = rally
        _write(rb.folder / f"{route.name}.plan", plan_dumps(qgc))
        _write(rb.folder / f"{route.name}.waypoints", waypoints_file(plan, route, items=items))
        entries.append(drone_entry(plan, route))
    for d in doc["drones"]:
        if int(d["drone"]) in counts:
            d["sorties"] = counts[int(d["drone"])]
    doc["drones"].extend(entries)
    doc["campaign"] = _campaign(doc)
    doc["makespan_s"] = max(float(d["land_s"]) for d in doc["drones"])
    doc["max_energy_pct"] = max(float(d["energy_pct"]) for d in doc["drones"])
    p = plan.params
    new = [
        NewSortie(name=r.name, vehicle=drone_name(r.drone), sortie=r.sortie, cells=r.cells, moved_from=src,
                  takeoff_s=r.takeoff_s, land_s=r.land_s, energy_pct=r.metrics.energy_pct, usable_pct=p.usable_pct)
        for r, src in zip(covered.routes, covered.sources, strict=True)
    ]  # fmt: skip
    doc.setdefault("replanned", []).append(_record(before, dropped, pieces, new, covered))
    now = replace(plan, drones=(*(replace(r, sorties=counts.get(r.drone, r.sorties)) for r in plan.drones),
                                *covered.routes))  # fmt: skip
    _write(rb.folder / ROUTES, routes.dumps(routes.with_replans(routes.routes_geojson(now), doc["replanned"])))
    _draw(rb.folder / PREVIEW, doc)
    _write(rb.folder / MANIFEST, dumps(doc))
    return new


def _cells(cells: Any) -> list[list[int]]:
    return [[int(i), int(j)] for i, j in cells]


def _record(before: str, dropped: Dropped, pieces: list[Piece], new: list[NewSortie], c: Covered) -> dict[str, Any]:
    by_source: dict[str, list[tuple[int, int]]] = {}
    for pc in pieces:
        by_source.setdefault(pc.source, []).extend(pc.cells)
    return {
        "from_sha256": before,
        "at_s": round(dropped.at_s, 1),
        "vehicle": dropped.vehicle,
        "reason": dropped.reason,
        "sorties": [
            {
                "name": name,
                "reached_waypoints": dropped.reached if k == 0 else 0,
                "cells": _cells(by_source.get(name, [])),
            }
            for k, name in enumerate(dropped.sorties)
        ],
        "new": [
            {
                "name": n.name,
                "vehicle": n.vehicle,
                "sortie": n.sortie,
                "cells": _cells(n.cells),
                "from": list(n.moved_from),
                "takeoff_s": round(n.takeoff_s, 3),
                "land_s": round(n.land_s, 3),
                "energy_pct": round(n.energy_pct, 4),
            }
            for n in new
        ],
        "uncovered": _cells(c.uncovered),
    }


def _campaign(doc: dict[str, Any]) -> dict[str, Any]:
    """plan.json's ``campaign`` of its ``drones[]`` as they are now (:func:`uavmission.manifest.campaign`)."""
    by: dict[int, list[dict[str, Any]]] = {}
    for d in doc["drones"]:
        by.setdefault(int(d["drone"]), []).append(d)
    old = doc.get("campaign") or {}
    return {
        **old,
        "vehicles": len(by),
        "sorties": len(doc["drones"]),
        "swaps": len(doc["drones"]) - len(by),
        "by_vehicle": [
            {"drone": v, "name": drone_name(v), "sorties": [d["name"] for d in sorted(ds, key=lambda d: d["sortie"])]}
            for v, ds in sorted(by.items())
        ],
    }
