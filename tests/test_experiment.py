"""The experiment runner: instances, results.csv rows, resume, determinism, summary, figures, CLI."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from uavmission.cli import main
from uavmission.errors import OutputError, UnreachableError
from uavmission.experiment.instances import make_instance, walled_in
from uavmission.experiment.presets import (
    PARITY_CLASSES,
    TABLE_2,
    Experiment,
    parity,
    parse_algorithms,
    parse_sizes,
    preset,
)
from uavmission.experiment.results import COLUMNS, Row, read_rows
from uavmission.experiment.runner import run_experiment
from uavmission.experiment.summary import summary_markdown
from uavmission.field import localize, rect_field
from uavmission.grid import build_grid
from uavmission.params import PlanParams
from uavmission.planners import PLANNERS
from uavmission.planners.single import plan_single
from uavmission.solve import solve

ORIGIN = (37.61, 126.99)


def tiny(**kw: object) -> Experiment:
    base: dict[str, object] = dict(
        name="tiny", sizes=((200.0, 200.0), (250.0, 200.0)), obstacles=(1,), trials=2, params=PlanParams(drones=4)
    )
    base.update(kw)
    return Experiment(**base)  # type: ignore[arg-type]


def test_paper_presets_follow_table_2() -> None:
    """paper-sizes: 16 areas, 4 per parity class in Table 2's order; paper-obstacles: 4 areas x 5..20."""
    sizes = preset("paper-sizes")
    assert len(sizes.sizes) == 16 and sizes.obstacles == (10,) and sizes.trials == 10
    assert [parity(s, 50.0) for s in TABLE_2] == [c for c in PARITY_CLASSES for _ in range(4)]
    assert sizes.params.drones == 8 and sizes.params.speed_m_s == 5 and sizes.params.radius_m == 25
    obs = preset("paper-obstacles")
    assert obs.obstacles == (5, 10, 15, 20)
    assert [parity(s, 50.0) for s in obs.sizes] == list(PARITY_CLASSES)
    assert sizes.algorithms == tuple(PLANNERS)


def test_parsers() -> None:
    """--sizes and --algorithms parse, paper names resolve, duplicates collapse."""
    assert parse_sizes("600x650, 950X950") == ((600.0, 650.0), (950.0, 950.0))
    assert parse_algorithms("all") == tuple(PLANNERS)
    assert parse_algorithms("MBS-MUCCPPAFOA,mbs,scan") == ("mbs", "scan")


def test_walled_in_instances_are_redrawn_with_the_next_seed() -> None:
    """Seed 0 of 250x250 with 14 obstacles walls a cell in (planners refuse it); the instance uses seed 1."""
    params = PlanParams(drones=4)
    fld = rect_field(
        length_m=250, width_m=250, origin_lat_deg=ORIGIN[0], origin_lon_deg=ORIGIN[1], obstacles=14, seed=0
    )
    assert walled_in(build_grid(localize(fld), 50.0, max_cells=10**6, margin_m=50.0)) > 0
    with pytest.raises(UnreachableError):
        solve(fld, PlanParams(drones=4, boundary_margin_m=50.0), "mbs")
    inst = make_instance((250.0, 250.0), 14, 0, params, origin=ORIGIN)
    assert (inst.seed, inst.redraws) == (1, 1) and walled_in(inst.grid) == 0
    assert make_instance((250.0, 250.0), 14, 2, params, origin=ORIGIN).seed == 200


def test_rows_cover_every_planner_and_respect_the_lower_bound(tmp_path: Path) -> None:
    """One row per planner x instance x trial, same seed for every planner, lb_s <= makespan_s."""
    out = run_experiment(tiny(), tmp_path, jobs=1)
    assert out.complete and out.computed == len(out.rows) == len(PLANNERS) * 2 * 2
    for r in out.rows:
        assert r.feasible and r.makespan_s is not None and r.lb_s is not None and r.ratio is not None
        assert 0 < r.lb_s <= r.makespan_s + 1e-6 and r.ratio == pytest.approx(r.makespan_s / r.lb_s, rel=1e-5)
        assert r.free_cells == r.columns * r.rows - 1
    seeds = {(r.size, r.trial): set() for r in out.rows}
    for r in out.rows:
        seeds[(r.size, r.trial)].add(r.seed)
    assert all(len(s) == 1 for s in seeds.values())
    with (tmp_path / "results.csv").open() as fh:
        assert next(csv.reader(fh)) == COLUMNS


