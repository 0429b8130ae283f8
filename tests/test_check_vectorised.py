"""``check``'s array-at-once coverage, no-fly, boundary, fence and separation tests against what they replaced.

The check tests every cell against every hold and every leg against the zones, the area and the fence in a few
numpy / shapely calls. Here each of those is recomputed the slow, obvious way (a Python loop over cells and legs,
one shapely predicate per leg) on Pennovation's four no-fly zones, for the written plan and for copies broken in
the ways the check exists to catch; the findings must be the same lists, in the same order. The closest
approach of the vehicles is compared with schedule.closest_approach, which measures every pair at every sample.
"""

from __future__ import annotations

import itertools
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, box

from conftest import PENNOVATION_FIELD
from uavmission import check_area, check_fork, check_separation
from uavmission.boundary import flight_region
from uavmission.check import COVER_TOL_M, INTERIOR_M, CheckReport, Sortie, _entry, check_folder
from uavmission.check_separation import closest_pair
from uavmission.cli import main
from uavmission.errors import MissionFileError
from uavmission.geo import LocalFrame
from uavmission.manifest import read_manifest
from uavmission.schedule import Track, closest_approach

M_DEG = 1 / 111_320.0  # about a metre of latitude


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("vec") / "m"
    assert main(["plan", str(PENNOVATION_FIELD), "--drones", "4", "--radius", "10", "--heading", "0",
                 "--out", str(out)]) == 0  # fmt: skip
    return out


def _waypoints(doc: dict[str, Any]) -> list[dict[str, Any]]:
    return [it for it in doc["mission"]["items"] if it["command"] == 16]


def _into_zone(doc: dict[str, Any]) -> None:
    ring = next(p for p in doc["geoFence"]["polygons"] if not p["inclusion"])["polygon"]
    _waypoints(doc)[3]["params"][4:6] = [sum(v[0] for v in ring) / len(ring), sum(v[1] for v in ring) / len(ring)]


def _across_zone(doc: dict[str, Any]) -> None:
    ring = next(p for p in doc["geoFence"]["polygons"] if not p["inclusion"])["polygon"]
    lat, lon = [v[0] for v in ring], [v[1] for v in ring]
    wps = _waypoints(doc)
    wps[1]["params"][4:6] = [min(lat) - 2 * M_DEG, (min(lon) + max(lon)) / 2]
    wps[2]["params"][4:6] = [max(lat) + 2 * M_DEG, (min(lon) + max(lon)) / 2]


def _outside(doc: dict[str, Any]) -> None:
    _waypoints(doc)[5]["params"][4] += 400 * M_DEG


def _drop_hovers(doc: dict[str, Any]) -> None:
    items = doc["mission"]["items"]
    hovers = [k for k, it in enumerate(items) if it["command"] == 16 and it["params"][0]]
    for k in reversed(hovers[2:9]):
        del items[k]


def _nudge(shift_m: float) -> Callable[[dict[str, Any]], None]:
    def nudge(doc: dict[str, Any]) -> None:
        for w in _waypoints(doc)[4:40:6]:
            if w["params"][0]:
                w["params"][4] += shift_m * M_DEG

    return nudge


def _duplicate(doc: dict[str, Any]) -> None:
    items = doc["mission"]["items"]
    k = next(i for i, it in enumerate(items) if it["command"] == 16)
    items.insert(k, json.loads(json.dumps(items[k])))  # a leg of length 0


def _no_fence(doc: dict[str, Any]) -> None:
    doc["geoFence"]["polygons"] = [p for p in doc["geoFence"]["polygons"] if not p["inclusion"]]


BREAKS: dict[str, tuple[str, Callable[[dict[str, Any]], None]] | None] = {
    "as-written": None,
    "into-zone": ("drone-01.plan", _into_zone),
    "across-zone": ("drone-03.plan", _across_zone),
    "outside": ("drone-02.plan", _outside),
    "dropped-hovers": ("drone-02.plan", _drop_hovers),
    "nudged-within-tolerance": ("drone-01.plan", _nudge(10.0 + COVER_TOL_M - 0.2)),
    "nudged-beyond-tolerance": ("drone-01.plan", _nudge(10.0 + COVER_TOL_M + 0.2)),
    "zero-length-leg": ("drone-04.plan", _duplicate),
    "no-fence": ("drone-02.plan", _no_fence),
}


def _broken(written: Path, tmp_path: Path, name: str) -> Path:
    out = tmp_path / name
    shutil.copytree(written, out)
    change = BREAKS[name]
    if change is not None:
        path = out / change[0]
        doc = json.loads(path.read_text())
        change[1](doc)
        path.write_text(json.dumps(doc))
    return out


