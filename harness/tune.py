"""python -m harness.tune NAME [--trials N] [--workers N] [--timeout S] [--sampler S] [--pruner P] [--report] ...

Tune an experiment's hyperparameters with Optuna over the search space in studies/NAME.toml's [search] table.
Every trial trains its seeds (in parallel, pruned together on their mean), the leading trials race on more seeds,
the race's winner (or the best trials) and the study file's own configuration are retrained on the same fresh
seeds, and results/studies/<study>/best.toml is the one with the best validated score.
Re-running continues the study; --fresh starts it over.
"""
from __future__ import annotations

import shlex
import sys

from harness.common.cli import ArgumentParser, add_results_flags, cli, default_workers
from harness.common.cli import console as make_console
from harness.common.errors import UserError
from harness.common.paths import results_dir
from harness.tuning.config import add_flags, check_flags


def make_parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m harness.tune", description=__doc__.split("\n\n")[1])
    p.add_argument("name", help="experiment name with a [search] table in studies/NAME.toml (or a study file's path)")
    p.add_argument("--workers", type=int, default=None, help="tuning processes (default: 1 per core)")
    p.add_argument("--stage-workers", type=int, default=None, metavar="N",
                   help="processes for the race's, validation's and ablation's runs (default: --workers): "
                        "seeded, independent runs score the same however many run at once, so this changes only "
                        "the wall time (the trials' order is kept by --window, whatever --workers is)")
    study = p.add_argument_group("how the study runs", "each overrides the study file's [tune] table, whose key has "
                                 "the same name (seeds_per_trial for --seeds-per-trial)")
    add_flags(study)
    p.add_argument("--storage", help="an Optuna storage URL (default: the embedded journal file)")
    p.add_argument("--study-name", help="study name in the storage (default: NAME)")
    p.add_argument("--report", action="store_true", help="summarise an existing study; run no trials")
    p.add_argument("--fresh", action="store_true", help="delete the study and its outputs, then start over")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override the base experiment, as in harness.train")
    p.add_argument("--tensorboard", action="store_true",
                   help="also write TensorBoard logs into each trial's and validation run's folder (tensorboard --logdir results/runs)")
    add_results_flags(p, "where the study goes")
    return p


@cli
def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    from harness.experiment.files import experiment_path

    # the flags and the name first: a mistake there is refused before torch is imported
    workers = default_workers() if args.workers is None else args.workers
    if workers < 1:
        raise UserError(f"--workers must be >= 1, got {workers}")
    if args.stage_workers is not None and args.stage_workers < 1:
        raise UserError(f"--stage-workers must be >= 1, got {args.stage_workers}")
    experiment_path(args.name)
    check_flags(vars(args))
    from harness.experiment.ranges import check_sets

    check_sets(args.sets)
    from harness.experiment.names import check_command_sets

    check_command_sets(args.name, None, args.sets)  # a key the algorithm does not take, from its source
    if not args.report:
        from harness.common.processes import start_early

        start_early()
    from harness.tuning import config, pipeline
    from harness.tuning.storage import redact

    shown = [redact(a) if a == args.storage else a for a in (sys.argv[1:] if argv is None else argv)]
    cfg = config.load(args.name, results_dir(args.results, args.published), vars(args),
                      sets=[*args.sets, *(["tensorboard=true"] if args.tensorboard else [])], storage_url=args.storage,
                      study_name=args.study_name, command=shlex.join(["python", "-m", "harness.tune", *shown]))
    console = make_console()
    from harness.experiment.overrides import repeated_sets

    for note in repeated_sets(args.sets):
        console.print(note, markup=False)
    if args.report:
        pipeline.report(cfg, console)
    else:
        pipeline.tune(cfg, workers, console, fresh=args.fresh, stage_workers=args.stage_workers)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