def test_infeasible_row_is_recorded_not_raised(tmp_path: Path) -> None:
    """One drone cannot fly the four sub-areas: feasible=false, empty makespan, drones_needed=4, lb from defaults."""
    exp = tiny(sizes=((200.0, 200.0),), trials=1, algorithms=("areas", "single"), params=PlanParams(drones=1))
    rows = {r.planner: r for r in run_experiment(exp, tmp_path, jobs=1).rows}
    a = rows["areas"]
    assert not a.feasible and a.makespan_s is None and a.ratio is None and a.drones_needed == 4
    assert a.lb_s is not None and a.lb_s > 0 and "InfeasibleError" in a.error
    assert rows["single"].feasible
    again = read_rows(tmp_path / "results.csv")
    assert {r.planner: r for r in again}["areas"] == a


def test_resume_recomputes_only_missing_rows_and_drops_a_torn_row(tmp_path: Path) -> None:
    """After deleting rows and tearing the last line, a rerun computes exactly those rows, same values."""
    first = run_experiment(tiny(), tmp_path, jobs=1)
    path = tmp_path / "results.csv"
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:-3]) + "\n" + lines[-3][: len(lines[-3]) // 2])  # 3 rows lost, 1 torn
    assert len(read_rows(path)) == len(first.rows) - 3
    again = run_experiment(tiny(), tmp_path, jobs=1)
    assert again.computed == 3 and again.complete
    strip = [(r.key, r.seed, r.makespan_s, r.lb_s) for r in again.rows]
    assert strip == [(r.key, r.seed, r.makespan_s, r.lb_s) for r in first.rows]
    assert run_experiment(tiny(), tmp_path, jobs=1).computed == 0


def test_parallel_run_equals_serial_run(tmp_path: Path) -> None:
    """jobs=2 gives the same rows (apart from timings) in the same order as jobs=1."""
    a = run_experiment(tiny(), tmp_path / "a", jobs=1).rows
    b = run_experiment(tiny(), tmp_path / "b", jobs=2).rows

    def drop(r: Row) -> dict[str, str]:
        d = r.to_csv()
        d.pop("plan_s")
        return d

    assert [drop(r) for r in a] == [drop(r) for r in b]


def test_other_parameters_refuse_to_resume(tmp_path: Path) -> None:
    """Rows made with N = 4 are not mixed with N = 5; --restart discards them."""
    run_experiment(tiny(), tmp_path, jobs=1)
    with pytest.raises(OutputError, match="drones 4 -> 5"):
        run_experiment(tiny(params=PlanParams(drones=5)), tmp_path, jobs=1)
    out = run_experiment(tiny(params=PlanParams(drones=5)), tmp_path, jobs=1, restart=True)
    assert out.computed == len(out.rows) and {r.drones_flying for r in out.rows} <= set(range(1, 6))


def test_changed_planning_code_recomputes_every_row(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Rows made by other planner code are stale (fingerprint in experiment.json differs): all recomputed."""
    first = run_experiment(tiny(), tmp_path, jobs=1)
    assert run_experiment(tiny(), tmp_path, jobs=1).computed == 0
    monkeypatch.setattr("uavmission.experiment.runner.code_fingerprint", lambda: "0" * 16)
    again = run_experiment(tiny(), tmp_path, jobs=1)
    assert again.stale and again.computed == len(first.rows) == len(read_rows(tmp_path / "results.csv"))


def test_a_new_planner_shows_up_without_code_changes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A planner added to PLANNERS gets rows, a summary column and a legend entry."""
    monkeypatch.setitem(PLANNERS, "mine", plan_single)
    exp = tiny(obstacles=(0, 1), trials=1)
    assert "mine" in exp.algorithms
    rows = run_experiment(exp, tmp_path, jobs=1).rows
    mine = [r for r in rows if r.planner == "mine"]
    assert len(mine) == 4 and all(r.lb_s is not None and r.feasible for r in mine)
    assert "| mine" in summary_markdown(exp, rows, [], "cmd") or " mine |" in summary_markdown(exp, rows, [], "cmd")


def _row(planner: str, size: tuple[float, float], trial: int, span: float | None) -> Row:
    return Row(
        planner=planner,
        paper_name="",
        length_m=size[0],
        width_m=size[1],
        columns=19,
        rows=19,
        parity="odd-odd",
        obstacles=10,
        trial=trial,
        seed=trial,
        redraws=0,
        free_cells=351,
        feasible=span is not None,
        makespan_s=span,
        lb_s=500.0,
        ratio=None if span is None else span / 500,
        max_energy_pct=None if span is None else 80.0,
        drones_flying=None,
        drones_needed=None,
        plan_s=0.01,
        error="" if span is not None else "InfeasibleError: x",
    )


def test_summary_claims_verdicts() -> None:
    """The chain holds when AS <= MBS <= single and scan is infeasible; it fails when AS is slowest."""
    s = (950.0, 950.0)
    good = (
        [_row("areas", s, t, 600) for t in range(2)]
        + [_row("mbs", s, t, 620) for t in range(2)]
        + [_row("single", s, t, 800) for t in range(2)]
        + [_row("scan", s, t, None) for t in range(2)]
    )
    md = summary_markdown(tiny(), good, [], "cmd")
    assert "| AS ≤ MBS ≤ single ≤ scan" in md
    chain_line = next(line for line in md.splitlines() if line.startswith("| AS ≤ MBS"))
    scan_line = next(line for line in md.splitlines() if line.startswith("| MUSCPP (scan) cannot"))
    assert "**holds**" in chain_line and "**holds**" in scan_line and "2/2 scan plans" in scan_line
    bad = [r if r.planner != "areas" else _row("areas", s, r.trial, 900) for r in good]
    md = summary_markdown(tiny(), bad, [], "cmd")
    chain_line = next(line for line in md.splitlines() if line.startswith("| AS ≤ MBS"))
    assert "**does not hold**" in chain_line
    assert math.isclose(600 / 500, good[0].ratio or 0)


def test_cli_writes_summary_and_figures(tmp_path: Path) -> None:
    """`uavmission experiment --sizes ... --obstacles 0,1` writes results.csv, summary.md and box plots."""
    out = tmp_path / "exp"
    code = main(
        [
            "experiment",
            "--sizes",
            "200x200",
            "--obstacles",
            "0,1",
            "--trials",
            "2",
            "--drones",
            "4",
            "--jobs",
            "1",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    assert (out / "results.csv").is_file() and (out / "boxplot-200x200.png").stat().st_size > 1000
    md = (out / "summary.md").read_text()
    assert "boxplot-200x200.png" in md and "MBS-MUCCPPAFOA" in md
    assert main(["experiment", "--trials", "2"]) == 2  # neither --preset nor --sizes


def test_variation_claim_compares_only_the_paper_planners() -> None:
    """A steadier planner beyond the paper does not take the "MBS varies least" claim away from MBS."""
    s = (800.0, 800.0)
    rows = []
    for o in (5, 20):
        for t in range(4):
            for p, base, wiggle in (
                ("areas", 400, 30),
                ("mbs", 450, 5),
                ("single", 500, 20),
                ("scan", 600, 20),
                ("mine", 380, 1),
            ):
                r = _row(p, s, t, base + o + wiggle * (t % 2))
                rows.append(Row(**{**r.__dict__, "obstacles": o}))
    md = summary_markdown(tiny(), rows, [], "cmd")
    line = next(ln for ln in md.splitlines() if ln.startswith("| MBS-MUCCPPAFOA varies least"))
    assert "**holds**" in line and "2/2 boxes" in line


def test_summary_names_the_bound_its_ratios_use() -> None:
    """summary.md states the single-sortie formula for one battery per drone and the campaign bound when drones
    may fly several sorties (the runner's lb_s is then campaign_lower_bound_s), not the single-sortie formula."""
    rows = [_row("mbs", (950.0, 950.0), t, 620) for t in range(2)]
    single = summary_markdown(tiny(), rows, [], "cmd")
    assert "max over k of (HT + D/V)" in single and "campaign bound" not in single
    campaign = summary_markdown(tiny(params=PlanParams(drones=4, max_sorties=0)), rows, [], "cmd")
    assert "campaign bound" in campaign and "max over k of" not in campaign


def test_a_campaign_summary_tables_the_sorties_each_planner_flew() -> None:
    """With several sorties per drone, summary.md has a sorties table: per area and planner the mean over the
    feasible trials and their range (an infeasible trial counts not; none feasible: a dash); one battery per
    drone has no such table."""
    rows = [
        Row(**{**_row("ours", (950.0, 950.0), 0, 900.0).__dict__, "sorties": 12}),
        Row(**{**_row("ours", (950.0, 950.0), 1, 950.0).__dict__, "sorties": 15}),
        Row(**{**_row("mbs", (950.0, 950.0), 0, None).__dict__, "sorties": None}),
        Row(**{**_row("mbs", (950.0, 950.0), 1, None).__dict__, "sorties": None}),
    ]
    campaign = summary_markdown(tiny(params=PlanParams(drones=4, max_sorties=0)), rows, [], "cmd").splitlines()
    head = campaign.index("## Sorties per planner: mean (min-max) over the feasible trials")
    header, line = campaign[head + 2], campaign[head + 4]
    assert header.index("ours") < header.index("MBS-MUCCPPAFOA")
    assert line == "| 950x950, 10 | 13.5 (12-15) | — |"
    assert not any(ln.startswith("## Sorties") for ln in summary_markdown(tiny(), rows, [], "cmd").splitlines())
