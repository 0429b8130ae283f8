#!/usr/bin/env python3
"""Start real SITL autopilots, one per drone of a mission folder, at the plan's start bases.

    python sitl/launch.py ardupilot missions/example --binary ~/ardupilot/build/sitl/bin/arducopter \\
        --defaults ~/ardupilot/Tools/autotest/default_params/copter.parm --speedup 5 --wait-ready
    python sitl/launch.py px4 missions/example --build ~/PX4-Autopilot/build/px4_sitl_default --wait-ready

Instance i (0-based, plan.json's drone order) stands at its drone's start
base, has system id i+1 and sends MAVLink to UDP 127.0.0.1:14540+i, so that
``uavmission upload missions/example --ports 14540-14547 --start`` finds it:

- ArduPilot: ``arducopter --model + --speedup K --defaults copter.parm
  --home LAT,LON,ALT,HDG -I i --sysid i+1 --serial0 udpclient:127.0.0.1:14540+i``;
  SERIAL1 stays on TCP 5762+10·i, a second MAVLink link (``--wait-ready`` and
  ``uavmission watch --connect tcpout://127.0.0.1:5762`` use it).
- PX4 SIH (no external simulator): ``PX4_SYS_AUTOSTART=10040 PX4_SIMULATOR=sihsim
  PX4_SIM_MODEL=sihsim_quadx PX4_HOME_LAT=<lat·1e7> PX4_HOME_LON=<lon·1e7>
  PX4_SIM_SPEED_FACTOR=K BUILD/bin/px4 -i i -d BUILD/etc``; PX4 instance i
  sends its API link to 14540+i and its GCS link to 14550 by itself.

Every instance runs in its own new working directory (ArduPilot keeps
eeprom.bin and logs there, PX4 its dataman and parameters) inside one run
folder, ``--run-dir``, by default a new ``uavmission-sitl-<firmware>-<time>``
folder in the system's temporary directory; its console goes to
``<run dir>/<drone>/console.log``. Nothing is written into the build folder
or the current directory.

``--wait-ready`` prints ``ready ...`` once every vehicle is armable (ArduPilot:
the pre-arm bit of SYS_STATUS, read on SERIAL1; PX4: the same bit on the GCS
link 14550 if that port is free, else "Ready for takeoff!" on its console),
never touching the ports ``upload`` uses. Ctrl-C or SIGTERM stops every
instance: SIGTERM (an instance started in the background of a
non-interactive shell ignores SIGINT), then SIGKILL after ``--stop-grace-s``.
``--dry-run`` prints the commands and starts (and creates) nothing.
Standard library only, but ``--wait-ready`` needs pymavlink (a dependency
of uavmission).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ARDUPILOT_BUILD_DOCS = "https://ardupilot.org/dev/docs/building-the-code.html"
PX4_BUILD_DOCS = "https://docs.px4.io/main/en/dev_setup/building_px4.html"
PREARM_BIT = 0x10000000  # MAV_SYS_STATUS_PREARM_CHECK
EKF_POS_HORIZ_ABS, EKF_CONST_POS_MODE, EKF_PRED_POS_HORIZ_ABS = 16, 128, 512  # EKF_STATUS_REPORT.flags
MSG_SYS_STATUS, MSG_EKF_STATUS_REPORT = 1, 193
MAV_CMD_SET_MESSAGE_INTERVAL = 511
PX4_GCS_PORT = 14550
PROG = "launch.py"


class LaunchError(Exception):
    """Something the user can fix: one line, exit code 2."""


@dataclass(frozen=True, kw_only=True)
class Instance:
    name: str
    index: int
    lat_deg: float
    lon_deg: float


@dataclass(frozen=True, kw_only=True)
class Launch:
    inst: Instance
    argv: list[str]
    env: dict[str, str]
    cwd: Path
    port: int
    monitor: str  # where --wait-ready listens


@dataclass(kw_only=True)
class Running:
    launch: Launch
    proc: subprocess.Popen[bytes]
    log: Path
    ready_s: float | None = None
    last_text: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def _pad(drone: dict[str, Any], bases: dict[str, Any]) -> tuple[float, float]:
    """Where the drone takes off: its own pad (plan.json ``pads.takeoff``), else its start base."""
    pad = (drone.get("pads") or {}).get("takeoff")
    if isinstance(pad, dict):
        return float(pad["lat_deg"]), float(pad["lon_deg"])
    base = bases[drone["start_base"]]
    return float(base["lat_deg"]), float(base["lon_deg"])


def instances(folder: Path) -> list[Instance]:
    """One instance per drone, standing on its take-off pad."""
    path = folder / "plan.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        bases = {b["name"]: b for b in doc["bases"]}
        out = []
        for i, d in enumerate(doc["drones"]):
            lat, lon = _pad(d, bases)
            out.append(Instance(name=str(d["name"]), index=i, lat_deg=lat, lon_deg=lon))
        return out
    except FileNotFoundError:
        raise LaunchError(f"{path}: no such file (a mission folder written by `uavmission plan`)") from None
    except (OSError, ValueError) as exc:
        raise LaunchError(f"{path}: not a readable plan.json ({exc})") from None
    except (KeyError, TypeError) as exc:
        raise LaunchError(f"{path}: not a plan.json of uavmission (missing {exc})") from None


def ardupilot(inst: Instance, args: argparse.Namespace, run_dir: Path) -> Launch:
    port = args.base_port + inst.index
    argv = [
        str(args.binary), "--model", "+", "--speedup", f"{args.speedup:g}", "--defaults", str(args.defaults),
        "--home", f"{inst.lat_deg:.8f},{inst.lon_deg:.8f},{args.home_alt_m:g},{args.heading_deg:g}",
        "-I", str(inst.index), "--sysid", str(inst.index + 1), "--serial0", f"udpclient:127.0.0.1:{port}",
    ]  # fmt: skip
    return Launch(inst=inst, argv=argv, env={}, cwd=run_dir / inst.name, port=port,
                  monitor=f"tcp 127.0.0.1:{5762 + 10 * inst.index}")  # fmt: skip


def px4(inst: Instance, args: argparse.Namespace, run_dir: Path) -> Launch:
    build = Path(args.build)
    env = {
        "PX4_SYS_AUTOSTART": "10040",
        "PX4_SIMULATOR": "sihsim",
        "PX4_SIM_MODEL": "sihsim_quadx",
        "PX4_HOME_LAT": str(round(inst.lat_deg * 1e7)),  # degrees x 1e7 as an integer, as PX4 reads it
        "PX4_HOME_LON": str(round(inst.lon_deg * 1e7)),
        "PX4_SIM_SPEED_FACTOR": f"{args.speedup:g}",
    }
    argv = [str(build / "bin" / "px4"), "-i", str(inst.index), "-d", str(build / "etc")]
    return Launch(inst=inst, argv=argv, env=env, cwd=run_dir / inst.name, port=14540 + inst.index,
                  monitor=f"udp {PX4_GCS_PORT} (system id {inst.index + 1}) or the console")  # fmt: skip


def _executable(path: Path) -> bool:
    return path.is_file() and os.access(path, os.X_OK)


def check_inputs(args: argparse.Namespace) -> None:
    """Resolve --binary/--defaults/--build (or their environment variables); one line for what is missing."""
    if args.firmware == "ardupilot":
        given = args.binary or os.environ.get("ARDUCOPTER")
        if not given:
            raise LaunchError(
                "no arducopter binary: give --binary PATH/arducopter or set ARDUCOPTER "
                f"(build ArduCopter SITL as {ARDUPILOT_BUILD_DOCS} says)"
            )
        found = shutil.which(given) if os.sep not in given else (given if _executable(Path(given)) else None)
        if found is None:
            raise LaunchError(
                f"{given}: no such executable arducopter binary (build ArduCopter SITL as "
                f"{ARDUPILOT_BUILD_DOCS} says, then give its build/sitl/bin/arducopter with --binary)"
            )
        args.binary = Path(found).resolve()
        defaults = args.defaults or os.environ.get("ARDUPILOT_DEFAULTS")
        if not defaults:
            raise LaunchError(
                "no defaults file: give --defaults PATH/copter.parm (ArduPilot's "
                "Tools/autotest/default_params/copter.parm) or set ARDUPILOT_DEFAULTS"
            )
        if not Path(defaults).is_file():
            raise LaunchError(f"--defaults {defaults}: no such file (ArduPilot's default_params/copter.parm)")
        args.defaults = Path(defaults).resolve()
    else:
        build = args.build or os.environ.get("PX4_SITL")
        if not build:
            raise LaunchError(
                "no PX4 build: give --build PATH/build/px4_sitl_default (with bin/px4 and etc/) or set PX4_SITL "
                f"(build PX4 SITL as {PX4_BUILD_DOCS} says)"
            )
        b = Path(build)
        if not _executable(b / "bin" / "px4") or not (b / "etc").is_dir():
            raise LaunchError(
                f"--build {build}: no bin/px4 and etc/ in it (build PX4 SITL as {PX4_BUILD_DOCS} says, "
                "then give its build/px4_sitl_default folder)"
            )
        args.build = b.resolve()


def default_run_dir(firmware: str) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path(tempfile.gettempdir()) / f"uavmission-sitl-{firmware}-{stamp}"
    path, k = base, 1
    while path.exists():
        k += 1
        path = base.with_name(f"{base.name}-{k}")
    return path


def make_run_dir(run_dir: Path, launches: list[Launch]) -> None:
    if run_dir.exists() and any(run_dir.iterdir()):
        raise LaunchError(
            f"--run-dir {run_dir}: already holds files; give a new folder (a reused PX4 folder starts with the "
            "last run's mission and parameters)"
        )
    try:
        for ln in launches:
            ln.cwd.mkdir(parents=True)
    except OSError as exc:
        raise LaunchError(f"--run-dir {run_dir}: cannot create it ({exc.strerror})") from None


def command_line(ln: Launch) -> str:
    env = " ".join(f"{k}={shlex.quote(v)}" for k, v in ln.env.items())
    return f"(cd {shlex.quote(str(ln.cwd))} && {env + ' ' if env else ''}{shlex.join(ln.argv)})"


# -- stopping ------------------------------------------------------------------------------
_stop_signal: list[int] = []


def _on_signal(signum: int, _frame: object) -> None:
    _stop_signal.append(signum)


def stopping() -> bool:
    return bool(_stop_signal)


def stop_all(running: list[Running], grace_s: float) -> tuple[int, int]:
    """SIGTERM every instance's process group, SIGKILL what is left after ``grace_s``; (stopped, killed)."""
    live = [r for r in running if r.proc.poll() is None]
    for r in live:
        _signal_group(r.proc, signal.SIGTERM)
    end = time.monotonic() + grace_s
    killed = 0
    for r in live:
        try:
            r.proc.wait(timeout=max(0.0, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            _signal_group(r.proc, signal.SIGKILL)
            r.proc.wait()
            killed += 1
    return len(live), killed


def _signal_group(proc: subprocess.Popen[bytes], sig: signal.Signals) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)  # its own session: the instance and anything it started


# -- readiness -----------------------------------------------------------------------------
def wait_ready(firmware: str, running: list[Running], timeout_s: float, t0: float) -> list[Running]:
    """Block until every instance is armable; the instances still not ready after ``timeout_s``."""
    try:
        from pymavlink import mavutil
    except ImportError:
        raise LaunchError("--wait-ready needs pymavlink: run from uavmission's venv or pip install pymavlink") from None
    gcs = _open_px4_gcs(mavutil) if firmware == "px4" else None
    end = time.monotonic() + timeout_s
    try:
        while not stopping() and time.monotonic() < end:
            pending = [r for r in running if r.ready_s is None]
            if not pending:
                return []
            for r in pending:
                if r.proc.poll() is not None:
                    return pending  # the supervisor reports the exit
                if firmware == "ardupilot":
                    _poll_ardupilot(mavutil, r)
                else:
                    _poll_px4_console(r)
                if r.ready_s is not None:
                    r.ready_s = time.monotonic() - t0
                    print(f"{r.launch.inst.name} armable after {r.ready_s:.1f} s", flush=True)
            if gcs is not None:
                _poll_px4_gcs(gcs, running, t0)
            time.sleep(0.1)
        return [r for r in running if r.ready_s is None]
    finally:
        for r in running:
            conn = r.extra.pop("conn", None)
            if conn is not None:
                conn.close()  # SERIAL1 is free again for a monitor
        if gcs is not None:
            gcs.close()


def _poll_ardupilot(mavutil: Any, r: Running) -> None:
    """On the instance's SERIAL1 (TCP 5762+10·i): ready once SYS_STATUS has the pre-arm bit and
    EKF_STATUS_REPORT an absolute horizontal position (arming alone does not need one, AUTO does:
    "Mode change to AUTO failed: requires position")."""
    conn = r.extra.get("conn")
    if conn is None:
        if time.monotonic() < r.extra.get("retry_at", 0.0):
            return
        port = 5762 + 10 * r.launch.inst.index
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                pass  # probe first: mavutil retries noisily on a closed port
            conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=254, source_component=190)
        except OSError:
            r.extra["retry_at"] = time.monotonic() + 1.0
            return
        r.extra.update(conn=conn, asked_at=0.0, prearm=False, position=False)
    if time.monotonic() - r.extra["asked_at"] > 5.0:  # ArduPilot streams nothing unasked
        r.extra["asked_at"] = time.monotonic()
        sysid = r.launch.inst.index + 1
        for msg_id in (MSG_SYS_STATUS, MSG_EKF_STATUS_REPORT):
            conn.mav.command_long_send(sysid, 1, MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 500000, 0, 0, 0, 0, 0)
    kinds = ["SYS_STATUS", "EKF_STATUS_REPORT", "STATUSTEXT"]
    while (msg := conn.recv_match(type=kinds, blocking=False)) is not None:
        kind = msg.get_type()
        if kind == "STATUSTEXT":
            r.last_text = str(msg.text).strip()
        elif kind == "SYS_STATUS":
            r.extra["prearm"] = bool(msg.onboard_control_sensors_health & msg.onboard_control_sensors_present
                                     & PREARM_BIT)  # fmt: skip
        else:
            flags = msg.flags
            r.extra["position"] = bool(flags & (EKF_POS_HORIZ_ABS | EKF_PRED_POS_HORIZ_ABS)) and not (
                flags & EKF_CONST_POS_MODE
            )
    if r.extra["prearm"] and r.extra["position"]:
        r.ready_s = 0.0
    elif r.extra["prearm"] and not r.last_text:
        r.last_text = "pre-arm checks pass, but no position estimate yet"


