"""The planner sub-folders of an ``-a all`` mission folder, named in messages that ask to pick one."""

from __future__ import annotations

from pathlib import Path

MANIFEST = "plan.json"


def planner_folders(folder: str | Path) -> list[Path]:
    """The sub-folders of ``folder`` holding a plan.json (one per planner after ``plan -a all``)."""
    p = Path(folder)
    if not p.is_dir():
        return []
    return sorted(sub for sub in p.iterdir() if sub.is_dir() and (sub / MANIFEST).is_file())


def pick_a_planner(folder: str | Path) -> str:
    """``"; it holds one plan per planner (areas, mbs, ...): give one of them, e.g. FOLDER/areas"`` or ``""``."""
    subs = planner_folders(folder)
    if not subs:
        return ""
    return f"; it holds one plan per planner ({', '.join(s.name for s in subs)}): give one of them, e.g. {subs[0]}"
