"""Upload 8 missions of ~100 items to 8 emulated autopilots: in parallel vs one by one.

    python benchmarks/bench_upload.py [--vehicles 8] [--items 100] [--firmware px4|ardupilot] [--repeat 3]

Everything runs over real UDP on 127.0.0.1 (emulated vehicles on their own
event loop in a thread, the uploader on the main one). Prints the figures;
asserts nothing.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import socket
import statistics
import threading
import time

from uavmission import mission as mi
from uavmission.dispatch import Retry, dispatch, port_url
from uavmission.dispatch.items import Home
from uavmission.dispatch.logs import route_mavsdk_logs
from uavmission.dispatch.missions import DroneMission
from uavmission.mission import FIRMWARE
from uavmission.sim import Fleet, FlightConfig, VehicleSpec


def free_base_port(n: int) -> int:
    for base in range(31000, 60000, 50):
        socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
        try:
            for k, s in enumerate(socks):
                s.bind(("127.0.0.1", base + k))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free port range")


def mission(name: str, lat: float, lon: float, items: int) -> DroneMission:
    wps = [mi.waypoint(lat + 1e-4 * (k % 10), lon + 1e-4 * (k // 10), 30.0, 1.0) for k in range(items - 3)]
    seq = [mi.takeoff(lat, lon, 30.0), mi.change_speed(5.0), *wps, mi.land(lat, lon)]
    return DroneMission(name=name, path=None, items=seq, home=Home(lat_deg=lat, lon_deg=lon))  # type: ignore[arg-type]


def run_fleet(fleet: Fleet, ready: threading.Event, stop_box: list[object]) -> None:
    async def main() -> None:
        stop = asyncio.Event()
        stop_box.extend([asyncio.get_running_loop(), stop])
        async with fleet:
            ready.set()
            await fleet.run(stop=stop)

    asyncio.run(main())


async def one_by_one(pairs: list[tuple[DroneMission, str]]) -> tuple[float, float]:
    """Wall time, and the sum of the transfers alone (without discovery)."""
    t0, transfer_s = time.perf_counter(), 0.0
    for pair in pairs:
        rep = await dispatch([pair], retry=Retry())
        assert rep.ok, rep
        transfer_s += rep.vehicles[0].upload_s
    return time.perf_counter() - t0, transfer_s


async def parallel(pairs: list[tuple[DroneMission, str]]) -> tuple[float, list[float]]:
    t0 = time.perf_counter()
    rep = await dispatch(pairs, retry=Retry())
    assert rep.ok, rep
    return time.perf_counter() - t0, [v.upload_s for v in rep.vehicles]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=8)
    ap.add_argument("--items", type=int, default=100)
    ap.add_argument("--firmware", choices=sorted(FIRMWARE), default="px4")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    route_mavsdk_logs()
    logging.getLogger("mavsdk").setLevel(logging.CRITICAL)
    base = free_base_port(args.vehicles)
    specs = [
        VehicleSpec(name=f"drone-{i + 1:02d}", system_id=i + 1, port=base + i, firmware=FIRMWARE[args.firmware],
                    home_lat_deg=51.788 + i * 1e-3, home_lon_deg=4.26, flight=FlightConfig(speed_m_s=5.0))
        for i in range(args.vehicles)
    ]  # fmt: skip
    pairs = [(mission(s.name, s.home_lat_deg, s.home_lon_deg, args.items), port_url(s.port)) for s in specs]
    fleet, ready, box = Fleet(specs, speedup=1.0), threading.Event(), []  # type: ignore[var-annotated]
    th = threading.Thread(target=run_fleet, args=(fleet, ready, box), daemon=True)
    th.start()
    ready.wait(30)
    try:
        seq_s, seq_xfer_s, par_s, per = [], [], [], []
        for _ in range(args.repeat):
            wall, xfer = asyncio.run(one_by_one(pairs))
            seq_s.append(wall)
            seq_xfer_s.append(xfer)
            total, each = asyncio.run(parallel(pairs))
            par_s.append(total)
            per.extend(each)
    finally:
        loop, stop = box
        loop.call_soon_threadsafe(stop.set)  # type: ignore[attr-defined]
        th.join(30)
    n_items = sum(len(m.items) for m, _ in pairs)
    print(f"{args.vehicles} vehicles x {args.items} items ({args.firmware}), upload + download + verify, "
          f"incl. discovery; median of {args.repeat}")  # fmt: skip
    print(f"  one by one : {statistics.median(seq_s):6.2f} s   (transfers alone {statistics.median(seq_xfer_s):.2f} s)")
    print(f"  parallel   : {statistics.median(par_s):6.2f} s   ({n_items} items)")
    print(f"  per vehicle (parallel, upload+download+verify only): median {statistics.median(per):.3f} s, "
          f"max {max(per):.3f} s")  # fmt: skip


if __name__ == "__main__":
    main()
