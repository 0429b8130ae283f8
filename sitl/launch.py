#!/usr/bin/env python3
"""Start real SITL autopilots, one per drone of a mission folder, at the plan's start bases.

    python sitl/launch.py ardupilot missions/example --binary ~/ardupilot/build/sitl/bin/arducopter \
        --defaults ~/ardupilot/Tools/autotest/default_params/copter.parm
    python sitl/launch.py px4 missions/example --build ~/PX4-Autopilot/build/px4_sitl_default

Instance i (0-based, plan.json's drone order) stands at its drone's start
base and sends MAVLink to UDP 127.0.0.1:14540+i, so that
``uavmission upload missions/example --ports 14540-14547 --start`` finds it:

- ArduPilot: ``arducopter --model + --instance i --home LAT,LON,ALT,HDG
  --defaults copter.parm --sysid i+1 --serial0 udpclient:127.0.0.1:14540+i``,
  run in its own folder (it writes eeprom.bin and logs there).
- PX4 (SIH, no external simulator): ``PX4_SYS_AUTOSTART=10040
  PX4_SIM_MODEL=sihsim_quadx PX4_HOME_LAT=.. PX4_HOME_LON=.. PX4_HOME_ALT=..
  BUILD/bin/px4 -i i -d BUILD/etc`` in ``BUILD/instance_i`` (as PX4's
  Tools/simulation/sitl_multiple_run.sh does); PX4 instance i sends its
  offboard/API link to 14540+i and has system id i+1 by itself.

``--dry-run`` prints the commands and starts nothing. Ctrl-C stops every
instance this script started. Standard library only.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True, kw_only=True)
class Instance:
    name: str
    index: int
    lat_deg: float
    lon_deg: float


@dataclass(frozen=True, kw_only=True)
class Launch:
    argv: list[str]
    env: dict[str, str]
    cwd: Path


def instances(folder: Path) -> list[Instance]:
    doc = json.loads((folder / "plan.json").read_text(encoding="utf-8"))
    bases = {b["name"]: b for b in doc["bases"]}
    return [
        Instance(name=d["name"], index=i, lat_deg=bases[d["start_base"]]["lat_deg"],
                 lon_deg=bases[d["start_base"]]["lon_deg"])
        for i, d in enumerate(doc["drones"])
    ]  # fmt: skip


def ardupilot(inst: Instance, args: argparse.Namespace) -> Launch:
    port = args.base_port + inst.index
    argv = [
        str(args.binary), "--model", "+", "--speedup", str(args.speedup), "--instance", str(inst.index),
        "--home", f"{inst.lat_deg:.8f},{inst.lon_deg:.8f},{args.home_alt_m:g},{args.heading_deg:g}",
        "--sysid", str(inst.index + 1), "--serial0", f"udpclient:127.0.0.1:{port}",
    ]  # fmt: skip
    if args.defaults:
        argv += ["--defaults", str(args.defaults)]
    return Launch(argv=argv, env={}, cwd=args.runs / f"ardupilot-{inst.index}")


def px4(inst: Instance, args: argparse.Namespace) -> Launch:
    build = Path(args.build)
    env = {
        "PX4_SYS_AUTOSTART": "10040",
        "PX4_SIM_MODEL": "sihsim_quadx",
        "PX4_HOME_LAT": f"{inst.lat_deg:.8f}",
        "PX4_HOME_LON": f"{inst.lon_deg:.8f}",
        "PX4_HOME_ALT": f"{args.home_alt_m:g}",
    }
    argv = [str(build / "bin" / "px4"), "-i", str(inst.index), "-d", str(build / "etc")]
    return Launch(argv=argv, env=env, cwd=build / f"instance_{inst.index}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("firmware", choices=("ardupilot", "px4"))
    ap.add_argument("folder", type=Path, help="mission folder with plan.json")
    ap.add_argument("--binary", default="arducopter", help="ArduPilot: the arducopter SITL binary")
    ap.add_argument("--defaults", help="ArduPilot: Tools/autotest/default_params/copter.parm")
    ap.add_argument("--speedup", type=float, default=1.0, help="ArduPilot: SITL speed-up")
    ap.add_argument("--build", default="build/px4_sitl_default", help="PX4: the px4_sitl_default build folder")
    ap.add_argument("--runs", type=Path, default=Path("sitl-runs"), help="ArduPilot: per-instance run folders")
    ap.add_argument("--base-port", type=int, default=14540)
    ap.add_argument("--home-alt-m", type=float, default=0.0, help="home altitude AMSL")
    ap.add_argument("--heading-deg", type=float, default=0.0)
    ap.add_argument("--dry-run", action="store_true", help="print the commands, start nothing")
    args = ap.parse_args(argv)
    if args.firmware == "px4" and args.base_port != 14540:
        ap.error("PX4 instances always send to 14540+i; --base-port applies to ArduPilot only")
    build = ardupilot if args.firmware == "ardupilot" else px4
    launches = [(inst, build(inst, args)) for inst in instances(args.folder)]
    for inst, ln in launches:
        env = " ".join(f"{k}={shlex.quote(v)}" for k, v in ln.env.items())
        print(f"# {inst.name} -> udp 127.0.0.1:{args.base_port + inst.index}")
        print(f"(mkdir -p {shlex.quote(str(ln.cwd))} && cd {shlex.quote(str(ln.cwd))} && "
              f"{env + ' ' if env else ''}{shlex.join(ln.argv)})")  # fmt: skip
    if args.dry_run:
        return 0
    procs = []
    try:
        for _, ln in launches:
            ln.cwd.mkdir(parents=True, exist_ok=True)
            log = (ln.cwd / "sitl.log").open("w")
            procs.append(subprocess.Popen(ln.argv, cwd=ln.cwd, env={**os.environ, **ln.env}, stdout=log,
                                          stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL))  # fmt: skip
            log.close()
        print(f"{len(procs)} instances running; Ctrl-C stops them", flush=True)
        while all(p.poll() is None for p in procs):
            time.sleep(0.5)
        print("an instance exited; stopping the others", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


if __name__ == "__main__":
    sys.exit(main())
