"""The whole of `harness.tune`, once through: trials on worker processes, the race, validation (with the verdict),
the ablation, then what the report needs measured; one `StudyResult`, from which harness.tuning.outputs writes
every file. `load` rebuilds the same `StudyResult` from a finished study's files (`--report`).

    config.load ──▶ trials (worker.py) ──▶ race ──▶ validation ──▶ ablation ──▶ summary ──▶ StudyResult ──▶ outputs
"""
from __future__ import annotations

import contextlib
import multiprocessing
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import optuna
from optuna.trial import FrozenTrial
from rich.console import Console
from rich.table import Table

from harness.common import format as fmt
from harness.common import processes
from harness.tuning import ablation, claims, outputs, racing, scoring, validation
from harness.tuning.config import TuneConfig
from harness.tuning.result import StudyResult
from harness.tuning.space import Param, decode
from harness.tuning.study import (
    FINISHED,
    Candidate,
    baseline_trial,
    candidates,
    complete_trials,
    delete_study,
    open_study,
    recover_zombies,
    spent,
)
from harness.tuning.worker import budget_text, worker_process


def run(cfg: TuneConfig, workers: int, console: Console, *, stage_workers: int | None = None,
        clock: Clock | None = None, answered: Callable[[StudyResult], None] | None = None) -> StudyResult:
    """The stages, each once, in order: trials on `workers` processes until the study's budget, the race,
    validation (the race's winner, or the top_k trials, beside the baseline), the ablation, the summary. The race,
    validation and ablation run their runs on `stage_workers` processes (default `workers`): seeded, independent
    runs, whose numbers do not depend on how many run at once. `clock` times the stages (see `Clock`).
    `answered` is given the result once validation has answered "did tuning help?" and before an ablation runs
    (its `ablation_pending` set), so the answer is on disk while the ablation trains."""
    say = console.print
    runners = stage_workers or workers
    clock = clock or Clock(cfg.study_dir / LEDGER)
    with clock.stage("trials"):
        study = run_trials(cfg, workers, console)
    console.print(top_table(study, cfg.spec.params))
    result = StudyResult(cfg, study)
    s = cfg.settings
    if s.race:
        with clock.stage("race"):
            result.race = racing.run_race(cfg, candidates(study, cfg.spec.params, s.race), runners, report=say)
    winner = result.race.winner if result.race else None
    chosen = ([Candidate(winner.trial, winner.tuning_value, winner.hyperparams)] if winner is not None
              else candidates(study, cfg.spec.params, s.top_k))
    if winner is not None or s.top_k:
        with clock.stage("validation"):
            result.validation = validation.validate(cfg, baseline_trial(study), chosen, runners, report=say)
    tuned = result.validation.best_tuned
    if cfg.spec.ablation is not None and s.ablation and result.validation.validated:
        if answered is not None:
            summarise(result)
            result.ablation_pending = "running"
            answered(result)
            result.ablation_pending = None
        starts = {"baseline": {}, **({"best": tuned.hyperparams} if tuned is not None else {})}
        with clock.stage("ablation"):
            result.ablation = ablation.run_ablation(cfg, cfg.spec.ablation, starts, runners, report=say)
    summarise(result)
    result.cost = {"workers": workers, "env_steps": env_steps(cfg.study_dir)}
    return result


def tune(cfg: TuneConfig, workers: int, console: Console, *, fresh: bool = False,
         stage_workers: int | None = None) -> StudyResult:
    """`harness.tune NAME`: run the study, write its files, say what it found and what it cost: this command's wall
    time, and in cost.json the study's over every command that worked on it (`Clock`)."""
    if fresh:  # before the clock reads the study's ledger of seconds: it goes with the study
        delete_study(cfg)
        console.print(f"deleted study {cfg.spec.name} and {cfg.study_dir}")
    clock = Clock(cfg.study_dir / LEDGER)

    def answered(r: StudyResult) -> None:
        outputs.write(r)
        outputs.tell(r, console, before_ablation=True)

    result = run(cfg, workers, console, stage_workers=stage_workers, clock=clock, answered=answered)
    outputs.write(result)
    clock.add("reports", clock.total() - sum(clock.seconds.values()))
    study = clock.study_seconds()
    result.cost.update(tuning_seconds=study.get("trials", 0.0), stage_seconds=study,
                       total_seconds=round(sum(study.values()), 1), commands=clock.commands())
    outputs.write_cost(result)
    outputs.tell(result, console)
    console.print(f"wall time of this command: {clock.total() / 60:.1f} min: "
                  + ", ".join(f"{k.replace('_', ' ')} {v / 60:.1f}" for k, v in clock.seconds.items()))
    if clock.commands() > 1:
        console.print(f"wall time of the study over the {clock.commands()} commands that worked on it: "
                      f"{result.cost['total_seconds'] / 60:.1f} min (cost.json)")
    return result


