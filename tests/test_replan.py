"""The replanning stage of `fly --replan` (uavmission.replan) on a planned campaign folder: the cells a dropped
vehicle left all land on new sorties of the others, each within battery minus reserve and clear of every other
sortie; the folder stays valid for `check`, the real mission readers and a resumed `fly`; bad folders get one line."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavwp

from conftest_dispatch import drone_mission, write_mission_folder
from uavmission.check import check_folder
from uavmission.cli import main
from uavmission.dispatch import load_missions, vehicles
from uavmission.dispatch.campaign_state import CampaignState
from uavmission.errors import MissionFileError
from uavmission.export.palette import drone_colour
from uavmission.export.preview import _tint, cell_image, render_preview
from uavmission.export.routes import with_replans
from uavmission.mission import MavAutopilot
from uavmission.plan import BasePoint
from uavmission.replan import Dropped, replanned_sorties
from uavmission.replan.cover import READING_PCT
from uavmission.replan.rebuild import ReplanError, rebuild
from uavmission.replan.stage import replan_folder
from uavmission.schedule import conflicts_with, insert_route, placed_of, route_timeline, sample
from uavmission.schedule.stagger import DT_S

VEHICLES = ["drone-01", "drone-02", "drone-03"]


@pytest.fixture
def folder(campaign_folder: Path) -> Path:
    """The emulator tests' campaign (3 drones x 3 sorties on a 35 % battery), a copy per test."""
    return campaign_folder


def _covering(doc: dict, name: str) -> list[tuple[int, int]]:
    (d,) = [d for d in doc["drones"] if d["name"] == name]
    return [tuple(w["cell"]) for w in d["waypoints"] if w["covers"]]


@pytest.mark.parametrize("reached", [0, 2])
def test_every_cell_left_lands_on_a_new_sortie_within_battery(folder: Path, reached: int) -> None:
    """drone-02 drops out having reached `reached` waypoints of its sortie 2: the covering cells of sortie 2 from
    that waypoint on and all of sortie 3 -- and no cell it had flown -- are the cells of the new sorties, each on
    drone-01 or drone-03, numbered after their last sortie, taking off from the pad it last landed on no earlier
    than that landing plus swap_s and not before not_before_s, using at most battery - reserve - 1 %; `check`
    then passes on the folder (coverage, energy from the files, swaps, separation)."""
    before = json.loads((folder / "plan.json").read_text())
    s2 = before["drones"][[d["name"] for d in before["drones"]].index("drone-02-s2")]
    flown = {tuple(w["cell"]) for w in s2["waypoints"][:reached] if w["covers"]}
    left = [tuple(w["cell"]) for w in s2["waypoints"][reached:] if w["covers"]] + _covering(before, "drone-02-s3")
    res = replan_folder(folder, Dropped(vehicle="drone-02", sorties=("drone-02-s2", "drone-02-s3"), reached=reached,
                                        at_s=200.0), VEHICLES, not_before_s=300.0)  # fmt: skip
    assert list(res.moved) == left and not res.uncovered
    assert sorted(c for n in res.new for c in n.cells) == sorted(left) and not flown & set(res.moved)
    after = json.loads((folder / "plan.json").read_text())
    p = after["params"]
    entries = {d["name"]: d for d in after["drones"]}
    for n in res.new:
        assert n.vehicle in ("drone-01", "drone-03")
        d = entries[n.name]
        own = sorted((e for e in after["drones"] if e["vehicle"] == n.vehicle), key=lambda e: e["sortie"])
        assert [e["sortie"] for e in own] == list(range(1, len(own) + 1))
        assert all(e["sorties"] == len(own) for e in own)
        prev = own[d["sortie"] - 2]
        assert d["pads"]["takeoff"] == prev["pads"]["land"]
        assert d["takeoff_s"] >= max(prev["land_s"] + p["swap_s"], 300.0) - 1e-6
        assert d["energy_pct"] <= p["battery_pct"] - p["reserve_pct"] - READING_PCT + 1e-9
    rep = check_folder(folder)
    assert rep.ok, rep.failures
    assert rep.closest is not None and rep.closest.horizontal_m >= p["separation_m"]
    assert all(e <= allowed for _, e, allowed in rep.energy)
    for a, b in zip(before["drones"], after["drones"], strict=False):  # old entries: only the sortie count changes
        assert {k: v for k, v in a.items() if k != "sorties"} == {k: v for k, v in b.items() if k != "sorties"}
    assert set(before) <= set(after) and after["campaign"]["sorties"] == 9 + len(res.new)


