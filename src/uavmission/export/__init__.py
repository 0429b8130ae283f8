"""Exporters: everything ``uavmission plan`` writes into a mission folder.

Per plan, one folder::

    plan.json            the manifest (see :mod:`uavmission.manifest`)
    drone-01.plan ...    QGroundControl plan per drone with work (:mod:`.missionfiles`)
    drone-01.waypoints   the same mission as QGC WPL 110 (Mission Planner)
    routes.geojson       routes, cells, no-fly zones, bases (:mod:`.routes`)
    preview.png          the picture (:mod:`.preview`)

With several plans (``-a all``), one such sub-folder per algorithm. Writing
is atomic and refuses folders holding files we did not write unless
``force`` (:mod:`.folder`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from ..manifest import MANIFEST, to_manifest
from ..manifest import dumps as manifest_dumps
from ..plan import DroneRoute, Plan
from ..qgcplan import dumps as plan_dumps
from . import routes
from .folder import Deferred, Tree, text_file, write_tree
from .missionfiles import drone_items, plan_file, waypoints_file

PREVIEW = "preview.png"
ROUTES = "routes.geojson"


def mission_tree(plan: Plan, *, firmware: str = "px4", photo: bool = False) -> dict[str, Any]:
    """Every file of one plan's folder: name -> text, or a function writing the file.

    Only the manifest dict is built here. ``plan.json`` and the ``.plan`` files (what ``check`` reads) are
    written by the parent; the ``.waypoints``, ``routes.geojson`` and the picture are :class:`~.folder.Deferred`,
    written by a forked child at the same time (each builds its own mission items: the two files of a drone
    then cost two cores a list each instead of one core one list and a wait)."""
    manifest = to_manifest(plan, firmware=firmware, photo=photo)
    fence = [(float(a), float(b)) for a, b in manifest["geofence"]["inclusion"]]
    tree: dict[str, Any] = {}
    for route, entry in zip(plan.drones, manifest["drones"], strict=True):
        files = entry["files"]

        def qgc(route: DroneRoute = route) -> str:
            items = drone_items(plan, route, photo=photo)
            return plan_dumps(plan_file(plan, route, firmware=firmware, fence=fence, items=items))

        def wpl(route: DroneRoute = route) -> str:
            return waypoints_file(plan, route, items=drone_items(plan, route, photo=photo))

        tree[files["plan"]] = text_file(qgc)
        tree[files["waypoints"]] = Deferred(text_file(wpl))
    tree[ROUTES] = Deferred(text_file(lambda: routes.routes_text(plan)))  # = routes.dumps(routes.routes_geojson(..))
    tree[PREVIEW] = Deferred(lambda path: draw_preview(manifest, path))
    tree[MANIFEST] = text_file(lambda: manifest_dumps(manifest))
    return tree


def draw_preview(manifest: dict[str, Any], path: Path) -> None:
    """``preview.py``'s picture of ``manifest`` in ``path``. matplotlib is imported here, where the picture is
    drawn (by the writer's forked child, beside the check), not with the package: it is most of a second."""
    from .preview import render_preview

    render_preview(manifest, path)


def _field_files(plans: Iterable[Plan]) -> list[Path]:
    """The input field files (kept in the folder, never counted as foreign)."""
    out = []
    for plan in plans:
        src = Path(plan.local.field.source)
        if plan.local.field.source and src.is_file():
            out.append(src)
    return out


def write_outputs(
    plan: Plan,
    out_dir: Path,
    *,
    firmware: str = "px4",
    photo: bool = False,
    force: bool = False,
    verify: Callable[[Path], None] | None = None,
) -> list[Path]:
    """Write the mission folder for ``plan``; returns the files written.

    ``verify(folder)`` runs on the staged folder before anything is moved in.
    """
    tree: Tree = mission_tree(plan, firmware=firmware, photo=photo)
    return write_tree(Path(out_dir), tree, keep=_field_files([plan]), force=force, verify=verify)


def write_all(
    plans: Sequence[Plan],
    out_dir: Path,
    *,
    firmware: str = "px4",
    photo: bool = False,
    force: bool = False,
    verify: Callable[[Path], None] | None = None,
) -> list[Path]:
    """Write one sub-folder per plan (named after its algorithm) into ``out_dir``, all or nothing.

    ``verify(folder)`` runs on each staged plan folder before anything is moved in.
    """
    if len(plans) == 1:
        return write_outputs(plans[0], out_dir, firmware=firmware, photo=photo, force=force, verify=verify)
    names = [p.algorithm for p in plans]
    if len(set(names)) != len(names):
        raise ValueError(f"expected one plan per algorithm, got {names}")
    tree: Tree = {p.algorithm: mission_tree(p, firmware=firmware, photo=photo) for p in plans}

    def each(stage: Path) -> None:
        for name in names:
            if verify is not None:
                verify(stage / name)

    return write_tree(Path(out_dir), tree, keep=_field_files(plans), force=force, verify=each)


__all__ = ["PREVIEW", "ROUTES", "mission_tree", "write_all", "write_outputs"]
