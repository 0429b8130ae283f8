"""``summary.md``: makespan tables per planner and size, and which of the paper's claims hold."""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise

from .presets import Experiment, parity, size_label
from .results import Row
from .stats import Cell, Group, label, planners_of, table

CHAIN = ("areas", "mbs", "single", "scan")  # the paper: AS <= MBS <= single <= scan


@dataclass(frozen=True, kw_only=True)
class Claim:
    text: str
    verdict: str  # "holds" | "partly" | "does not hold" | "not tested"
    evidence: str


def _name(p: str) -> str:
    return label(p)


def _fmt(v: float | None, nd: int = 1) -> str:
    return "—" if v is None else ("∞" if math.isinf(v) else f"{v:.{nd}f}")


def _verdict(k: int, n: int) -> str:
    return "not tested" if n == 0 else "holds" if k == n else "does not hold" if k == 0 else "partly"


def _glabel(g: Group) -> str:
    return f"{size_label(g[0])}, {g[1]} obst."


def chain_claim(tab: dict[Group, dict[str, Cell]]) -> tuple[Claim, list[str]]:
    """AS <= MBS <= single <= scan, on the mean of every trial (infeasible = infinitely long)."""
    lines = [
        "| area, obstacles | "
        + " | ".join(f"{_name(a)} ≤ {_name(b)}" for a, b in pairwise(CHAIN))
        + " | chain on means |",
        "|---|" + "---|" * len(CHAIN),
    ]
    held = tested = 0
    pair_k = [0] * (len(CHAIN) - 1)
    pair_n = [0] * (len(CHAIN) - 1)
    for g, cells in tab.items():
        if not all(p in cells for p in CHAIN):
            continue
        tested += 1
        means = [cells[p].mean_all for p in CHAIN]
        ok = all(a <= b + 1e-9 for a, b in pairwise(means))
        held += ok
        parts = []
        for k, (a, b) in enumerate(pairwise(CHAIN)):
            ta, tb = cells[a].by_trial, cells[b].by_trial
            trials = sorted(set(ta) & set(tb))
            good = sum(ta[t] <= tb[t] + 1e-9 for t in trials)
            pair_k[k] += good
            pair_n[k] += len(trials)
            parts.append(f"{good}/{len(trials)}")
        lines.append(f"| {_glabel(g)} | " + " | ".join(parts) + f" | {'yes' if ok else 'no'} |")
    pairs = ", ".join(
        f"{_name(a)} ≤ {_name(b)} in {k}/{n} instances"
        for (a, b), k, n in zip(pairwise(CHAIN), pair_k, pair_n, strict=True)
    )
    ev = f"the chain holds on the means in {held} of {tested} work areas; per instance: {pairs}"
    return Claim(
        text="AS ≤ MBS ≤ single ≤ scan (MUAV-CCPPAFOA-AS ≤ MBS-MUCCPPAFOA ≤ MUAV-CCPPAFOA ≤ MUSCPP)",
        verdict=_verdict(held, tested),
        evidence=ev,
    ), lines


def scan_950_claim(rows: Sequence[Row]) -> Claim:
    mine = [r for r in rows if r.planner == "scan" and r.size == (950.0, 950.0)]
    bad = [r for r in mine if not r.feasible]
    ev = f"{len(bad)}/{len(mine)} scan plans at 950×950 infeasible"
    if mine and len(bad) < len(mine):
        worst = max(r.max_energy_pct or 0.0 for r in mine if r.feasible)
        ev += f"; the feasible ones use up to {worst:.1f} % of a battery"
    return Claim(
        text="MUSCPP (scan) cannot cover 950×950 with the same parameters",
        verdict=_verdict(len(bad), len(mine)),
        evidence=ev,
    )


def fig13_claim(tab: dict[Group, dict[str, Cell]]) -> Claim:
    """Fig. 13: AS better than MBS at 750×750 and 850×850, slightly worse at 650×650 and 950×950."""
    want = {(750.0, 750.0): True, (850.0, 850.0): True, (650.0, 650.0): False, (950.0, 950.0): False}
    k = n = 0
    parts = []
    for (size, _), cells in tab.items():
        if size in want and "areas" in cells and "mbs" in cells:
            a, m = cells["areas"].mean_all, cells["mbs"].mean_all
            better = a < m
            n += 1
            k += better == want[size]
            parts.append(f"{size_label(size)}: AS {_fmt(a)} vs MBS {_fmt(m)}")
    return Claim(
        text="Fig. 13: AS beats MBS at 750×750 and 850×850 but is slightly worse at 650×650 and 950×950",
        verdict=_verdict(k, n),
        evidence="; ".join(parts) or "sizes not run",
    )


