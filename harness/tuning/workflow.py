"""The whole of `harness.tune`: set up the study, run trials on worker processes, validate the best configurations
on fresh seeds, write the outputs (best.toml, validation.json, trials.csv, report.md, plots)."""
from __future__ import annotations

import json
import multiprocessing
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna
from rich.console import Console
from rich.table import Table

from harness.common.errors import UserError
from harness.common.fileio import write_json
from harness.experiment.algorithms import trains
from harness.experiment.evaluations import too_few_evaluations
from harness.experiment.files import load_experiment_file
from harness.experiment.overrides import build_experiment
from harness.tuning import ablation, outputs, plots, racing, report, validation
from harness.tuning.baseline import baseline_values, contains, explain
from harness.tuning.objective import parse_objective
from harness.tuning.settings import TuneSettings, resolve_settings
from harness.tuning.space import Param, check_space, parse_space
from harness.tuning.storage import redact
from harness.tuning.study import (
    FINISHED,
    TuneConfig,
    complete_trials,
    delete_study,
    finished_count,
    open_study,
    recover_zombies,
    worker,
)


@dataclass
class Plan:
    """A tuning command, resolved: the study's configuration and how to run it."""

    cfg: TuneConfig
    settings: TuneSettings
    ablation: ablation.AblationPlan | None = None
    """The study file's [ablation] design, run after validation."""


def plan(name: str, results: Path, flags: dict[str, object], *, sets: Sequence[str] = (),
         storage_url: str | None = None, study_name: str | None = None, command: str = "") -> Plan:
    """Everything checked before a trial runs: the study file's [search], [objective] and [tune] tables with the
    flags on top, the base experiment at the study's budget, every value the space can produce."""
    _, others = load_experiment_file(name)
    s = resolve_settings(others.get("tune", {}), flags)
    sets = [*(f"{k}={json.dumps(v)}" for k, v in s.experiment.items()), *sets]  # [tune] experiment, then --set
    params = parse_space(others.get("search", {}))  # first: a file with nothing to tune says so, whatever else
    base = build_experiment(name, timesteps=s.timesteps, sets=sets, check_env=True)
    if not trains(base.algo):
        raise UserError(f"cannot tune {base.name}: {base.algo} takes no training steps, so no hyperparameter "
                        "changes what it learns")
    short = too_few_evaluations(base)
    if short:  # every trial's value would be an untrained policy's score
        raise UserError(f"cannot tune {base.name}: {short}")
    check_space(base, params)
    own, outside = baseline_values(base, params)  # trial 0 is the study file's own configuration, where it can be
    objective = parse_objective(others.get("objective"))
    study_name = study_name or base.name
    cfg = TuneConfig(study_name=study_name, base=base, params=params, objective=objective, command=command,
                     study_dir=results / "studies" / study_name, storage_url=storage_url, sampler=s.sampler,
                     sampler_seed=s.sampler_seed, pruner=s.pruner, n_trials=s.trials,
                     seeds_per_trial=s.seeds_per_trial, timeout=s.timeout, startup_trials=s.startup_trials,
                     prune_warmup=s.prune_warmup, prune_startup=s.prune_startup, search_table=others.get("search", {}),
                     baseline={} if outside else own, baseline_note=explain(outside) if outside else "")
    full = build_experiment(name, sets=list(sets)).total_timesteps  # the study file's own budget
    cfg.file_budget = full
    cfg.full_budget = full if s.full_budget and full > base.total_timesteps else None
    design = ablation.parse_ablation(others.get("ablation"), base, s.validation_seed_list)
    cfg.enqueued = enqueued(s.enqueue, design, params, own)
    return Plan(cfg, s, design if s.ablation else None)


