"""Real ArduCopter SITL: plan the example field and Pennovation on SITL's battery drain, fly every drone
with ``sitl/fly.py`` and check from the recorded tracks that every covering waypoint was hovered over
within 1 m, no track point lies in a no-fly zone, every vehicle landed within 1 m of its NAV_LAND
point, no battery went below the reserve and the plan's separation held. Planned vs flown time per
drone is printed (the ±5 % target is information, not an assertion).

Needs ``ARDUCOPTER`` (the arducopter SITL binary, ``build/sitl/bin/arducopter``) and a defaults
file (``ARDUPILOT_DEFAULTS``, by default ``../shared/sitl/ardupilot/copter.parm`` beside the
repository); skipped with the reason when either is absent. ``python -m pytest -m sitl -s`` runs
only these and shows the tables. Both cases take about two minutes of wall time on 2 cores at
speed-up 10 (8 + 6 instances, about 25-35 s of flight each).

With ``PX4_SITL`` (a ``px4_sitl_default`` build folder) two more fly on PX4 SIH: the README's
launch / upload / watch flow, and the example field through ``sitl/fly.py --firmware px4`` with the
same checks but the battery (see fly.py for PX4's slow pass instead of a hover at a 1 s hold).
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from conftest import EXAMPLE_FIELD, PENNOVATION_FIELD

ROOT = Path(__file__).resolve().parent.parent
FLY = ROOT / "sitl" / "fly.py"
DEFAULT_DEFAULTS = ROOT.parent / "shared" / "sitl" / "ardupilot" / "copter.parm"
SPEEDUP = 10.0
# ArduCopter SITL's quadrotor (copter.parm, BATT_CAPACITY 3300 mAh) drains 0.230-0.237 % of its battery per
# second, flying or hovering (24 sorties of 154-620 s measured on 2026-12-18, 4.7.0-dev). Planned on the
# highest: a campaign's sorties fill their batteries to the reserve (only the legs to the pads left over), so
# on the mean drain a sortie draining at the top of the range would land up to 0.7 points into the reserve
SITL_DRAIN_PCT_S = 0.237

pytestmark = pytest.mark.sitl


def _sitl_inputs() -> tuple[str, Path]:
    binary = os.environ.get("ARDUCOPTER")
    if not binary:
        pytest.skip("real SITL: ARDUCOPTER is not set (path to an ArduCopter SITL binary, build/sitl/bin/arducopter)")
    defaults = Path(os.environ.get("ARDUPILOT_DEFAULTS") or DEFAULT_DEFAULTS)
    if not defaults.is_file():
        pytest.skip(f"real SITL: no defaults file {defaults} (set ARDUPILOT_DEFAULTS to ArduPilot's copter.parm)")
    return binary, defaults


def _fly_module() -> ModuleType:
    name = "uavmission_sitl_fly"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, FLY)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


# every case is planned on the drain of the vehicle it flies, so the battery plan.json prints is checked too
# (on the defaults, made for a larger battery, SITL's 3.3 Ah quadrotor used twice what the plan said)
DRAIN = ["--flight-drain", str(SITL_DRAIN_PCT_S), "--hover-drain", str(SITL_DRAIN_PCT_S)]
CASES = [
    pytest.param(EXAMPLE_FIELD, ["--drones", "8", *DRAIN], id="example-8"),
    pytest.param(PENNOVATION_FIELD, ["--drones", "6", "--radius", "10", *DRAIN], id="pennovation-6"),
]


@pytest.mark.parametrize(("field", "options"), CASES)
def test_fly_on_real_arducopter(
    field: Path, options: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _fly_and_check(field, options, tmp_path, capsys)


def test_transit_layers_on_real_arducopter(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Pennovation, 5 drones from its one base (R = 25 m): some drones fly their commute on a transit layer.
    On real ArduCopter they pass the checks above, each layered drone reaches its layer (within 1 m) and is
    at the survey altitude (within 1 m) while it hovers over its cells."""
    folder, _ = _fly_and_check(PENNOVATION_FIELD, ["--drones", "5", *DRAIN], tmp_path, capsys)
    doc = json.loads((folder / "plan.json").read_text(encoding="utf-8"))
    layered = [d for d in doc["drones"] if d["takeoff_alt_m"] > doc["params"]["altitude_m"]]
    assert layered, "the case exercises transit layers"
    survey_m = doc["params"]["altitude_m"]
    for d in layered:
        lines = (tmp_path / "flown" / "tracks" / f"{d['name']}.csv").read_text(encoding="utf-8").splitlines()
        head = lines[0].split(",")
        rows = [dict(zip(head, (float(v) for v in line.split(",")), strict=True)) for line in lines[1:]]
        assert max(r["rel_alt_m"] for r in rows) == pytest.approx(d["takeoff_alt_m"], abs=1.0), d["name"]
        for w in (w for w in d["waypoints"] if w["covers"]):
            east = 111_320.0 * math.cos(math.radians(w["lat_deg"]))
            hovering = [r for r in rows if math.hypot((r["lon_deg"] - w["lon_deg"]) * east,
                                                      (r["lat_deg"] - w["lat_deg"]) * 111_320.0) < 1.0
                        and math.hypot(r["vx_m_s"], r["vy_m_s"]) < 0.5]  # fmt: skip
            assert hovering and all(abs(r["rel_alt_m"] - survey_m) < 1.0 for r in hovering), (d["name"], w)