def obstacle_claims(tab: dict[Group, dict[str, Cell]], planners: list[str]) -> list[Claim]:
    counts = sorted({g[1] for g in tab})
    if len(counts) < 2:
        return []
    sizes = list(dict.fromkeys(g[0] for g in tab))
    lo, hi = counts[0], counts[-1]
    k = n = 0
    for p in planners:
        for s in sizes:
            a, b = tab.get((s, lo), {}).get(p), tab.get((s, hi), {}).get(p)
            if a and b and a.mean is not None and b.mean is not None:
                n += 1
                k += b.mean > a.mean
    grow = Claim(
        text=f"every planner's makespan grows with the obstacle count ({lo} → {hi})",
        verdict=_verdict(k, n),
        evidence=f"mean at {hi} > mean at {lo} for {k}/{n} (planner, area) pairs",
    )
    least = {p: 0 for p in planners}
    spreads: dict[str, list[float]] = {p: [] for p in planners}
    m = 0
    for cells in tab.values():
        sp = {p: c.spread() for p, c in cells.items() if p in planners and c.spread() is not None}
        for p, v in sp.items():
            if v is not None:
                spreads.setdefault(p, []).append(v)
        if sp:
            m += 1
            least[min(sp, key=lambda p: sp[p] or 0.0)] += 1
    mean_sp = ", ".join(f"{_name(p)} {statistics.fmean(v):.1f} s" for p, v in spreads.items() if v)
    var = Claim(
        text="MBS-MUCCPPAFOA varies least with the obstacle positions",
        verdict=_verdict(least.get("mbs", 0), m),
        evidence=f"smallest 5–90 % spread in {least.get('mbs', 0)}/{m} boxes; mean spread: {mean_sp}",
    )
    return [grow, var]


def _bound_text(campaign: bool) -> str:
    """What ``lb_s`` is (:func:`.runner.make_row` picks the bound by ``max_sorties``)."""
    if campaign:
        return (
            "`lb_s` = the campaign bound (`experiment/campaign_bound.py`, which argues it): the larger of a drone's "
            "share of the far cells and, over every number of sorties S the battery allows, the fleet's hover, "
            "take-off and landing, least flight length (level bands, the nearest cells' ends, the far sorties' "
            "battery) and S − N swaps, divided among N drones; `ratio` = makespan / lb."
        )
    return (
        "`lb_s` = max over k of (HT + D/V)·⌈k/N⌉ + (2·r_(k) − D)/V with r_(k) the k-th largest distance "
        "from a free cell to its nearest base of that planner; `ratio` = makespan / lb."
    )


def _sorties_table(rows: Sequence[Row], tab: dict[Group, dict[str, Cell]], planners: Sequence[str]) -> list[str]:
    """Sorties flown in all (several per drone in a campaign) per area and planner: mean over the feasible
    trials, with the range when the trials differ."""
    out = [
        "## Sorties per planner: mean (min-max) over the feasible trials",
        "",
        "| area, obstacles | " + " | ".join(_name(q) for q in planners) + " |",
        "|---|" + "---|" * len(planners),
    ]
    for g in tab:
        cols = []
        for q in planners:
            got = [r.sorties for r in rows if (r.size, r.obstacles) == g and r.planner == q and r.feasible]
            counts = [k for k in got if k is not None]
            if not counts:
                cols.append("—")
                continue
            lo, hi = min(counts), max(counts)
            cols.append(f"{statistics.fmean(counts):.1f}" + (f" ({lo}-{hi})" if lo != hi else ""))
        out.append(f"| {size_label(g[0])}, {g[1]} | " + " | ".join(cols) + " |")
    return out


