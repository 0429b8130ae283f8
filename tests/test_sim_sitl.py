"""The SITL launchers put instance i at drone i's start base, talking to UDP 14540+i (dry run: no binaries)."""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest

from conftest_dispatch import drone_mission, write_mission_folder
from uavmission.mission import MavAutopilot

LAUNCH = Path(__file__).resolve().parent.parent / "sitl" / "launch.py"


def _run(args: list[str]) -> int:
    main = runpy.run_path(str(LAUNCH))["main"]
    code: int = main(args)
    return code


def test_ardupilot_commands(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """arducopter --instance i --home LAT,LON,ALT,HDG --sysid i+1 --serial0 udpclient:127.0.0.1:14540+i."""
    folder = write_mission_folder(
        tmp_path / "m", [drone_mission("drone-01", 51.788, 4.26), drone_mission("drone-02", 51.789, 4.27)],
        MavAutopilot.ARDUPILOTMEGA,
    )  # fmt: skip
    assert _run(["ardupilot", str(folder), "--binary", "/opt/arducopter", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "/opt/arducopter --model + --speedup 1.0 --instance 1 --home 51.78900000,4.27000000,0,0" in out
    assert "--sysid 2 --serial0 udpclient:127.0.0.1:14541" in out
    assert "cd sitl-runs/ardupilot-0 " in out


def test_px4_commands(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """PX4 SIH: px4 -i i in BUILD/instance_i with PX4_HOME_LAT/LON at the start base."""
    folder = write_mission_folder(tmp_path / "m", [drone_mission("drone-01", 51.788, 4.26)], MavAutopilot.PX4)
    assert _run(["px4", str(folder), "--build", "/px4/build", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "PX4_SYS_AUTOSTART=10040 PX4_SIM_MODEL=sihsim_quadx PX4_HOME_LAT=51.78800000 PX4_HOME_LON=4.26000000" in out
    assert "/px4/build/bin/px4 -i 0 -d /px4/build/etc" in out and "cd /px4/build/instance_0 " in out