def enqueued(labels: Sequence[str], design: ablation.AblationPlan | None, params: Sequence[Param],
             own: dict[str, object]) -> dict[str, dict[str, object]]:
    """`[tune] enqueue` as configurations of the space: "claim" is the study file's own value of every searched
    parameter (those the space holds) with each [ablation.factors] parameter at the claim's value."""
    out: dict[str, dict[str, object]] = {}
    by_name = {p.name: p for p in params}
    for label in labels:  # "claim", the only one (settings.ENQUEUE)
        if design is None:
            raise UserError("[tune] enqueue = [\"claim\"] needs an [ablation] table with the claim's factors")
        values = dict(own)
        for f in design.factors:
            if f.name not in by_name:
                raise UserError(f"[tune] enqueue claim: [ablation.factors] {f.name} is not searched, so the claim is "
                                "not a point of [search]; add it to [search] or drop enqueue")
            if not contains(by_name[f.name], f.claim):
                raise UserError(f"[tune] enqueue claim: the claim's {f.name} = {json.dumps(f.claim)} is outside its "
                                "[search] range; widen the range or drop enqueue")
            values[f.name] = f.claim
        out[label] = values
    return out


def redacted_command(argv: Sequence[str], storage_url: str | None) -> list[str]:
    return [redact(a) if a == storage_url else a for a in argv]


def top_table(study: optuna.Study, n: int = 10) -> Table:
    table = Table(title=f"top trials of {study.study_name}", show_edge=False)
    for col in ("trial", "value", "per seed", "hyperparameters"):
        table.add_column(col)
    for t in complete_trials(study)[:n]:
        table.add_row(str(t.number), f"{t.value:.2f}", ", ".join(f"{v:.0f}" for v in t.user_attrs.get("seed_values", [])),
                      ", ".join(f"{k}={v}" for k, v in sorted(t.params.items())))
    return table


def watch(cfg: TuneConfig, procs: Sequence[multiprocessing.process.BaseProcess], console: Console) -> None:
    """Show progress until the worker processes end: a bar on a terminal, a line per finished trial otherwise."""
    from tqdm import tqdm

    study = open_study(cfg)
    seen: set[int] = {t.number for t in study.get_trials(deepcopy=False) if t.state.is_finished()}
    bar = tqdm(total=cfg.n_trials, initial=min(finished_count(study), cfg.n_trials), desc="trials",
               disable=not sys.stderr.isatty())
    while True:
        alive = any([p.is_alive() for p in procs])  # every one polled: a dead worker is reaped, not a zombie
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


def summarise(p: Plan, console: Console) -> None:
    """`--report`: the outputs of an existing study, no new trials."""
    study = open_study(p.cfg, create=False)
    console.print(top_table(study))
    validated, full = validation.load_validated(p.cfg.study_dir / "validation.json")
    found = ablation.load(p.cfg.study_dir / "ablation.json", p.ablation) if p.ablation is not None else None
    write_outputs(p.cfg, study, validated, console, full=full, ablation_result=found,
                  race=racing.load(p.cfg.study_dir / "race.json"))


