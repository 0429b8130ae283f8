"""``campaign.json``: what ``uavmission fly`` has flown of a campaign folder, so that a rerun resumes.

    tool "uavmission", kind "campaign", schema 1
    plan_sha256        the plan.json it is about (a different plan.json: refused, unless that one
                       extends it: ``fly --replan`` added sorties, and its last ``replanned`` record
                       names this digest as ``from_sha256``; fly records the new digest at once)
    runs[{started, ended, result}]
                       each ``fly`` run: ISO 8601 wall-clock times; result "done", "interrupted",
                       "not started" or "N not flown"
    sorties{NAME: {vehicle, sortie, status, endpoint, started, landed, takeoff_s, started_s,
                   late_s, battery_start_pct, battery_end_pct, note, error}}
                       status "started": started, its landing not seen (fly ended while it flew);
                       "landed": flown; "failed": started, then lost or not in the air (flown again
                       by the next run). takeoff_s: the planned take-off on the campaign clock,
                       started_s: the campaign clock when it was started, late_s the difference.

It is written whole after every change (a temporary file, then :func:`os.replace`), so an
interrupted ``fly`` leaves the last consistent state. The plan folder writer counts it as its
own: a re-plan of the folder removes it with the old plan's tracks (it described the old plan).
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import os
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from ..errors import MissionFileError, OutputError
from ..manifest import MANIFEST

CAMPAIGN = "campaign.json"
SCHEMA = 1
STARTED, LANDED, FAILED = "started", "landed", "failed"


def now_iso() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def extended_from(folder: Path) -> str | None:
    """The digest of the plan.json the folder's plan.json extends by its last ``replanned`` record (None: none).

    ``fly --replan`` writes plan.json, then campaign.json with the new digest; a ``fly`` ended between the two
    left campaign.json naming the plan.json before."""
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        last = (doc.get("replanned") or [None])[-1]
        return str(last["from_sha256"]) if isinstance(last, dict) and "from_sha256" in last else None
    except (OSError, UnicodeDecodeError, ValueError, AttributeError, TypeError, KeyError):
        return None


def plan_digest(folder: Path) -> str:
    try:
        return hashlib.sha256((folder / MANIFEST).read_bytes()).hexdigest()
    except OSError as exc:
        raise MissionFileError(
            f"{folder / MANIFEST}: cannot read it ({exc.strerror}); fly needs the plan.json `uavmission plan` writes"
        ) from None


@dataclass(kw_only=True)
class SortieRecord:
    """One sortie's line in ``campaign.json``."""

    vehicle: str
    sortie: int
    status: str
    endpoint: str = ""
    started: str | None = None
    landed: str | None = None
    takeoff_s: float | None = None
    started_s: float | None = None
    late_s: float | None = None
    battery_start_pct: float | None = None
    battery_end_pct: float | None = None
    note: str | None = None
    error: str | None = None

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> SortieRecord:
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in known})


class CampaignState:
    """The records of one campaign folder: :meth:`open` it; :meth:`put`, :meth:`update` and :meth:`forget` save."""

    def __init__(self, folder: Path, plan_sha256: str) -> None:
        self.folder = folder
        self.path = folder / CAMPAIGN
        self.plan_sha256 = plan_sha256
        self.sorties: dict[str, SortieRecord] = {}
        self.runs: list[dict[str, Any]] = []
        self.existed = False

    @classmethod
    def open(cls, folder: Path, *, restart: bool = False) -> CampaignState:
        """The folder's campaign (empty if none yet, or with ``restart``); :class:`MissionFileError` if
        ``campaign.json`` is unreadable or belongs to another plan.json."""
        state = cls(folder, plan_digest(folder))
        if restart or not state.path.exists():
            return state
        try:
            doc = json.loads(state.path.read_text(encoding="utf-8"))
            if not isinstance(doc, dict) or doc.get("kind") != "campaign":
                raise ValueError("not a campaign record")
            records = {str(k): SortieRecord.from_json(v) for k, v in (doc.get("sorties") or {}).items()}
            runs = [r for r in doc.get("runs") or [] if isinstance(r, dict)]
        except (OSError, UnicodeDecodeError, ValueError, TypeError, AttributeError) as exc:
            raise MissionFileError(
                f"{state.path}: cannot read it ({exc}); remove it, or pass --restart to fly every sortie again"
            ) from None
        recorded = doc.get("plan_sha256")
        if recorded != state.plan_sha256 and (recorded is None or recorded != extended_from(folder)):
            raise MissionFileError(
                f"{state.path}: records a campaign of another plan.json (the folder was planned again since); "
                "pass --restart to fly this plan from its first sorties"
            )
        state.sorties, state.runs, state.existed = records, runs, True
        return state

    def status(self, name: str) -> str | None:
        rec = self.sorties.get(name)
        return rec.status if rec else None

    def save(self) -> None:
        doc = {
            "tool": "uavmission", "kind": "campaign", "schema": SCHEMA, "plan_sha256": self.plan_sha256,
            "runs": self.runs, "sorties": {k: asdict(v) for k, v in self.sorties.items()},
        }  # fmt: skip
        tmp = self.path.with_name(f".{CAMPAIGN}.tmp")
        try:
            tmp.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8")
            os.replace(tmp, self.path)
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot record the campaign ({exc.strerror})") from None

    def begin_run(self) -> None:
        self.runs.append({"started": now_iso(), "ended": None, "result": None})
        self.save()

    def end_run(self, result: str) -> None:
        if self.runs:
            self.runs[-1].update(ended=now_iso(), result=result)
        self.save()

    def forget(self, name: str) -> None:
        if self.sorties.pop(name, None) is not None:
            self.save()

    def update(self, name: str, **changes: Any) -> None:
        rec = self.sorties[name]
        for k, v in changes.items():
            setattr(rec, k, v)
        self.save()

    def put(self, name: str, rec: SortieRecord) -> None:
        self.sorties[name] = rec
        self.save()