def test_new_sortie_files_read_back_as_the_plan_writes_them(folder: Path) -> None:
    """The new sorties' .plan files load as the campaign loads every sortie (the QGC reader, plan.json's pads and
    energy, the vehicle's sorties 1..K) and their .waypoints through pymavlink's mavwp: the same positions, one
    NAV_WAYPOINT holding HT per covering waypoint of plan.json; plan.json names the dropped sorties replanned."""
    res = replan_folder(folder, Dropped(vehicle="drone-02", sorties=("drone-02-s3",)), VEHICLES, not_before_s=0.0)
    assert res.new
    missions = {m.name: m for m in load_missions(folder)}
    fleet = dict(vehicles(list(missions.values())))
    doc = json.loads((folder / "plan.json").read_text())
    for n in res.new:
        m = missions[n.name]
        assert m.vehicle_name == n.vehicle and fleet[n.vehicle][-1].name == n.name and m.energy_pct is not None
        wp = mavwp.MAVWPLoader()
        assert wp.load(str(folder / f"{n.name}.waypoints")) == len(m.items) + 1
        pts = [(wp.wp(k).x, wp.wp(k).y) for k in range(1, wp.count()) if wp.wp(k).command == 16]
        (entry,) = [d for d in doc["drones"] if d["name"] == n.name]
        assert np.allclose(pts, [(w["lat_deg"], w["lon_deg"]) for w in entry["waypoints"]], atol=1e-7)
        holds = [wp.wp(k).param1 for k in range(1, wp.count()) if wp.wp(k).command == 16]
        assert holds == [w["hover_s"] + w["wait_s"] for w in entry["waypoints"]]
    marks = replanned_sorties(doc)
    assert list(marks) == ["drone-02-s3"] and marks["drone-02-s3"].complete


def test_insert_route_keeps_a_sortie_clear_of_fixed_ones(folder: Path) -> None:
    """A sortie flying drone-01-s1's very waypoints as drone 3 (from a pad 40 m off) at drone-01-s1's take-off
    conflicts with it; insert_route gives it a take-off time, waits or a layer with which it conflicts with
    no fixed sortie (the scheduler's buffer and timing window included), no earlier than asked."""
    rb = rebuild(folder)
    p = rb.ctx.params
    fixed_route = next(r for r in rb.plan.drones if r.drone == 1 and r.sortie == 1)
    pad = fixed_route.launch
    off = BasePoint(name="x pad", x_m=pad.x_m, y_m=pad.y_m + 40.0, lat_deg=pad.lat_deg, lon_deg=pad.lon_deg)
    cand = replace(fixed_route, drone=3, sortie=4, sorties=4, start_pad=off, end_pad=off)
    fixed = [placed_of(fixed_route, p)]
    plain = sample(route_timeline(cand, p), 3, DT_S)
    at = round(fixed_route.takeoff_s / DT_S)
    kw = {"horizontal_m": p.separation_m, "vertical_m": p.vertical_separation_m}
    assert conflicts_with(plain, at, fixed, **kw) is not None  # the case is a real conflict
    got = insert_route(cand, p, fixed, fixed_route.takeoff_s)
    assert got.takeoff_s >= fixed_route.takeoff_s
    track = sample(route_timeline(got, p), 3, DT_S)
    assert conflicts_with(track, round(got.takeoff_s / DT_S), fixed, **kw) is None
    assert got.metrics.energy_pct <= p.usable_pct + 1e-9


