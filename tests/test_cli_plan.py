"""`uavmission plan` from the command line: good runs write the manifest, bad input one line and exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import BAD_FIELDS, EXAMPLE_FIELD, Planned
from uavmission.cli import main
from uavmission.planners import PLANNERS

RECT = ["--rect", "950x950", "--origin", "37.61,126.99", "--obstacles", "10", "--seed", "3", "--flight-model", "paper"]


def test_plan_writes_a_manifest_with_every_documented_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A plan of the paper instance writes plan.json with the documented keys and prints the makespan."""
    assert main(["plan", *RECT, "--drones", "8", "--algorithm", "areas", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "plan.json").read_text())
    for key in (
        "tool",
        "version",
        "schema",
        "algorithm",
        "params",
        "projection",
        "grid",
        "bases",
        "bases_used",
        "drones",
        "makespan_s",
        "max_energy_pct",
        "cells",
        "unreachable",
        "nofly",
    ):
        assert key in doc, key
    assert doc["algorithm"] == "areas" and doc["params"]["drones"] == 8
    assert doc["grid"]["m"] == 19 and len(doc["grid"]["states"]) == 19
    d = doc["drones"][0]
    for key in ("start_base", "end_base", "waypoints", "cells", "flight_s", "hover_s", "total_s", "energy_pct",
                "takeoff_s", "land_s", "pads", "trajectory"):  # fmt: skip
        assert key in d, key
    for key in ("flight_model", "reserve_pct", "flight_model_params", "separation_m", "vertical_separation_m"):
        assert key in doc["params"], key
    for w in d["waypoints"]:
        assert {"alt_m", "t_s", "wait_s"} <= set(w)
    assert doc["makespan_s"] == pytest.approx(max(x["takeoff_s"] + x["total_s"] for x in doc["drones"]), abs=2e-3)
    assert doc["makespan_s"] == max(x["land_s"] for x in doc["drones"])
    assert doc["cells"]["covered"] == doc["cells"]["free"] == 351
    assert f"{doc['makespan_s']:.1f}" in capsys.readouterr().out


def test_all_writes_one_folder_per_planner(all_planned: Planned) -> None:
    """--algorithm all writes each planner's manifest into its own subfolder and prints them side by side
    (the session's -a all folder: a 150 m square for 4 drones)."""
    table = all_planned.stdout[all_planned.stdout.index("algorithm") :]  # the side-by-side table, one row each
    for name in PLANNERS:
        assert json.loads((all_planned.folder / name / "plan.json").read_text())["algorithm"] == name
        assert any(row.split("│")[1].strip() == name for row in table.splitlines() if row.count("│") > 2), name


BAD_RUNS = {
    "missing file": (["nope.geojson"], "no such file"),
    "not json": ([str(BAD_FIELDS / "not_json.geojson")], "not a JSON file"),
    "no area": ([str(BAD_FIELDS / "no_area.geojson")], "role = 'area'"),
    "radius": ([*RECT, "--radius", "0"], "radius"),
    "speed": ([*RECT, "--speed", "-5"], "speed_m_s > 0, got -5"),
    "drones": ([*RECT, "--drones", "0"], "drones > 0"),
    "drain": ([*RECT, "--flight-drain", "0"], "flight_drain_pct_s > 0"),
    "hover drain": ([*RECT, "--hover-drain", "-1"], "hover_drain_pct_s > 0"),
    "max cells": ([*RECT, "--max-cells", "100"], "--max-cells"),
    "algorithm": ([*RECT, "-a", "dijkstra"], "unknown algorithm"),
    "too few drones": ([*RECT, "--drones", "1", "-a", "single", "--max-sorties", "1"], "--drones"),
    "too few batteries": ([*RECT, "--drones", "1", "-a", "single", "--batteries", "3"], "--batteries 6"),
    "negative sorties": ([*RECT, "--max-sorties", "-1"], "max_sorties"),
    "negative swap": ([*RECT, "--swap-s", "-5"], "swap_s"),
    "unknown base": ([str(EXAMPLE_FIELD), "-a", "single", "--base", "moon"], "no base named 'moon'"),
    "rect without origin": (["--rect", "950x950"], "--origin"),
}


