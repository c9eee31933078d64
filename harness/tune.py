"""python -m harness.tune NAME [--trials N] [--workers N] [--timeout S] [--sampler S] [--pruner P] [--report] ...

Tune an experiment's hyperparameters with Optuna over the search space in studies/NAME.toml's [search] table.
Every trial trains its seeds (in parallel, pruned together on their mean), the leading trials race on more seeds,
the race's winner (or the best trials) and the study file's own configuration are retrained on the same fresh
seeds, and results/studies/<study>/best.toml is the one with the best validated score.
Re-running continues the study; --fresh starts it over.
"""
from __future__ import annotations

import argparse
import shlex
import sys

from harness.common.cli import ArgumentParser, add_results_flags, cli, default_workers
from harness.common.cli import console as make_console
from harness.common.errors import UserError
from harness.common.paths import results_dir
from harness.tuning.settings import PRUNERS, SAMPLERS


def make_parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m harness.tune", description=__doc__.split("\n\n")[1])
    p.add_argument("name", help="experiment name with a [search] table in studies/NAME.toml")
    p.add_argument("--trials", type=int, help="finished trials the study should reach, all workers together")
    p.add_argument("--workers", type=int, default=None, help="tuning processes (default: 1 per core)")
    p.add_argument("--timeout", type=float, help="stop starting trials after this many seconds")
    p.add_argument("--sampler", choices=SAMPLERS, help="Optuna sampler (default tpe)")
    p.add_argument("--sampler-seed", type=int, help="sampler seed (default 0; worker i uses seed + i)")
    p.add_argument("--pruner", choices=PRUNERS, help="Optuna pruner (default median)")
    p.add_argument("--seeds-per-trial", type=int, help="seeds each trial trains (default 3)")
    p.add_argument("--top-k", type=int, help="without a race: configurations to validate on fresh seeds (default 3; "
                                            "0 = none)")
    p.add_argument("--race", type=int, help="re-score this many of the best trials on racing seeds and validate the "
                                            "race's winner (default: [tune] race, else 0 = no race)")
    p.add_argument("--race-seeds", type=int, help="racing seeds per candidate (default 4)")
    p.add_argument("--startup-trials", type=int, help="random trials before TPE models the space (default 10)")
    p.add_argument("--prune-warmup", type=int, help="env steps before a trial may be pruned (default: "
                                                    "learning_starts + one evaluation)")
    p.add_argument("--prune-startup", type=int, help="finished trials before any is pruned (default 5)")
    p.add_argument("--validation-seeds", help="seeds for validation (default 0-4)")
    p.add_argument("--full-budget", action=argparse.BooleanOptionalAction, default=None,
                   help="also retrain the baseline and the best tuned configuration at the study file's own budget "
                        "when tuning used fewer steps (default: [tune] full_budget, else on)")
    p.add_argument("--ablation", action=argparse.BooleanOptionalAction, default=None,
                   help="run the study file's [ablation] design after validation (default: [tune] ablation, else on)")
    p.add_argument("--enqueue", type=lambda v: [] if v == "none" else v.split(","), metavar="claim|none",
                   help="configurations tried right after trial 0: claim (the [ablation] claim's values on the study "
                        "file's configuration) or none (default: [tune] enqueue)")
    p.add_argument("--storage", help="an Optuna storage URL (default: the embedded journal file)")
    p.add_argument("--study-name", help="study name in the storage (default: NAME)")
    p.add_argument("--report", action="store_true", help="summarise an existing study; run no trials")
    p.add_argument("--fresh", action="store_true", help="delete the study and its outputs, then start over")
    p.add_argument("--timesteps", type=int, help="override the experiment's total_timesteps")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override the base experiment, as in harness.train")
    p.add_argument("--tensorboard", action="store_true",
                   help="also write TensorBoard logs into each trial's and validation run's folder (tensorboard --logdir results/runs)")
    add_results_flags(p, "where the study goes")
    return p


@cli
def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    from harness.tuning import workflow

    workers = default_workers() if args.workers is None else args.workers
    if workers < 1:
        raise UserError(f"--workers must be >= 1, got {workers}")
    results = results_dir(args.results, args.published)
    shown = workflow.redacted_command(sys.argv[1:] if argv is None else argv, args.storage)
    plan = workflow.plan(args.name, results, vars(args), sets=[*args.sets, *(["tensorboard=true"] if args.tensorboard else [])], storage_url=args.storage,
                         study_name=args.study_name, command=shlex.join(["python", "-m", "harness.tune", *shown]))
    console = make_console()
    if args.report:
        workflow.summarise(plan, console)
    else:
        workflow.tune(plan, workers, results, console, fresh=args.fresh)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
