"""python -m harness.train NAME [--seeds 0-4] [--workers N] [--timesteps N] [--set key=value ...] [--params FILE]

Train an experiment from studies/NAME.toml for one or more seeds; each seed becomes a run folder under
results/runs/NAME/<config-id>/seed_<k>/. Complete seeds are skipped (--force retrains them).
"""
from __future__ import annotations

from harness.common.cli import ArgumentParser, add_results_flags, cli, command_line, default_workers, step_count
from harness.common.cli import console as make_console
from harness.common.errors import UserError
from harness.common.paths import results_dir


def make_parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m harness.train", description=__doc__.split("\n\n")[1])
    p.add_argument("name", help="experiment name (see `python -m harness.list`) or a path to a study .toml file")
    p.add_argument("--seeds", default="0", help="seeds to train, e.g. 0-4 or 0,3,7 (default: 0)")
    p.add_argument("--workers", type=int, default=None,
                   help=f"parallel training processes (default: the number of cores, {default_workers()})")
    p.add_argument("--timesteps", type=step_count, default=None, metavar="N",
                   help="override the experiment's total_timesteps (20000, 20_000 or 2e4)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a hyperparameter (or an [experiment] field); TOML/JSON literal values, repeatable")
    p.add_argument("--params", default=None, metavar="FILE",
                   help="hyperparameters from a TOML file, e.g. results/studies/NAME/best.toml")
    add_results_flags(p, "where the runs go")
    p.add_argument("--algo", default=None, metavar="NAME",
                   help="train the study's env and budget with another algorithm: a built-in name or "
                        "package.module:ClassName (your own agent); runs go under <name>__<algo>")
    p.add_argument("--force", action="store_true", help="retrain seeds that are already complete")
    p.add_argument("--tensorboard", action="store_true",
                   help="also write TensorBoard logs into each run folder (tensorboard --logdir results/runs)")
    return p


@cli
def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    from harness.experiment.seeds import parse_seeds

    seeds = parse_seeds(args.seeds)  # the flags first: a mistake there is refused before torch is imported
    workers = default_workers() if args.workers is None else args.workers
    if workers < 1:
        raise UserError(f"--workers must be >= 1, got {workers}")
    from harness.experiment.ranges import check_sets

    check_sets(args.sets)
    from harness.experiment.names import check_command_sets

    check_command_sets(args.name, args.algo, args.sets)  # a key the algorithm does not take, from its source
    from harness.common.processes import start_early

    start_early()
    from harness.experiment.overrides import build_experiment

    notes: list[str] = []
    exp = build_experiment(args.name, params_file=args.params, timesteps=args.timesteps,
                           sets=[*args.sets, *(["tensorboard=true"] if args.tensorboard else [])],
                           check_env=True, algo=args.algo, notes=notes)
    results = results_dir(args.results, args.published)
    console = make_console()
    from harness.experiment.algorithms import trains
    from harness.experiment.evaluations import too_few_evaluations

    short = too_few_evaluations(exp) if trains(exp.algo) else None  # a planner or random agent has no curve to show
    if short:
        notes.append(f"warning: {short}; the learning curve will barely show learning")
    from harness.experiment.overrides import repeated_sets

    notes += repeated_sets(args.sets)
    for note in notes:
        console.print(note if note.startswith(("warning:", "note:")) else f"note: {note}", markup=False)
    budget = exp.budget() if trains(exp.algo) else "no training steps (evaluations only)"
    console.print(f"[bold]{exp.name}[/]: {exp.algo} on {exp.env_id}, {budget}, "
                  f"config {exp.config_id()}, seeds {args.seeds}, {min(workers, len(seeds))} worker(s)")
    from harness.training.batch import train_seeds

    outcomes = train_seeds(exp, seeds, results, workers=workers, force=args.force,
                           command=command_line("harness.train", argv), console=console)
    skipped = [o.seed for o in outcomes if o.ok and o.result is not None and o.result.skipped]
    if args.tensorboard and skipped:  # logs are written while training, and these seeds trained nothing now
        console.print(f"note: --tensorboard wrote no logs for seed(s) {', '.join(map(str, skipped))}: they were already "
                      "complete, and TensorBoard logs are written while training; --force retrains them with logs")
    return 0 if all(o.ok for o in outcomes) else 1


if __name__ == "__main__":
    raise SystemExit(main())