def _sorties(folder: Path) -> tuple[dict[str, Any], LocalFrame, list[Sortie]]:
    doc = read_manifest(folder)
    proj = doc["projection"]
    frame = LocalFrame(lat0_deg=proj["lat0_deg"], lon0_deg=proj["lon0_deg"], heading_deg=proj["heading_deg"])
    return doc, frame, [_entry(folder, frame, k, d) for k, d in enumerate(doc["drones"])]


def _uncovered_by_loops(doc: dict[str, Any], sorties: list[Sortie]) -> list[tuple[int, int]]:
    """Every free cell against every hold (max-norm distance from its centre), row by row."""
    g = doc["grid"]
    m, n, d, x0, y0 = g["m"], g["n"], g["cell_m"], g["origin_x_m"], g["origin_y_m"]
    holds = [pt for s in sorties for pt, ok in zip(s.points[1:-1], s.seen, strict=True) if ok]
    lost = {tuple(u["cell"]) for u in doc.get("unreachable", [])}
    out = []
    for j, i in itertools.product(range(n), range(m)):
        if g["states"][j][i] != "0" or (i, j) in lost:
            continue
        cx, cy = x0 + (i + 0.5) * d, y0 + (j + 0.5) * d
        if not any(max(abs(x - cx), abs(y - cy)) <= d / 2 + COVER_TOL_M for x, y in holds):
            out.append((i, j))
    return out


def _leg(a: tuple[float, float], b: tuple[float, float]) -> Any:
    return Point(a) if a == b else LineString([a, b])


def _nofly_by_loops(sorties: list[Sortie]) -> list[str]:
    out = []
    for s in sorties:
        if s.exclusions:
            zone = shapely.union_all([z.buffer(-INTERIOR_M) for z in s.exclusions])
            out += [f"{s.name} leg {k + 1}" for k, (a, b) in enumerate(itertools.pairwise(s.points))
                    if zone.intersects(_leg(a, b))]  # fmt: skip
    return out


def _outside_by_loops(doc: dict[str, Any], frame: LocalFrame, sorties: list[Sortie]) -> list[str]:
    area = shapely.union_all(check_area._polygons(doc["area"], frame))
    margin = float(doc["params"].get("boundary_margin_m", 0.0))
    inside = flight_region(area, [], margin_m=margin, clearance_m=0.0, cell_m=doc["grid"]["cell_m"]).inside
    grown = inside.buffer(check_area.TOL_M, quad_segs=2)
    out = []
    for s in sorties:
        pts = s.points[1:-1]
        out += [f"{s.name} waypoint {k + 1}" for k, p in enumerate(pts) if not grown.covers(Point(p))]
        out += [f"{s.name} leg {k + 2}" for k, (a, b) in enumerate(itertools.pairwise(pts))
                if a != b and not grown.covers(LineString([a, b]))]  # fmt: skip
    return out


def _fence_by_loops(sorties: list[Sortie]) -> list[str]:
    out = []
    for s in sorties:
        if not s.inclusions:
            out.append(f"{s.name} has no inclusion fence")
            continue
        fence = shapely.union_all([p.buffer(check_area.TOL_M, quad_segs=2) for p in s.inclusions])
        out += [f"{s.name} leg {k + 1}" for k, (a, b) in enumerate(itertools.pairwise(s.points))
                if not fence.covers(_leg(a, b))]  # fmt: skip
    return out


def _seen_by_one_union(doc: dict[str, Any], frame: LocalFrame, sorties: list[Sortie]) -> float:
    area = shapely.union_all(check_area._polygons(doc["area"], frame))
    zones = check_area._polygons([z["polygon"] for z in doc["nofly"]], frame)
    fly = area.difference(shapely.union_all(zones)) if zones else area
    w, h = doc["coverage"]["footprint_w_m"], doc["coverage"]["footprint_h_m"]
    holds = [pt for s in sorties for pt, ok in zip(s.points[1:-1], s.seen, strict=True) if ok]
    union = shapely.union_all([box(x - w / 2, y - h / 2, x + w / 2, y + h / 2) for x, y in holds])
    return float(union.intersection(fly).area / fly.area)


FINDS = {  # what each break must make the check find (so that equal lists are not two empty ones)
    "into-zone": ("nofly_legs",),
    "across-zone": ("nofly_legs",),
    "outside": ("outside_points", "fence_breaches", "uncovered"),
    "dropped-hovers": ("uncovered",),
    "nudged-beyond-tolerance": ("uncovered",),
    "no-fence": ("fence_breaches",),
}


