"""What the dispatch hands the replanning stage and what it gets back; plan.json's ``replanned`` record."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True, kw_only=True)
class Dropped:
    """A vehicle out of the campaign and its sorties not flown, in order: the first may be the one it was
    flying when it dropped out, of which it had reached ``reached`` waypoints (0: it flew none of it)."""

    vehicle: str  # drone-02
    sorties: tuple[str, ...]  # drone-02-s2, drone-02-s3
    reached: int = 0
    at_s: float = 0.0  # the campaign clock
    reason: str = ""


@dataclass(frozen=True, kw_only=True)
class NewSortie:
    """A sortie the replanning added: ``cells`` of ``moved_from`` onto ``vehicle``."""

    name: str  # drone-01-s4
    vehicle: str
    sortie: int
    cells: tuple[tuple[int, int], ...]
    moved_from: tuple[str, ...]  # the dropped sorties whose cells it flies
    takeoff_s: float
    land_s: float
    energy_pct: float
    usable_pct: float

    def line(self) -> str:
        """``replan: drone-01-s4 (drone-01, sortie 4): 7 cells of drone-02-s3, take-off t=612.5 s, ...``"""
        return (
            f"replan: {self.name} ({self.vehicle}, sortie {self.sortie}): {len(self.cells)} cells of "
            f"{', '.join(self.moved_from)}, take-off t={self.takeoff_s:.1f} s, landing t={self.land_s:.1f} s, "
            f"energy {self.energy_pct:.1f} % of {self.usable_pct:g} % usable"
        )


@dataclass(frozen=True, kw_only=True)
class ReplanResult:
    dropped: Dropped
    new: tuple[NewSortie, ...]
    moved: tuple[tuple[int, int], ...]  # every cell left to fly, in order
    uncovered: tuple[tuple[int, int], ...] = ()  # of those, cells no vehicle left can fly
    changed: tuple[str, ...] = ()  # existing sorties whose entry changed (their vehicle's sortie count)
    sorties: dict[str, Replanned] = field(default_factory=dict)  # the dropped sorties, as plan.json now says
    lines: tuple[str, ...] = field(default_factory=tuple)


@dataclass(frozen=True, kw_only=True)
class Replanned:
    """What became of a dropped sortie: ``note`` says where its cells went; ``complete``: every one of them."""

    note: str
    complete: bool


def replanned_sorties(manifest: dict[str, Any]) -> dict[str, Replanned]:
    """The sorties plan.json's ``replanned`` records handed to other vehicles (see :mod:`.write`)."""
    out: dict[str, Replanned] = {}
    for rec in manifest.get("replanned") or []:
        if not isinstance(rec, dict):
            continue
        into = ", ".join(str(n.get("name")) for n in rec.get("new") or [] if isinstance(n, dict)) or "no sortie"
        lost = {tuple(c) for c in rec.get("uncovered") or [] if isinstance(c, list)}
        for s in rec.get("sorties") or []:
            if not isinstance(s, dict) or s.get("name") is None:
                continue
            cells = [tuple(c) for c in s.get("cells") or [] if isinstance(c, list)]
            missing = sum(1 for c in cells if c in lost)
            note = f"its {len(cells)} cells left moved to {into}" if cells else "no cell left to fly"
            if missing:
                note += f"; {missing} of them no vehicle left can fly: not flown"
            out[str(s["name"])] = Replanned(note=note, complete=not missing)
    return out
