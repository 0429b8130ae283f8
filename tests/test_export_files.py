"""The other files of a mission folder: clean JSON, routes.geojson, preview.png, and `uavmission show`."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from matplotlib.image import imread

from conftest import EXAMPLE_FIELD, PENNOVATION_FIELD, Planned, long_side_heading
from uavmission.cli import main
from uavmission.export import routes
from uavmission.export.palette import drone_colour
from uavmission.export.preview import OBSTACLE, north_up, title_of
from uavmission.field import load_field
from uavmission.geo import LocalFrame
from uavmission.params import PlanParams
from uavmission.planners import PLANNERS
from uavmission.schedule import schedule
from uavmission.solve import solve


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Pennovation (four no-fly zones) with mbs, 4 drones, no battery limit (an infinite parameter), photos on,
    along its long side (not auto: it would also schedule the slow north-up grid)."""
    out = tmp_path_factory.mktemp("pennovation")
    argv = ["plan", str(PENNOVATION_FIELD), "--drones", "4", "--battery", "inf", "--photo", "-a", "mbs",
            "--heading", long_side_heading(PENNOVATION_FIELD), "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    return out


def _strict_json(path: Path) -> Any:
    def refuse(name: str) -> None:
        raise AssertionError(f"{path.name}: {name} is not JSON")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


def _versions(obj: Any, where: str = "") -> list[tuple[str, Any]]:
    """Every value of a key named 'version' (except the tool's version string in plan.json), with its path."""
    found = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k == "version" and where != "":
                found.append((f"{where}.{k}", v))
            found += _versions(v, f"{where}.{k}")
    elif isinstance(obj, list):
        for n, v in enumerate(obj):
            found += _versions(v, f"{where}[{n}]")
    return found


def test_no_nan_or_infinity_in_any_json_and_versions_are_integers(folder: Path) -> None:
    """plan.json, every .plan and routes.geojson parse as strict JSON; every .plan 'version' is an int, not 1.0."""
    files = [folder / "plan.json", folder / "routes.geojson", *sorted(folder.glob("*.plan"))]
    assert len(files) >= 3
    for path in files:
        doc = _strict_json(path)
        if path.suffix == ".plan":
            versions = [("version", doc["version"]), *_versions(doc)]
            assert len(versions) >= 4 + len(doc["geoFence"]["polygons"])
            for where, v in versions:
                assert type(v) is int, f"{path.name}: {where} = {v!r} is not an integer"
            assert doc["version"] == 1 and doc["mission"]["version"] == 2
            assert doc["geoFence"]["version"] == 2 and doc["rallyPoints"]["version"] == 2
    assert _strict_json(folder / "plan.json")["params"]["battery_pct"] is None


def test_routes_geojson_has_a_line_per_drone_with_its_times(folder: Path) -> None:
    """routes.geojson: per drone a LineString base -> waypoints -> base whose properties match plan.json."""
    doc = _strict_json(folder / "routes.geojson")
    manifest = _strict_json(folder / "plan.json")
    routes = [f for f in doc["features"] if f["properties"]["role"] == "route"]
    assert len(routes) == len(manifest["drones"])
    bases = {b["name"]: b for b in manifest["bases"]}
    for feat, d in zip(routes, manifest["drones"], strict=True):
        p = feat["properties"]
        assert feat["geometry"]["type"] == "LineString" and p["drone"] == d["drone"]
        for key in ("flight_s", "hover_s", "total_s", "energy_pct"):
            assert math.isclose(p[key], d[key], abs_tol=1e-3), key
        assert {d["start_base"], d["end_base"]} <= set(bases)
        s, e = d["pads"]["takeoff"], d["pads"]["land"]  # a route starts and ends on its drone's pads
        want = [
            (s["lon_deg"], s["lat_deg"]),
            *((w["lon_deg"], w["lat_deg"]) for w in d["waypoints"]),
            (e["lon_deg"], e["lat_deg"]),
        ]
        got = feat["geometry"]["coordinates"]
        assert len(got) == len(want)
        assert np.allclose(np.asarray(got), np.asarray(want), atol=1e-9, rtol=0)


def test_routes_geojson_has_every_cell_with_its_state_and_the_zones_and_bases(folder: Path) -> None:
    """routes.geojson: m*n cells whose state counts match plan.json, plus each no-fly zone and base."""
    doc = _strict_json(folder / "routes.geojson")
    manifest = _strict_json(folder / "plan.json")
    by_role: dict[str, list[dict[str, Any]]] = {}
    for f in doc["features"]:
        by_role.setdefault(f["properties"]["role"], []).append(f)
    cells = by_role["cell"]
    g = manifest["grid"]
    assert len(cells) == g["m"] * g["n"]
    states = [c["properties"]["state"] for c in cells]
    c = manifest["cells"]
    assert states.count("covered") == c["covered"]
    assert states.count("obstacle") == c["obstacle"] and states.count("outside") == c["outside"]
    owners = {tuple(w["cell"]): d["drone"] for d in manifest["drones"] for w in d["waypoints"] if w["covers"]}
    for cell in cells:
        i, j = cell["properties"]["cell"]
        assert cell["properties"]["drone"] == owners.get((i, j))
        assert (
            g["states"][j][i]
            == {"covered": "0", "free": "0", "unreachable": "0", "obstacle": "2", "outside": "3"}[
                cell["properties"]["state"]
            ]
        )
    assert [f["properties"]["name"] for f in by_role["nofly"]] == [z["name"] for z in manifest["nofly"]]
    assert [f["properties"]["name"] for f in by_role["base"]] == [b["name"] for b in manifest["bases"]]
    assert len(by_role["area"]) == 1


def _has_colour(img: np.ndarray, colour: str, tol: float = 0.02) -> int:
    rgb = np.asarray(to_rgb(colour))
    return int(np.count_nonzero(np.all(np.abs(img[:, :, :3] - rgb) < tol, axis=2)))


def test_preview_is_a_png_with_each_drone_colour_and_the_obstacles(folder: Path) -> None:
    """preview.png decodes, is screen-sized, and shows every drone's colour and dark obstacle cells."""
    img = imread(folder / "preview.png")
    h, w = img.shape[:2]
    assert 600 <= w <= 1600 and 400 <= h <= 1400
    manifest = _strict_json(folder / "plan.json")
    for d in manifest["drones"]:
        assert _has_colour(img, drone_colour(d["drone"])) > 200, f"drone {d['drone']} is not drawn"
    assert _has_colour(img, OBSTACLE) > 1000


def test_preview_title_names_algorithm_paper_and_makespan(folder: Path) -> None:
    """The title carries the algorithm, the paper's name for it and the makespan in seconds."""
    manifest = _strict_json(folder / "plan.json")
    assert title_of(manifest) == f"mbs (MBS-MUCCPPAFOA) — makespan {manifest['makespan_s']:.0f} s"


def test_show_prints_the_table_and_redraws_from_plan_json_alone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`show` on a folder with only plan.json prints every drone's total and writes preview.png again (the example
    along its long side: a turned grid, without planning auto's other candidates)."""
    out = tmp_path / "m"
    assert main(["plan", str(EXAMPLE_FIELD), "--drones", "5", "--heading", long_side_heading(EXAMPLE_FIELD),
                 "--out", str(out)]) == 0  # fmt: skip
    capsys.readouterr()
    for p in out.iterdir():
        if p.name != "plan.json":
            p.unlink()
    assert main(["show", str(out)]) == 0
    printed = capsys.readouterr().out
    manifest = _strict_json(out / "plan.json")
    for d in manifest["drones"]:
        assert f"{d['total_s']:.1f}" in printed
    assert f"makespan {manifest['makespan_s']:.0f} s" in printed
    assert imread(out / "preview.png").shape[0] > 400
    assert sorted(p.name for p in out.iterdir()) == ["plan.json", "preview.png"]


def test_show_of_an_all_folder_shows_each_planner(
    all_planned: Planned, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`show` on an -a all folder (a copy of the session's) shows each planner's table and redraws each picture."""
    out = all_planned.copy_to(tmp_path / "m")
    for sub in out.iterdir():
        (sub / "preview.png").unlink()
    assert main(["show", str(out)]) == 0
    printed = capsys.readouterr().out
    for name in PLANNERS:
        assert name in printed and (out / name / "preview.png").is_file()


def test_show_without_a_plan_says_what_to_do(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`show` on an empty folder exits 2 with one line telling to run `uavmission plan`."""
    assert main(["show", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "uavmission plan" in err and len(err.strip().splitlines()) == 1


def test_the_preview_turns_a_turned_grid_back_to_north_up() -> None:
    """north_up(h) takes the frame metres of a grid turned by h to the east / north metres of the same point."""
    xy = np.array([[120.0, -40.0], [-300.0, 250.0], [0.0, 10.0]])
    north = LocalFrame(lat0_deg=51.8, lon0_deg=4.26)
    for h in (0.0, 33.0, 105.6, -70.0):
        lon, lat = LocalFrame(lat0_deg=51.8, lon0_deg=4.26, heading_deg=h).to_geodetic(xy[:, 0], xy[:, 1])
        e, n = north.to_local(lon, lat)
        assert north_up(h).transform(xy) == pytest.approx(np.column_stack([e, n]), abs=1e-6)


def test_a_wide_field_on_a_grid_turned_90_degrees_is_drawn_wide(tmp_path: Path) -> None:
    """A 400 m (east) x 100 m field planned with --heading 90 is drawn north up: wider than tall, as at 0."""
    for h in ("0", "90"):
        out = tmp_path / h
        argv = ["plan", "--rect", "400x100", "--origin", "10,10", "--heading", h, "--drones", "2", "--out", str(out)]
        assert main(argv) == 0
        img = imread(out / "preview.png")
        assert img.shape[1] > 1.5 * img.shape[0], (h, img.shape)


@pytest.mark.parametrize(
    ("path", "heading", "algorithm"), [(PENNOVATION_FIELD, 0.0, "ours"), (PENNOVATION_FIELD, 33.0, "mbs"),
                                       (EXAMPLE_FIELD, 17.5, "single")],
)  # fmt: skip
def test_routes_text_is_the_dumped_collection(path: Path, heading: float, algorithm: str) -> None:
    """The routes.geojson the folder gets (cells written from one text per grid corner) is, character for
    character, the dumped FeatureCollection of a dict per cell: no-fly zones, turned grids, obstacle, outside and
    covered cells; and every cell of the grid is in it once."""
    plan = schedule(solve(load_field(path), PlanParams(drones=3, heading_deg=heading), algorithm))
    text = routes.routes_text(plan)
    assert text == routes.dumps(routes.routes_geojson(plan))
    cells = [f for f in json.loads(text)["features"] if f["properties"]["role"] == "cell"]
    assert len(cells) == plan.grid.m * plan.grid.n
    assert {f["properties"]["state"] for f in cells} >= {"covered", "outside"}
