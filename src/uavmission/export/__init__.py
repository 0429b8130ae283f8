"""Exporters: everything `uavmission plan` writes into a mission folder.

(Minimal for now: plan.json only; the mission files come with issue 3.)
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..manifest import MANIFEST, dumps, to_manifest
from ..plan import Plan


def write_outputs(plan: Plan, out_dir: Path, *, firmware: str = "px4", photo: bool = False,
                  force: bool = False) -> list[Path]:
    """Write the mission folder for ``plan``; returns the files written."""
    del force
    out_dir.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=".plan.json.")
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(dumps(to_manifest(plan, firmware=firmware, photo=photo)))
    os.replace(tmp, out_dir / MANIFEST)
    return [out_dir / MANIFEST]