def test_campaign_on_real_arducopter(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The example field with 2 drones on SITL's own battery drain (SITL_DRAIN_PCT_S, measured): 4 sorties each.
    ``uavmission fly`` flies the campaign on real ArduCopter, the recorder playing the crew (a battery reset to
    100 % after each landing): every sortie passes the checks above, uses within 3 points of the battery
    plan.json gives it and never goes below the reserve, each later sortie takes off within 5 plan seconds of
    its planned time, and each later take-off needed the switch out of AUTO (ArduCopter stays in AUTO after
    landing)."""
    folder, flight = _fly_and_check(EXAMPLE_FIELD, ["--drones", "2", *DRAIN], tmp_path, capsys)
    doc = json.loads((folder / "plan.json").read_text(encoding="utf-8"))
    assert doc["campaign"]["sorties"] > doc["campaign"]["vehicles"], "the case is a campaign"
    log = (tmp_path / "run" / "fly.log").read_text(encoding="utf-8")
    assert log.count("mode AUTO refuses arming: switched to GUIDED") == doc["campaign"]["swaps"], log
    assert len(flight.drones) == doc["campaign"]["sorties"]
    assert flight.check("battery").ok, flight.check("battery").detail
    for r in flight.drones:
        assert r.observed_takeoff_s is not None and abs(r.observed_takeoff_s - r.takeoff_s) <= 5.0, r
        assert r.battery_used_pct is not None and r.planned_pct is not None, r
        assert abs(r.battery_used_pct - r.planned_pct) <= 3.0, r


def test_replan_on_real_arducopter(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The campaign above with drone-02's instance killed at t = 600 s (in its second sortie) and
    ``fly --replan``: the other vehicle flies the cells left on new sorties, so every cell of plan.json is
    hovered over by some vehicle, no sortie goes below the reserve or lands off its pad, the separation
    holds, and the folder still passes ``uavmission check``. About 5 minutes of wall time."""
    binary, defaults = _sitl_inputs()
    folder = _plan(tmp_path, str(EXAMPLE_FIELD), "--drones", "2", *DRAIN, "--firmware", "ardupilot")
    fly = _fly_module()
    lines: list[str] = []
    flight = fly.fly(folder, binary=binary, defaults=defaults, speedup=SPEEDUP, out=tmp_path / "flown",
                     run_dir=tmp_path / "run", say=lines.append, drop=("drone-02", 600.0), replan=True)  # fmt: skip
    report = fly.format_report(flight)
    with capsys.disabled():
        print(f"\n-- example --drones 2, drone-02 dropped at 600 s, fly --replan, ArduCopter SITL\n{report}")
    log = "\n".join(lines)
    assert flight.upload_code == 0, f"fly failed:\n{log}"
    for name in ("flown", "cells", "no-fly", "landing", "battery", "separation"):
        c = flight.check(name)
        assert c.ok, f"{name}: {c.detail}\n{report}\n{log}"
    doc = json.loads((folder / "plan.json").read_text(encoding="utf-8"))
    assert doc["replanned"] and doc["replanned"][0]["vehicle"] == "drone-02", doc.get("replanned")
    check = subprocess.run([sys.executable, "-m", "uavmission", "check", str(folder)], capture_output=True, text=True,
                           check=False)  # fmt: skip
    assert check.returncode == 0, check.stdout + check.stderr


def _plan(tmp_path: Path, *args: str) -> Path:
    """``uavmission plan ARGS --out TMP/mission`` as a user runs it (it must succeed); the folder."""
    folder = tmp_path / "mission"
    plan = subprocess.run([sys.executable, "-m", "uavmission", "plan", *args, "--out", str(folder)],
                          capture_output=True, text=True, check=False)  # fmt: skip
    assert plan.returncode == 0, plan.stdout + plan.stderr
    return folder


def _fly_and_check(
    field: Path, options: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str], firmware: str = "ardupilot"
) -> tuple[Path, Any]:
    """Plan ``field`` for ``firmware``, fly it on real SITL (ArduCopter at speed-up 10, PX4 SIH at 4), print the
    table, assert every check passed (on PX4 there is none of the battery: SIH's is not the vehicle's)."""
    if firmware == "px4":
        where: dict[str, Any] = {"firmware": "px4", "build": _px4_build()}
        speedup, kind, checks = 4.0, "PX4 SIH", ("flown", "coverage", "no-fly", "landing", "separation")
    else:
        binary, defaults = _sitl_inputs()
        where = {"binary": binary, "defaults": defaults}
        speedup, kind = SPEEDUP, "ArduCopter SITL"
        checks = ("flown", "coverage", "no-fly", "landing", "battery", "separation")
    folder = _plan(tmp_path, str(field), *options, "--firmware", firmware)
    fly = _fly_module()
    lines: list[str] = []
    t0 = time.monotonic()
    flight = fly.fly(folder, **where, speedup=speedup, out=tmp_path / "flown", run_dir=tmp_path / "run",
                     say=lines.append)  # fmt: skip
    wall = time.monotonic() - t0
    report = fly.format_report(flight)
    with capsys.disabled():
        print(f"\n-- {field.parent.name} {' '.join(options)}, {kind} at speedup {speedup:g}, "
              f"{wall:.1f} s wall (armable after {flight.ready_wall_s or 0:.1f} s)")  # fmt: skip
        print(report)
    log = "\n".join(lines)
    assert flight.upload_code == 0, f"upload failed:\n{log}"
    for name in checks:
        c = flight.check(name)
        assert c.ok, f"{name}: {c.detail}\n{report}\n{log}"
    if firmware == "px4":
        assert all(c.name != "battery" for c in flight.checks), "SIH's battery is not the vehicle's: not checked"
    assert all(r.rate_hz is not None and r.rate_hz >= 5.0 for r in flight.drones), report
    assert all((tmp_path / "flown" / "tracks" / f"{r.name}.csv").is_file() for r in flight.drones)
    return folder, flight