def _poll_px4_console(r: Running) -> None:
    try:
        text = r.log.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return
    if "Ready for takeoff" in text:
        r.ready_s = 0.0
    else:
        fails = [ln for ln in text.splitlines() if "Preflight Fail" in ln or "ERROR" in ln]
        if fails:
            r.last_text = fails[-1].strip()


def _open_px4_gcs(mavutil: Any) -> Any:
    """PX4's GCS link (all instances send it to 14550); None if that port is taken (QGroundControl)."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind(("127.0.0.1", PX4_GCS_PORT))
    except OSError:
        return None
    return mavutil.mavlink_connection(f"udpin:127.0.0.1:{PX4_GCS_PORT}", source_system=254)


def _poll_px4_gcs(gcs: Any, running: list[Running], t0: float) -> None:
    by_sysid = {r.launch.inst.index + 1: r for r in running}
    while (msg := gcs.recv_match(type=["SYS_STATUS", "STATUSTEXT"], blocking=False)) is not None:
        r = by_sysid.get(msg.get_srcSystem())
        if r is None or r.ready_s is not None:
            continue
        if msg.get_type() == "STATUSTEXT":
            r.last_text = str(msg.text).strip()
        elif msg.onboard_control_sensors_health & PREARM_BIT and msg.onboard_control_sensors_present & PREARM_BIT:
            r.ready_s = time.monotonic() - t0
            print(f"{r.launch.inst.name} armable after {r.ready_s:.1f} s", flush=True)


# -- main ----------------------------------------------------------------------------------
def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog=PROG, description=(__doc__ or "").splitlines()[0])
    ap.add_argument("firmware", choices=("ardupilot", "px4"))
    ap.add_argument("folder", type=Path, help="mission folder with plan.json")
    ap.add_argument("--binary", help="ArduPilot: the arducopter SITL binary (default: $ARDUCOPTER)")
    ap.add_argument("--defaults", help="ArduPilot: its copter.parm defaults file (default: $ARDUPILOT_DEFAULTS)")
    ap.add_argument("--build", help="PX4: the px4_sitl_default build folder with bin/px4 and etc/ (default: $PX4_SITL)")
    ap.add_argument("--speedup", type=float, default=1.0, help="simulation speed-up (ArduPilot --speedup, "
                    "PX4 PX4_SIM_SPEED_FACTOR)")  # fmt: skip
    ap.add_argument("--run-dir", type=Path,
                    help="a new folder for every instance's working directory and console log "
                    "(default: a new uavmission-sitl-<firmware>-<time> in the system temp dir)")  # fmt: skip
    ap.add_argument("--base-port", type=int, default=14540, help="ArduPilot: instance i sends to this + i")
    ap.add_argument("--home-alt-m", type=float, default=0.0, help="ArduPilot: home altitude AMSL (PX4 1.15 ignores it)")
    ap.add_argument("--heading-deg", type=float, default=0.0, help="ArduPilot: heading at home")
    ap.add_argument("--wait-ready", action="store_true", help="print 'ready' once every vehicle is armable")
    ap.add_argument("--ready-timeout-s", type=float, default=180.0, help="give up waiting after this long")
    ap.add_argument("--stop-grace-s", type=float, default=10.0, help="SIGKILL instances still running this long "
                    "after SIGTERM")  # fmt: skip
    ap.add_argument("--dry-run", action="store_true", help="print the commands, start and create nothing")
    args = ap.parse_args(argv)
    if args.firmware == "px4" and args.base_port != 14540:
        ap.error("PX4 instances always send to 14540+i; --base-port applies to ArduPilot only")
    if not args.speedup > 0:
        ap.error(f"--speedup {args.speedup:g}: expected a number > 0")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        return launch(args)
    except LaunchError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2


def launch(args: argparse.Namespace) -> int:
    insts = instances(args.folder)
    if args.dry_run:
        args.binary = args.binary or os.environ.get("ARDUCOPTER") or "arducopter"
        args.defaults = args.defaults or os.environ.get("ARDUPILOT_DEFAULTS") or "copter.parm"
        args.build = args.build or os.environ.get("PX4_SITL") or "build/px4_sitl_default"
    else:
        check_inputs(args)
    run_dir = (args.run_dir or default_run_dir(args.firmware)).absolute()
    build = ardupilot if args.firmware == "ardupilot" else px4
    launches = [build(inst, args, run_dir) for inst in insts]
    print(f"# run folder: {run_dir}")
    for ln in launches:
        print(f"# {ln.inst.name} -> udp 127.0.0.1:{ln.port}, system id {ln.inst.index + 1}; monitor: {ln.monitor}")
        print(command_line(ln))
    if args.dry_run:
        return 0
    make_run_dir(run_dir, launches)
    (run_dir / "commands.txt").write_text("".join(command_line(ln) + "\n" for ln in launches), encoding="utf-8")
    _stop_signal.clear()
    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    running: list[Running] = []
    t0 = time.monotonic()
    try:
        for ln in launches:
            log = ln.cwd / "console.log"
            with log.open("wb") as out:
                proc = subprocess.Popen(
                    ln.argv, cwd=ln.cwd, env={**os.environ, **ln.env}, stdout=out, stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL, start_new_session=True,  # its own group: we stop it, not the tty
                )  # fmt: skip
            running.append(Running(launch=ln, proc=proc, log=log))
        print(f"{len(running)} instances running; Ctrl-C or SIGTERM stops them", flush=True)
        if args.wait_ready and not stopping():
            late = wait_ready(args.firmware, running, args.ready_timeout_s, t0)
            if late and not stopping() and all(r.proc.poll() is None for r in running):
                for r in late:
                    why = f": {r.last_text}" if r.last_text else ""
                    print(f"{PROG}: error: {r.launch.inst.name} not armable after {args.ready_timeout_s:g} s{why} "
                          f"(console: {r.log})", file=sys.stderr)  # fmt: skip
                return 1
            if not late:
                slowest = max(r.ready_s or 0.0 for r in running)
                print(f"ready: {len(running)} vehicles armable after {slowest:.1f} s", flush=True)
        while not stopping():
            dead = [r for r in running if r.proc.poll() is not None]
            if dead:
                for r in dead:
                    print(f"{PROG}: error: {r.launch.inst.name} exited with code {r.proc.returncode} "
                          f"(console: {r.log}); stopping the others", file=sys.stderr)  # fmt: skip
                return 1
            time.sleep(0.2)
        return 0
    finally:
        stopped, killed = stop_all(running, args.stop_grace_s)
        for s, handler in previous.items():
            signal.signal(s, handler)
        how = f" ({killed} killed after {args.stop_grace_s:g} s)" if killed else ""
        print(f"stopped {stopped} instances{how}; logs in {run_dir}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
