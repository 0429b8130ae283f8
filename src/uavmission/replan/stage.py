""":func:`replan_folder`: the replanning stage as the dispatch calls it (see the package docstring)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from .cover import cover, pieces_left
from .rebuild import ReplanError, rebuild
from .request import Dropped, ReplanResult, replanned_sorties
from .write import write_new


def replan_folder(folder: Path, dropped: Dropped, vehicles: Sequence[str], *, not_before_s: float) -> ReplanResult:
    """Move ``dropped``'s cells left onto ``vehicles`` (names), write the new sorties into ``folder``.

    Each new sortie takes off no earlier than ``not_before_s`` on the campaign clock (the dispatch's
    now, plus the time an upload takes). Nothing is written when there is nothing to move or no
    vehicle to move it to; :class:`ReplanError` when the folder cannot be replanned.
    """
    rb = rebuild(folder)
    known = {d["name"] for d in rb.doc["drones"]}
    missing = [n for n in dropped.sorties if n not in known]
    if missing:
        raise ReplanError(f"{folder / 'plan.json'}: no sortie {', '.join(missing)}")
    pieces = pieces_left(rb, dropped.sorties, dropped.reached)
    moved = tuple(c for pc in pieces for c in pc.cells)
    left = [v for v in vehicles if v != dropped.vehicle]
    if not moved:
        return ReplanResult(dropped=dropped, new=(), moved=(), lines=(f"replan: {dropped.vehicle} left no cell "
                                                                      "to fly: nothing to move",))  # fmt: skip
    if not left:
        line = f"replan: no vehicle left to fly the {len(moved)} cells of {dropped.vehicle}: not flown"
        return ReplanResult(dropped=dropped, new=(), moved=moved, uncovered=moved, lines=(line,))
    covered = cover(rb, pieces, left, not_before_s)
    new = write_new(rb, covered, dropped, pieces) if covered.routes else []
    changed = tuple(sorted({d["name"] for d in rb.doc["drones"] if d["vehicle"] in {n.vehicle for n in new}}
                           - {n.name for n in new}))  # fmt: skip
    parts = ", ".join(f"{len(pc.cells)} of {pc.source}" for pc in pieces)
    head = (
        f"replan: {dropped.vehicle} dropped out at t={dropped.at_s:.1f} s with {len(moved)} cells not flown "
        f"({parts}): {len(new)} new sorties on {', '.join(sorted({n.vehicle for n in new})) or 'no vehicle'}"
    )
    counts = {d["vehicle"]: d["sorties"] for d in rb.doc["drones"] if d["vehicle"] in {n.vehicle for n in new}}
    if counts:
        head += " (now " + ", ".join(f"{v}: {k} sorties" for v, k in sorted(counts.items())) + ")"
    lines = [head + (f"; {folder / 'plan.json'} extended" if new else "")]
    lines += [n.line() for n in new]
    if covered.uncovered:
        shown = ", ".join(str(c) for c in covered.uncovered[:5]) + (" ..." if len(covered.uncovered) > 5 else "")
        lines.append(f"replan: {len(covered.uncovered)} cells no vehicle left can fly in one battery: {shown}")
    mine = {k: v for k, v in replanned_sorties(rb.doc).items() if k in dropped.sorties} if new else {}
    return ReplanResult(dropped=dropped, new=tuple(new), moved=moved, uncovered=covered.uncovered, changed=changed,
                        sorties=mine,
                        lines=tuple(lines))  # fmt: skip


def check_replannable(folder: Path) -> None:
    """:class:`ReplanError` (one line) unless ``folder`` is a campaign :func:`replan_folder` can work on."""
    rebuild(folder)
