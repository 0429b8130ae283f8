"""`uavmission watch` as a user runs it: lines a log file can hold, a quiet wait, lost links, exit codes."""

from __future__ import annotations

import asyncio
import io
import threading
import time
from pathlib import Path

import pytest
from rich.console import Console

from conftest_dispatch import FleetThread, drone_mission, free_ports, vehicle_spec, write_mission_folder
from test_dispatch_watch import ARMED, IN_AIR, Script, StandIn, px4_mode
from uavmission.cli import main
from uavmission.cli.watch import table
from uavmission.dispatch import dispatch, load_missions, port_url
from uavmission.dispatch.watch import Watcher
from uavmission.mission import MavAutopilot


def test_nothing_answers_one_quiet_waiting_line(capsys: pytest.CaptureFixture[str]) -> None:
    """No vehicle on three ports: a header, one 'waiting for 3' line, one 'no heartbeat within' line, exit 1."""
    ports = free_ports(3)
    span = f"{ports[0]}-{ports[2]}"
    rc = main(["watch", "--ports", span, "--plain", "--duration-s", "2.5", "--timeout-s", "1", "--interval-s", "0.1"])
    out, err = capsys.readouterr()
    lines = out.strip().splitlines()
    assert rc == 1
    assert lines[0].startswith("uavmission watch: 3 vehicles on udpin://127.0.0.1:") and "vehicle" in lines[1]
    assert sum("waiting for 3 of 3 vehicles" in ln for ln in lines) == 1, lines
    assert sum("no heartbeat within 1 s from 3 of 3 vehicles" in ln and "still listening" in ln for ln in lines) == 1
    assert len(lines) == 2 + 2 + 1 + 3, lines  # header, the two waiting lines, the summary, a line per vehicle
    assert len(err.strip().splitlines()) == 3 and "no autopilot heartbeat" in err


def test_lost_link_ends_until_done_with_exit_1(capsys: pytest.CaptureFixture[str]) -> None:
    """A PX4 flying in flight termination goes quiet: one 'lost' line, --until-done ends at once with 1."""
    (port,) = free_ports(1)
    script = Script(autopilot=int(MavAutopilot.PX4), custom_mode=px4_mode(10), base_mode=ARMED, landed=IN_AIR)
    with StandIn(port, script):
        threading.Timer(2.5, lambda: setattr(script, "silent", True)).start()
        t0 = time.monotonic()
        rc = main(["watch", "--connect", port_url(port), "--plain", "--until-done", "--lost-after-s", "1",
                   "--duration-s", "30", "--interval-s", "0.1"])  # fmt: skip
        took = time.monotonic() - t0
    out, err = capsys.readouterr()
    assert rc == 1 and took < 10.0, (took, out)
    assert "TERMINATION" in out and "UNKNOWN" not in out
    assert sum("lost (no heartbeat for 1 s)" in ln for ln in out.splitlines()) == 2  # the change, the final line
    assert f"udpin://127.0.0.1:{port}: link lost (no heartbeat for 1 s)" in err


@pytest.mark.slow
def test_watch_started_before_upload_names_drones_and_ends_when_done(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """watch FOLDER before upload, not in a terminal: a header, drone names, one line per change,
    the count follows the upload, and --until-done ends with 0 when every drone landed and disarmed."""
    ms = [drone_mission(f"drone-{k:02d}", 51.788 + k * 2e-4, 4.26) for k in (1, 2)]
    folder = write_mission_folder(tmp_path / "m", ms, MavAutopilot.ARDUPILOTMEGA)
    ports = free_ports(2)
    specs = [vehicle_spec(m.name, p, system_id=i + 1, firmware=MavAutopilot.ARDUPILOTMEGA, boot_s=2.0,
                          lat_deg=m.home.lat_deg, lon_deg=m.home.lon_deg)
             for i, (m, p) in enumerate(zip(ms, ports, strict=True))]  # fmt: skip
    missions = load_missions(folder)

    def upload() -> None:
        time.sleep(3.0)  # watch has heard both by then
        pairs = [(m, port_url(p)) for m, p in zip(missions, ports, strict=True)]
        assert asyncio.run(dispatch(pairs, start=True)).ok

    with FleetThread(specs, speedup=20.0):
        uploader = threading.Thread(target=upload)
        uploader.start()
        rc = main(["watch", str(folder), "--ports", f"{ports[0]}-{ports[1]}", "--until-done", "--duration-s", "60"])
        uploader.join(30)
    out = capsys.readouterr().out.strip().splitlines()
    assert rc == 0, out
    assert out[0].startswith("uavmission watch: 2 vehicles")
    changes = out[2:-3]
    assert any("drone-01  1 ArduPilot  0/0" in ln for ln in changes), changes  # nothing uploaded yet
    assert any("drone-02  2 ArduPilot" in ln and "AUTO" in ln for ln in changes)
    assert out[-3].startswith("watch ended after") and "2 done" in out[-3]
    assert all(ln.startswith(name) and "7/7" in ln and "disarmed" in ln and "done" in ln
               for ln, name in zip(out[-2:], ("drone-01", "drone-02"), strict=True))  # fmt: skip
    assert len(changes) < 60, changes  # one line per change, not one per vehicle and refresh


def test_live_table_rows_and_the_all_waiting_caption() -> None:
    """The terminal view: one row per vehicle with its name, items and mode; nothing heard: one caption."""
    eps = ["udpin://127.0.0.1:14540", "udpin://127.0.0.1:14541"]
    w = Watcher(eps, names={eps[0]: "drone-01", eps[1]: "drone-02"})

    def render() -> str:
        buf = io.StringIO()
        Console(file=buf, width=200).print(table(w))
        return buf.getvalue()

    assert "waiting for 2 of 2 vehicles (drone-01, drone-02)" in render()
    st = w.status[eps[0]]
    st.heard_at, st.system_id, st.autopilot, st.autopilot_id = time.monotonic(), 1, "PX4", int(MavAutopilot.PX4)
    st.items, st.seq, st.flight_mode, st.armed, st.landed_state = 7, 3, "TERMINATION", True, "IN_AIR"
    text = render()
    assert "drone-01" in text and "3/7" in text and "TERMINATION" in text and "armed in air" in text
    assert "drone-02" in text and "waiting" in text
