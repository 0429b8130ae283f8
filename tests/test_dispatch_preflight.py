"""Pre-flight checks and the staggered start of `upload --start`, against emulated vehicles over real UDP."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest

from conftest_dispatch import FleetThread, drone_mission, free_ports, write_mission_folder
from uavmission.cli import main
from uavmission.mission import MavAutopilot
from uavmission.sim import FleetSettings, load_manifest, specs_from_manifest

pytestmark = pytest.mark.slow
LAT, LON = 51.788, 4.26
NAMES = [f"drone-{k:02d}" for k in range(1, 6)]


def _folder(tmp_path: Path, firmware: MavAutopilot = MavAutopilot.PX4, n: int = 5, **keys: dict[str, object]) -> Path:
    missions = [drone_mission(name, LAT + k * 3e-4, LON) for k, name in enumerate(NAMES[:n])]
    energy = {name: {"energy_pct": 20.0} | keys.get(name.replace("-", "_"), {}) for name in NAMES[:n]}
    return write_mission_folder(tmp_path / "m", missions, firmware, drone_keys=energy, params={"reserve_pct": 10.0})


def _fleet(folder: Path, settings: FleetSettings, speedup: float = 20.0) -> tuple[str, FleetThread]:
    doc = load_manifest(folder)
    ports = free_ports(len(doc["drones"]))
    specs = specs_from_manifest(doc, FleetSettings(**(vars(settings) | {"base_port": ports[0]})), folder)
    return f"{ports[0]}-{ports[-1]}", FleetThread(specs, speedup=speedup)


def test_preflight_refuses_unfit_vehicles_and_starts_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Off its pad, armed, in the air, low battery: each vehicle's line names its check, exit 1, nothing started,
    the healthy vehicle untouched (verified, not armed). Before: all five were started."""
    folder = _folder(tmp_path)
    settings = FleetSettings(boot_s=0.5, offsets_m={1: 50.0}, armed={2}, airborne_m={3: 20.0},
                             batteries_pct={4: 25.0})  # fmt: skip
    span, ft = _fleet(folder, settings)
    with ft:
        rc = main(["upload", str(folder), "--ports", span, "--start", "--timeout-s", "5"])
        vs = ft.fleet.vehicles
        assert not any(v.started for v in vs)
        assert not vs[0].state.armed and vs[2].state.armed  # nobody disarmed what it did not arm
    out, err = capsys.readouterr()
    assert rc == 1
    assert (
        "5/5 verified" in out and "nothing started (pre-flight failed: drone-02, drone-03, drone-04, drone-05)" in out
    )
    errors = err.strip().splitlines()
    assert len(errors) == 4, err
    assert "drone-02" in errors[0] and re.search(r"pre-flight: (49\.9|50\.0) m from its take-off pad", errors[0])
    assert "(--max-start-offset 10 m)" in errors[0]
    assert "drone-03" in errors[1] and "pre-flight: armed" in errors[1]
    assert (
        "drone-04" in errors[2] and "pre-flight: armed" in errors[2] and "in the air (landed state IN_AIR)" in errors[2]
    )
    assert "drone-05" in errors[3] and "battery 25 % < 30 % needed (mission 20 % + reserve 10 %)" in errors[3]
    assert "drone-01" not in err


def test_max_start_offset_and_skip_preflight(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A vehicle 50 m off passes with --max-start-offset 60; --skip-preflight starts a low battery."""
    folder = _folder(tmp_path, n=2)
    span, ft = _fleet(folder, FleetSettings(boot_s=0.5, offsets_m={0: 50.0}, batteries_pct={1: 5.0}))
    with ft:
        assert main(["upload", str(folder), "--ports", span, "--start", "--max-start-offset", "60"]) == 1
        assert "battery 5 % < 30 % needed" in capsys.readouterr().err
        assert main(["upload", str(folder), "--ports", span, "--start", "--skip-preflight"]) == 0
        assert all(v.started for v in ft.fleet.vehicles)
    assert "2 started" in capsys.readouterr().out


def test_staggered_start_follows_takeoff_s(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """takeoff_s 0 and 30 at --speedup 20: the second vehicle is armed and started 1.5 s after the first, and
    flies 30 simulated seconds later; each start is printed."""
    folder = _folder(tmp_path, n=2, drone_02={"takeoff_s": 30.0})
    span, ft = _fleet(folder, FleetSettings(boot_s=0.5))
    with ft:
        rc = main(["upload", str(folder), "--ports", span, "--start", "--speedup", "20"])
        out = capsys.readouterr().out
        assert rc == 0, out
        assert ft.wait_landed(30.0)
        first, second = (v.track[0].time_s for v in ft.fleet.vehicles)
    assert second - first == pytest.approx(30.0, abs=4.0)
    starts = [ln for ln in out.splitlines() if "started at t0 +" in ln]
    assert len(starts) == 2 and starts[0].startswith("drone-01") and starts[1].startswith("drone-02"), out
    at = float(starts[1].split("t0 + ")[1].split(" s")[0])
    assert 1.4 <= at < 3.0


def test_failed_arming_leaves_no_vehicle_armed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """ArduPilot: drone-02 never passes its pre-arm checks; drone-01 armed meanwhile is disarmed again, nothing
    flies, and drone-02's line gives ArduPilot's reason and the time waited. Before: drone-01 took off."""
    folder = _folder(tmp_path, MavAutopilot.ARDUPILOTMEGA, n=2)
    doc = load_manifest(folder)
    ports = free_ports(2)
    specs = specs_from_manifest(doc, FleetSettings(base_port=ports[0], boot_s=0.5), folder)
    specs[1] = type(specs[1])(**(vars(specs[1]) | {"boot_s": 1e9}))
    with FleetThread(specs, speedup=20.0) as ft:
        t0 = time.monotonic()
        rc = main(["upload", str(folder), "--ports", f"{ports[0]}-{ports[1]}", "--start", "--arm-timeout-s", "2"])
        assert time.monotonic() - t0 >= 2.0
        time.sleep(0.3)
        vs = ft.fleet.vehicles
        assert not any(v.started for v in vs) and not any(v.state.armed for v in vs)
    out, err = capsys.readouterr()
    assert rc == 1
    assert "drone-01  disarmed" in out, out
    assert "drone-02  waiting to arm: FAILED: Arm: " in out
    lines = err.strip().splitlines()
    assert any("drone-02" in ln and "arming refused: FAILED after 2." in ln and "Arm: " in ln for ln in lines), err
    assert any("drone-01" in ln and "not started: drone-02 failed to start" in ln for ln in lines), err