@pytest.mark.parametrize("name", list(BREAKS))
def test_the_check_finds_what_the_loops_find(written: Path, tmp_path: Path, name: str) -> None:
    """Uncovered cells, legs into a no-fly zone, points and legs outside the area, legs outside the fence: the
    same lists as one hold, cell or leg at a time; the seen fraction that of one plain union to 1e-9; a plan
    broken in one of these ways fails, and the written plan and one with a zero-length leg pass."""
    folder = _broken(written, tmp_path, name)
    rep: CheckReport = check_folder(folder)
    doc, frame, sorties = _sorties(folder)
    assert rep.uncovered == _uncovered_by_loops(doc, sorties)
    assert rep.nofly_legs == _nofly_by_loops(sorties)
    assert rep.outside_points == _outside_by_loops(doc, frame, sorties)
    assert rep.fence_breaches == _fence_by_loops(sorties)
    assert rep.seen_fraction == pytest.approx(_seen_by_one_union(doc, frame, sorties), abs=1e-9)
    for finding in FINDS.get(name, ()):
        assert getattr(rep, finding), finding
    if name in FINDS:
        assert not rep.ok
    if name in ("as-written", "zero-length-leg"):
        assert rep.ok, rep.failures


def test_the_coverage_test_agrees_with_the_loops_at_the_tolerance_edge() -> None:
    """Holds placed within a micrometre of the edge of a cell's grown square, on both sides: the array test names
    exactly the cells the per-cell loop names (the same floating-point comparison)."""
    from uavmission.check import _cells_with_a_hold

    d, x0, y0, m, n = 20.0, 3.25, -7.5, 9, 7
    reach = d / 2 + COVER_TOL_M
    rng = np.random.default_rng(2)
    i, j = rng.integers(0, m, 60), rng.integers(0, n, 60)
    side = rng.choice([-1.0, 1.0], size=(60, 2))
    eps = rng.choice([-1e-6, 0.0, 1e-6], size=(60, 2))
    holds = np.column_stack([x0 + (i + 0.5) * d, y0 + (j + 0.5) * d]) + side * (reach + eps)
    got = _cells_with_a_hold(holds, m, n, d, x0, y0)
    for jj, ii in itertools.product(range(n), range(m)):
        cx, cy = x0 + (ii + 0.5) * d, y0 + (jj + 0.5) * d
        want = any(max(abs(x - cx), abs(y - cy)) <= reach for x, y in holds.tolist())
        assert got[jj, ii] == want, (ii, jj)
    assert 0 < got.sum() < m * n


def _random_tracks(seed: int, drones: int, snapped: bool, *, most_samples: int) -> list[Track]:
    """Tracks of different lengths (held at their end by the readers): random walks, or positions on a 5 m lattice
    (many exact ties)."""
    rng = np.random.default_rng(seed)
    horizon = int(rng.integers(5, most_samples))
    tracks = []
    for d in range(drones):
        n = int(rng.integers(1, horizon + 1))
        xyz = rng.integers(0, 4, (n, 3)) * 5.0 if snapped else np.cumsum(rng.normal(0.0, 3.0, (n, 3)), axis=0)
        xyz[:, 2] = np.abs(xyz[:, 2])
        tracks.append(Track(drone=d + 1, xyz=xyz, dt_s=0.1))
    return tracks


@settings(max_examples=150)
@given(
    seed=st.integers(0, 10_000),
    drones=st.integers(2, 9),
    snapped=st.booleans(),
    vertical_m=st.sampled_from([0.5, 5.0, 1e9]),
)
def test_the_closest_pair_is_the_closest_approach(seed: int, drones: int, snapped: bool, vertical_m: float) -> None:
    """closest_pair (pairs near in x only) gives the very Approach of schedule.closest_approach (every pair at
    every sample): random walks, or positions on a 5 m lattice (many exact ties: the first pair and the earliest
    sample win), tracks of different lengths held at their end, with and without a vertical band."""
    tracks = _random_tracks(seed, drones, snapped, most_samples=200)
    want = closest_approach(tracks, [0] * drones, vertical_m=vertical_m)
    assert closest_pair(tracks, vertical_m=vertical_m) == want


def test_the_closest_pair_when_neighbours_in_x_are_never_level() -> None:
    """Neighbours in x always 10 m apart vertically, the pair two apart in x level: no bound from neighbours, and
    the answer is still closest_approach's (every pair measured)."""
    x = np.array([0.0, 1.0, 2.0, 3.0])
    z = np.array([0.0, 10.0, 0.0, 10.0])
    tracks = [Track(drone=k + 1, xyz=np.array([[x[k], 0.0, z[k]]] * 3), dt_s=0.1) for k in range(4)]
    got = closest_pair(tracks, vertical_m=5.0)
    assert got == closest_approach(tracks, [0] * 4, vertical_m=5.0)
    assert got is not None and (got.drone_a, got.drone_b, got.horizontal_m) == (1, 3, 2.0)


