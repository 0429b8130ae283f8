"""`uavmission fly` and `upload --sortie` on a campaign folder (3 drones x 3 sorties), against emulated autopilots
over real UDP: every cell hovered over, batteries swapped and never below the reserve, a vehicle that falls
silent fails alone, an interrupted campaign resumes; plus the campaign record and the emulator's fleet layout."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from conftest import CAMPAIGN_ARGS
from conftest_dispatch import FleetThread, free_ports
from uavmission.cli import main
from uavmission.dispatch import load_missions, vehicles
from uavmission.dispatch.campaign_state import CAMPAIGN, CampaignState
from uavmission.errors import MissionFileError
from uavmission.sim import FleetSettings, TrackPoint, load_manifest, read_track, specs_from_manifest
from uavmission.sim.model import distance_m

SPEEDUP = 40.0
SIM_SWAP_S = 20.0  # the emulated crew swaps a battery in 20 s; the plan allows 60 s per turnaround


@pytest.fixture
def planned(campaign_planned: Path) -> Path:
    return campaign_planned


@pytest.fixture
def folder(campaign_folder: Path) -> Path:
    return campaign_folder


def _fleet(folder: Path, **settings: Any) -> tuple[str, FleetThread]:
    doc = load_manifest(folder)
    ports = free_ports(len(doc["campaign"]["by_vehicle"]))
    kw: dict[str, Any] = {"base_port": ports[0], "boot_s": 0.5, "swap_s": SIM_SWAP_S} | settings
    specs = specs_from_manifest(doc, FleetSettings(**kw), folder)
    return f"{ports[0]}-{ports[-1]}", FleetThread(specs, speedup=SPEEDUP, tracks_dir=folder / "tracks")


def _flights(track: list[TrackPoint]) -> list[list[TrackPoint]]:
    """A vehicle's track cut into its flights (each starts with the point on the ground)."""
    out: list[list[TrackPoint]] = []
    for p in track:
        if p.phase == "ground" or not out:
            out.append([])
        out[-1].append(p)
    return out


def _fly(folder: Path, span: str, *extra: str) -> list[str]:
    return ["fly", str(folder), "--ports", span, "--speedup", str(SPEEDUP), "--plain", *extra]


def test_sim_runs_one_vehicle_per_drone_at_its_first_pad(planned: Path) -> None:
    """A campaign plan.json (9 sorties) gives 3 emulated vehicles, each at its first sortie's pad, told how many
    flights to fly and to swap batteries after plan.json's swap_s (60 s) to the plan's full battery (35 %)."""
    doc = load_manifest(planned)
    specs = specs_from_manifest(doc, FleetSettings(), planned)
    assert [s.name for s in specs] == ["drone-01", "drone-02", "drone-03"]
    firsts = {d["vehicle"]: d for d in doc["drones"] if d["sortie"] == 1}
    for s in specs:
        pad = firsts[s.name]["pads"]["takeoff"]
        assert (s.home_lat_deg, s.home_lon_deg) == (pad["lat_deg"], pad["lon_deg"])
        assert s.missions == 3 and s.swap_s == 60.0 and s.swap_battery_pct == 35.0
    assert [s.port for s in specs] == [14540, 14541, 14542]


def test_missions_group_by_vehicle_and_refuse_a_gap(folder: Path) -> None:
    """load_missions keeps plan.json's 9 entries; vehicles() groups them 3 x 3 in order; a sortie numbered 2 of a
    vehicle without a sortie 1 is refused naming the vehicle."""
    fleet = vehicles(load_missions(folder))
    assert [(n, [m.sortie for m in ms]) for n, ms in fleet] == [(f"drone-0{k}", [1, 2, 3]) for k in (1, 2, 3)]
    assert fleet[0][1][1].name == "drone-01-s2" and fleet[0][1][1].sortie_label == "sortie 2/3"
    doc = json.loads((folder / "plan.json").read_text())
    doc["drones"] = [d for d in doc["drones"] if d["name"] != "drone-02-s1"]
    (folder / "plan.json").write_text(json.dumps(doc))
    with pytest.raises(MissionFileError, match=r"vehicle drone-02: expected sorties 1\.\.2"):
        vehicles(load_missions(folder))


