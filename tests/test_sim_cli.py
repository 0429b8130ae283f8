"""The user's commands: `uavmission sim` in its own process, `upload` and `watch` against it, over UDP."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from conftest_dispatch import drone_mission, free_ports, write_mission_folder
from uavmission.cli import main
from uavmission.mission import MavAutopilot

pytestmark = pytest.mark.slow


@contextmanager
def sim(folder: Path, base_port: int, *extra: str, shared_port: int | None = None) -> Iterator[subprocess.Popen[str]]:
    """`uavmission sim` running until the block ends (or it exits by itself)."""
    cmd = [sys.executable, "-m", "uavmission", "sim", "--plan", str(folder), "--base-port", str(base_port), *extra]
    if shared_port is not None:
        cmd += ["--shared-port", str(shared_port)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert proc.stdout is not None
        lines = [proc.stdout.readline() for _ in range(3)]
        assert all("-> udp 127.0.0.1:" in ln for ln in lines), lines
        if shared_port is not None:
            assert all(ln.rstrip().endswith(f"-> udp 127.0.0.1:{shared_port}") for ln in lines), lines
        yield proc
    finally:
        if proc.poll() is None:
            proc.terminate()
        proc.communicate(timeout=30)


def _folder(tmp_path: Path) -> Path:
    missions = [drone_mission(f"drone-{k:02d}", 51.788 + k * 2e-4, 4.26) for k in (1, 2, 3)]
    return write_mission_folder(tmp_path / "m", missions, MavAutopilot.PX4)


def test_upload_reports_a_rejecting_vehicle_and_starts_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """One vehicle answers MAV_MISSION_DENIED: exit 1, one error line naming it, the others verified, none started."""
    folder = _folder(tmp_path)
    ports = free_ports(3)
    with sim(folder, ports[0], "--speedup", "40", "--reject", "drone-02"):
        rc = main(["upload", str(folder), "--ports", f"{ports[0]}-{ports[2]}", "--start", "--timeout-s", "10"])
    out, err = capsys.readouterr()
    assert rc == 1
    assert err.strip().splitlines() == [
        f"uavmission upload: error: drone-02 at udpin://127.0.0.1:{ports[1]}: vehicle rejected the mission: "
        "MAV_MISSION_DENIED"
    ]
    assert "2/3 verified" in out and "nothing started" in out


def test_sim_upload_watch_until_landed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """sim --exit-when-done, upload --start, watch --until-done: all flown, disarmed on the ground, tracks written."""
    folder = _folder(tmp_path)
    ports = free_ports(3)
    span = f"{ports[0]}-{ports[2]}"
    with sim(folder, ports[0], "--speedup", "40", "--exit-when-done") as proc:
        assert main(["upload", str(folder), "--ports", span, "--start"]) == 0
        rc = main(["watch", "--ports", span, "--plain", "--until-done", "--interval-s", "0.5", "--duration-s", "60"])
        assert rc == 0
        assert proc.wait(timeout=30) == 0
    out = capsys.readouterr().out.strip().splitlines()
    last = out[-3:]
    assert all("7/7" in ln and "disarmed on ground" in ln for ln in last), last
    tracks = sorted(p.name for p in (folder / "tracks").glob("*.csv"))
    assert tracks == ["drone-01.csv", "drone-02.csv", "drone-03.csv", "near_misses.csv"]
    assert (folder / "tracks" / "near_misses.csv").read_text().count("\n") == 1  # 22 m apart: the header only


def test_upload_without_autopilot_times_out_naming_the_endpoint(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Nobody on the port: exit 1 and the endpoint in the error line."""
    folder = write_mission_folder(tmp_path / "m", [drone_mission("drone-01", 51.788, 4.26)], MavAutopilot.PX4)
    (port,) = free_ports(1)
    assert main(["upload", str(folder), "--ports", str(port), "--timeout-s", "1"]) == 1
    err = capsys.readouterr().err
    assert f"drone-01 at udpin://127.0.0.1:{port}: no autopilot heartbeat within 1 s" in err


def test_sim_shared_port_and_upload_by_sysid(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """sim --shared-port P puts all three on P; upload --map drone-0k=udpin://...:P#sysid=N verifies all three."""
    folder = _folder(tmp_path)
    (port,) = free_ports(1)
    url = f"udpin://127.0.0.1:{port}"
    maps = [a for k, sid in ((1, 2), (2, 3), (3, 1)) for a in ("--map", f"drone-{k:02d}={url}#sysid={sid}")]
    with sim(folder, port + 1, "--speedup", "40", shared_port=port):
        rc = main(["upload", str(folder), *maps, "--timeout-s", "10"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "3/3 verified" in out and f"{url}#sysid=3" in out