@pytest.mark.parametrize("case", sorted(BAD_RUNS))
def test_bad_input_is_one_line_exit_2_and_nothing_written(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Each bad input gives exit code 2, one stderr line naming the problem, and no output folder."""
    args, phrase = BAD_RUNS[case]
    out = tmp_path / "out"
    assert main(["plan", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert phrase in err and len(err.splitlines()) == 1, err
    assert not out.exists()


def test_console_script_prints_no_traceback(tmp_path: Path) -> None:
    """Run as a program, a bad field ends with one line on stderr and exit 2, no traceback."""
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "uavmission",
            "plan",
            str(BAD_FIELDS / "bowtie_area.geojson"),
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert "bowtie_area.geojson" in proc.stderr and "invalid polygon" in proc.stderr


@pytest.mark.usefixtures("no_search_cap")  # the two north-up plans are compared exactly (CI saw 252.1 vs 241.8 s)
def test_heading_auto_is_the_default_and_heading_0_keeps_north(tmp_path: Path) -> None:
    """Without --heading the grid takes the candidate heading with the smallest planned makespan (here the
    area's long side, ~105°), kept if it also lands first once scheduled, else north-up:
    never later than --heading 0, which keeps north; both in plan.json. (Which of the two lands first once
    scheduled depends on the separation delays of the searched routes; ``ours``' wedge starts flipped it.)"""
    assert main(["plan", str(EXAMPLE_FIELD), "--heading", "0", "--out", str(tmp_path / "n")]) == 0
    assert main(["plan", str(EXAMPLE_FIELD), "--out", str(tmp_path / "a")]) == 0
    north = json.loads((tmp_path / "n" / "plan.json").read_text())
    turned = json.loads((tmp_path / "a" / "plan.json").read_text())
    notes = turned["notes"]["heading"]
    tried, scheduled = notes["makespan_by_heading_s"], notes["scheduled_makespan_s"]
    assert north["grid"]["heading_deg"] == 0.0 and "0" in tried and len(tried) >= 2
    best = min((k for k, v in tried.items() if v is not None), key=lambda k: tried[k])
    assert 100 < float(best) < 110 and tried[best] <= tried["0"] and set(scheduled) == {best, "0"}
    chosen = f"{turned['grid']['heading_deg']:g}"
    assert notes["chosen_deg"] == turned["grid"]["heading_deg"]
    assert chosen == (best if scheduled[best] <= scheduled["0"] else "0"), (scheduled, chosen)
    assert turned["makespan_s"] == pytest.approx(scheduled[chosen], abs=1e-3)
    assert turned["makespan_s"] <= north["makespan_s"] + 1e-6 and scheduled["0"] == pytest.approx(north["makespan_s"])
    assert turned["cells"]["covered"] == turned["cells"]["free"]


def test_a_field_without_bases_names_the_assumed_take_off_points(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--rect has no bases: plan says in one line which take-off points it assumed, with their positions."""
    assert main(["plan", "--rect", "300x200", "--origin", "37.61,126.99", "--drones", "2", "--out", str(tmp_path)]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "assumed take-off points" in x)
    for side in ("S", "N", "W", "E"):  # the edge-centre bases the planners place, as the paper does
        assert f"{side} (37.6" in line


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--model-param", "WPNAV_JERKK=2", "--flight-model", "ardupilot"], "has no parameter 'WPNAV_JERKK'"),
        (["--model-param", "WPNAV_JERK", "--flight-model", "ardupilot"], "NAME=VALUE"),
        (["--model-param", "WPNAV_JERK=0", "--flight-model", "ardupilot"], "jerk_m_s3 > 0"),
        (["--reserve-pct", "100"], "reserve_pct < battery_pct"),
        (["--separation", "-1"], "separation_m >= 0"),
    ],
)
def test_bad_flight_options_are_one_line_exit_2(
    args: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A wrong flight-model parameter, reserve or separation: one line naming it, exit 2, nothing written."""
    out = tmp_path / "m"
    assert (
        main(["plan", "--rect", "300x200", "--origin", "37.61,126.99", "--drones", "2", "--out", str(out), *args]) == 2
    )
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