@settings(max_examples=100)
@given(
    seed=st.integers(0, 10_000),
    drones=st.integers(2, 6),
    snapped=st.booleans(),
    vertical_m=st.sampled_from([0.5, 5.0, 1e9]),
    block=st.integers(1, 40),
)
def test_the_closest_pair_block_by_block_is_the_closest_approach(
    seed: int, drones: int, snapped: bool, vertical_m: float, block: int
) -> None:
    """Measured a few samples at a time (check_separation.BLOCK, each block with its own bound), the closest pair is
    still schedule.closest_approach's, ties to the first pair and the earliest sample across blocks."""
    tracks = _random_tracks(seed, drones, snapped, most_samples=120)
    want = closest_approach(tracks, [0] * drones, vertical_m=vertical_m)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(check_separation, "BLOCK", block)
        assert closest_pair(tracks, vertical_m=vertical_m) == want


def test_a_block_without_level_neighbours_is_measured_within_the_others_closest() -> None:
    """Block 1 (samples 0-2): neighbours in x never level, the pair two apart level at 2 m; block 2: level
    neighbours 5 m apart. The first block has no bound of its own; it is measured within the second's 5 m, and
    its 2 m pair is the answer, as closest_approach finds it."""
    x = np.array([0.0, 1.0, 2.0, 3.0])
    z = np.array([0.0, 10.0, 0.0, 10.0])
    tracks = []
    for k in range(4):
        early = [[x[k], 0.0, z[k]]] * 3
        late = [[5.0 * k, 0.0, 0.0]] * 3
        tracks.append(Track(drone=k + 1, xyz=np.array(early + late), dt_s=0.1))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(check_separation, "BLOCK", 3)
        got = closest_pair(tracks, vertical_m=5.0)
    assert got == closest_approach(tracks, [0] * 4, vertical_m=5.0)
    assert got is not None and (got.drone_a, got.drone_b, got.horizontal_m, got.t_s) == (1, 3, 2.0, 0.0)


def test_the_report_is_the_same_in_one_process(written: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The check forks its area stages and part of its tracks (check_fork): with fork off, every field of the report
    is the same, failures in the same order (here on a copy broken twice: a waypoint in a zone, a battery too small)."""
    folder = written.parent / "report-twice"
    if not folder.exists():
        shutil.copytree(written, folder)
        path = folder / "drone-01.plan"
        doc = json.loads(path.read_text(encoding="utf-8"))
        _into_zone(doc)
        path.write_text(json.dumps(doc), encoding="utf-8")
        manifest = json.loads((folder / "plan.json").read_text(encoding="utf-8"))
        manifest["params"]["battery_pct"] = manifest["params"]["reserve_pct"] + 1.0
        (folder / "plan.json").write_text(json.dumps(manifest), encoding="utf-8")
    forked = check_folder(folder)
    monkeypatch.setattr(check_fork, "ENABLED", False)
    alone = check_folder(folder)
    assert any("no-fly" in f for f in forked.failures) and "battery" in forked.failures[-1]
    assert vars(forked) == vars(alone)


def test_a_failure_in_the_checks_child_is_raised_as_itself(written: Path, tmp_path: Path) -> None:
    """A malformed grid in plan.json is found by the coverage stage, which runs in the forked child: the parent
    raises the same MissionFileError (one line for the CLI), not a generic failure."""
    folder = shutil.copytree(written, tmp_path / "m")
    manifest = json.loads((folder / "plan.json").read_text(encoding="utf-8"))
    manifest["grid"]["states"] = manifest["grid"]["states"][:1]
    (folder / "plan.json").write_text(json.dumps(manifest), encoding="utf-8")
    with pytest.raises(MissionFileError, match=r"grid\.states"):
        check_folder(folder)


def test_shares_hand_each_index_to_one_process() -> None:
    """check_fork.Shares after a fork: the child and this process together take every index exactly once."""
    items = list(range(500))
    shares = check_fork.Shares(items)
    try:
        child = check_fork.Forked(lambda: [v for v in iter(shares.take, None)])
        mine = list(iter(shares.take, None))
        theirs = child.result()
    finally:
        shares.close()
    assert sorted(mine + theirs) == items and not set(mine) & set(theirs)
