"""The SITL launcher: command lines and environment (dry run), clear errors without a binary, and
a clean stop of every instance, tried on stand-in processes (small Python scripts given as the binary)."""

from __future__ import annotations

import json
import os
import runpy
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from conftest_dispatch import drone_mission, write_mission_folder
from uavmission.mission import MavAutopilot

ROOT = Path(__file__).resolve().parent.parent
LAUNCH = ROOT / "sitl" / "launch.py"
COPTER_PARM = ROOT.parent / "shared" / "sitl" / "ardupilot" / "copter.parm"


def _run(args: list[str]) -> int:
    main = runpy.run_path(str(LAUNCH))["main"]
    code: int = main(args)
    return code


@pytest.fixture(autouse=True)
def _no_sitl_env(monkeypatch: pytest.MonkeyPatch) -> None:
    for var in ("ARDUCOPTER", "ARDUPILOT_DEFAULTS", "PX4_SITL"):
        monkeypatch.delenv(var, raising=False)


def _folder(tmp_path: Path, n: int = 2) -> Path:
    ms = [drone_mission(f"drone-{k + 1:02d}", 51.788 + k * 1e-3, 4.26 + k * 1e-2) for k in range(n)]
    return write_mission_folder(tmp_path / "m", ms, MavAutopilot.ARDUPILOTMEGA)


