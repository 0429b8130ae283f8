"""``uavmission experiment``: reproduce the paper's section IV (results.csv, summary.md, figures)."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from ..errors import ParameterError
from ..experiment.presets import (
    DEFAULT_ORIGIN,
    PRESETS,
    Experiment,
    parse_algorithms,
    parse_ints,
    parse_sizes,
    preset,
)
from ..experiment.runner import run_experiment
from ..experiment.summary import summary_markdown
from .model_args import add_model_args, model_params


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "experiment",
        help="reproduce the paper's evaluation (section IV)",
        description="Plan every instance with every planner, in parallel and resumably; write results.csv, "
        "summary.md and the paper-style figures.",
    )
    p.add_argument("--preset", choices=PRESETS,
                   help="paper-sizes (Figs. 10-13), paper-obstacles (Figs. 14-17) or campaign (1.5-3 km squares, "
                   "several sorties per drone)")  # fmt: skip
    p.add_argument("--sizes", metavar="LxW,...", help="work areas in metres, e.g. 600x600,950x950")
    p.add_argument("--obstacles", metavar="K,...", help="obstacle cell counts, e.g. 10 or 5,10,15,20 (default 10)")
    p.add_argument("--trials", type=int, help="random obstacle layouts per area and count (default 10)")
    p.add_argument("--algorithms", "-a", default="all", help="planners, comma-separated, or all (default)")
    add_model_args(p)
    p.add_argument("--seed", type=int, default=0, help="base seed: trial t uses seed + 100 t (default 0)")
    p.add_argument("--out", type=Path, help="output folder (default experiments/<preset> or experiments/custom)")
    p.add_argument("--jobs", "-j", type=int, help="worker processes (default: all cores)")
    p.add_argument("--restart", action="store_true", help="discard the rows already in results.csv")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(run=run)


def experiment_from(args: argparse.Namespace) -> Experiment:
    params = model_params(args)
    algorithms = parse_algorithms(args.algorithms)
    if args.preset:
        if args.sizes or args.obstacles:
            raise ParameterError("preset", "--preset fixes the sizes and obstacles; drop --sizes / --obstacles")
        return preset(args.preset, params=params, trials=args.trials, algorithms=algorithms, base_seed=args.seed)
    if not args.sizes:
        raise ParameterError("sizes", "give --preset paper-sizes|paper-obstacles or --sizes LxW[,LxW...]")
    return Experiment(
        name="custom",
        sizes=parse_sizes(args.sizes),
        obstacles=parse_ints("obstacles", args.obstacles) if args.obstacles else (10,),
        trials=10 if args.trials is None else args.trials,
        algorithms=algorithms,
        params=params,
        origin=DEFAULT_ORIGIN,
        base_seed=args.seed,
    )


def run(args: argparse.Namespace) -> int:
    console = Console(stderr=True)
    exp = experiment_from(args)
    if args.jobs is not None and args.jobs < 1:
        raise ParameterError("jobs", f"expected --jobs >= 1, got {args.jobs}")
    out: Path = args.out if args.out is not None else Path("experiments") / exp.name
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    ) as bar:
        tid = bar.add_task(f"{exp.name}: plans", total=None)

        def progress(done: int, todo: int) -> None:
            bar.update(tid, completed=done, total=todo)

        try:
            outcome = run_experiment(exp, out, jobs=args.jobs, restart=args.restart, progress=progress)
        except KeyboardInterrupt:
            bar.stop()
            console.print(
                f"interrupted: the rows so far are in {out / 'results.csv'}; run the same command again to resume"
            )
            return 130
    if outcome.stale:
        console.print(f"the planning code changed since the rows in {out / 'results.csv'}: recomputed them all")
    for f in outcome.failures:
        console.print(f"[red]failed[/red] {f}")
    if not outcome.complete:
        console.print(f"{len(outcome.failures)} instances failed; {out / 'results.csv'} is incomplete")
        return 1
    figures: list[tuple[str, str]] = []
    if not args.no_figures:
        from ..experiment.figures import make_figures  # matplotlib's pyplot: only when figures are drawn

        figures = make_figures(outcome.rows, out)
    command = "uavmission experiment " + " ".join(shlex.quote(a) for a in _argv())
    (out / "summary.md").write_text(summary_markdown(exp, outcome.rows, figures, command), encoding="utf-8")
    console.print(
        f"{outcome.computed} plans computed, {len(outcome.rows) - outcome.computed} reused  ->  "
        f"{out / 'summary.md'}, {len(figures)} figures"
    )
    return 0


def _argv() -> list[str]:
    argv = sys.argv[1:]
    return argv[1:] if argv and argv[0] == "experiment" else argv
