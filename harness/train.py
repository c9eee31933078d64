"""python -m harness.train NAME [--seeds 0-4] [--workers N] [--timesteps N] [--set key=value ...] [--params FILE]

Train an experiment from studies/NAME.toml for one or more seeds; each seed becomes a run folder under
results/runs/NAME/<config-id>/seed_<k>/. Complete seeds are skipped (--force retrains them).
"""
from __future__ import annotations

import shlex
import sys

from rich.console import Console
from rich.table import Table

from harness.config import build_experiment
from harness.errors import ArgumentParser, UserError, cli
from harness.launch import Outcome, default_workers, run_many
from harness.paths import RESULTS_ENV_VAR, results_dir
from harness.seeds import parse_seeds


def make_parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m harness.train", description=__doc__.split("\n\n")[1])
    p.add_argument("name", help="experiment name (see `python -m harness.list`) or a path to a study .toml file")
    p.add_argument("--seeds", default="0", help="seeds to train, e.g. 0-4 or 0,3,7 (default: 0)")
    p.add_argument("--workers", type=int, default=None,
                   help=f"parallel training processes (default: the number of cores, {default_workers()})")
    p.add_argument("--timesteps", type=int, default=None, help="override the experiment's total_timesteps")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a hyperparameter (or an [experiment] field); TOML/JSON literal values, repeatable")
    p.add_argument("--params", default=None, metavar="FILE",
                   help="hyperparameters from a TOML file, e.g. results/studies/NAME/best.toml")
    p.add_argument("--results", default=None, metavar="DIR",
                   help=f"where outputs go (default: ${RESULTS_ENV_VAR} or results/ at the project root)")
    p.add_argument("--algo", default=None, metavar="NAME",
                   help="train the study's env and budget with another algorithm: a built-in name or "
                        "package.module:ClassName (your own agent); runs go under <name>__<algo>")
    p.add_argument("--force", action="store_true", help="retrain seeds that are already complete")
    return p


@cli
def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    seeds = parse_seeds(args.seeds)
    workers = default_workers() if args.workers is None else args.workers
    if workers < 1:
        raise UserError(f"--workers must be >= 1, got {workers}")
    notes: list[str] = []
    exp = build_experiment(args.name, params_file=args.params, timesteps=args.timesteps, sets=args.sets,
                           check_env=True, algo=args.algo, notes=notes)
    results = results_dir(args.results)
    console = Console(stderr=False)
    for note in notes:
        console.print(f"note: {note}")
    console.print(f"[bold]{exp.name}[/]: {exp.algo} on {exp.env_id}, {exp.total_timesteps:,} steps, "
                  f"config {exp.config_id()}, seeds {args.seeds}, {min(workers, len(seeds))} worker(s)")

    def report(o: Outcome) -> None:
        if o.ok:
            r = o.result
            what = "already complete" if r.skipped else f"{r.wall_seconds:.1f} s, {_fps(r.fps)} fps"
            console.print(f"  seed {o.seed}: final return {r.final_mean:.2f} ± {r.final_std:.2f} ({what})")
        else:
            console.print(f"  [red]seed {o.seed} failed[/]: {o.error}")

    command = shlex.join(["python", "-m", "harness.train", *(sys.argv[1:] if argv is None else argv)])
    outcomes = run_many([(exp, s) for s in seeds], results, workers=workers, force=args.force, command=command,
                        progress_bar=sys.stdout.isatty() and len(seeds) == 1, report=report)
    console.print(summary_table(outcomes, results))
    return 0 if all(o.ok for o in outcomes) else 1


def _fps(fps: float) -> str:
    return f"{fps:,.0f}" if fps else "-"  # planners and the random agent take no training steps


def summary_table(outcomes: list[Outcome], results) -> Table:
    table = Table(title=f"run folders under {results}", show_edge=False)
    for col in ("seed", "final return", "wall s", "fps", "run folder"):
        table.add_column(col, justify="right" if col != "run folder" else "left")
    for o in sorted(outcomes, key=lambda o: o.seed):
        if o.ok:
            r = o.result
            table.add_row(str(o.seed), f"{r.final_mean:.2f} ± {r.final_std:.2f}", f"{r.wall_seconds:.1f}",
                          _fps(r.fps), str(r.path.relative_to(results)))
        else:
            table.add_row(str(o.seed), "[red]failed[/]", "", "", o.error or "")
    return table


if __name__ == "__main__":
    raise SystemExit(main())
