"""The paper-style figures: mean makespan vs size per parity class (Figs. 10–13), box plots (Figs. 14–17).

* ``makespan-vs-size-<parity>.png``: x = work area, y = mean makespan over
  the feasible trials, one line per planner (paper names); a size where a
  planner had no feasible plan is marked "infeasible".
* ``boxplot-<L>x<W>.png``: per obstacle count one box per planner, whiskers
  at the 5th and 90th percentiles, as the paper sets them.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from .presets import (
    OBSTACLE_FIGURES,
    PARITY_CLASSES,
    PARITY_TITLES,
    SIZE_FIGURES,
    Size,
    size_label,
)
from .results import Row
from .stats import label, planners_of, table

MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray")


def _style(planners: list[str]) -> dict[str, tuple[str, str]]:
    return {p: (COLOURS[k % len(COLOURS)], MARKERS[k % len(MARKERS)]) for k, p in enumerate(planners)}


def size_figures(rows: Sequence[Row], out: Path, obstacles: int) -> list[tuple[str, str]]:
    """One PNG per parity class with at least two sizes: mean makespan vs work area."""
    planners = planners_of(rows)
    style = _style(planners)
    tab = table([r for r in rows if r.obstacles == obstacles])
    made = []
    for par in PARITY_CLASSES:
        sizes: list[Size] = sorted({g[0] for g in tab if next(r for r in rows if r.size == g[0]).parity == par})
        if len(sizes) < 2:
            continue
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        xs = list(range(len(sizes)))
        for p in planners:
            ys = [tab[(s, obstacles)].get(p) for s in sizes]
            means = [c.mean if c is not None else None for c in ys]
            colour, marker = style[p]
            ax.plot(
                [x for x, m in zip(xs, means, strict=True) if m is not None],
                [m for m in means if m is not None],
                marker=marker,
                color=colour,
                label=label(p),
            )
            for x, c in zip(xs, ys, strict=True):
                if c is not None and c.feasible == 0:
                    ax.annotate(
                        f"{label(p)}: infeasible",
                        (x, 0.02),
                        xycoords=("data", "axes fraction"),
                        ha="center",
                        fontsize=7,
                        color=colour,
                        rotation=90,
                        va="bottom",
                    )
        ax.set_xticks(xs, [f"{s[0]:g}×{s[1]:g}" for s in sizes])
        ax.set_xlabel("work area (m)")
        ax.set_ylabel("mean makespan (s)")
        ax.set_title(f"Work area divided into {PARITY_TITLES[par]} ({obstacles} obstacles)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        name = f"makespan-vs-size-{par}.png"
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        made.append((name, f"Mean makespan vs work area, {PARITY_TITLES[par]} (paper Fig. {SIZE_FIGURES[par]})"))
    return made


def box_figures(rows: Sequence[Row], out: Path) -> list[tuple[str, str]]:
    """One PNG per work area: box plots of the makespan per obstacle count and planner."""
    planners = planners_of(rows)
    style = _style(planners)
    tab = table(rows)
    made = []
    for size in dict.fromkeys(g[0] for g in tab):
        counts = sorted(g[1] for g in tab if g[0] == size)
        fig, ax = plt.subplots(figsize=(8.4, 4.4))
        width = 0.8 / max(1, len(planners))
        for k, p in enumerate(planners):
            data, pos = [], []
            for x, o in enumerate(counts):
                c = tab[(size, o)].get(p)
                if c is not None and c.makespans:
                    data.append(c.makespans)
                    pos.append(x + (k - (len(planners) - 1) / 2) * width)
            if not data:
                continue
            colour, _ = style[p]
            bp = ax.boxplot(
                data,
                positions=pos,
                widths=width * 0.85,
                whis=(5, 90),
                patch_artist=True,
                showfliers=True,
                manage_ticks=False,
            )
            for box in bp["boxes"]:
                box.set_facecolor(colour)
                box.set_alpha(0.55)
            for med in bp["medians"]:
                med.set_color("black")
            ax.plot([], [], color=colour, linewidth=8, alpha=0.55, label=label(p))
        ax.set_xticks(range(len(counts)), [str(o) for o in counts])
        ax.set_xlabel("obstacle cells")
        ax.set_ylabel("makespan (s)")
        fig_no = OBSTACLE_FIGURES.get(size)
        ax.set_title(f"Makespan, {size_label(size).replace('x', ' × ')} m (whiskers 5 % and 90 %)")
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # outside: boxes stay visible
        fig.tight_layout()
        name = f"boxplot-{size_label(size)}.png"
        fig.savefig(out / name, dpi=110, bbox_inches="tight")
        plt.close(fig)
        cap = f"Makespan per obstacle count, {size_label(size)} m, whiskers at 5 % and 90 %"
        made.append((name, cap + (f" (paper Fig. {fig_no})" if fig_no else "")))
    return made


def make_figures(rows: Sequence[Row], out: Path) -> list[tuple[str, str]]:
    """Line figures for parity classes with several sizes (at one obstacle count); box plots when
    the run has several obstacle counts or no line figure."""
    counts = sorted({r.obstacles for r in rows})
    if not counts:
        return []
    made = size_figures(rows, out, counts[0]) if len(counts) == 1 else []
    if len(counts) > 1 or not made:
        made += box_figures(rows, out)
    return made
