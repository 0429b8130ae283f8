"""Upload every drone's mission to its vehicle in parallel, verify, and start all together.

:func:`dispatch` never leaves a half-done fleet: each vehicle's failure is
reported with its endpoint and the others carry on; ``start`` arms and
starts only when every vehicle verified. Two endpoints answering with the
same system id both fail (a ground station could not tell them apart).
Drones on one link (``URL#sysid=N``) share one MAVSDK instance and each
gets the vehicle with its system id.
"""

from __future__ import annotations

import asyncio
import time
from collections import defaultdict
from dataclasses import dataclass, replace

from .endpoints import check_shared, key, split_sysid
from .errors import DuplicateSystemIdError, VehicleError, VerificationError
from .items import compare, to_raw
from .link import Retry, VehicleLink
from .missions import DroneMission


@dataclass(frozen=True, kw_only=True)
class VehicleReport:
    """One row of the upload table."""

    drone: str
    endpoint: str
    system_id: int | None = None
    autopilot: str = "-"
    items: int = 0
    verified: bool = False
    upload_s: float = 0.0
    started: bool = False
    error: str | None = None


@dataclass(frozen=True, kw_only=True)
class DispatchReport:
    vehicles: list[VehicleReport]
    start_requested: bool
    elapsed_s: float

    @property
    def ok(self) -> bool:
        good = all(v.verified and v.error is None for v in self.vehicles)
        return good and (not self.start_requested or all(v.started for v in self.vehicles))


async def _connect(endpoint: str, timeout_s: float) -> VehicleLink | VehicleError:
    try:
        return await VehicleLink.connect(endpoint, timeout_s=timeout_s)
    except VehicleError as exc:
        return exc


async def _connect_all(pairs: list[tuple[DroneMission, str]], timeout_s: float) -> list[VehicleLink | VehicleError]:
    """A link per drone, in order: one MAVSDK instance per link, its vehicles matched by system id."""
    check_shared([(m.name, ep) for m, ep in pairs])
    groups: dict[str, list[int]] = defaultdict(list)
    for i, (_, ep) in enumerate(pairs):
        groups[key(ep)].append(i)

    async def one(idx: list[int]) -> list[tuple[int, VehicleLink | VehicleError]]:
        base, sysid = split_sysid(pairs[idx[0]][1])
        if sysid is None:  # alone on its link (check_shared): its first autopilot, as ever
            return [(idx[0], await _connect(base, timeout_s))]
        sysids = [split_sysid(pairs[i][1])[1] or 0 for i in idx]
        got = await VehicleLink.connect_shared(base, sysids, timeout_s=timeout_s)
        return [(i, got[s]) for i, s in zip(idx, sysids, strict=True)]

    found = dict(pair for part in await asyncio.gather(*(one(ix) for ix in groups.values())) for pair in part)
    return [found[i] for i in range(len(pairs))]


async def _upload_one(link: VehicleLink, mission: DroneMission, retry: Retry) -> VehicleReport:
    t0 = time.perf_counter()
    raw = to_raw(mission.items, home_item=mission.home if link.ardupilot else None)
    row = VehicleReport(
        drone=mission.name, endpoint=link.endpoint, system_id=link.system_id,
        autopilot=link.autopilot_name, items=len(raw),
    )  # fmt: skip
    try:
        await link.upload(raw, retry, vehicle=mission.name)
        got = await link.download(retry, vehicle=mission.name)
        diffs = compare(raw, got, ardupilot=link.ardupilot)
        if diffs:
            raise VerificationError(link.endpoint, diffs, vehicle=mission.name)
    except VehicleError as exc:
        return replace(row, upload_s=time.perf_counter() - t0, error=exc.reason)
    return replace(row, verified=True, upload_s=time.perf_counter() - t0)


async def _start_one(link: VehicleLink, row: VehicleReport, retry: Retry) -> VehicleReport:
    try:
        await link.arm_and_start(retry, vehicle=row.drone)
    except VehicleError as exc:
        return replace(row, error=exc.reason)
    return replace(row, started=True)


async def dispatch(
    pairs: list[tuple[DroneMission, str]],
    *,
    start: bool = False,
    connect_timeout_s: float = 10.0,
    retry: Retry | None = None,
) -> DispatchReport:
    """Connect to every endpoint, upload and verify all missions in parallel, then maybe start;
    :class:`MatchError` (before connecting) if drones share a link without distinct system ids."""
    retry = retry or Retry()
    t0 = time.perf_counter()
    found = await _connect_all(pairs, connect_timeout_s)
    links: dict[str, VehicleLink] = {}
    rows: dict[str, VehicleReport] = {}
    by_id: dict[int, list[str]] = defaultdict(list)
    try:
        for (mission, ep), res in zip(pairs, found, strict=True):
            if isinstance(res, VehicleError):
                rows[mission.name] = VehicleReport(drone=mission.name, endpoint=ep, error=res.reason)
            else:
                links[mission.name] = res
                by_id[res.system_id].append(mission.name)
        for sysid, names in by_id.items():
            if len(names) < 2:
                continue
            for name in names:
                link = links.pop(name)
                others = ", ".join(_endpoint_of(pairs, n) for n in names if n != name)
                err = DuplicateSystemIdError(link.endpoint, sysid, others)
                rows[name] = VehicleReport(drone=name, endpoint=link.endpoint, system_id=sysid, error=err.reason)
                link.close()
        todo = [(m, links[m.name]) for m, _ in pairs if m.name in links]
        done = await asyncio.gather(*(_upload_one(link, m, retry) for m, link in todo))
        rows.update({r.drone: r for r in done})
        all_verified = all(r.verified for r in rows.values()) and len(rows) == len(pairs)
        if start and all_verified:
            started = await asyncio.gather(*(_start_one(links[n], rows[n], retry) for n in links))
            rows.update({r.drone: r for r in started})
    finally:
        for link in links.values():
            link.close()
    ordered = [rows[m.name] for m, _ in pairs]
    return DispatchReport(vehicles=ordered, start_requested=start, elapsed_s=time.perf_counter() - t0)


def _endpoint_of(pairs: list[tuple[DroneMission, str]], name: str) -> str:
    return next(ep for m, ep in pairs if m.name == name)


def format_table(report: DispatchReport) -> str:
    """The table ``uavmission upload`` prints."""
    head = ("vehicle", "endpoint", "sysid", "autopilot", "items", "verified", "seconds", "started", "result")
    body = [
        (
            r.drone, r.endpoint, str(r.system_id) if r.system_id is not None else "-", r.autopilot,
            str(r.items), "yes" if r.verified else "no", f"{r.upload_s:.2f}",
            "yes" if r.started else ("no" if report.start_requested else "-"), r.error or "ok",
        )
        for r in report.vehicles
    ]  # fmt: skip
    widths = [max(len(row[k]) for row in [head, *body]) for k in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in [head, *body]]
    return "\n".join(lines)