def summary_markdown(exp: Experiment, rows: Sequence[Row], figures: Sequence[tuple[str, str]], command: str) -> str:
    """The whole summary.md: parameters, tables, claims, figures, notes."""
    tab = table(rows)
    planners = planners_of(rows)
    p = exp.params
    n_inst = len({(r.size, r.obstacles, r.trial) for r in rows})
    redrawn = len({(r.size, r.obstacles, r.trial) for r in rows if r.redraws})
    out = [
        f"# Experiment `{exp.name}`",
        "",
        f"Reproduce: `{command}`",
        "",
        f"{len(exp.sizes)} work areas × obstacle counts {', '.join(map(str, exp.obstacles))} × {exp.trials} "
        f"trials = {n_inst} instances, each planned by {len(planners)} planners ({len(rows)} rows in "
        f"`results.csv`). N = {p.drones}, V = {p.speed_m_s:g} m/s, R = {p.radius_m:g} m (cells of "
        f"{p.cell_m:g} m), HT = {p.hover_s:g} s, SEL = {p.flight_drain_pct_s:g} %/s, "
        f"HTEL = {p.hover_drain_pct_s:g} %/s, E = {p.battery_pct:g} %.",
        "",
    ]
    out += [
        "## Makespan per planner (s): mean / median over the feasible trials",
        "",
        "| area (m × n cells), obstacles | " + " | ".join(_name(q) for q in planners) + " |",
        "|---|" + "---|" * len(planners),
    ]
    for g, cells in tab.items():
        m = next(r for r in rows if r.size == g[0])
        cols = []
        for q in planners:
            c = cells.get(q)
            if c is None:
                cols.append("")
                continue
            txt = f"{_fmt(c.mean)} / {_fmt(c.median)}"
            if c.feasible < c.trials:
                txt += f" ({c.trials - c.feasible}/{c.trials} infeasible)"
            cols.append(txt)
        out.append(
            f"| {size_label(g[0])} ({m.columns}×{m.rows}, {parity(g[0], p.cell_m)}), {g[1]} | "
            + " | ".join(cols)
            + " |"
        )
    if p.max_sorties != 1:
        out += ["", *_sorties_table(rows, tab, planners)]
    out += ["", "## The paper's claims in our runs", ""]
    extra = [q for q in planners if q not in CHAIN]
    if extra:
        out += [
            f"The claims are about the paper's four planners; {', '.join(f'`{q}`' for q in extra)} "
            "appear in the tables and figures only.",
            "",
        ]
    claims: list[Claim] = []
    chain_lines: list[str] = []
    if all(q in planners for q in CHAIN):
        chain, chain_lines = chain_claim(tab)
        claims.append(chain)
    if any(r.size == (950.0, 950.0) for r in rows):
        claims.append(scan_950_claim(rows))
    if any(g[0] in ((650.0, 650.0), (950.0, 950.0)) for g in tab):
        claims.append(fig13_claim(tab))
    claims += obstacle_claims(tab, [q for q in planners if q in CHAIN])
    out += ["| claim | verdict | evidence |", "|---|---|---|"]
    out += [f"| {c.text} | **{c.verdict}** | {c.evidence} |" for c in claims]
    if chain_lines:
        out += [
            "",
            "Per work area, trials where each step of the chain holds (an infeasible plan counts as infinitely long):",
            "",
            *chain_lines,
        ]
    out += [
        "",
        "## Against the lower bound",
        "",
        _bound_text(exp.params.max_sorties != 1),
        "",
        "| planner | feasible | mean ratio | max ratio | mean planning ms |",
        "|---|---|---|---|---|",
    ]
    for q in planners:
        mine = [r for r in rows if r.planner == q]
        ratios = [r.ratio for r in mine if r.ratio is not None]
        out.append(
            f"| {_name(q)} (`{q}`) | {sum(r.feasible for r in mine)}/{len(mine)} | "
            f"{_fmt(statistics.fmean(ratios) if ratios else None, 3)} | {_fmt(max(ratios, default=None), 3)} | "
            f"{statistics.fmean(r.plan_s for r in mine) * 1000:.1f} |"
        )
    if figures:
        out += ["", "## Figures", ""]
        for fname, caption in figures:
            out += [f"![{caption}]({fname})", "", f"*{caption}*", ""]
    out += [
        "## Notes",
        "",
        f"- Instance seeds: trial t of a work area uses seed {exp.base_seed} + 100·t; the obstacle cells are "
        "drawn by `rect_field` (`uavmission plan --rect LxW --obstacles K --seed S` replays a row). When "
        "random obstacles wall free cells in (no path from outside), the instance is redrawn with the next "
        f"seed, deterministically: {redrawn} of {n_inst} instances were redrawn (column `redraws`).",
        "- An infeasible plan (InfeasibleError, e.g. not enough drones for the battery) is a row with "
        "`feasible = false`, an empty makespan and `drones_needed` when the planner said; its `lb_s` uses "
        "the planner's default bases.",
        "- Means and medians are over the feasible trials; the chain claim counts an infeasible trial as "
        "infinitely long.",
        "",
    ]
    return "\n".join(out)