def _px4_build() -> Path:
    build = os.environ.get("PX4_SITL")
    if not build:
        pytest.skip("real SITL: PX4_SITL is not set (a PX4 build folder with bin/px4 and etc/, px4_sitl_default)")
    path = Path(build)
    if not (path / "bin" / "px4").is_file() or not (path / "etc").is_dir():
        pytest.skip(f"real SITL: {path} has no bin/px4 and etc/ (set PX4_SITL to a px4_sitl_default build folder)")
    return path


def test_fly_example_on_real_px4_sih(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The example field planned for 4 drones on the default (px4) model and flown by ``sitl/fly.py`` on four
    PX4 SIH instances: every vehicle flew and disarmed, every covering waypoint was passed within 1.5 m slower
    than 2 m/s (PX4 1.15 does not come to rest at a 1 s hold), no track point in a no-fly zone, every landing
    within 2.5 m of its NAV_LAND point (SIH lands on its position estimate), the separation held. Planned vs
    flown is printed. About 2 minutes."""
    _fly_and_check(EXAMPLE_FIELD, ["--drones", "4"], tmp_path, capsys, firmware="px4")


def test_fly_on_real_px4_sih(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Real PX4 SIH: the README's flow (launch --wait-ready, upload --start, watch --until-done) flies two drones
    to the end, and each lands within 1.5 m of its landing pad (positions as watch reports them)."""
    build = _px4_build()
    folder = tmp_path / "mission"
    speedup = "4"
    run = [sys.executable, "-m", "uavmission"]
    argv = [*run, "plan", "--rect", "200x100", "--origin", "51.78,4.26", "--drones", "2", "--firmware", "px4"]
    plan = subprocess.run([*argv, "--out", str(folder)], capture_output=True, text=True, check=False)
    assert plan.returncode == 0, plan.stdout + plan.stderr
    launcher = subprocess.Popen(
        [sys.executable, str(ROOT / "sitl" / "launch.py"), "px4", str(folder), "--build", str(build), "--speedup",
         speedup, "--wait-ready", "--run-dir", str(tmp_path / "run")],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        assert launcher.stdout is not None
        seen = []
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:
            line = launcher.stdout.readline()
            seen.append(line)
            if line.startswith("ready") or not line:
                break
        assert seen and seen[-1].startswith("ready"), "".join(seen)
        up = subprocess.run([*run, "upload", str(folder), "--ports", "14540-14541", "--start", "--speedup", speedup],
                            capture_output=True, text=True, check=False, timeout=180)  # fmt: skip
        assert up.returncode == 0 and "2 started" in up.stdout, up.stdout + up.stderr
        watch = subprocess.run([*run, "watch", str(folder), "--ports", "14540-14541", "--until-done", "--plain"],
                               capture_output=True, text=True, check=False, timeout=300)  # fmt: skip
        with capsys.disabled():
            print("\n-- PX4 SIH, 2 drones:\n" + "\n".join(watch.stdout.splitlines()[-3:]))
        assert watch.returncode == 0 and "2 done" in watch.stdout, watch.stdout + watch.stderr
    finally:
        launcher.terminate()
        launcher.communicate(timeout=30)  # drains and closes its pipe
    doc = json.loads((folder / "plan.json").read_text())
    last = {ln.split()[0]: ln.split()[4] for ln in watch.stdout.splitlines()[-2:]}
    for d in doc["drones"]:
        lat, lon = (float(v) for v in last[d["name"]].split(","))
        pad = d["pads"]["land"]
        north = (lat - pad["lat_deg"]) * 111_320.0
        east = (lon - pad["lon_deg"]) * 111_320.0 * math.cos(math.radians(lat))
        assert math.hypot(north, east) < 1.5, (d["name"], last[d["name"]], pad)
