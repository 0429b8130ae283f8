"""Writing mission folders: all files or none, only into folders of ours unless --force, stale files removed."""

from __future__ import annotations

import json
import os
import shutil
import stat
import time
from pathlib import Path
from typing import Any

import pytest

from conftest import EXAMPLE_FIELD, PENNOVATION_FIELD, SMALL_RECT, Planned
from uavmission import check_fork, export
from uavmission.check import check_folder
from uavmission.cli import main
from uavmission.errors import OutputError, PlanningError
from uavmission.export import write_outputs
from uavmission.export.folder import write_tree
from uavmission.field import load_field
from uavmission.params import PlanParams
from uavmission.plan import DroneRoute, Plan
from uavmission.planners import PLANNERS
from uavmission.solve import solve


def _plan(out: Path, *extra: str, field: Path | None = None) -> int:
    """`plan` into ``out``: of ``field``, else of the session's small square (conftest.SMALL_RECT, 4 drones);
    these tests are about the folder, not the field."""
    where = SMALL_RECT if field is None else [str(field)]
    return main(["plan", *where, "--out", str(out), "--flight-model", "paper", *extra])


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _names(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


def test_a_run_writes_every_file_readable_by_others(tmp_path: Path) -> None:
    """One run writes plan.json, routes.geojson, preview.png and a .plan + .waypoints per flying drone, mode 0644."""
    out = tmp_path / "m"
    assert _plan(out) == 0
    flying = len(json.loads((out / "plan.json").read_text(encoding="utf-8"))["drones"])
    assert 1 <= flying <= 4
    want = {"plan.json", "routes.geojson", "preview.png"}
    want |= {f"drone-{k:02d}.{ext}" for k in range(1, flying + 1) for ext in ("plan", "waypoints")}
    assert _names(out) == want
    for p in out.iterdir():
        assert stat.S_IMODE(p.stat().st_mode) & 0o044 == 0o044, f"{p.name} is not readable by others"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "a staging folder was left behind"


def test_refuses_a_folder_with_foreign_files_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A folder holding a file we did not write is refused with one line naming it; nothing is written."""
    out = tmp_path / "m"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert _plan(out) == 2
    err = capsys.readouterr().err
    assert "notes.txt" in err and "--force" in err and len(err.strip().splitlines()) == 1
    assert _names(out) == {"notes.txt"}


def test_force_writes_next_to_foreign_files_and_keeps_them(tmp_path: Path) -> None:
    """With --force the mission is written and the foreign file is left untouched, also on a rerun."""
    out = tmp_path / "m"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert _plan(out, "--force") == 0
    assert _plan(out, "--force", "--drones", "2") == 0
    assert (out / "notes.txt").read_text() == "mine" and (out / "plan.json").is_file()


def test_the_input_field_file_in_the_default_folder_is_not_foreign(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`plan missions/demo/field.geojson` writes into missions/demo/ next to its field file, twice, and keeps it."""
    monkeypatch.chdir(tmp_path)
    folder = tmp_path / "missions" / "demo"
    folder.mkdir(parents=True)
    shutil.copy(EXAMPLE_FIELD, folder / "field.geojson")
    field_bytes = (folder / "field.geojson").read_bytes()
    for _ in range(2):
        assert main(["plan", "missions/demo/field.geojson", "--drones", "3", "--heading", "0"]) == 0
    assert (folder / "plan.json").is_file() and (folder / "drone-01.plan").is_file()
    assert (folder / "field.geojson").read_bytes() == field_bytes


def test_a_failed_run_leaves_the_previous_output_intact(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """If writing a file fails half-way (here: the picture), the previous files stay byte for byte, no partial files."""
    out = tmp_path / "m"
    assert _plan(out) == 0
    before = _snapshot(out)

    def boom(manifest: object, path: Path) -> None:
        path.write_bytes(b"half a png")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("uavmission.export.draw_preview", boom)
    assert _plan(out, "--drones", "2") == 2
    assert _snapshot(out) == before
    assert [p.name for p in tmp_path.iterdir()] == ["m"], "a staging folder was left behind"


def test_a_picture_the_forked_writer_fails_on_is_one_error_line_and_nothing_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """preview.png is drawn in a forked child (export/folder.Deferred): an error there that is no OSError is still
    one line on stderr naming it, exit 2, the previous files byte for byte and no staging folder left."""
    out = tmp_path / "m"
    assert _plan(out) == 0
    before = _snapshot(out)
    capsys.readouterr()

    def boom(manifest: object, path: Path) -> None:
        path.write_bytes(b"half a png")
        raise RuntimeError("the renderer\nbroke")

    monkeypatch.setattr("uavmission.export.draw_preview", boom)
    assert _plan(out, "--drones", "2") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error:" in err and "RuntimeError: the renderer broke" in err
    assert _snapshot(out) == before
    assert [p.name for p in tmp_path.iterdir()] == ["m"], "a staging folder was left behind"


def test_a_forked_writer_that_dies_without_a_word_fails_the_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A child that ends without reporting (killed, os._exit) fails the run with one line saying how it ended, and
    no folder is written."""
    out = tmp_path / "m"

    def dies(manifest: object, path: Path) -> None:
        os._exit(3)

    monkeypatch.setattr("uavmission.export.draw_preview", dies)
    assert _plan(out) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exit code 3" in err
    assert list(tmp_path.iterdir()) == [], "a folder or a staging folder was left behind"


def test_a_failed_verify_stops_the_forked_writer_and_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """When the check in the parent fails while the child is still drawing, the child is ended and waited for
    before the staging folder is removed: nothing appears afterwards, not even the picture."""
    plan = solve(load_field(PENNOVATION_FIELD), PlanParams(drones=2), "mbs")

    def slow(manifest: object, path: Path) -> None:
        time.sleep(1.0)
        path.write_bytes(b"png")

    def refuse(stage: Path) -> None:
        assert (stage / "plan.json").is_file()  # the parent's files are in before verify
        raise PlanningError("the plan fails its own check")

    monkeypatch.setattr("uavmission.export.draw_preview", slow)
    with pytest.raises(PlanningError, match="its own check"):
        write_outputs(plan, tmp_path / "m", verify=refuse)
    time.sleep(1.5)  # past the child's sleep: had it lived on, its picture would be here by now
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("drone", [1, 2, 3, 4])
def test_a_failed_plan_file_fails_the_run_whichever_process_writes_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], drone: int
) -> None:
    """The .plan files are shared between the parent and the forked child (each to the first free): a disk full
    on any one of them is the same single line (the OSError's), exit 2, and no folder, in either process."""
    out = tmp_path / "m"
    real = export.plan_file

    def full(plan: Plan, route: DroneRoute, **kwargs: Any) -> dict[str, Any]:
        if route.drone == drone:
            raise OSError(28, "No space left on device")
        return real(plan, route, **kwargs)

    monkeypatch.setattr("uavmission.export.plan_file", full)
    assert _plan(out, "--time-limit", "0") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err and "nothing was changed" in err
    assert list(tmp_path.iterdir()) == [], "a folder or a staging folder was left behind"


def test_the_files_are_the_same_without_fork(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """With fork off (as where there is none) the deferred files are written in this process: the same bytes."""
    plan = solve(load_field(PENNOVATION_FIELD), PlanParams(drones=3), "mbs")
    write_outputs(plan, tmp_path / "forked")
    monkeypatch.setattr(check_fork, "ENABLED", False)
    write_outputs(plan, tmp_path / "here")
    assert _snapshot(tmp_path / "forked") == _snapshot(tmp_path / "here")
    assert {"preview.png", "routes.geojson", "drone-01.waypoints"} <= _names(tmp_path / "here")


def test_a_run_with_fewer_drones_removes_the_stale_drone_files(tmp_path: Path) -> None:
    """After 8 drones, a run with 2 leaves exactly drone-01 and drone-02 files."""
    out = tmp_path / "m"
    assert _plan(out, "--drones", "8", "--heading", "0", field=EXAMPLE_FIELD) == 0
    assert (out / "drone-08.waypoints").is_file()
    assert _plan(out, "--drones", "2", "--heading", "0", field=EXAMPLE_FIELD) == 0
    drones = sorted(p.name for p in out.glob("drone-*"))
    assert drones == ["drone-01.plan", "drone-01.waypoints", "drone-02.plan", "drone-02.waypoints"]


def test_all_then_one_then_all_keeps_each_layout_clean(all_planned: Planned, tmp_path: Path) -> None:
    """-a all leaves only planner sub-folders; a single run then replaces them; -a all again removes its files."""
    out = all_planned.copy_to(tmp_path / "m")
    assert _names(out) == set(PLANNERS)
    assert all((out / a / "drone-01.plan").is_file() for a in PLANNERS)
    assert _plan(out, "-a", "mbs") == 0
    assert "plan.json" in _names(out) and not (_names(out) & set(PLANNERS))
    assert _plan(out, "-a", "all") == 0
    assert _names(out) == set(PLANNERS)


def test_all_refuses_a_planner_folder_with_foreign_files(
    all_planned: Planned, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """-a all does not write any planner's folder when one of them holds a foreign file (the refused run would
    change every file: another altitude)."""
    out = all_planned.copy_to(tmp_path / "m")
    before = _snapshot(out)
    (out / "mbs" / "flight-log.csv").write_text("t,x\n")
    assert _plan(out, "-a", "all", "--altitude", "40") == 2
    assert "flight-log.csv" in capsys.readouterr().err
    after = _snapshot(out)
    assert after.pop("mbs/flight-log.csv") == b"t,x\n" and after == before


def test_write_outputs_refuses_a_file_where_the_folder_should_be(tmp_path: Path) -> None:
    """An --out that is an existing file raises OutputError and leaves the file alone."""
    target = tmp_path / "m"
    target.write_text("x")
    plan = solve(load_field(PENNOVATION_FIELD), PlanParams(drones=2), "mbs")
    with pytest.raises(OutputError, match="not a folder"):
        write_outputs(plan, target)
    assert target.read_text() == "x"


def test_a_stale_file_the_new_plan_json_lists_is_removed_and_a_foreign_one_kept(tmp_path: Path) -> None:
    """After the move, an old file that only the new plan.json's drone ``files`` make ours (not one of our names)
    is removed as stale, a foreign file next to it is kept (--force), a stale drone file is removed by its name,
    and the files of the tree are in."""
    folder = tmp_path / "m"
    folder.mkdir()
    for name in ("notes.txt", "mine.kml", "drone-09.plan"):
        (folder / name).write_text("old\n", encoding="utf-8")
    manifest = {"tool": "uavmission", "drones": [{"files": {"plan": "drone-01.plan", "kml": "mine.kml"}}]}
    tree = {"drone-01.plan": "{}\n", "plan.json": json.dumps(manifest)}
    written = write_tree(folder, tree, force=True)
    assert sorted(p.name for p in written) == ["drone-01.plan", "plan.json"]
    assert _names(folder) == {"drone-01.plan", "plan.json", "notes.txt"}
    assert (folder / "notes.txt").read_text(encoding="utf-8") == "old\n"


def test_a_failed_fork_writes_the_same_files_in_one_process(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """No process to spare (os.fork raises EAGAIN): the writer and the check run everything here, the same bytes."""
    plan = solve(load_field(PENNOVATION_FIELD), PlanParams(drones=3), "mbs")
    write_outputs(plan, tmp_path / "forked", verify=lambda stage: None)
    forked = check_folder(tmp_path / "forked")

    def no_fork() -> int:
        raise OSError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(os, "fork", no_fork)
    write_outputs(plan, tmp_path / "here", verify=lambda stage: None)
    assert _snapshot(tmp_path / "forked") == _snapshot(tmp_path / "here")
    here = check_folder(tmp_path / "here")
    assert {**vars(forked), "folder": ""} == {**vars(here), "folder": ""}