def report(cfg: TuneConfig, console: Console) -> StudyResult:
    """`harness.tune NAME --report`: a finished study's files made again from its storage and files; no trials."""
    result = load(cfg)
    console.print(top_table(result.study, cfg.spec.params))
    outputs.write(result)
    outputs.tell(result, console)
    return result


def load(cfg: TuneConfig) -> StudyResult:
    """A finished study's StudyResult from its storage and files: what `run` returned, for `--report`."""
    d = cfg.study_dir
    result = StudyResult(cfg, open_study(cfg, create=False), racing.decode(scoring.read(d / "race.json")),
                         validation.decode(scoring.read(d / "validation.json")),
                         ablation.decode(scoring.read(d / "ablation.json"), cfg.spec.ablation),
                         cost=scoring.read(d / "cost.json") or {})
    if (result.ablation is None and cfg.spec.ablation is not None and cfg.settings.ablation
            and result.validation.validated):
        result.ablation_pending = "not run"
    summarise(result)
    return result


def summarise(result: StudyResult) -> None:
    """What the report shows that is measured, not decided: parameter importances, the exploratory look at lecture
    notes 004's claim in the trials, the env's random episode length and the ablation's anneal lengths. Each is
    worked out once: called again after the ablation (the answer is written before it), only what the ablation adds
    is new."""
    cfg = result.cfg
    if result.importances is None:  # the trials are finished before the first call: they do not change after it
        result.importances = claims.importances(result.study)
    needs_episodes = cfg.base.algo == "dqn" and (claims.notes004_applies(cfg) or result.ablation is not None)
    if needs_episodes and result.episode_length is None:
        result.episode_length = claims.random_episode_length(cfg.base.env_id)
    if claims.notes004_applies(cfg) and result.episode_length and result.exploratory is None:
        result.exploratory = claims.notes004(result.study, cfg, result.episode_length)
    if result.ablation is not None:
        result.ablation.anneals = ablation.anneal_words(cfg.base, result.ablation.plan, result.ablation.factors,
                                                        result.episode_length)


LEDGER = "stage_seconds.json"
"""The study's wall seconds by stage, summed over every command that worked on it (see `Clock`)."""


class Clock:
    """Wall seconds by stage: this command's (`seconds`), and the study's, summed over every command that worked on
    it, kept in the study's LEDGER as each stage ends or is interrupted: a study stopped in its validation and
    resumed spent the first command's trials, race and part of its validation too (cost.json said the second
    command's 7.5 minutes for a study that took 30)."""

    def __init__(self, ledger: Path | None = None) -> None:
        self.start = time.perf_counter()
        self.seconds: dict[str, float] = {}
        self.ledger = ledger
        self._counted = False

    @contextlib.contextmanager
    def stage(self, name: str) -> Iterator[None]:
        started = time.perf_counter()
        try:
            yield
        finally:  # an interrupted stage's seconds count too: the next command resumes from its runs
            self.add(name, time.perf_counter() - started)

    def add(self, name: str, seconds: float) -> None:
        self.seconds[name] = round(self.seconds.get(name, 0.0) + seconds, 1)
        if self.ledger is None or not self.ledger.parent.is_dir():
            return
        from harness.common.fileio import write_json

        kept = self._read()
        kept["stage_seconds"][name] = round(kept["stage_seconds"].get(name, 0.0) + seconds, 1)
        if not self._counted:
            kept["commands"] += 1
            self._counted = True
        write_json(self.ledger, kept, durable=False)

    def _read(self) -> dict:
        import json

        try:
            kept = json.loads(self.ledger.read_text()) if self.ledger is not None else {}
        except (OSError, ValueError):
            kept = {}
        return {"stage_seconds": dict(kept.get("stage_seconds", {})), "commands": int(kept.get("commands", 0))}

    def study_seconds(self) -> dict[str, float]:
        """The study's seconds by stage over every command (this one's where there is no ledger)."""
        return self._read()["stage_seconds"] if self.ledger is not None and self.ledger.is_file() else dict(self.seconds)

    def commands(self) -> int:
        return max(self._read()["commands"], 1)

    def total(self) -> float:
        return time.perf_counter() - self.start