def tune(p: Plan, workers: int, results: Path, console: Console, *, fresh: bool = False) -> None:
    """The stages, each once, in order: trials on `workers` processes until the study's budget, the race,
    validation (the race's winner, or the top_k trials, beside the baseline), the ablation, the outputs."""
    cfg, s = p.cfg, p.settings
    if fresh:
        delete_study(cfg)
        console.print(f"deleted study {cfg.study_name} and {cfg.study_dir}")
    study = open_study(cfg)
    for n in (recover_zombies(study) if cfg.storage_url is None else []):  # RDB storages: Optuna's heartbeat
        console.print(f"trial {n} was left running by a dead worker: marked FAIL, its parameters queued again")
    base = cfg.base
    console.print(f"[bold]{cfg.study_name}[/]: {base.algo} on {base.env_id}, {base.total_timesteps:,} steps per run, "
                  f"{cfg.seeds_per_trial} seed{'s' if cfg.seeds_per_trial != 1 else ''} per trial; {finished_count(study)}/{cfg.n_trials} trials finished; "
                  f"{workers} worker(s); storage {cfg.describe_storage()}")
    start = time.perf_counter()
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=worker, args=(cfg, i)) for i in range(workers)]
    for proc in procs:
        proc.start()
    try:
        watch(cfg, procs, console)
    except KeyboardInterrupt:
        for proc in procs:
            proc.join(timeout=30)
        raise
    for proc in procs:
        proc.join()
    if any(proc.exitcode for proc in procs):
        console.print(f"[red]a tuning worker exited with status {[proc.exitcode for proc in procs]}[/]")
    wall = time.perf_counter() - start
    seconds = {"trials": wall}
    clock = time.perf_counter()

    def lap(stage: str) -> None:
        nonlocal clock
        seconds[stage] = time.perf_counter() - clock
        clock = time.perf_counter()

    study = open_study(cfg)
    console.print(top_table(study))
    race, chosen = None, None
    if s.race:
        race = racing.run_race(cfg, study, s.race, s.race_seeds, workers, report=console.print)
        racing.save(cfg.study_dir / "race.json", race)
        if race.winner is not None:
            chosen = [(race.winner.trial, race.winner.tuning_value, race.winner.hyperparams)]
        lap("race")
    validated = validation.validate_top(cfg, study, s.top_k, s.validation_seed_list, workers, results,
                                        report=console.print, chosen=chosen) if s.top_k or chosen else []
    lap("validation")
    full = validation.at_full_budget(cfg, validated, cfg.full_budget, workers, results, report=console.print)
    if full:
        lap("full_budget")
    found = None
    if p.ablation is not None and validated:
        starts: dict[str, dict[str, Any]] = {"baseline": {}}
        tuned = validation.best_tuned(validated)
        if tuned is not None:
            starts["best"] = tuned.hyperparams
        found = ablation.run_ablation(cfg, p.ablation, starts, workers, report=console.print)
        ablation.save(cfg.study_dir / "ablation.json", found)
        lap("ablation")
    write_outputs(cfg, study, validated, console, full=full, ablation_result=found, race=race)
    lap("reports")
    total = time.perf_counter() - start
    write_json(cfg.study_dir / "cost.json", {"workers": workers, "tuning_seconds": round(wall, 1),
                                            "total_seconds": round(total, 1),
                                            "stage_seconds": {k: round(v, 1) for k, v in seconds.items()},
                                            "env_steps": env_steps(cfg.study_dir)})
    console.print(f"wall time of this command: {total / 60:.1f} min: "
                  + ", ".join(f"{k.replace('_', ' ')} {v / 60:.1f}" for k, v in seconds.items()))


def env_steps(study_dir: Path) -> dict[str, int]:
    """Env steps the study spent, by stage: its trials, validation and ablation run folders (meta.json)."""
    import json

    out = {}
    for stage in ("trials", "race", "validation", "ablation"):
        out[stage] = sum(int(json.loads(p.read_text()).get("timesteps") or 0)
                         for p in (study_dir / stage).rglob("meta.json"))
    return out


def write_outputs(cfg: TuneConfig, study: optuna.Study, validated: list[validation.Validated],
                  console: Console, full: list[validation.Validated] | None = None,
                  ablation_result: ablation.AblationResult | None = None, race: racing.Race | None = None) -> None:
    out = cfg.study_dir
    tuned, base = validation.best_tuned(validated), validation.the_baseline(validated)
    said = ""
    if tuned is not None and base is not None:
        said = validation.verdict(tuned, base).sentence(report.metric_words(cfg))
    if validated:
        winner = validated[0]
        other = base if not winner.baseline else tuned
        outputs.write_best(out / "best.toml", cfg, winner, other, said)
        validation.save_validated(out / "validation.json", validated, full)
    outputs.write_trials_csv(study, out / "trials.csv")
    best_number = next((v.trial for v in validated), None)
    made = plots.write_plots(study, out, validated_best=best_number)
    report.write_report(out / "report.md", study, cfg, validated, made, full=full, ablation=ablation_result,
                        race=race)
    if said:
        console.print(f"[bold]{said}[/]")
    if validated:
        b = validated[0]
        console.print(f"best.toml: {'the study file' + chr(39) + 's own configuration' if b.baseline else f'trial {b.trial}'}, "
                      f"validated {b.mean:.2f} [{b.ci[0]:.2f}, {b.ci[1]:.2f}] on seeds {b.seeds} -> {out / 'best.toml'}")
    console.print(f"report: {out / 'report.md'}")