def test_campaign_record_belongs_to_its_plan(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """campaign.json names its plan.json by digest: after a re-plan with other parameters fly refuses the old
    record (exit 2, --restart named) -- but the re-plan itself counts campaign.json as its own: no --force needed,
    and it is removed with the old plan."""
    state = CampaignState.open(folder)
    state.begin_run()
    assert (folder / CAMPAIGN).is_file()
    assert CampaignState.open(folder).runs[0]["result"] is None
    doc = json.loads((folder / "plan.json").read_text())
    doc["notes"] = {"edited": True}
    (folder / "plan.json").write_text(json.dumps(doc))
    assert main(["fly", str(folder), "--dry-run"]) == 2
    assert "records a campaign of another plan.json" in capsys.readouterr().err
    assert main(["fly", str(folder), "--dry-run", "--restart"]) == 0
    assert main(["plan", *CAMPAIGN_ARGS, "--out", str(folder)]) == 0
    assert not (folder / CAMPAIGN).exists()


def test_upload_sends_one_sortie_per_vehicle(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """upload sends sortie 1 of each vehicle and says how to fly the rest; --sortie 2 sends every vehicle its
    sortie 2 (matched by vehicle: drone-0k to the k-th port), take-off times counted from the earliest; a sortie
    no vehicle has is refused (exit 2)."""
    span, ft = _fleet(folder)
    missions = {m.name: m for m in load_missions(folder)}
    with ft:
        assert main(["upload", str(folder), "--ports", span]) == 0
        out = capsys.readouterr().out
        assert "drone-01: sortie 1 of 3; use `uavmission fly` for the campaign or `upload --sortie K`" in out
        assert "3/3 verified" in out
        for v in ft.fleet.vehicles:
            want = [it.lat_deg for it in missions[f"{v.spec.name}-s1"].items]
            assert [it.lat_deg for it in v.items] == pytest.approx(want, abs=1e-7)
        assert main(["upload", str(folder), "--ports", span, "--sortie", "2"]) == 0
        out = capsys.readouterr().out
        assert "3/3 verified" in out and "drone-02-s2" in out and "sortie 1 of 3" not in out
        base_s = min(m.takeoff_s for m in missions.values() if m.sortie == 2)
        assert f"sortie 2: take-off times counted from the earliest, t={base_s:g} s on the campaign clock" in out
        for v in ft.fleet.vehicles:
            want = [it.lat_deg for it in missions[f"{v.spec.name}-s2"].items]
            assert [it.lat_deg for it in v.items] == pytest.approx(want, abs=1e-7)
            assert v.uploads == 2 and not v.started
    assert main(["upload", str(folder), "--ports", span, "--sortie", "4", "--dry-run"]) == 2
    assert "no vehicle flies a sortie 4 (at most 3 sorties each)" in capsys.readouterr().err


@pytest.mark.slow
def test_fly_flies_every_sortie_and_hovers_over_every_cell(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """fly, 3 vehicles x 3 sorties with emulated swaps: exit 0, 9/9 flown; from the tracks: every covering waypoint
    of every sortie hovered over, each flight starting on a full battery (the swap), no battery ever below the
    20 % reserve, no sortie started before its planned take-off relative to the first (at most a tick early),
    no near miss; campaign.json has every sortie landed."""
    doc = load_manifest(folder)
    span, ft = _fleet(folder)
    t0 = time.monotonic()
    with ft:
        rc = main(_fly(folder, span))
        wall_s = time.monotonic() - t0
        out = capsys.readouterr().out
        assert rc == 0, out
        flights = {v.spec.name: v.flights for v in ft.fleet.vehicles}
        swaps = {v.spec.name: v.swaps for v in ft.fleet.vehicles}
    assert "9/9 sorties flown (9 in this run)" in out, out
    assert flights == {"drone-01": 3, "drone-02": 3, "drone-03": 3} and min(swaps.values()) >= 2
    reserve = doc["params"]["reserve_pct"]
    covered: set[tuple[int, int]] = set()
    by_vehicle = {v["name"]: v["sorties"] for v in doc["campaign"]["by_vehicle"]}
    sorties = {d["name"]: d for d in doc["drones"]}
    started_s: dict[str, float] = {}  # each sortie's take-off on the fleet's clock (one for all its vehicles)
    for vehicle, names in by_vehicle.items():
        track = read_track(folder / "tracks" / f"{vehicle}.csv")
        assert min(p.battery_pct for p in track) >= reserve
        cut = _flights(track)
        assert len(cut) == 3
        for flight, name in zip(cut, names, strict=True):
            assert flight[0].battery_pct == pytest.approx(doc["params"]["battery_pct"])
            holds = [p for p in flight if p.phase == "hold"]
            for w in (w for w in sorties[name]["waypoints"] if w["covers"]):
                assert any(distance_m(h.lat_deg, h.lon_deg, w["lat_deg"], w["lon_deg"]) < 0.5 for h in holds), name
                covered.add(tuple(w["cell"]))
            started_s[name] = flight[0].time_s
    assert len(covered) == doc["cells"]["free"]
    # The campaign clock's start on the fleet's clock: the least late first sortie (a first sortie late by a
    # loaded machine's second is 40 s at 40x; measured from its own vehicle's first flight, an on-time later
    # sortie looked that much early). No sortie starts before its takeoff_s on it (3 s: a tick or two at 40x).
    clock0_s = min(started_s[names[0]] - sorties[names[0]]["takeoff_s"] for names in by_vehicle.values())
    for name, t_s in started_s.items():
        assert t_s - clock0_s >= sorties[name]["takeoff_s"] - 3.0, (name, t_s - clock0_s, sorties[name]["takeoff_s"])
    state = json.loads((folder / CAMPAIGN).read_text())
    assert sorted(state["sorties"]) == sorted(sorties) and {r["status"] for r in state["sorties"].values()} == {
        "landed"
    }
    assert state["runs"][-1]["result"] == "done"
    misses = (folder / "tracks" / "near_misses.csv").read_text().splitlines()
    print(f"fly: 9 sorties in {wall_s:.1f} s wall at speedup {SPEEDUP:g}; late starts: "
          + ", ".join(ln.split("  ")[-1] for ln in out.splitlines() if " late:" in ln))  # fmt: skip
    assert len(misses) == 1, misses


@pytest.mark.slow
def test_a_silent_vehicle_fails_alone(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """drone-02 stops answering during its second sortie: after --lost-after-s it fails with its sorties 2
    (failed) and 3 (not flown) reported, exit 1; drone-01 and drone-03 fly all three sorties."""
    span, ft = _fleet(folder)
    done = threading.Event()

    def silence_in_second_flight() -> None:
        v = ft.fleet.vehicles[1]
        while not done.is_set():
            if v.flights >= 2 and v.model.flying:
                v.link.faults = replace(v.link.faults, silent=True)
                return
            time.sleep(0.05)

    with ft:
        killer = threading.Thread(target=silence_in_second_flight, daemon=True)
        killer.start()
        rc = main(_fly(folder, span, "--lost-after-s", "2"))
        done.set()
        flights = [v.flights for v in ft.fleet.vehicles]
    out, err = capsys.readouterr()
    assert rc == 1, out
    assert flights == [3, 2, 3]
    rows = {ln.split()[0]: ln for ln in out.splitlines() if ln.startswith("drone-0") and "-s" in ln.split()[0]}
    assert all(rows[f"drone-0{k}-s{s}"].split()[2] == "landed" for k in (1, 3) for s in (1, 2, 3)), out
    assert "failed" in rows["drone-02-s2"] and "link lost in flight" in rows["drone-02-s2"]
    assert "not flown" in rows["drone-02-s3"] and "drone-02 failed" in rows["drone-02-s3"]
    assert "7/9 sorties flown" in out and "not flown: drone-02-s2, drone-02-s3" in out
    errors = [ln for ln in err.splitlines() if "error:" in ln]
    port = int(span.split("-")[0]) + 1
    assert len(errors) == 1, err
    assert errors[0].startswith(f"uavmission fly: error: drone-02 at udpin://127.0.0.1:{port}: link lost in flight: ")


def _records(folder: Path) -> dict[str, Any]:
    try:
        got: dict[str, Any] = json.loads((folder / CAMPAIGN).read_text())["sorties"]
    except (OSError, ValueError):
        return {}
    return got


def _interrupted(folder: Path, span: str, sortie: int, *, twice: bool) -> tuple[int, str]:
    """`fly` in its own process, sent SIGINT (``twice``: and again at once) when a sortie ``sortie`` started."""
    env = os.environ | {"PYTHONPATH": str(Path(__file__).resolve().parent.parent / "src")}
    proc = subprocess.Popen([sys.executable, "-m", "uavmission", *_fly(folder, span)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)  # fmt: skip
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end and proc.poll() is None:
            if any(r["sortie"] == sortie and r["status"] == "started" for r in _records(folder).values()):
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        if twice:
            time.sleep(0.3)
            proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, out


@pytest.mark.slow
def test_an_interrupted_campaign_resumes(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """fly in its own process, interrupted (SIGINT) once a second sortie is in the air: it starts no new sortie,
    waits for that one to land and exits 130 saying how to resume. The rerun (resuming) is interrupted twice once a
    third sortie is in the air: it quits at once, that sortie recorded as started. A third run watches it land (or,
    landed already, counts it as flown) and flies the rest: 9/9 flown, each vehicle 3 missions, none twice."""
    span, ft = _fleet(folder)
    with ft:
        rc, out = _interrupted(folder, span, 2, twice=False)
        assert rc == 130, out
        assert "stopping: no new sortie will be started;" in out and "in the air fly their missions on" in out
        assert "run `uavmission fly` again to resume" in out
        recs = _records(folder)
        assert all(r["status"] == "landed" for r in recs.values()), recs  # the one in the air was seen landing
        flown_before = len(recs)
        assert 4 <= flown_before < 9
        rc, out = _interrupted(folder, span, 3, twice=True)
        assert rc == 130, out
        assert f"resuming: {flown_before} of 9 sorties flown before" in out and "quitting now" in out
        in_air = [n for n, r in _records(folder).items() if r["status"] == "started"]
        assert any(n.endswith("-s3") for n in in_air), out  # the third sortie that triggered it (others may fly too)
        capsys.readouterr()
        rc = main(_fly(folder, span))
        out = capsys.readouterr().out
        flights = [v.flights for v in ft.fleet.vehicles]
    assert rc == 0, out
    for name in in_air:  # each sortie left in the air is watched landing, or found landed
        watched = f"{name} was started by an earlier run and is in the air: watching it land" in out
        assert watched or f"{name} started by an earlier run, found on the ground: counted as flown" in out, out
    assert "9/9 sorties flown" in out
    assert flights == [3, 3, 3]
    runs = [r["result"] for r in json.loads((folder / CAMPAIGN).read_text())["runs"]]
    assert runs == ["interrupted", "interrupted", "done"]
    print(f"resume: {in_air[0]} {'watched landing' if watched else 'found landed'}")


def _silence_in_second_flight(ft: FleetThread, done: threading.Event, silenced_s: list[float]) -> None:
    """drone-02 stops answering once its second flight is under way (it flies on, unheard)."""
    v = ft.fleet.vehicles[1]
    while not done.is_set():
        if v.flights >= 2 and v.model.flying and v.model.time_s > 0:
            silenced_s.append(v.model.time_s)
            v.link.faults = replace(v.link.faults, silent=True)
            return
        time.sleep(0.05)


@pytest.mark.slow
def test_replan_moves_a_silent_vehicles_cells_onto_the_others(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """drone-02 stops answering during its second sortie; fly --replan moves the cells it had not reached and its
    third sortie onto new sorties of drone-01 / drone-03 and flies them: exit 0, drone-02-s2 and -s3 reported
    replanned, one output line per new sortie (cells, vehicle, take-off). From the tracks: every free cell is
    hovered over -- drone-02's holds counted only until it fell silent -- no battery below the reserve, and the
    emulator saw no near miss. The folder then passes `check` (coverage, energy, swaps, separation over the
    planned trajectories), plan.json lists the new sorties under `replanned`, and a rerun has nothing left."""
    doc = load_manifest(folder)
    span, ft = _fleet(folder)
    done, silenced_s = threading.Event(), []
    with ft:
        killer = threading.Thread(target=_silence_in_second_flight, args=(ft, done, silenced_s), daemon=True)
        killer.start()
        rc = main(_fly(folder, span, "--lost-after-s", "2", "--replan"))
        done.set()
        flights = {v.spec.name: v.flights for v in ft.fleet.vehicles}
    out, err = capsys.readouterr()
    assert rc == 0, out + err
    after = load_manifest(folder)
    (rec,) = after["replanned"]
    assert rec["vehicle"] == "drone-02" and [s["name"] for s in rec["sorties"]] == ["drone-02-s2", "drone-02-s3"]
    new = rec["new"]
    assert new and {n["vehicle"] for n in new} <= {"drone-01", "drone-03"}
    for n in new:  # one line per new sortie: which cells, which vehicle, when
        line = next(ln for ln in out.splitlines() if f"replan: {n['name']} ({n['vehicle']}," in ln)
        assert f"{len(n['cells'])} cells of" in line and f"take-off t={n['takeoff_s']:.1f} s" in line, line
    moved = {tuple(c) for s in rec["sorties"] for c in s["cells"]}
    assert moved == {tuple(c) for n in new for c in n["cells"]}
    assert flights["drone-02"] == 2 and sum(flights.values()) == 8 + len(new)
    rows = {ln.split()[0]: ln for ln in out.splitlines() if ln.startswith("drone-0") and "-s" in ln.split()[0]}
    assert "replanned" in rows["drone-02-s2"] and "replanned" in rows["drone-02-s3"]
    assert all(rows[n["name"]].split()[2] == "landed" for n in new), out
    reserve = doc["params"]["reserve_pct"]
    holds = []
    for v in ("drone-01", "drone-02", "drone-03"):
        track = read_track(folder / "tracks" / f"{v}.csv")
        assert min(p.battery_pct for p in track) >= reserve, v
        holds += [p for p in track if p.phase == "hold" and (v != "drone-02" or p.time_s <= silenced_s[0])]
    cells = {tuple(w["cell"]): w for d in doc["drones"] for w in d["waypoints"] if w["covers"]}
    unseen = [
        c for c, w in cells.items()
        if not any(distance_m(h.lat_deg, h.lon_deg, w["lat_deg"], w["lon_deg"]) < 0.5 for h in holds)
    ]  # fmt: skip
    assert len(cells) == doc["cells"]["free"] and not unseen, unseen
    assert len((folder / "tracks" / "near_misses.csv").read_text().splitlines()) == 1
    assert main(["check", str(folder)]) == 0, capsys.readouterr().out
    capsys.readouterr()
    assert main(_fly(folder, span, "--dry-run")) == 0
    out = capsys.readouterr().out
    assert "drone-02" in out and "replanned: drone-02-s2, drone-02-s3" in out
    assert all("left: all flown" in ln for ln in out.splitlines() if ln.startswith("drone-0")), out
    print(f"replan: {len(moved)} cells of drone-02 moved onto {', '.join(n['name'] for n in new)}")


@pytest.mark.slow
def test_replan_after_a_vehicle_lands_early(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """drone-03 lands where it took off after the first waypoint of its second sortie (the emulator's land_early
    fault: a failsafe; MISSION_CURRENT stays at the next item): fly --replan reports it landed early, moves the
    cells of drone-03-s2 after that waypoint and all of drone-03-s3 onto new sorties of drone-01 / drone-02 and
    flies them: exit 0, every free cell hovered over (from all the tracks), no battery below the reserve. At twice
    the speed-up of the others (no timing or near miss asserted here: the silent-vehicle test does that)."""
    doc = load_manifest(folder)
    ports = free_ports(3)
    settings = FleetSettings(base_port=ports[0], boot_s=0.5, swap_s=SIM_SWAP_S)
    specs = specs_from_manifest(doc, settings, folder)
    specs[2] = replace(specs[2], land_early=(2, 1))
    ft = FleetThread(specs, speedup=2 * SPEEDUP, tracks_dir=folder / "tracks")
    with ft:
        span = f"{ports[0]}-{ports[-1]}"
        rc = main(["fly", str(folder), "--ports", span, "--speedup", str(2 * SPEEDUP), "--plain", "--replan"])
        flights = {v.spec.name: v.flights for v in ft.fleet.vehicles}
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "drone-03  failed: landed early: the mission was at item" in out, out
    (rec,) = load_manifest(folder)["replanned"]
    assert rec["vehicle"] == "drone-03" and rec["sorties"][0] == {
        "name": "drone-03-s2", "reached_waypoints": 1, "cells": [list(c) for c in _cells_of(doc, "drone-03-s2")[1:]],
    }  # fmt: skip
    assert {n["vehicle"] for n in rec["new"]} <= {"drone-01", "drone-02"} and flights["drone-03"] == 2
    holds = [p for v in flights for p in read_track(folder / "tracks" / f"{v}.csv") if p.phase == "hold"]
    cells = {tuple(w["cell"]): w for d in doc["drones"] for w in d["waypoints"] if w["covers"]}
    unseen = [
        c for c, w in cells.items()
        if not any(distance_m(h.lat_deg, h.lon_deg, w["lat_deg"], w["lon_deg"]) < 0.5 for h in holds)
    ]  # fmt: skip
    assert not unseen, unseen
    reserve = doc["params"]["reserve_pct"]
    assert all(min(p.battery_pct for p in read_track(folder / "tracks" / f"{v}.csv")) >= reserve for v in flights)


def _cells_of(doc: dict[str, Any], name: str) -> list[tuple[int, int]]:
    (d,) = [d for d in doc["drones"] if d["name"] == name]
    return [tuple(w["cell"]) for w in d["waypoints"] if w["covers"]]
