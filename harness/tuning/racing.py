"""The race: a study's leading candidates re-scored on more seeds before one is chosen.

A trial's value is the mean over its own few seeds, and on CartPole DQN one seed's score spreads by ~50 around its
configuration's mean: among many trials, the best one is often only the luckiest (the winner's curse: round 2's
pick scored 252 on its tuning seeds and 172 on fresh ones). The race retrains the `race` best distinct tuned trials
(COMPLETE, by tuning value; the study file's own configuration is not a candidate, validation compares with it) on
the same `race_seeds` racing seeds (harness.experiment.seeds.racing_seeds: no trial ran on them and nothing is
reported on them), scores each run with the study's objective, and picks the candidate with the best mean over the
racing seeds alone: the tuning seeds it was chosen on do not count. Every candidate runs on the same seeds, so the
comparison is paired (a hard seed is hard for all of them).

Optuna has no stage for this (its pruners work along one trial's steps, not across seeds of finished trials), so
it is ours; the runs go through the one pool, on long-lived worker processes, into results/studies/<study>/race/.
"""
from __future__ import annotations

import json
import statistics
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna

from harness.common.fileio import write_text
from harness.experiment.evaluations import learning_starts
from harness.experiment.seeds import racing_seeds
from harness.reports.stats import bootstrap_ci
from harness.training.pool import run_many
from harness.tuning.baseline import is_baseline
from harness.tuning.space import apply_params
from harness.tuning.study import TuneConfig, best_trials


@dataclass
class Entrant:
    """One candidate of the race, retrained on the racing seeds."""

    trial: int
    tuning_value: float
    """Its value in the study (on its own tuning seeds, where it was chosen)."""
    hyperparams: dict[str, Any]
    config_id: str
    values: list[float]
    """The objective of each racing run, in seed order."""
    mean: float
    ci: tuple[float, float]
    """95% bootstrap CI of the mean over the racing seeds."""


@dataclass
class Race:
    seeds: list[int]
    entrants: list[Entrant]
    """Best racing mean first."""
    maximize: bool = True

    @property
    def winner(self) -> Entrant | None:
        return self.entrants[0] if self.entrants else None


def candidates(cfg: TuneConfig, study: optuna.Study, n: int) -> list[tuple[optuna.trial.FrozenTrial, dict[str, Any]]]:
    """The n best distinct tuned configurations by tuning value (the baseline is never a candidate)."""
    return [(t, v) for t, v in best_trials(study, cfg.params, n + 1) if not is_baseline(t)][:n]


def run_race(cfg: TuneConfig, study: optuna.Study, n: int, n_seeds: int, workers: int,
             report: Callable[[str], None] = print) -> Race:
    """Retrain the n best distinct tuned trials on the study's racing seeds; the best racing mean first."""
    seeds = racing_seeds(cfg.study_name, n_seeds)
    field = candidates(cfg, study, n)
    maximize = cfg.objective.direction == "maximize"
    if not field:
        return Race(seeds, [], maximize)
    report(f"race: trials {', '.join(str(t.number) for t, _ in field)} (the {len(field)} best by tuning value) "
           f"on the same {n_seeds} racing seeds")
    exps = [apply_params(cfg.base, values) for _, values in field]
    outcomes = run_many([(exp, s) for exp in exps for s in seeds], cfg.study_dir / "race", workers=workers,
                        command=cfg.command, long_lived=True)
    scores: dict[str, dict[int, float]] = {}
    for o in outcomes:
        if o.ok and o.result is not None:
            scores.setdefault(o.exp.config_id(), {})[o.seed] = cfg.objective.of_run(o.result.path,
                                                                                   learning_starts(o.exp))
        else:
            report(f"  race run failed: {o.exp.config_id()} seed {o.seed}: {o.error}")
    entrants = []
    for (trial, values), exp in zip(field, exps, strict=True):
        got = scores.get(exp.config_id(), {})
        if len(got) < len(seeds):  # a candidate that did not finish every racing seed is out of the race
            continue
        vals = [got[s] for s in seeds]
        entrants.append(Entrant(trial.number, float(trial.value or 0.0), values, exp.config_id(), vals,
                                statistics.fmean(vals), bootstrap_ci(vals)))
    entrants.sort(key=lambda e: e.mean, reverse=maximize)
    for e in entrants:
        report(f"  trial {e.trial}: tuning value {e.tuning_value:.1f}, racing mean {e.mean:.1f} "
               f"[{e.ci[0]:.1f}, {e.ci[1]:.1f}]")
    return Race(seeds, entrants, maximize)


def save(path: Path, race: Race) -> None:
    data = {"seeds": race.seeds, "maximize": race.maximize, "entrants": [e.__dict__ for e in race.entrants]}
    write_text(path, json.dumps(data, indent=2) + "\n")


def load(path: Path) -> Race | None:
    if not path.is_file():
        return None
    data = json.loads(path.read_text())
    entrants = [Entrant(**{**e, "ci": tuple(e["ci"])}) for e in data["entrants"]]
    return Race(data["seeds"], entrants, data.get("maximize", True))
