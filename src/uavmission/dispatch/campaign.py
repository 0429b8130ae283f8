"""Fly a campaign: every vehicle's sorties in order, a battery swap between them (``uavmission fly``).

The policies, in one place:

- **Start.** Every vehicle with sorties left is connected, its next sortie uploaded, read back and
  checked as ``upload --start`` does (on its pad, disarmed, on the ground, battery for the sortie plus
  the reserve). Only when all passed does the campaign clock start; otherwise nothing is started (fix
  the vehicle and run again). The campaign clock counts plan seconds, ``speedup`` of them per wall
  second; a resumed campaign's clock starts at the take-off time of the earliest sortie left, so the
  sorties left keep their planned offsets.
- **On time, never early.** A sortie is started at its planned ``takeoff_s`` on the campaign clock,
  even if its vehicle is ready sooner. A vehicle not ready then (landed late, a slower swap) starts it
  as soon as it is ready, and the delay is said: the planned separation holds only for sorties started
  on time.
- **Between sorties.** A vehicle that flew and is disarmed on the ground has landed. It is ready for its
  next sortie once it reports a battery of at least that sortie's ``energy_pct`` plus the reserve, or,
  when its battery reading did not drop during the flight (no battery model), ``swap_s`` plan seconds
  after landing. Then the sortie is uploaded, verified and checked, and started at its time. Switched
  off for the swap, a landed vehicle may be silent for up to ``swap_timeout_s`` wall seconds.
- **Failures are per vehicle.** Silent in the air for ``lost_after_s``, an upload or a check refused,
  arming refused, not in the air ``takeoff_timeout_s`` after its start, landed before its mission reached
  its last waypoint (by MISSION_CURRENT, when the vehicle reports it): that vehicle's sorties left are
  not flown, the other vehicles go on.
- **Replan** (``replan``, ``fly --replan``): when a vehicle fails after the clock started, the cells it
  did not fly (of the sortie it was flying, from the first waypoint it had not reached, and of its sorties
  not started) are handed to the replanning stage (:mod:`uavmission.replan`, in a thread: the vehicles are
  watched meanwhile), which writes new sorties for the vehicles still answering into the folder; each is
  appended to its vehicle's sorties and flown like them (a vehicle done already flies again). The
  dropped sorties are reported "replanned" (plan.json's ``replanned`` says so, and a rerun does not fly
  them); the campaign is done when every sortie has landed or was replanned.
- **Stop** (:meth:`Campaign.request_stop`, Ctrl-C): no new sortie is started; the vehicles in the air
  fly their missions on and are watched until they land. ``quit`` ends at once.
- **Resume.** Each start and landing is written to ``campaign.json`` (:mod:`.campaign_state`); a rerun
  skips the sorties that landed. A sortie started whose landing was not seen is watched until it lands
  when its vehicle is in the air, else counted as flown (``refly`` names sorties to fly again).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..errors import UavMissionError
from ..mission import MavCmd
from ..replan import Dropped, Replanned, ReplanResult
from .campaign_state import FAILED, LANDED, STARTED, CampaignState, SortieRecord, now_iso, plan_digest
from .errors import PreflightError, StartError
from .link import Retry, VehicleLink
from .missions import DroneMission, load_missions
from .upload import IN_AIR_ALT_M, IN_AIR_STATES, SETTLE_S, open_links, preflight, start_armed
from .upload import _upload_one as upload_one

log = logging.getLogger(__name__)
POLL_S = 0.1
ANSWERING_S = 3.0  # heartbeats come at 1 Hz: one within this long and the vehicle answers
DROPPED_PCT = 0.5  # a battery reading that fell this much in flight follows the battery
REPLAN_LEAD_S = 3.0  # wall seconds a replanned sortie needs before its take-off (upload, checks)

Replanner = Callable[[Dropped, list[str], float], ReplanResult]  # (dropped, vehicles left, not before s)


@dataclass(frozen=True, kw_only=True)
class CampaignOptions:
    speedup: float = 1.0
    swap_s: float = 120.0  # plan seconds after landing, for a vehicle whose battery reading does not drop
    retry: Retry = field(default_factory=Retry)
    connect_timeout_s: float = 10.0
    max_start_offset_m: float = 10.0
    lost_after_s: float = 10.0  # wall seconds without a heartbeat in the air (or waiting to start): failed
    swap_timeout_s: float = 600.0  # wall seconds without a heartbeat after landing: failed
    takeoff_timeout_s: float = 30.0  # wall seconds from the start until it must be in the air
    late_tolerance_s: float = 1.0  # plan seconds a start may trail its plan unremarked


@dataclass(kw_only=True)
class VehicleRun:
    """One vehicle's part of the campaign, as the live table shows it (updated as it goes)."""

    name: str
    endpoint: str
    sorties: list[DroneMission]
    todo: list[DroneMission] = field(default_factory=list)  # not flown yet, in order
    state: str = "waiting"
    detail: str = ""
    current: DroneMission | None = None
    done_items: int = 0
    next_start_s: float | None = None  # planned take-off of the next sortie, campaign seconds
    error: str | None = None
    link: VehicleLink | None = None
    in_air_at_start: bool = False  # resumed while flying a sortie started by an earlier run
    landed_at: float | None = None  # monotonic
    battery_dropped: bool = False
    flown: list[str] = field(default_factory=list)  # landed in this run

    @property
    def battery_pct(self) -> float | None:
        return self.link.state.battery_pct if self.link is not None else None

    @property
    def items(self) -> int:
        return len(self.current.items) if self.current is not None else 0

    @property
    def sortie_label(self) -> str:
        m = self.current or (self.todo[0] if self.todo else None)
        k = m.sortie if m is not None else len(self.sorties)
        return f"{k}/{len(self.sorties)}"


