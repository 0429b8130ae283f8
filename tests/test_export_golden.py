"""Golden files: the mission folder of a small field, compared after canonical JSON formatting.

The field is a 100 m x 60 m rectangle with two obstacle cells, R = 10 m
(5 x 3 cells), 2 drones, photos on. JSON files are compared after parsing,
rounding floats to 9 decimals and dumping with sorted keys (so key order and
float noise below 1e-9 do not matter; the tool's version string is left
out); the ``.waypoints`` text is compared as it is, since its exact layout
is what Mission Planner reads.

After an intended change of the output, regenerate with
``UPDATE_GOLDEN=1 pytest tests/test_export_golden.py`` and review the diff.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest

from uavmission.cli import main

GOLDEN = Path(__file__).resolve().parent / "golden" / "rect-100x60"
ARGS = [
    "--rect",
    "100x60",
    "--origin",
    "37.61,126.99",
    "--obstacles",
    "2",
    "--seed",
    "1",
    "--radius",
    "10",
    "--drones",
    "2",
    "--photo",
    "--algorithm",
    "mbs",
]
FILES = ["drone-01.plan", "drone-02.plan", "drone-01.waypoints", "drone-02.waypoints", "routes.geojson", "plan.json"]


def _round(obj: Any) -> Any:
    if isinstance(obj, float):
        return round(obj, 9) + 0.0  # + 0.0 turns -0.0 into 0.0
    if isinstance(obj, dict):
        return {k: _round(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_round(v) for v in obj]
    return obj


def canonical(name: str, text: str) -> str:
    """The form files are compared in: canonical JSON for JSON files, the text itself otherwise."""
    if name.endswith(".waypoints"):
        return text
    doc = json.loads(text)
    if name == "plan.json":
        doc.pop("version", None)
    return json.dumps(_round(doc), indent=1, sort_keys=True, ensure_ascii=False, allow_nan=False) + "\n"


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("golden")
    assert main(["plan", *ARGS, "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("name", FILES)
def test_file_matches_its_golden_copy(folder: Path, name: str) -> None:
    """The written file equals tests/golden/rect-100x60/<name> after canonical formatting."""
    got = canonical(name, (folder / name).read_text(encoding="utf-8"))
    golden = GOLDEN / name
    if os.environ.get("UPDATE_GOLDEN"):
        GOLDEN.mkdir(parents=True, exist_ok=True)
        golden.write_text(got, encoding="utf-8", newline="\n")
    assert golden.is_file(), f"{golden} is missing; run with UPDATE_GOLDEN=1 once and review it"
    assert got == golden.read_text(encoding="utf-8"), f"{name} differs from its golden copy"


def test_the_golden_folder_has_no_other_mission_files(folder: Path) -> None:
    """The run writes exactly the golden files plus preview.png (no extra drone)."""
    assert sorted(p.name for p in folder.iterdir()) == sorted([*FILES, "preview.png"])
