"""Several vehicles on one UDP port, told apart by system id (`--map drone-01=URL#sysid=N`), real UDP on loopback."""

from __future__ import annotations

from pathlib import Path

import pytest

from conftest_dispatch import FleetThread, drone_mission, free_ports, write_mission_folder
from uavmission.cli import main
from uavmission.mission import MavAutopilot, MavCmd
from uavmission.sim import FleetSettings, load_manifest, specs_from_manifest

pytestmark = pytest.mark.slow
ITEMS = {"drone-01": 2, "drone-02": 4, "drone-03": 6}  # waypoints: each drone's mission has its own length


def _folder(tmp_path: Path) -> Path:
    missions = [drone_mission(name, 51.788 + k * 3e-4, 4.26, n=n) for k, (name, n) in enumerate(ITEMS.items())]
    return write_mission_folder(tmp_path / "m", missions, MavAutopilot.PX4)


def _fleet(folder: Path, port: int, count: int) -> FleetThread:
    specs = specs_from_manifest(load_manifest(folder), FleetSettings(shared_port=port, boot_s=1.0))[:count]
    assert {s.port for s in specs} == {port} and [s.system_id for s in specs] == list(range(1, count + 1))
    return FleetThread(specs, speedup=20.0)


def test_three_vehicles_on_one_port_each_get_their_own_mission(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """drone-01 -> sysid 3, drone-02 -> 1, drone-03 -> 2 on one port: all verified and started, each its mission."""
    folder = _folder(tmp_path)
    (port,) = free_ports(1)
    url = f"udpin://127.0.0.1:{port}"
    want = {"drone-01": 3, "drone-02": 1, "drone-03": 2}
    maps = [a for name, sid in want.items() for a in ("--map", f"{name}={url}#sysid={sid}")]
    with _fleet(folder, port, 3) as ft:
        # the vehicles stand at each other's pads (sysid 3 is the third vehicle): no pre-flight here
        rc = main(["upload", str(folder), *maps, "--start", "--skip-preflight", "--timeout-s", "10"])
        out = capsys.readouterr().out
        assert rc == 0, out
        assert "3/3 verified" in out and "3 started" in out
    by_sysid = {v.spec.system_id: v for v in ft.fleet.vehicles}
    for k, (name, sid) in enumerate(want.items()):
        v = by_sysid[sid]
        assert v.started and v.uploads == 1, name
        assert len(v.items) == ITEMS[name] + 3, name  # TAKEOFF, speed, the waypoints, LAND
        takeoff = v.items[0]
        assert takeoff.command == MavCmd.NAV_TAKEOFF and takeoff.params[4] == pytest.approx(51.788 + k * 3e-4, abs=1e-7)


def test_absent_system_id_fails_only_that_drone(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Two vehicles (sysid 1, 2) on the port, drone-03 asks for sysid 7: it alone fails, naming port and id."""
    folder = _folder(tmp_path)
    (port,) = free_ports(1)
    url = f"udpin://127.0.0.1:{port}"
    maps = ["--map", f"drone-01={url}#sysid=1", "--map", f"drone-02={url}#sysid=2", "--map", f"drone-03={url}#sysid=7"]
    with _fleet(folder, port, 2) as ft:
        rc = main(["upload", str(folder), *maps, "--timeout-s", "2"])
    out, err = capsys.readouterr()
    assert rc == 1
    assert err.strip().splitlines() == [
        f"uavmission upload: error: drone-03 at {url}#sysid=7: no autopilot with system id 7 on {url} within 2 s"
    ]
    assert "2/3 verified" in out
    assert [len(v.items) for v in ft.fleet.vehicles] == [ITEMS["drone-01"] + 3, ITEMS["drone-02"] + 3]


@pytest.mark.parametrize(
    ("maps", "phrase"),
    [
        (["drone-01=udpin://127.0.0.1:{p}#sysid=2", "drone-02=udp://:{p}#sysid=2", "drone-03=udp://:{p}#sysid=3"],
         "--map: drone-01 and drone-02 both mapped to udp://:{p}#sysid=2"),
        (["drone-01=udpin://127.0.0.1:{p}#sysid=1", "drone-02=udpin://127.0.0.1:{p}", "drone-03=udp://:{p}#sysid=3"],
         "drone-01 and drone-02 and drone-03 share udpin://127.0.0.1:{p}: give each its system id"),
        (["drone-01=udpin://127.0.0.1:{p}#sysid=0"], "expected URL#sysid=N with a system id N in 1..255"),
    ],
    ids=["same-sysid", "one-without-sysid", "sysid-0"],
)  # fmt: skip
def test_ambiguous_shared_map_is_refused_before_connecting(
    maps: list[str], phrase: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two drones on one (endpoint, sysid), a shared link without a sysid, a bad sysid: one line, exit 2."""
    folder = _folder(tmp_path)
    (port,) = free_ports(1)
    args = [a for m in maps for a in ("--map", m.format(p=port))]
    assert main(["upload", str(folder), *args, "--timeout-s", "1"]) == 2
    err = capsys.readouterr().err
    assert phrase.format(p=port) in err and len(err.strip().splitlines()) == 1, err


def test_drone_and_endpoint_counts_disagree_is_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Three drone files for one --ports endpoint is the user's input error: exit 2, one line, nothing sent."""
    folder = _folder(tmp_path)
    (port,) = free_ports(1)
    assert main(["upload", str(folder), "--ports", str(port), "--timeout-s", "1"]) == 2
    err = capsys.readouterr().err
    assert "3 drone files (drone-01, drone-02, drone-03) for 1 endpoints" in err and len(err.strip().splitlines()) == 1