@dataclass(frozen=True, kw_only=True)
class SortieOutcome:
    name: str
    vehicle: str
    sortie: int
    sorties: int
    result: str  # landed, landed earlier, in the air, failed, not flown, replanned
    reason: str = ""
    late_s: float | None = None

    @property
    def flown(self) -> bool:
        return self.result in ("landed", "landed earlier")

    @property
    def done(self) -> bool:
        """Flown, or its cells handed to other vehicles' sorties (``replanned``)."""
        return self.flown or self.result == "replanned"


@dataclass(frozen=True, kw_only=True)
class CampaignReport:
    outcomes: list[SortieOutcome]
    vehicles: list[VehicleRun]
    started: bool  # the campaign clock started (else nothing was started)
    stopped: bool  # a stop was requested
    quit: bool  # ... and it ended at once
    elapsed_s: float

    @property
    def ok(self) -> bool:
        return all(o.done for o in self.outcomes)


def _in_air(link: VehicleLink) -> bool:
    st = link.state
    if st.landed_state in IN_AIR_STATES:
        return True
    return st.landed_state in (None, "UNKNOWN") and st.alt_rel_m is not None and st.alt_rel_m > IN_AIR_ALT_M


class Campaign:
    """``await Campaign(fleet, state, options).run()``; ``fleet``: (vehicle, endpoint, its sorties in order)."""

    def __init__(
        self,
        fleet: list[tuple[str, str, list[DroneMission]]],
        state: CampaignState,
        options: CampaignOptions,
        *,
        progress: Callable[[str, str], None] | None = None,
        refly: Collection[str] = (),
        replan: Replanner | None = None,
        replanned: Mapping[str, Replanned] | None = None,
    ) -> None:
        self.options = options
        self.state = state
        self.vehicles = [VehicleRun(name=n, endpoint=ep, sorties=list(s)) for n, ep, s in fleet]
        self._progress = progress
        self.refly = set(refly)
        self.replan = replan
        self.replanned = {k: v for k, v in (replanned or {}).items() if k not in self.refly}
        self._tasks: dict[str, asyncio.Task[None]] = {}  # each vehicle's sorties
        self._replans: list[asyncio.Task[None]] = []
        self._replan_lock = asyncio.Lock()
        self.stop = asyncio.Event()
        self.quit = asyncio.Event()
        self.t0: float | None = None  # monotonic when the campaign clock started
        self.shift_s = 0.0  # the campaign clock at t0
        self.started_at = time.monotonic()

    # -- the clock -----------------------------------------------------------------------
    def clock_s(self) -> float | None:
        """Campaign seconds now (None before the clock started)."""
        if self.t0 is None:
            return None
        return self.shift_s + (time.monotonic() - self.t0) * self.options.speedup

    def wall_at(self, takeoff_s: float) -> float:
        assert self.t0 is not None
        return self.t0 + (takeoff_s - self.shift_s) / self.options.speedup

    def say(self, vehicle: str, line: str) -> None:
        if self._progress is not None:
            self._progress(vehicle, line)

    def request_stop(self) -> None:
        """Start no new sortie; say which vehicles fly on."""
        if self.stop.is_set():
            return
        self.stop.set()
        flying = [f"{v.name} (sortie {v.sortie_label})" for v in self.vehicles if v.state in ("arming", "flying")]
        if flying:
            self.say("", f"stopping: no new sortie will be started; {', '.join(flying)} in the air fly their "
                         "missions on; waiting for them to land (interrupt again to quit now)")  # fmt: skip
        else:
            self.say("", "stopping: no new sortie will be started")

    # -- the run -------------------------------------------------------------------------
    async def run(self) -> CampaignReport:
        t_start = time.monotonic()
        for name in self.refly:
            self.state.forget(name)
        for v in self.vehicles:
            v.todo = [m for m in v.sorties if self.state.status(m.name) != LANDED and m.name not in self.replanned]
            v.state = "waiting" if v.todo else "done"
        active = [v for v in self.vehicles if v.todo]
        if not active:
            return self._report(t_start)
        self.state.begin_run()
        result = "not started"
        links: dict[str, VehicleLink] = {}
        try:
            for v in active:
                v.state = "connecting"
            links, rows = await open_links(
                [(v.name, v.endpoint) for v in active], self.options.connect_timeout_s, self.say
            )
            for v in active:
                v.link = links.get(v.name)
                if v.name in rows and rows[v.name].error:
                    v.state, v.error = "failed", rows[v.name].error
            if any(v.link is None for v in active):
                for v in active:
                    if v.error is None:
                        v.state, v.detail = "not started", "another vehicle failed before the start"
            elif await self._prepare_all(active):
                self._start_clock(active)
                result = await self._fly_all(active)
        except asyncio.CancelledError:
            if not self.quit.is_set():  # cancelled as a way to quit: report; else not ours to swallow
                raise
        finally:
            for link in links.values():
                with contextlib.suppress(Exception):
                    await link.aclose()
            report = self._report(t_start)
            if self.quit.is_set():
                result = "interrupted"
            elif result != "not started":
                left = sum(1 for o in report.outcomes if not o.done)
                result = "done" if not left else ("interrupted" if self.stop.is_set() else f"{left} not flown")
            self.state.end_run(result)
        return report

    async def _prepare_all(self, active: list[VehicleRun]) -> bool:
        """Streams, the resumed sorties, then every first sortie uploaded and checked; False: one failed."""
        await asyncio.gather(*(v.link.request_streams() for v in active if v.link is not None))
        end = time.monotonic() + SETTLE_S
        while time.monotonic() < end and any(
            v.link is not None and (v.link.state.armed is None or v.link.state.landed_state is None) for v in active
        ):
            await asyncio.sleep(POLL_S)
        for v in active:
            m = v.todo[0]
            assert v.link is not None
            if self.state.status(m.name) != STARTED:
                continue
            if v.link.state.armed and _in_air(v.link):
                v.in_air_at_start = True
                self.say(v.name, f"{m.name} was started by an earlier run and is in the air: watching it land")
            else:
                note = "started by an earlier run, found on the ground: counted as flown"
                self.state.update(m.name, status=LANDED, note=note)
                self.say(v.name, f"{m.name} {note} (--refly {m.name} flies it again)")
                v.todo.pop(0)
                if not v.todo:
                    v.state = "done"
        todo = [v for v in active if v.todo and not v.in_air_at_start]
        errors = await asyncio.gather(*(self._prepare(v, v.todo[0]) for v in todo))
        bad = [(v, e) for v, e in zip(todo, errors, strict=True) if e is not None]
        for v, err in bad:
            v.state, v.error = "failed", err
        if bad:
            for v in active:
                if v.error is None and v.state != "done":
                    v.state, v.detail = "not started", "another vehicle failed before the start"
            return False
        return True

    def _start_clock(self, active: list[VehicleRun]) -> None:
        firsts = [v.todo[1 if v.in_air_at_start else 0].takeoff_s for v in active if len(v.todo) > v.in_air_at_start]
        self.shift_s = min(firsts, default=0.0)
        self.t0 = time.monotonic()
        if any(self.state.status(m.name) is not None for v in self.vehicles for m in v.sorties):
            flown = sum(1 for v in self.vehicles for m in v.sorties if self.state.status(m.name) == LANDED)
            total = sum(len(v.sorties) for v in self.vehicles)
            self.say("", f"resuming: {flown} of {total} sorties flown before; the campaign clock restarts at "
                         f"t={self.shift_s:g} s, the earliest take-off left")  # fmt: skip
        else:
            self.say("", f"campaign clock started (speedup {self.options.speedup:g})")

    async def _fly_all(self, active: list[VehicleRun]) -> str:
        for v in active:
            if v.todo:
                self._tasks[v.name] = asyncio.create_task(self._fly_vehicle(v, prepared=not v.in_air_at_start))
        quit_wait = asyncio.create_task(self.quit.wait())
        try:
            while True:  # a replan may start a vehicle's task again: wait for what runs now
                waiting: set[asyncio.Task[Any]] = {t for t in [*self._tasks.values(), *self._replans] if not t.done()}
                if not waiting:
                    break
                done, _ = await asyncio.wait(waiting | {quit_wait}, return_when=asyncio.FIRST_COMPLETED)
                if quit_wait in done:
                    break
        finally:
            quit_wait.cancel()
            tasks = [*self._tasks.values(), *self._replans]
            for t in tasks:
                t.cancel()
            for t in tasks:
                with contextlib.suppress(asyncio.CancelledError):
                    await t
        return "flown"

    # -- one vehicle ---------------------------------------------------------------------
    def _fail(self, v: VehicleRun, reason: str) -> None:
        v.state, v.error, v.detail = "failed", reason, ""
        left = ", ".join(m.name for m in v.todo)
        replan = self.replan is not None and self.t0 is not None and not self.stop.is_set() and bool(v.todo)
        note = "; replanning its cells left" if replan else ""
        self.say(v.name, f"failed: {reason}" + (f"; not flown: {left}{note}" if left else ""))
        if replan:
            self._replans.append(asyncio.create_task(self._replan(v, self._dropped(v, reason))))

    def _dropped(self, v: VehicleRun, reason: str) -> Dropped:
        """What ``v`` leaves: its sorties not flown and, of the one it was flying, the waypoints it reached."""
        m = v.todo[0]
        reached = 0
        if v.current is not None and v.current.name == m.name:  # the items before the one it was at are done
            reached = sum(1 for it in m.items[: v.done_items] if it.command == MavCmd.NAV_WAYPOINT)
        return Dropped(vehicle=v.name, sorties=tuple(x.name for x in v.todo), reached=reached,
                       at_s=self.clock_s() or 0.0, reason=reason)  # fmt: skip

    async def _replan(self, v: VehicleRun, dropped: Dropped) -> None:
        """Hand ``dropped`` to the replanner; fly the sorties it adds (see the module docstring)."""
        assert self.replan is not None
        async with self._replan_lock:  # one at a time: each works on the plan.json the last one wrote
            left = [u.name for u in self.vehicles if u.error is None and u.link is not None]
            not_before_s = (self.clock_s() or 0.0) + REPLAN_LEAD_S * self.options.speedup
            try:
                result = await asyncio.to_thread(self.replan, dropped, left, not_before_s)
                missions = await asyncio.to_thread(load_missions, self.state.folder) if result.new else []
            except UavMissionError as exc:
                self.say("", f"replan failed: {exc}; {', '.join(dropped.sorties)} not flown")
                return
            except Exception as exc:  # the vehicles fly on whatever went wrong here
                log.exception("replan")
                self.say("", f"replan failed: unexpected error {exc!r}; {', '.join(dropped.sorties)} not flown")
                return
            for line in result.lines:
                self.say("", line)
            if not result.new:
                return
            self.state.plan_sha256 = plan_digest(self.state.folder)
            self.state.save()
            self.replanned.update(result.sorties)
            self._adopt(missions, [n.name for n in result.new])

    def _adopt(self, missions: list[DroneMission], new: list[str]) -> None:
        """The folder's sorties as reloaded after a replan: ``new`` appended to their vehicles, whose task
        runs again if it had ended."""
        by_name = {m.name: m for m in missions}
        for u in self.vehicles:
            mine = [by_name[n] for n in new if by_name[n].vehicle_name == u.name]
            if not mine:
                continue
            u.sorties = [by_name.get(m.name, m) for m in u.sorties] + mine
            u.todo = [by_name.get(m.name, m) for m in u.todo] + mine
            task = self._tasks.get(u.name)
            if u.error is None and (task is None or task.done()):
                self._tasks[u.name] = asyncio.create_task(self._fly_vehicle(u, prepared=False))

    async def _prepare(self, v: VehicleRun, m: DroneMission) -> str | None:
        """Upload, read back and check ``m``; the reason it failed, or None."""
        link = v.link
        assert link is not None
        say = self._teller(v)
        v.current, v.done_items, v.next_start_s = m, 0, m.takeoff_s
        v.state, v.detail = "uploading", m.name
        row = await upload_one(link, m, self.options.retry, say)
        if row.error is not None:
            return row.error
        v.state = "checking"
        failed = await preflight(link, m, max_offset_m=self.options.max_start_offset_m, retry=self.options.retry,
                                 say=say)  # fmt: skip
        if failed:
            return PreflightError(link.endpoint, failed).reason
        v.state, v.detail = "scheduled", ""
        return None

    def _teller(self, v: VehicleRun) -> Callable[[str], None]:
        return lambda line: self.say(v.name, line)

    async def _fly_vehicle(self, v: VehicleRun, *, prepared: bool) -> None:
        try:
            await self._fly_sorties(v, prepared=prepared)
        except Exception as exc:  # a vehicle fails alone, even on what we did not foresee
            log.exception("%s: campaign", v.name)
            self._fail(v, f"unexpected error: {exc!r}")

    async def _fly_sorties(self, v: VehicleRun, *, prepared: bool) -> None:
        first = True
        while v.todo:
            m = v.todo[0]
            if first and v.in_air_at_start:
                v.current, v.done_items = m, 0
                v.in_air_at_start = False  # watched once: a task started again by a replan does not
                if not await self._watch_flight(v, m, resumed=True):
                    return
            else:
                if not (first and prepared):
                    if not await self._wait_ready(v, m):
                        return
                    if self.stop.is_set():
                        v.state, v.detail = "stopped", ""
                        return
                    err = await self._prepare(v, m)
                    if err is not None:
                        self._fail(v, err)
                        return
                if not await self._start(v, m) or not await self._watch_flight(v, m):
                    return
            first = False
            v.todo.pop(0)
        v.state, v.detail, v.next_start_s = "done", "", None

    async def _wait_ready(self, v: VehicleRun, m: DroneMission) -> bool:
        """Until the vehicle is back on the ground with a fresh battery (see the module docstring)."""
        link = v.link
        assert link is not None
        o = self.options
        need = m.battery_needed_pct
        landed_at = v.landed_at or time.monotonic()
        v.state, v.current, v.next_start_s, v.done_items = "swapping", None, m.takeoff_s, 0
        while True:
            if self.stop.is_set():
                v.state, v.detail = "stopped", ""
                return False
            st, now = link.state, time.monotonic()
            silent_s = now - max(st.heard_at or landed_at, landed_at)
            if silent_s > o.swap_timeout_s:
                why = f"no heartbeat for {silent_s:.0f} s since it landed (--swap-timeout-s {o.swap_timeout_s:g})"
                self._fail(v, why)
                return False
            if silent_s > ANSWERING_S:
                v.detail = f"no heartbeat for {silent_s:.0f} s (switched off for the swap?)"
            elif st.armed or _in_air(link):
                v.detail = "armed or in the air: waiting for it to stand disarmed on the ground"
            elif v.battery_dropped and need is not None and st.battery_pct is not None:
                if st.battery_pct >= need:
                    self.say(v.name, f"battery {st.battery_pct:.0f} % >= {need:.0f} % for {m.name}: ready")
                    return True
                v.detail = f"battery {st.battery_pct:.0f} % < {need:.0f} % for {m.name}: waiting for the swap"
            else:
                left_s = landed_at + o.swap_s / o.speedup - now
                if left_s <= 0:
                    self.say(v.name, f"{o.swap_s:g} s since landing (battery reading unchanged in flight): ready")
                    return True
                v.detail = f"swap: {left_s * o.speedup:.0f} s left (battery reading unchanged in flight)"
            await asyncio.sleep(POLL_S)

    async def _start(self, v: VehicleRun, m: DroneMission) -> bool:
        """Arm and start ``m`` at its planned take-off (later only if the vehicle was not ready)."""
        link = v.link
        assert link is not None
        o = self.options
        planned = self.wall_at(m.takeoff_s)
        v.state, v.next_start_s = "scheduled", m.takeoff_s
        while time.monotonic() < planned:
            if self.stop.is_set():
                v.state, v.detail = "stopped", ""
                return False
            silent_s = time.monotonic() - (link.state.heard_at or planned)
            if silent_s > o.lost_after_s:
                self._fail(v, f"no heartbeat for {silent_s:.0f} s while waiting for the start of {m.name}")
                return False
            v.detail = f"{m.name} in {(planned - time.monotonic()) * o.speedup:.0f} s"
            await asyncio.sleep(min(POLL_S, max(0.0, planned - time.monotonic())))
        if self.stop.is_set():
            v.state, v.detail = "stopped", ""
            return False
        v.state, v.detail = "arming", m.name
        link.state.mission_seq = link.state.reached_seq = None  # the last sortie's, until the vehicle says
        say = self._teller(v)
        try:
            await link.arm(o.retry, vehicle=v.name, progress=say)
        except StartError as exc:
            self._fail(v, exc.reason)
            return False
        err = await start_armed(link, o.retry, vehicle=v.name, say=say)
        if err is not None:
            await link.disarm()
            self._fail(v, err.reason)
            return False
        clock = self.clock_s() or 0.0
        late_s = max(0.0, clock - m.takeoff_s)
        v.next_start_s = None
        self.state.put(
            m.name,
            SortieRecord(
                vehicle=v.name, sortie=m.sortie, status=STARTED, endpoint=v.endpoint, started=now_iso(),
                takeoff_s=m.takeoff_s, started_s=round(clock, 1), late_s=round(late_s, 1),
                battery_start_pct=link.state.battery_pct,
            ),
        )  # fmt: skip
        line = f"{m.name} started at t={clock:.1f} s (planned {m.takeoff_s:g} s)"
        if late_s > o.late_tolerance_s:
            line += f", {late_s:.1f} s late: separation from the other drones is not guaranteed for this sortie"
        self.say(v.name, line)
        return True

    async def _watch_flight(self, v: VehicleRun, m: DroneMission, *, resumed: bool = False) -> bool:
        """Until ``m`` has landed (True) or the vehicle is lost or never took off (False)."""
        link = v.link
        assert link is not None
        o = self.options
        st = link.state
        t_start = time.monotonic()
        flew = resumed
        first_seq = 1 if link.ardupilot else 0
        bat_start = st.battery_pct
        bat_low = bat_start  # the lowest reading in flight (at speedups a swap may come before the landing is seen)
        peak, seen_seq = 0, False
        v.state, v.detail, v.current = "flying", m.name, m
        while True:
            now = time.monotonic()
            silent_s = now - (st.heard_at or t_start)
            if silent_s > o.lost_after_s:
                reason = f"link lost in flight: no heartbeat for {silent_s:.0f} s (--lost-after-s {o.lost_after_s:g})"
                self.state.update(m.name, status=FAILED, error=reason)
                self._fail(v, reason)
                return False
            if st.armed and _in_air(link):
                flew = True
            if st.battery_pct is not None and flew:
                bat_low = st.battery_pct if bat_low is None else min(bat_low, st.battery_pct)
            if flew and (st.mission_seq is not None or st.reached_seq is not None):
                # items behind it: before the one it flies (MISSION_CURRENT), up to the last it reached
                behind = max(-1 if st.mission_seq is None else st.mission_seq - first_seq,
                             -1 if st.reached_seq is None else st.reached_seq - first_seq + 1)  # fmt: skip
                peak, seen_seq = max(peak, min(len(m.items), behind)), True
                v.done_items = peak
            if flew and st.armed is False and st.landed_state not in ("IN_AIR", "TAKING_OFF"):
                break
            if not flew and now - t_start > o.takeoff_timeout_s:
                reason = f"not in the air {now - t_start:.0f} s after the start of {m.name}"
                self.state.update(m.name, status=FAILED, error=reason)
                with contextlib.suppress(Exception):
                    await link.disarm()
                self._fail(v, reason)
                return False
            await asyncio.sleep(POLL_S)
        v.landed_at = time.monotonic()
        last_wp = max((k for k, it in enumerate(m.items) if it.command == MavCmd.NAV_WAYPOINT), default=-1)
        if seen_seq and peak <= last_wp:  # on the ground before its last waypoint: a failsafe, a pilot
            reason = (f"landed early: the mission was at item {peak + 1} of {len(m.items)} (its last waypoint is "
                      f"item {last_wp + 1})")  # fmt: skip
            self.state.update(m.name, status=FAILED, error=reason)
            v.state, v.current = "landed", m
            self._fail(v, reason)
            return False
        v.done_items = len(m.items)
        bat = bat_low
        v.battery_dropped = bat is not None and bat_start is not None and bat_start - bat >= DROPPED_PCT
        if m.name not in self.state.sorties:  # never: started by this run or an earlier one
            self.state.put(m.name, SortieRecord(vehicle=v.name, sortie=m.sortie, status=STARTED))
        self.state.update(m.name, status=LANDED, landed=now_iso(), battery_end_pct=bat)
        v.flown.append(m.name)
        line = f"{m.name} landed at t={self.clock_s() or 0.0:.1f} s (planned {m.land_s or 0.0:.1f} s)"
        if bat is not None:
            line += f", battery {bat:.0f} % at the lowest"
            if bat < m.reserve_pct:
                line += f" -- below the {m.reserve_pct:g} % reserve"
        self.say(v.name, line)
        v.state, v.detail, v.current = "landed", "", None
        return True

    # -- the report ----------------------------------------------------------------------
    def _report(self, t_start: float) -> CampaignReport:
        outcomes = [self._outcome(v, m) for v in self.vehicles for m in v.sorties]
        return CampaignReport(
            outcomes=outcomes, vehicles=self.vehicles, started=self.t0 is not None, stopped=self.stop.is_set(),
            quit=self.quit.is_set(), elapsed_s=time.monotonic() - t_start,
        )  # fmt: skip

    def _outcome(self, v: VehicleRun, m: DroneMission) -> SortieOutcome:
        rec = self.state.sorties.get(m.name)
        if m.name in v.flown:
            result, reason = "landed", ""
        elif m.name in self.replanned:
            moved = self.replanned[m.name]
            result, reason = "replanned" if moved.complete else "not flown", moved.note
        elif rec is not None and rec.status == LANDED:
            result, reason = "landed earlier", rec.note or ""
        elif rec is not None and rec.status == STARTED:
            result, reason = "in the air", "started; its landing was not seen"
        elif rec is not None and rec.status == FAILED:
            result, reason = "failed", rec.error or ""
        else:
            result, reason = "not flown", self._why_not(v)
        return SortieOutcome(
            name=m.name, vehicle=v.name, sortie=m.sortie, sorties=len(v.sorties), result=result, reason=reason,
            late_s=rec.late_s if rec is not None else None,
        )  # fmt: skip

    def _why_not(self, v: VehicleRun) -> str:
        if v.error is not None:
            return f"{v.name} failed: {v.error}"
        if self.t0 is None:
            return "nothing started: " + (v.detail or "a vehicle failed before the start")
        if self.stop.is_set():
            return "stopped before its start"
        return v.detail or v.state