def run_trials(cfg: TuneConfig, workers: int, console: Console) -> optuna.Study:
    """The trials stage: `workers` tuning processes until the study has its budget, with progress shown."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # "A new study created": our own lines say what happens
    study = open_study(cfg)
    for n in (recover_zombies(study) if cfg.storage_url is None else []):  # RDB storages: Optuna's heartbeat
        console.print(f"trial {n} was left running by a dead worker: marked FAIL, its parameters queued again")
    base, s = cfg.base, cfg.settings
    console.print(f"[bold]{cfg.spec.name}[/]: {base.algo} on {base.env_id}, {base.budget()} per run, "
                  f"{s.seeds_words()}; "
                  f"{budget_text(study, cfg)}; {workers} worker(s); storage "
                  f"{cfg.describe_storage()}")
    idle = idle_workers_words(int(study.user_attrs.get("window", 0)), workers)
    if idle:
        console.print(f"[yellow]{idle}[/]")
    ctx = processes.context()
    procs = [processes.process(ctx, worker_process, (cfg, i)) for i in range(workers)]
    try:
        with processes.starting(ctx):
            for proc in procs:
                proc.start()
        watch(cfg, procs, console)
    except KeyboardInterrupt:
        # Ctrl-C reached the workers too (one process group); `kill` of this process alone did not: stop them the
        # same way after a moment (SIGTERM -> KeyboardInterrupt there: their trials say interrupted)
        from harness.common.processes import stop_processes

        stop_processes(procs, grace=10.0)
        raise
    for proc in procs:
        proc.join()
    codes = [proc.exitcode for proc in procs]
    if all(codes):  # nobody finished the budget: stages on whatever trials there are would answer nothing
        raise RuntimeError(f"every tuning worker failed (exit status {codes}; their errors are above); the study "
                           "keeps the trials that finished, and the same command resumes it")
    if any(codes):
        console.print(f"[red]a tuning worker exited with status {codes}[/]")
    return open_study(cfg)


def idle_workers_words(window: int, workers: int) -> str | None:
    """What to say when this command's workers outnumber the study's window (None when they do not, or on the free
    schedule): the extra ones wait their turn (harness.tuning.schedule), which costs wall time, never numbers."""
    if not 0 < window < workers:
        return None
    return (f"window {window} with {workers} workers: trial n waits for every trial up to n - {window}, so up to "
            f"{workers - window} worker(s) at a time will wait their turn; --window {workers} or more keeps them busy "
            "(in a new study: the window shapes its draws)")


def watch(cfg: TuneConfig, procs: Sequence[multiprocessing.process.BaseProcess], console: Console) -> None:
    """Show progress until the worker processes end: a bar on a terminal, a line per finished trial otherwise."""
    from tqdm import tqdm

    study = open_study(cfg)
    seen: set[int] = {t.number for t in study.get_trials(deepcopy=False) if t.state.is_finished()}
    total, in_trials = cfg.settings.trials, cfg.settings.budget == "trials"

    def share(trials: list[FrozenTrial]) -> float | int:  # whole trials shown as such: "3/32", not "3.0/32"
        n = spent(trials, cfg)
        return round(n) if in_trials else n

    bar = tqdm(total=total, initial=min(share(study.get_trials(deepcopy=False, states=FINISHED)), total),
               desc="trials", disable=not sys.stderr.isatty(), bar_format=None if in_trials else
               "{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total} full runs' worth [{elapsed}<{remaining}]")
    while True:
        alive = any([p.is_alive() for p in procs])  # every one polled: a dead worker is reaped, not a zombie
        for t in study.get_trials(deepcopy=False):
            if t.state.is_finished() and t.number not in seen:
                seen.add(t.number)
                if t.state in FINISHED:
                    bar.update(share([t]))
                if bar.disable:
                    value = f"{t.value:.2f}" if t.value is not None else t.user_attrs.get("fail_reason", "")
                    console.print(f"  trial {t.number}: {t.state.name.lower()} {value}")
        if not alive:
            break
        time.sleep(2)
    bar.close()


def top_table(study: optuna.Study, params: Sequence[Param], n: int = 10) -> Table:
    """The best trials, their per-seed values and hyperparameters (decoded: SB3's names and values)."""
    table = Table(title=f"top trials of {study.study_name}", show_edge=False)
    for col in ("trial", "value", "per seed", "hyperparameters"):
        table.add_column(col)
    for t in complete_trials(study)[:n]:
        table.add_row(str(t.number), f"{t.value:.2f}", ", ".join(f"{v:.0f}" for v in t.user_attrs.get("seed_values", [])),
                      fmt.params(decode(list(params), t.params)))
    return table


def env_steps(study_dir: Path) -> dict[str, int]:
    """Env steps a study spent, by stage: its trials, race, validation and ablation run folders (meta.json)."""
    import json

    return {stage: sum(int(json.loads(p.read_text()).get("timesteps") or 0)
                       for p in (study_dir / stage).rglob("meta.json"))
            for stage in ("trials", "race", "validation", "ablation")}