def test_ardupilot_commands(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """arducopter --speedup K --defaults PARM --home LAT,LON,ALT,HDG -I i --sysid i+1 --serial0 udpclient:..14540+i,
    in RUN_DIR/drone; nothing created."""
    folder, run = _folder(tmp_path), tmp_path / "run"
    args = ["ardupilot", str(folder), "--binary", "/opt/arducopter", "--defaults", "/opt/copter.parm",
            "--speedup", "5", "--run-dir", str(run), "--dry-run"]  # fmt: skip
    assert _run(args) == 0
    out = capsys.readouterr().out
    assert (
        f"(cd {run}/drone-02 && /opt/arducopter --model + --speedup 5 --defaults /opt/copter.parm "
        "--home 51.78900000,4.27000000,0,0 -I 1 --sysid 2 --serial0 udpclient:127.0.0.1:14541)"
    ) in out
    assert "-I 0 --sysid 1 --serial0 udpclient:127.0.0.1:14540" in out and "monitor: tcp 127.0.0.1:5772" in out
    assert not run.exists()


def test_px4_commands(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """PX4 SIH: home as integers in degrees x 1e7, the speed factor, no PX4_HOME_ALT, a working
    directory per instance in the run folder (not in the build folder)."""
    folder, run = _folder(tmp_path), tmp_path / "run"
    args = ["px4", str(folder), "--build", "/px4/build", "--speedup", "4", "--run-dir", str(run), "--dry-run"]
    assert _run(args) == 0
    out = capsys.readouterr().out
    assert (
        f"(cd {run}/drone-01 && PX4_SYS_AUTOSTART=10040 PX4_SIMULATOR=sihsim PX4_SIM_MODEL=sihsim_quadx "
        "PX4_HOME_LAT=517880000 PX4_HOME_LON=42600000 PX4_SIM_SPEED_FACTOR=4 /px4/build/bin/px4 -i 0 -d /px4/build/etc)"
    ) in out
    assert "PX4_HOME_LAT=517890000 PX4_HOME_LON=42700000" in out and "-i 1 -d" in out
    assert "PX4_HOME_ALT" not in out and "/px4/build/instance" not in out


def test_default_run_folder_is_new_and_in_the_temp_dir(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    folder = _folder(tmp_path)
    assert _run(["ardupilot", str(folder), "--binary", "/opt/arducopter", "--dry-run"]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    run = Path(line.removeprefix("# run folder: "))
    assert run.parent == Path(tempfile.gettempdir()).absolute() and run.name.startswith("uavmission-sitl-ardupilot-")
    assert not run.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["m"]


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["ardupilot"], "no arducopter binary: give --binary PATH/arducopter or set ARDUCOPTER"),
        (["ardupilot", "--binary", "/nonexistent/arducopter"], "/nonexistent/arducopter: no such executable"),
        (["px4"], "no PX4 build: give --build"),
        (["px4", "--build", "BUILD"], "no bin/px4 and etc/ in it"),
    ],
)
def test_without_a_binary_one_line_and_nothing_on_disk(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, argv: list[str], says: str
) -> None:
    """No binary: one line naming it and the build docs, exit 2, no traceback, nothing created
    (not in the current folder, not in the temp dir, not in the PX4 build folder)."""
    folder = _folder(tmp_path)
    build = tmp_path / "px4build"
    build.mkdir()
    monkeypatch.chdir(tmp_path)
    before_tmp = set(Path(tempfile.gettempdir()).glob("uavmission-sitl-*"))
    args = [a.replace("BUILD", str(build)) for a in argv]
    assert _run([args[0], str(folder), *args[1:]]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and says in err, err
    assert ("ardupilot.org/dev/docs/building-the-code" in err) or ("docs.px4.io" in err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m", "px4build"] and not any(build.iterdir())
    assert set(Path(tempfile.gettempdir()).glob("uavmission-sitl-*")) == before_tmp


def test_defaults_come_from_the_option_or_ardupilot_defaults(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    folder, binary = _folder(tmp_path), _stand_in(tmp_path)
    assert _run(["ardupilot", str(folder), "--binary", str(binary)]) == 2
    assert "no defaults file: give --defaults PATH/copter.parm" in capsys.readouterr().err
    monkeypatch.setenv("ARDUPILOT_DEFAULTS", str(COPTER_PARM))  # ../shared/sitl/ardupilot/copter.parm
    assert _run(["ardupilot", str(folder), "--binary", str(binary), "--run-dir", str(tmp_path / "r"), "--dry-run"]) == 0
    assert f"--defaults {COPTER_PARM} " in capsys.readouterr().out


def test_a_used_run_folder_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder, binary = _folder(tmp_path), _stand_in(tmp_path)
    run = tmp_path / "run"
    (run / "drone-01").mkdir(parents=True)
    (run / "drone-01" / "dataman").write_bytes(b"old mission")
    parm = tmp_path / "copter.parm"
    parm.write_text("FRAME_CLASS 1\n")
    args = ["ardupilot", str(folder), "--binary", str(binary), "--defaults", str(parm), "--run-dir", str(run)]
    assert _run(args) == 2
    assert "already holds files; give a new folder" in capsys.readouterr().err


# -- real processes: the launcher in its own process, stand-ins as the autopilots ---------------
STAND_IN = """#!{python}
import json, os, signal, sys, time
signal.signal(signal.SIGINT, signal.SIG_IGN)      # as when started in the background of a non-interactive shell
if {ignore_term}:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
with open("stand-in.json", "w") as f:             # in its working directory
    json.dump({{"pid": os.getpid(), "argv": sys.argv[1:], "cwd": os.getcwd(),
               "env": {{k: v for k, v in os.environ.items() if k.startswith("PX4_")}}}}, f)
print("INFO  [commander] Ready for takeoff!", flush=True)
if {exit_after} is not None:
    time.sleep({exit_after})
    sys.exit(3)
while True:
    time.sleep(0.1)
"""


def _stand_in(tmp_path: Path, *, ignore_term: bool = False, exit_after: float | None = None, name: str = "ac") -> Path:
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    text = STAND_IN.format(python=sys.executable, ignore_term=ignore_term, exit_after=exit_after)
    path.write_text(text, encoding="utf-8")
    path.chmod(0o755)
    return path


def _launcher(args: list[str], *, ignore_sigint: bool = True) -> subprocess.Popen[str]:
    """The launcher as a background job of a non-interactive shell would be: SIGINT ignored."""

    def pre() -> None:
        if ignore_sigint:
            signal.signal(signal.SIGINT, signal.SIG_IGN)

    return subprocess.Popen([sys.executable, str(LAUNCH), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=pre)  # fmt: skip


def _read_until(proc: subprocess.Popen[str], marker: str, timeout_s: float = 20.0) -> list[str]:
    assert proc.stdout is not None
    lines: list[str] = []
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line.rstrip())
        if marker in line:
            return lines
    raise AssertionError(f"no {marker!r} in {lines}")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _wait_file(path: Path, timeout_s: float = 10.0) -> dict[str, object]:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            got: dict[str, object] = json.loads(path.read_text())
            return got
        except (OSError, ValueError):
            time.sleep(0.05)
    raise AssertionError(f"{path} not written")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_stops_instances_that_ignore_sigint(tmp_path: Path, sig: signal.Signals) -> None:
    """Instances ignore SIGINT; a SIGTERM or Ctrl-C to the launcher stops them all (with SIGTERM),
    each ran in its own folder of the run folder with its console log there, and exit code 0."""
    folder, binary, run = _folder(tmp_path), _stand_in(tmp_path), tmp_path / "run"
    parm = tmp_path / "copter.parm"
    parm.write_text("FRAME_CLASS 1\n")
    proc = _launcher(["ardupilot", str(folder), "--binary", str(binary), "--defaults", str(parm), "--run-dir",
                      str(run), "--speedup", "3"], ignore_sigint=sig == signal.SIGTERM)  # fmt: skip
    try:
        _read_until(proc, "2 instances running")
        infos = [_wait_file(run / f"drone-0{k}" / "stand-in.json") for k in (1, 2)]
        pids = [int(str(i["pid"])) for i in infos]
        assert all(_alive(p) for p in pids)
        assert infos[1]["cwd"] == str(run / "drone-02")
        argv = infos[1]["argv"]
        assert isinstance(argv, list) and "--sysid" in argv and argv[argv.index("--sysid") + 1] == "2"
        assert (run / "drone-01" / "console.log").read_text().startswith("INFO  [commander] Ready")
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert f"stopped 2 instances; logs in {run}" in out and "killed" not in out
    time.sleep(0.2)
    assert not any(_alive(p) for p in pids)


def test_instances_deaf_to_sigterm_are_killed_after_the_grace(tmp_path: Path) -> None:
    build = tmp_path / "px4build"
    (build / "etc").mkdir(parents=True)
    _stand_in(build, ignore_term=True, name="bin/px4")
    folder, run = _folder(tmp_path, 1), tmp_path / "run"
    proc = _launcher(["px4", str(folder), "--build", str(build), "--run-dir", str(run), "--stop-grace-s", "1"])
    try:
        _read_until(proc, "1 instances running")
        info = _wait_file(run / "drone-01" / "stand-in.json")
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=15)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0 and "stopped 1 instances (1 killed after 1 s)" in out and 0.9 < took < 8.0
    assert not _alive(int(str(info["pid"])))
    assert not list(build.glob("instance*")) and sorted(p.name for p in build.iterdir()) == ["bin", "etc"]


def test_px4_wait_ready_and_environment(tmp_path: Path) -> None:
    """--wait-ready prints 'ready' once each PX4 console says "Ready for takeoff!"; the instance got
    the integer home and the speed factor in its environment."""
    build = tmp_path / "px4build"
    (build / "etc").mkdir(parents=True)
    _stand_in(build, name="bin/px4")
    folder, run = _folder(tmp_path), tmp_path / "run"
    proc = _launcher(["px4", str(folder), "--build", str(build), "--run-dir", str(run), "--wait-ready",
                      "--speedup", "4"])  # fmt: skip
    try:
        lines = _read_until(proc, "ready:")
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert lines[-1].startswith("ready: 2 vehicles armable after")
    assert sum("armable after" in ln for ln in lines) == 3
    env = _wait_file(run / "drone-02" / "stand-in.json")["env"]
    assert isinstance(env, dict)
    assert env["PX4_HOME_LAT"] == "517890000" and env["PX4_HOME_LON"] == "42700000"
    assert env["PX4_SIM_SPEED_FACTOR"] == "4" and "PX4_HOME_ALT" not in env


def test_an_instance_that_exits_stops_the_others(tmp_path: Path) -> None:
    folder, run = _folder(tmp_path, 1), tmp_path / "run"
    binary = _stand_in(tmp_path, exit_after=0.5)
    parm = tmp_path / "copter.parm"
    parm.write_text("FRAME_CLASS 1\n")
    proc = _launcher(["ardupilot", str(folder), "--binary", str(binary), "--defaults", str(parm), "--run-dir",
                      str(run)])  # fmt: skip
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 1
    assert f"drone-01 exited with code 3 (console: {run}/drone-01/console.log)" in err


def test_instances_stand_on_their_own_pads(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Drones sharing a base are launched at their plan.json pads (at least 15 m apart), not on the base point."""
    from conftest import EXAMPLE_FIELD
    from uavmission.cli import main as cli

    folder = tmp_path / "m"
    assert cli(["plan", str(EXAMPLE_FIELD), "--drones", "4", "--firmware", "ardupilot", "--out", str(folder)]) == 0
    doc = json.loads((folder / "plan.json").read_text())
    capsys.readouterr()
    args = ["ardupilot", str(folder), "--binary", "/opt/arducopter", "--defaults", "/opt/copter.parm",
            "--run-dir", str(tmp_path / "run"), "--dry-run"]  # fmt: skip
    assert _run(args) == 0
    out = capsys.readouterr().out
    for d in doc["drones"]:
        pad = d["pads"]["takeoff"]
        assert f"--home {pad['lat_deg']:.8f},{pad['lon_deg']:.8f}," in out, d["name"]


def _fly_main(args: list[str]) -> int:
    main = runpy.run_path(str(ROOT / "sitl" / "fly.py"))["main"]
    code: int = main(args)
    return code


def _planned(out: Path, *args: str) -> Path:
    """``uavmission plan ARGS --out OUT``, which must succeed; OUT."""
    run = subprocess.run([sys.executable, "-m", "uavmission", "plan", *args, "--out", str(out)],
                         capture_output=True, text=True, check=False)  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    return out


def test_fly_on_px4_refuses_a_campaign_and_a_missing_build(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """sitl/fly.py --firmware px4: a campaign (several sorties per vehicle) is refused in one line naming the
    folder (SIH's battery cannot be swapped), before any instance starts; a single-sortie plan without a PX4 build
    says what to give; both exit 2 and leave no run folder."""
    from conftest import EXAMPLE_FIELD

    campaign = _planned(tmp_path / "campaign", str(EXAMPLE_FIELD), "--drones", "1", "--heading", "0")
    assert "drone-01-s2.plan" in {p.name for p in campaign.iterdir()}
    runs = tmp_path / "runs"
    assert _fly_main([str(campaign), "--firmware", "px4", "--build", str(tmp_path), "--run-dir", str(runs)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(campaign) in err[0] and "ArduCopter only" in err[0], err
    single = _planned(tmp_path / "single", "--rect", "200x100", "--origin", "51.78,4.26", "--drones", "2",
                      "--firmware", "px4")  # fmt: skip
    assert _fly_main([str(single), "--firmware", "px4", "--run-dir", str(runs)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no PX4 build" in err[0], err
    assert not runs.exists()
