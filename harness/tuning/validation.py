"""Validation of a study's best configurations on fresh seeds.

Each of the top-k configurations is retrained on the validation seeds (default 0-4, never used by any trial)
through the one pool, into ordinary run folders (results/runs/<name>/<config-id>/), so the tuned configuration
shows up in leaderboards as its own row and `harness.train --params best.toml --seeds 0-4` finds those runs
complete. The configuration with the best validated score is the one best.toml holds.
"""
from __future__ import annotations

import json
import statistics
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import optuna

from harness.common.fileio import write_text
from harness.experiment.seeds import TUNING_SEED_BASE
from harness.reports.stats import bootstrap_ci
from harness.training.pool import run_many
from harness.tuning.space import apply_params
from harness.tuning.study import TuneConfig, best_trials


@dataclass
class Validated:
    """One configuration retrained on the validation seeds."""

    trial: int
    """The trial that found it."""
    tuning_value: float
    """Its value in the study (on tuning seeds)."""
    hyperparams: dict
    """The sampled values, under dotted SB3 names."""
    config_id: str
    seeds: list[int]
    values: list[float]
    """The objective of each validation run, in seed order."""
    mean: float
    ci: tuple[float, float]
    """95% bootstrap CI of the mean over the validation seeds."""
    run_dirs: list[str]
    """The validation run folders, relative to the results root."""


def validate_top(cfg: TuneConfig, study: optuna.Study, k: int, seeds: list[int], workers: int,
                 results: Path, report: Callable[[str], None] = print) -> list[Validated]:
    """Retrain the top k distinct configurations on `seeds`; best validated first."""
    assert all(s < TUNING_SEED_BASE for s in seeds), "validation seeds must differ from tuning seeds"
    out = []
    for trial, values in best_trials(study, cfg.params, k):
        exp = apply_params(cfg.base, values)
        report(f"validating trial {trial.number} (tuning value {trial.value:.2f}) on seeds {seeds[0]}-{seeds[-1]}")
        outcomes = run_many([(exp, s) for s in seeds], results, workers=workers, command=cfg.command)
        ok = sorted((o for o in outcomes if o.ok), key=lambda o: o.seed)
        scores = [cfg.objective.of_run(o.result.path) for o in ok]  # type: ignore[union-attr]
        if not scores:
            report(f"  every validation run of trial {trial.number} failed: {outcomes[0].error}")
            continue
        v = Validated(trial=trial.number, tuning_value=float(trial.value or 0.0), hyperparams=values,
                      config_id=exp.config_id(), seeds=[o.seed for o in ok], values=scores,
                      mean=statistics.fmean(scores), ci=bootstrap_ci(scores),
                      run_dirs=[str(o.result.path.relative_to(results)) for o in ok])  # type: ignore[union-attr]
        report(f"  validated {v.mean:.2f} [{v.ci[0]:.2f}, {v.ci[1]:.2f}] over {len(scores)} seeds")
        out.append(v)
    maximize = cfg.objective.direction == "maximize"
    return sorted(out, key=lambda v: v.mean, reverse=maximize)


def save_validated(path: Path, validated: list[Validated]) -> None:
    write_text(path, json.dumps([v.__dict__ for v in validated], indent=2) + "\n")


def load_validated(path: Path) -> list[Validated]:
    if not path.is_file():
        return []
    return [Validated(**{**d, "ci": tuple(d["ci"])}) for d in json.loads(path.read_text())]
