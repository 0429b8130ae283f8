"""Shared fixtures: the real fields from ../shared/fields (copied into missions/), Hypothesis settings, and one
``plan -a all`` folder planned once per session (the tests that change it work on a copy)."""

from __future__ import annotations

import contextlib
import io
import json
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from uavmission.cli import main
from uavmission.field import auto_heading_deg, load_field
from uavmission.planners import campaign as campaign_module
from uavmission.planners import ours as ours_module

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE_FIELD = ROOT / "missions" / "example" / "field.geojson"
PENNOVATION_FIELD = ROOT / "missions" / "pennovation" / "field.geojson"
BAD_FIELDS = Path(__file__).resolve().parent / "fields" / "bad"
# A 150 m square (3 x 3 cells, the four edge-centre bases) for 4 drones: the cheapest field every planner plans
# (areas needs a drone per base); the mission-folder and `show` tests need the layout, not a big field.
SMALL_RECT = ["--rect", "150x150", "--origin", "0.5,0.5", "--drones", "4"]


def long_side_heading(path: Path) -> str:
    """``--heading`` along the area's long side, rounded as auto's candidates are: a turned grid planned alone,
    for tests about something else than the heading. Auto (one of whose candidates this is) also plans the others
    and schedules north-up, the slow grid to schedule on Pennovation (8 drones: 8 s with auto, 2.5 s with this)."""
    return repr(round(auto_heading_deg(load_field(path)), 3))


settings.register_profile(
    "ci", max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)
settings.register_profile("dev", max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci")


@pytest.fixture
def example_field_path() -> Path:
    return EXAMPLE_FIELD


@pytest.fixture
def pennovation_field_path() -> Path:
    return PENNOVATION_FIELD


@dataclass(frozen=True)
class Planned:
    """A folder `uavmission plan` wrote and what it printed on stdout."""

    folder: Path
    stdout: str

    def copy_to(self, dest: Path) -> Path:
        """A copy of the folder at ``dest`` (for a test that changes or re-plans it)."""
        shutil.copytree(self.folder, dest)
        return dest


@pytest.fixture(scope="session")
def all_planned(tmp_path_factory: pytest.TempPathFactory) -> Planned:
    """`plan SMALL_RECT -a all` into a new folder, once per session: read it, or copy it (Planned.copy_to)."""
    folder = tmp_path_factory.mktemp("all") / "m"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["plan", *SMALL_RECT, "-a", "all", "--out", str(folder)]) == 0
    return Planned(folder=folder, stdout=printed.getvalue())


@contextlib.contextmanager
def uncapped_search() -> Iterator[None]:
    """ours' default search budget without its cap in CPU seconds: the budget counts move evaluations, so the
    same input gives the same plan, but a slower CPU can hit the cap and end the search early (two plans of one
    field that should be equal then differ). For module-scoped fixtures too (test_improve's no_cap is per test)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ours_module, "DEFAULT_CAP_S", 1e9)
        yield


# The campaign the emulator tests fly (test_dispatch_campaign, test_replan): a 300 x 200 m field (24 cells, a base
# at each edge's centre) where the example sits, 3 drones on a 35 % battery (15 % usable): 3 sorties each, with
# delayed take-offs, a wait and transit layers from the schedule. Its sorties keep room for 10 s of waits
# (--wait-room-s 10): filled to the battery (the campaign default) 2 sorties each cover the field.
CAMPAIGN_ARGS = ["--rect", "300x200", "--origin", "51.788,4.26", "--drones", "3", "--battery", "35", "--swap-s", "60",
                 "--max-sorties", "3", "--wait-room-s", "10"]  # fmt: skip


@pytest.fixture(scope="session")
def campaign_planned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The campaign field (CAMPAIGN_ARGS) planned once per session: 3 drones x 3 sorties (read it, or copy it)."""
    folder = tmp_path_factory.mktemp("campaign") / "m"
    with uncapped_search():  # the same campaign on a busy machine (the cap would end ours' search early)
        assert main(["plan", *CAMPAIGN_ARGS, "--out", str(folder)]) == 0
    doc = json.loads((folder / "plan.json").read_text(encoding="utf-8"))
    counts = [len(v["sorties"]) for v in doc["campaign"]["by_vehicle"]]
    assert counts == [3, 3, 3], f"the test campaign is no longer 3 drones x 3 sorties ({counts}): adjust CAMPAIGN_ARGS"
    return folder


@pytest.fixture
def campaign_folder(campaign_planned: Path, tmp_path: Path) -> Path:
    """A copy of the campaign folder for one test (it flies, replans or edits it)."""
    return shutil.copytree(campaign_planned, tmp_path / "m")


@pytest.fixture(scope="session", autouse=True)
def _no_wall_clock_caps() -> Iterator[None]:
    """Every test in this process plans without the searches' caps in CPU seconds (ours' DEFAULT_CAP_S, the
    campaign search's CAMPAIGN_CAP_S): their budgets count move evaluations, so a plan depends on its input
    only, also where a cap would bind with a CPU a little slower (the suite's processes, pytest -n 3, share
    the cores and their caches). Plans in subprocesses keep the caps, as a user's do."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ours_module, "DEFAULT_CAP_S", 1e9)
        mp.setattr(campaign_module, "CAMPAIGN_CAP_S", (1e9, 1e9))
        yield


@pytest.fixture
def no_search_cap() -> Iterator[None]:
    """uncapped_search for one test."""
    with uncapped_search():
        yield
