"""python -m harness.tune NAME [--trials N] [--workers N] [--timeout S] [--sampler S] [--pruner P] [--report] ...

Tune an experiment's hyperparameters with Optuna over the search space in studies/NAME.toml's [search] table.
Every trial trains several seeds (in parallel, pruned together on their mean), the best configurations are
retrained on fresh seeds, and results/studies/<study>/best.toml is the one with the best validated score.
Re-running continues the study; --fresh starts it over.
"""
from __future__ import annotations

import multiprocessing
import shlex
import shutil
import sys
import time

import optuna
from optuna.trial import TrialState
from rich.console import Console
from rich.table import Table

from harness.config import build_experiment, load_study
from harness.errors import ArgumentParser, UserError, cli
from harness.launch import default_workers
from harness.objective import parse_objective
from harness.paths import RESULTS_ENV_VAR, results_dir
from harness.search import check_space, parse_space
from harness.seeds import parse_seeds
from harness.study import (FINISHED, PRUNERS, SAMPLERS, TuneConfig, describe_storage, open_study, recover_zombies,
                           redact, worker)
from harness.trial import TUNING_SEED_BASE
from harness import tune_report

TUNE_DEFAULTS = {"trials": 30, "seeds_per_trial": 3, "top_k": 3, "validation_seeds": "0-4", "sampler": "tpe",
                 "pruner": "median", "timeout": None, "timesteps": None, "sampler_seed": 0}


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
    p.add_argument("--top-k", type=int, help="configurations to validate on fresh seeds (default 3; 0 = none)")
    p.add_argument("--validation-seeds", help="seeds for validation (default 0-4)")
    p.add_argument("--storage", help="an Optuna storage URL (default: the embedded journal file)")
    p.add_argument("--study-name", help="study name in the storage (default: NAME)")
    p.add_argument("--report", action="store_true", help="summarise an existing study; run no trials")
    p.add_argument("--fresh", action="store_true", help="delete the study and its outputs, then start over")
    p.add_argument("--timesteps", type=int, help="override the experiment's total_timesteps")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override the base experiment, as in harness.train")
    p.add_argument("--results", metavar="DIR", help=f"where outputs go (default: ${RESULTS_ENV_VAR} or results/)")
    return p


def resolve_settings(args, table: dict) -> dict:
    unknown = set(table) - set(TUNE_DEFAULTS)
    if unknown:
        raise UserError(f"[tune]: unknown key(s) {', '.join(sorted(unknown))}; allowed: {', '.join(TUNE_DEFAULTS)}")
    s = {**TUNE_DEFAULTS, **table}
    for key in TUNE_DEFAULTS:
        value = getattr(args, key, None)
        if value is not None:
            s[key] = value
    for key, low in (("trials", 1), ("seeds_per_trial", 1), ("top_k", 0)):
        if not isinstance(s[key], int) or s[key] < low:
            raise UserError(f"--{key.replace('_', '-')} must be an integer >= {low}, got {s[key]!r}")
    if s["sampler"] not in SAMPLERS:
        raise UserError(f"unknown sampler {s['sampler']!r}; allowed: {', '.join(SAMPLERS)}")
    if s["pruner"] not in PRUNERS:
        raise UserError(f"unknown pruner {s['pruner']!r}; allowed: {', '.join(PRUNERS)}")
    if s["timeout"] is not None and s["timeout"] <= 0:
        raise UserError(f"--timeout must be > 0, got {s['timeout']}")
    s["validation_seeds"] = parse_seeds(str(s["validation_seeds"]))
    if max(s["validation_seeds"]) >= TUNING_SEED_BASE:
        raise UserError(f"validation seeds must be below {TUNING_SEED_BASE:,} (tuning seeds start there)")
    return s


def top_table(study: optuna.Study, n: int = 10) -> Table:
    maximize = study.direction == optuna.study.StudyDirection.MAXIMIZE
    done = sorted([t for t in study.trials if t.state == TrialState.COMPLETE], key=lambda t: t.value,
                  reverse=maximize)[:n]
    table = Table(title=f"top trials of {study.study_name}", show_edge=False)
    for col in ("trial", "value", "per seed", "hyperparameters"):
        table.add_column(col)
    for t in done:
        table.add_row(str(t.number), f"{t.value:.2f}", ", ".join(f"{v:.0f}" for v in t.user_attrs.get("seed_values", [])),
                      ", ".join(f"{k}={v}" for k, v in sorted(t.params.items())))
    return table


