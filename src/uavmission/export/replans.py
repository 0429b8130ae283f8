"""What plan.json's ``replanned`` records (``fly --replan``) say, read once for the pictures and the GeoJSON."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Replans:
    """The records of one plan.json read together (empty for a plan as planned)."""

    records: int
    reached: dict[str, int]  # dropped sortie name -> waypoints its vehicle reached before it dropped out (0: none)
    moved_from: dict[str, list[str]]  # new sortie name -> the dropped sorties whose cells it flies
    dropped: dict[int, float]  # drone -> campaign clock at which it dropped out
    moved: int  # cells moved onto new sorties
    new: int  # new sorties
    uncovered: list[tuple[int, int]]  # cells no vehicle left could fly

    @classmethod
    def of(cls, records: Sequence[dict[str, Any]] | None) -> Replans:
        reached: dict[str, int] = {}
        moved_from: dict[str, list[str]] = {}
        dropped: dict[int, float] = {}
        moved = new = 0
        uncovered: list[tuple[int, int]] = []
        for rec in records or []:
            for k, s in enumerate(rec.get("sorties") or []):
                reached[str(s["name"])] = int(s.get("reached_waypoints", 0)) if k == 0 else 0
                moved += len(s.get("cells") or [])
            for n in rec.get("new") or []:
                moved_from[str(n["name"])] = [str(x) for x in n.get("from") or []]
            tail = str(rec.get("vehicle", "")).rsplit("-", 1)[-1]
            dropped[int(tail) if tail.isdigit() else 0] = float(rec.get("at_s", 0.0))
            new += len(rec.get("new") or [])
            uncovered += [(int(i), int(j)) for i, j in rec.get("uncovered") or []]
        return cls(records=len(records or []), reached=reached, moved_from=moved_from, dropped=dropped,
                   moved=moved - len(uncovered), new=new, uncovered=uncovered)  # fmt: skip

    def line(self) -> str:
        """The preview's subtitle addition ('' when nothing was replanned)."""
        if not self.dropped:
            return ""
        who = ", ".join(f"drone {v:02d} at {t:.0f} s" for v, t in self.dropped.items())
        out = f"; replanned after {who}: {self.moved} cells onto {self.new} new sorties"
        return out + (f", {len(self.uncovered)} not flown" if self.uncovered else "")