def test_a_resumed_fly_accepts_the_extended_plan(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """campaign.json names its plan.json by digest: when a replan extended plan.json and fly ended before it
    recorded the new digest, the record still opens (plan.json's last replanned record names the digest it
    extended) and a rerun's dry run has the new sorties left and drone-02-s3 replanned, not left; once the new
    digest is recorded, a plan.json edited any other way is refused again."""
    state = CampaignState.open(folder)
    state.begin_run()
    res = replan_folder(folder, Dropped(vehicle="drone-02", sorties=("drone-02-s3",)), VEHICLES, not_before_s=0.0)
    again = CampaignState.open(folder)
    assert again.runs
    capsys.readouterr()
    assert main(["fly", str(folder), "--dry-run"]) == 0
    rows = {ln.split()[0]: ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("drone-0")}
    assert "replanned: drone-02-s3" in rows["drone-02"] and "drone-02-s3 at" not in rows["drone-02"]
    for n in res.new:
        assert f"{n.name} at t={n.takeoff_s:g} s" in rows[n.vehicle]
    again.save()  # as fly does: the new digest
    doc = json.loads((folder / "plan.json").read_text())
    doc["notes"] = {"edited": True}
    (folder / "plan.json").write_text(json.dumps(doc))
    with pytest.raises(MissionFileError, match=r"another plan\.json"):
        CampaignState.open(folder)


def test_no_vehicle_left_moves_nothing(folder: Path) -> None:
    """With no other vehicle left the cells are reported not flown and the folder is not touched."""
    text = (folder / "plan.json").read_text()
    res = replan_folder(folder, Dropped(vehicle="drone-02", sorties=("drone-02-s3",)), ["drone-02"], not_before_s=0)
    assert not res.new and res.uncovered == res.moved and res.moved
    assert "no vehicle left" in res.lines[0] and (folder / "plan.json").read_text() == text


def test_replan_refuses_a_folder_without_a_campaign(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """fly --replan on a hand-built folder (plan.json without campaign, grid or area) exits 2 with one line
    naming plan.json and no traceback, before connecting to anything; without --replan it goes on (dry run)."""
    folder = write_mission_folder(tmp_path / "m", [drone_mission("drone-01", 51.788, 4.26)], MavAutopilot.PX4)
    assert main(["fly", str(folder), "--replan", "--dry-run"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "plan.json: no campaign" in err[0] and "Traceback" not in err[0], err
    assert main(["fly", str(folder), "--dry-run"]) == 0
    with pytest.raises(ReplanError, match="no campaign"):
        rebuild(folder)


def test_a_new_pad_where_no_other_vehicle_has_one(folder: Path) -> None:
    """drone-03 (pads at E and S) drops out before its sortie 2: the east cells are out of reach, on 15 % usable,
    from drone-01's and drone-02's own pads (W, N, S), so a new sortie lands at E on a new pad, at least the pad
    spacing (separation + 5 m) from every other pad of the plan; every cell left is on a new sortie and the
    folder passes `check` (fence, separation on the ground and in the air)."""
    before = json.loads((folder / "plan.json").read_text())
    res = replan_folder(folder, Dropped(vehicle="drone-03", sorties=("drone-03-s2", "drone-03-s3")), VEHICLES,
                        not_before_s=320.0)  # fmt: skip
    assert not res.uncovered and sorted(c for n in res.new for c in n.cells) == sorted(res.moved)
    after = json.loads((folder / "plan.json").read_text())
    old_pads = {(round(d["pads"][k]["x_m"], 3), round(d["pads"][k]["y_m"], 3), d["vehicle"])
                for d in before["drones"] for k in ("takeoff", "land")}  # fmt: skip
    new = [d for d in after["drones"] if d["name"] in {n.name for n in res.new}]
    fresh = [d["pads"]["land"] for d in new if (round(d["pads"]["land"]["x_m"], 3), round(d["pads"]["land"]["y_m"], 3),
                                                 d["vehicle"]) not in old_pads]  # fmt: skip
    assert fresh and all(d["end_base"] == "E" for d in new if d["pads"]["land"] in fresh)
    spacing = after["params"]["separation_m"] + 5.0
    for pad in fresh:
        others = [(x, y) for x, y, _ in old_pads if (x, y) != (round(pad["x_m"], 3), round(pad["y_m"], 3))]
        assert min(np.hypot(pad["x_m"] - x, pad["y_m"] - y) for x, y in others) >= spacing - 1e-3
    rep = check_folder(folder)
    assert rep.ok, rep.failures


def test_routes_and_preview_show_the_campaign_as_replanned(folder: Path, tmp_path: Path) -> None:
    """After a replan routes.geojson has one route per sortie of the extended plan.json (the new ones marked
    `replanned: new` with the sorties they take cells from, along plan.json's waypoints; drone-02's marked
    `dropped` with the waypoints it reached) and every moved cell owned by the vehicle that now flies it;
    preview.png is redrawn from the extended plan.json (not the picture as planned) and tints the moved cells
    in the new vehicle's colour."""
    before_png = (folder / "preview.png").read_bytes()
    res = replan_folder(folder, Dropped(vehicle="drone-02", sorties=("drone-02-s2", "drone-02-s3"), reached=2,
                                        at_s=200.0), VEHICLES, not_before_s=300.0)  # fmt: skip
    assert res.new
    doc = json.loads((folder / "plan.json").read_text())
    gj = json.loads((folder / "routes.geojson").read_text())
    routes = {f["properties"]["name"]: f for f in gj["features"] if f["properties"]["role"] == "route"}
    assert sorted(routes) == sorted(d["name"] for d in doc["drones"]) and gj["uavmission"]["replanned"] == 1
    entries = {d["name"]: d for d in doc["drones"]}
    for n in res.new:
        props = routes[n.name]["properties"]
        assert props["replanned"] == "new" and props["moved_from"] == list(n.moved_from)
        line = routes[n.name]["geometry"]["coordinates"][1:-1]
        assert np.allclose(line, [(w["lon_deg"], w["lat_deg"]) for w in entries[n.name]["waypoints"]], atol=1e-8)
    assert routes["drone-02-s2"]["properties"]["flown_waypoints"] == 2
    assert routes["drone-02-s3"]["properties"] == {**routes["drone-02-s3"]["properties"], "replanned": "dropped",
                                                   "flown_waypoints": 0}  # fmt: skip
    assert "replanned" not in routes["drone-01-s1"]["properties"]
    owner = {tuple(f["properties"]["cell"]): f["properties"]["drone"] for f in gj["features"]
             if f["properties"]["role"] == "cell"}  # fmt: skip
    for n in res.new:
        assert all(owner[c] == int(n.vehicle[-2:]) for c in n.cells)
    png = (folder / "preview.png").read_bytes()
    assert png != before_png
    render_preview(doc, tmp_path / "again.png")
    assert (tmp_path / "again.png").read_bytes() == png
    img = cell_image(doc)
    for n in res.new:
        i, j = n.cells[0]
        assert np.allclose(img[j, i], _tint(drone_colour(int(n.vehicle[-2:]))))


def test_cells_no_vehicle_could_take_are_marked_not_flown() -> None:
    """A replanned record with cells no vehicle left could fly: routes.geojson gives those cells the state
    `not_flown` and no drone, the dropped sorties `replanned: dropped`; other features are unchanged."""
    doc = {"type": "FeatureCollection", "uavmission": {"algorithm": "ours"}, "features": [
        {"type": "Feature", "properties": {"role": "route", "name": "drone-02-s2"}, "geometry": None},
        {"type": "Feature", "properties": {"role": "cell", "cell": [3, 4], "state": "covered", "drone": 2},
         "geometry": None},
        {"type": "Feature", "properties": {"role": "cell", "cell": [3, 5], "state": "covered", "drone": 2},
         "geometry": None},
    ]}  # fmt: skip
    rec = {"sorties": [{"name": "drone-02-s2", "reached_waypoints": 1, "cells": [[3, 4]]}], "new": [],
           "uncovered": [[3, 4]]}  # fmt: skip
    out = with_replans(doc, [rec])
    props = [f["properties"] for f in out["features"]]
    assert props[0] == {"role": "route", "name": "drone-02-s2", "replanned": "dropped", "flown_waypoints": 1}
    assert props[1]["state"] == "not_flown" and props[1]["drone"] is None
    assert props[2] == doc["features"][2]["properties"] and out["uavmission"]["replanned"] == 1
    assert with_replans(doc, []) is doc