def watch(cfg: TuneConfig, procs, console: Console) -> None:
    """Show progress until the worker processes end: a bar on a terminal, a line per finished trial otherwise."""
    from tqdm import tqdm

    study = open_study(cfg)
    seen: set[int] = {t.number for t in study.get_trials(deepcopy=False) if t.state.is_finished()}
    bar = tqdm(total=cfg.n_trials, initial=min(len([t for t in study.get_trials(deepcopy=False, states=FINISHED)]),
                                                cfg.n_trials), desc="trials", disable=not sys.stderr.isatty())
    while True:
        alive = any(p.is_alive() for p in procs)
        for t in study.get_trials(deepcopy=False):
            if t.state.is_finished() and t.number not in seen:
                seen.add(t.number)
                if t.state in FINISHED:
                    bar.update(1)
                if bar.disable:
                    value = f"{t.value:.2f}" if t.value is not None else t.user_attrs.get("fail_reason", "")
                    console.print(f"  trial {t.number}: {t.state.name.lower()} {value}")
        if not alive:
            break
        time.sleep(2)
    bar.close()


@cli
def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    console = Console()
    _, others = load_study(args.name)
    s = resolve_settings(args, others.get("tune", {}))
    workers = default_workers() if args.workers is None else args.workers
    if workers < 1:
        raise UserError(f"--workers must be >= 1, got {workers}")
    base = build_experiment(args.name, timesteps=s["timesteps"], sets=args.sets, check_env=True)
    params = parse_space(others.get("search", {}))
    check_space(base, params)
    objective = parse_objective(others.get("objective"))
    results = results_dir(args.results)
    study_name = args.study_name or base.name
    argv_shown = [redact(a) if a == args.storage else a for a in (sys.argv[1:] if argv is None else argv)]
    cfg = TuneConfig(study_name=study_name, base=base, params=params, objective=objective,
                     command=shlex.join(["python", "-m", "harness.tune", *argv_shown]),
                     study_dir=results / "studies" / study_name, storage_url=args.storage, sampler=s["sampler"],
                     sampler_seed=s["sampler_seed"], pruner=s["pruner"], n_trials=s["trials"],
                     seeds_per_trial=s["seeds_per_trial"], timeout=s["timeout"], search_table=others.get("search", {}))
    if args.report:
        study = open_study(cfg, create=False)
        console.print(top_table(study))
        _write_outputs(cfg, study, tune_report.load_validated(cfg.study_dir / "validation.json"), console)
        return 0
    if args.fresh:
        _delete(cfg, console)
    study = open_study(cfg)
    for n in (recover_zombies(study) if cfg.storage_url is None else []):  # RDB storages: Optuna's heartbeat
        console.print(f"trial {n} was left running by a dead worker: marked FAIL, its parameters queued again")
    finished = len(study.get_trials(deepcopy=False, states=FINISHED))
    console.print(f"[bold]{study_name}[/]: {base.algo} on {base.env_id}, {base.total_timesteps:,} steps per run, "
                  f"{cfg.seeds_per_trial} seeds per trial; {finished}/{cfg.n_trials} trials finished; "
                  f"{workers} worker(s); storage {describe_storage(cfg)}")
    start = time.perf_counter()
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=worker, args=(cfg, i)) for i in range(workers)]
    for p in procs:
        p.start()
    try:
        watch(cfg, procs, console)
    except KeyboardInterrupt:
        for p in procs:
            p.join(timeout=30)
        raise
    for p in procs:
        p.join()
    if any(p.exitcode for p in procs):
        console.print(f"[red]a tuning worker exited with status {[p.exitcode for p in procs]}[/]")
    wall = time.perf_counter() - start
    study = open_study(cfg)
    console.print(top_table(study))
    validated = tune_report.validate_top(cfg, study, s["top_k"], s["validation_seeds"], workers, results,
                                         report=console.print) if s["top_k"] else []
    _write_outputs(cfg, study, validated, console)
    console.print(f"wall time of this command: {wall / 60:.1f} min (tuning), "
                  f"{(time.perf_counter() - start) / 60:.1f} min (with validation and reports)")
    return 0


def _write_outputs(cfg: TuneConfig, study: optuna.Study, validated, console: Console) -> None:
    out = cfg.study_dir
    if validated:
        tune_report.write_best(out / "best.toml", cfg, validated[0])
        tune_report.save_validated(out / "validation.json", validated)
    tune_report.write_trials_csv(study, out / "trials.csv")
    plots = tune_report.write_plots(study, out)
    tune_report.write_report(out / "report.md", study, cfg, validated, plots)
    if validated:
        b = validated[0]
        console.print(f"best: trial {b.trial}, validated {b.mean:.2f} [{b.ci[0]:.2f}, {b.ci[1]:.2f}] on seeds "
                      f"{b.seeds} -> {out / 'best.toml'}")
    console.print(f"report: {out / 'report.md'}")


def _delete(cfg: TuneConfig, console: Console) -> None:
    from harness.study import make_storage

    storage = make_storage(cfg) if cfg.storage_url else None
    if storage is not None and cfg.study_name in optuna.get_all_study_names(storage):
        optuna.delete_study(study_name=cfg.study_name, storage=storage)
    if cfg.study_dir.exists():
        shutil.rmtree(cfg.study_dir)
    console.print(f"deleted study {cfg.study_name} and {cfg.study_dir}")


if __name__ == "__main__":
    raise SystemExit(main())
