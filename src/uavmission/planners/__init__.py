"""The planners: one module each, one signature (:class:`Planner`), one registry.

| name   | paper name                 |
|--------|----------------------------|
| scan   | MUSCPP (baseline)          |
| single | MUAV-CCPPAFOA (Algo 1)     |
| mbs    | MBS-MUCCPPAFOA (Algo 2)    |
| areas  | MUAV-CCPPAFOA-AS (Algo 3)  |
| ours   | beyond the paper           |
"""

from __future__ import annotations

from ..errors import ParameterError
from .areas import plan_areas
from .base import Planner, PlannerOptions
from .mbs import plan_mbs
from .ours import plan_ours
from .single import plan_scan, plan_single

PLANNERS: dict[str, Planner] = {
    "scan": plan_scan,
    "single": plan_single,
    "mbs": plan_mbs,
    "areas": plan_areas,
    "ours": plan_ours,
}

PAPER_NAMES = {
    "scan": "MUSCPP",
    "single": "MUAV-CCPPAFOA",
    "mbs": "MBS-MUCCPPAFOA",
    "areas": "MUAV-CCPPAFOA-AS",
    "ours": "(beyond the paper)",
}

_ALIASES = {v.lower(): k for k, v in PAPER_NAMES.items() if k != "ours"}


def display_name(name: str) -> str:
    """``mbs (MBS-MUCCPPAFOA)``, ``ours (beyond the paper)``: a planner as tables and titles show it."""
    paper = PAPER_NAMES.get(name, "")
    if not paper:
        return name
    return f"{name} {paper}" if paper.startswith("(") else f"{name} ({paper})"


def resolve(name: str) -> str:
    """A planner's registry name from its name or its paper name (any case)."""
    key = name.strip().lower()
    if key in PLANNERS:
        return key
    if key in _ALIASES:
        return _ALIASES[key]
    choices = ", ".join([*PLANNERS, "all"])
    raise ParameterError("algorithm", f"unknown algorithm {name!r}; choose one of {choices} (or a paper name)")


__all__ = ["PAPER_NAMES", "PLANNERS", "Planner", "PlannerOptions", "display_name", "resolve"]
