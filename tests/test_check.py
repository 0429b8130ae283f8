"""``uavmission check`` recomputes the promises from the files, and catches a file that breaks one."""

from __future__ import annotations

import itertools
import json
import tempfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import EXAMPLE_FIELD, PENNOVATION_FIELD, long_side_heading
from uavmission.check import check_folder
from uavmission.cli import main
from uavmission.export import write_outputs
from uavmission.field import rect_field
from uavmission.params import PlanParams
from uavmission.schedule import schedule
from uavmission.solve import solve


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("check") / "m"
    assert main(["plan", str(PENNOVATION_FIELD), "--drones", "4", "--radius", "10", "--firmware", "ardupilot",
                 "--heading", long_side_heading(PENNOVATION_FIELD), "--out", str(out)]) == 0  # fmt: skip
    return out


def _copy(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for p in src.iterdir():
        if p.is_file():
            (dst / p.name).write_bytes(p.read_bytes())
    return dst


def test_a_written_plan_passes(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """What plan writes passes check: full coverage, no leg through a no-fly zone, batteries, separation."""
    capsys.readouterr()
    assert main(["check", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "OK" in out and "no-fly: 0 legs" in out and "separation: closest" in out


def test_a_waypoint_moved_into_a_nofly_zone_fails(
    folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A .plan whose waypoint sits inside an exclusion polygon: its legs cross the zone, exit 1."""
    bad = _copy(folder, tmp_path / "bad")
    doc = json.loads((bad / "drone-01.plan").read_text())
    ring = next(p for p in doc["geoFence"]["polygons"] if not p["inclusion"])["polygon"]
    lat = sum(v[0] for v in ring) / len(ring)
    lon = sum(v[1] for v in ring) / len(ring)
    item = next(it for it in doc["mission"]["items"] if it["command"] == 16)
    item["params"][4:6] = [lat, lon]
    (bad / "drone-01.plan").write_text(json.dumps(doc))
    assert main(["check", str(bad)]) == 1
    assert "cross a no-fly zone" in capsys.readouterr().out


def test_the_check_reports_the_seen_fraction_plan_json_states(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """check prints the seen fraction it recomputes from the .plan holds, at least what plan.json states, and no
    route point outside the area or the fence."""
    capsys.readouterr()
    assert main(["check", str(folder)]) == 0
    out = capsys.readouterr().out
    stated = json.loads((folder / "plan.json").read_text())["coverage"]["seen_fraction"]
    line = next(x for x in out.splitlines() if x.startswith("seen: "))
    assert float(line.split()[1]) >= 100 * stated - 0.01 and stated >= 0.98
    assert "boundary: 0 route points" in out and "fence: 0 legs" in out


def test_a_waypoint_moved_outside_the_area_fails(
    folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A .plan whose transit or hover point sits 30 m beyond the area's westmost vertex: outside the area and
    outside the fence, exit 1."""
    bad = _copy(folder, tmp_path / "bad")
    area = json.loads((bad / "plan.json").read_text())["area"][0]
    lat, lon = min(area, key=lambda v: v[1])
    doc = json.loads((bad / "drone-01.plan").read_text())
    items = [it for it in doc["mission"]["items"] if it["command"] == 16]
    items[len(items) // 2]["params"][4:6] = [lat, lon - 30 / (111_320 * 0.766)]  # ~30 m west at 40 deg N
    (bad / "drone-01.plan").write_text(json.dumps(doc))
    assert main(["check", str(bad)]) == 1
    out = capsys.readouterr().out
    assert "outside the area grown by the 0 m boundary margin" in out
    assert "not inside the inclusion fence" in out


def test_a_plan_without_its_inclusion_fence_fails(
    folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A .plan whose inclusion polygon was removed fails the fence check, naming the file's drone."""
    bad = _copy(folder, tmp_path / "bad")
    doc = json.loads((bad / "drone-02.plan").read_text())
    doc["geoFence"]["polygons"] = [p for p in doc["geoFence"]["polygons"] if not p["inclusion"]]
    (bad / "drone-02.plan").write_text(json.dumps(doc))
    assert main(["check", str(bad)]) == 1
    assert "drone-02 has no inclusion fence" in capsys.readouterr().out


def test_a_dropped_hover_leaves_a_cell_uncovered(
    folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A .plan missing a hovering waypoint leaves its cell without a hover: exit 1, the cell is named."""
    bad = _copy(folder, tmp_path / "bad")
    doc = json.loads((bad / "drone-02.plan").read_text())
    items = doc["mission"]["items"]
    k = next(i for i, it in enumerate(items) if it["command"] == 16 and it["params"][0])
    del items[k]
    (bad / "drone-02.plan").write_text(json.dumps(doc))
    assert main(["check", str(bad)]) == 1
    assert "free cells have no hover" in capsys.readouterr().out


def test_two_drones_started_to_meet_fail_separation(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Two drones of a shared base set to the same pad and take-off time come closer than 10 m: exit 1."""
    out = tmp_path / "m"
    assert main(["plan", str(EXAMPLE_FIELD), "--drones", "8", "--heading", long_side_heading(EXAMPLE_FIELD),
                 "--out", str(out)]) == 0  # fmt: skip
    doc = json.loads((out / "plan.json").read_text())
    by_base: dict[str, list[dict[str, object]]] = {}
    for d in doc["drones"]:
        by_base.setdefault(d["start_base"], []).append(d)
    a, b = next(ds for ds in by_base.values() if len(ds) >= 2)[:2]  # two share a base
    pa = json.loads((out / a["files"]["plan"]).read_text())  # type: ignore[index]
    pb = json.loads((out / b["files"]["plan"]).read_text())  # type: ignore[index]
    pb["mission"]["items"][0]["params"][4:6] = pa["mission"]["items"][0]["params"][4:6]  # same take-off pad
    (out / b["files"]["plan"]).write_text(json.dumps(pb))  # type: ignore[index]
    a["takeoff_s"] = b["takeoff_s"] = 0.0
    (out / "plan.json").write_text(json.dumps(doc))
    capsys.readouterr()
    assert main(["check", str(out)]) == 1
    assert "apart" in capsys.readouterr().out


def test_a_battery_below_the_sortie_fails(folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """With the manifest's battery cut to 30 %, the sorties need more than battery minus reserve: exit 1."""
    bad = _copy(folder, tmp_path / "bad")
    doc = json.loads((bad / "plan.json").read_text())
    doc["params"]["battery_pct"] = 30.0
    (bad / "plan.json").write_text(json.dumps(doc))
    assert main(["check", str(bad)]) == 1
    assert "more than the 10 % allowed" in capsys.readouterr().out


def test_a_folder_without_a_plan_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """check on a folder with no plan.json says so in one line, exit 2, no traceback."""
    assert main(["check", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "plan.json" in err and len(err.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example field by 2 drones with a 45 % battery: several sorties each (along its long side)."""
    out = tmp_path_factory.mktemp("campaign") / "m"
    assert main(["plan", str(EXAMPLE_FIELD), "--drones", "2", "--battery", "45", "--firmware", "ardupilot",
                 "--swap-s", "60", "--heading", long_side_heading(EXAMPLE_FIELD), "--out", str(out)]) == 0  # fmt: skip
    return out


def test_a_campaign_passes_and_chains_each_drones_sorties(campaign: Path) -> None:
    """Each sortie of a drone takes off >= swap after the one before landed, from the pad it landed on."""
    doc = json.loads((campaign / "plan.json").read_text())
    assert doc["campaign"]["vehicles"] == 2 and doc["campaign"]["sorties"] == len(doc["drones"]) > 2
    for v in doc["campaign"]["by_vehicle"]:
        entries = {d["name"]: d for d in doc["drones"]}
        names = v["sorties"]
        assert names == [f"{v['name']}-s{k + 1}" for k in range(len(names))]
        for a, b in itertools.pairwise(names):
            assert entries[b]["takeoff_s"] >= entries[a]["land_s"] + 60.0 - 1e-6
            assert entries[b]["pads"]["takeoff"] == entries[a]["pads"]["land"]
        assert all((campaign / f"{n}.plan").is_file() and (campaign / f"{n}.waypoints").is_file() for n in names)


def test_a_sortie_started_before_the_swap_fails(
    campaign: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Sortie 2 moved to take off 10 s after sortie 1 landed (swap 60 s): exit 1, the sortie is named."""
    bad = _copy(campaign, tmp_path / "bad")
    doc = json.loads((bad / "plan.json").read_text())
    first, second = doc["drones"][0], doc["drones"][1]
    assert (first["drone"], first["sortie"], second["sortie"]) == (second["drone"], 1, 2)
    second["takeoff_s"] = first["land_s"] + 10.0
    (bad / "plan.json").write_text(json.dumps(doc))
    assert main(["check", str(bad)]) == 1
    out = capsys.readouterr().out
    assert "swap order" in out and second["name"] in out


def test_a_sortie_taking_off_away_from_its_landing_pad_fails(
    campaign: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Sortie 2's take-off moved 30 m north of where sortie 1 landed: exit 1, named with the distance."""
    bad = _copy(campaign, tmp_path / "bad")
    name = json.loads((bad / "plan.json").read_text())["drones"][1]["name"]
    doc = json.loads((bad / f"{name}.plan").read_text())
    take = next(it for it in doc["mission"]["items"] if it["command"] == 22)
    take["params"][4] += 30.0 / 111_320.0
    (bad / f"{name}.plan").write_text(json.dumps(doc))
    assert main(["check", str(bad)]) == 1
    assert f"{name} takes off 30" in capsys.readouterr().out


@settings(max_examples=12)
@given(
    size=st.sampled_from([(300.0, 250.0), (400.0, 350.0)]),
    obstacles=st.integers(0, 4),
    seed=st.integers(0, 50),
    drones=st.integers(1, 3),
    small=st.booleans(),
    model=st.sampled_from(["paper", "ardupilot"]),
)
def test_random_campaigns_pass_their_check(
    size: tuple[float, float], obstacles: int, seed: int, drones: int, small: bool, model: str
) -> None:
    """Random multi-sortie plans, written and read back: every free cell hovered over, no leg through a
    no-fly cell, every sortie within battery less reserve, each sortie after the last one's landing + swap."""
    f = rect_field(length_m=size[0], width_m=size[1], origin_lat_deg=52.0, origin_lon_deg=5.0, obstacles=obstacles,
                   seed=seed, cell_m=50.0)  # fmt: skip
    battery = (25.0 if small else 35.0) if model == "paper" else (40.0 if small else 60.0)  # 1-6 sorties a drone
    p = PlanParams(drones=drones, battery_pct=battery, max_sorties=0, swap_s=30.0, flight_model=model,
                   reserve_pct=0.0 if model == "paper" else 10.0, allow_partial=True)  # fmt: skip
    plan = schedule(solve(f, p, "ours"))
    with tempfile.TemporaryDirectory() as tmp:
        write_outputs(plan, Path(tmp) / "m")
        rep = check_folder(Path(tmp) / "m")
    assert rep.ok, rep.failures
    assert rep.covered_cells == rep.free_cells - len(plan.unreachable)
    assert rep.drones == plan.fleet and len(rep.times) == len(plan.drones)
    assert not rep.swaps
