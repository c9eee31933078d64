"""Validation of a study's best configurations on fresh seeds, beside the study file's own configuration.

The top-k tuned configurations and the baseline (the study file's own configuration at the tuning budget) are
retrained on the validation seeds (default 0-4, never used by any trial) through the one pool, into the study's
own folder (results/studies/<study>/validation/runs/...: a fresh clone trains them, it never finds published run
folders instead). The verdict compares the best validated tuned configuration with the baseline on those seeds;
best.toml holds whichever validated higher. When the tuning budget is shorter than the study file's, both are also
trained at the study file's budget, since that is what a user runs next.
"""
from __future__ import annotations

import dataclasses
import json
import statistics
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import optuna
import pandas as pd

from harness.common.fileio import write_text
from harness.experiment.evaluations import learning_starts
from harness.experiment.experiment import Experiment
from harness.experiment.seeds import TUNING_SEED_BASE
from harness.reports.stats import (
    bootstrap_ci,
    mean_difference_ci,
    probability_of_improvement,
    probability_of_improvement_ci,
    welch_p,
)
from harness.training import runfolder
from harness.training.pool import run_many
from harness.tuning.baseline import is_baseline
from harness.tuning.space import apply_params
from harness.tuning.study import TuneConfig


@dataclass
class Validated:
    """One configuration retrained on the validation seeds."""

    trial: int | None
    """The trial that found it (the baseline: its trial 0, or None when the space could not hold it)."""
    tuning_value: float | None
    """Its value in the study (on tuning seeds); None for a baseline that was not a trial."""
    hyperparams: dict
    """The sampled values, under dotted SB3 names (the baseline: the study file's own values of them)."""
    config_id: str
    seeds: list[int]
    values: list[float]
    """The objective of each validation run, in seed order."""
    mean: float
    ci: tuple[float, float]
    """95% bootstrap CI of the mean over the validation seeds."""
    run_dirs: list[str]
    """The validation run folders, relative to the results root."""
    baseline: bool = False
    """The study file's own configuration (what tuning must beat)."""
    budget: int = 0
    """Env steps per run."""
    final: list[float] = dataclasses.field(default_factory=list)
    """Each run's final evaluation (the leaderboard's score), beside the objective."""
    maximize: bool = True
    """The objective's direction: False when lower is better (seconds or steps to a threshold)."""
    stayed: list[bool] = dataclasses.field(default_factory=list)
    """Objectives with a threshold: per run, whether every evaluation after the first at or above it, and the final
    evaluation, stayed there."""


@dataclass
class Verdict:
    """Tuned against the study file's own configuration at one budget, on the same validation seeds."""

    budget: int
    tuned: Validated
    baseline: Validated
    difference: tuple[float, float, float]
    """mean(tuned) - mean(baseline), with its 95% bootstrap CI."""
    p_improvement: tuple[float, float, float]
    """P(a tuned run beats a baseline run), with its 95% bootstrap CI."""
    welch: float

    @property
    def answer(self) -> str:
        """better, worse, or no evidence of a difference (the CI of the difference decides)."""
        lo, hi = self.difference[1], self.difference[2]
        if not self.tuned.maximize:  # lower is better
            lo, hi = -hi, -lo
        return "better" if lo > 0 else "worse" if hi < 0 else "no evidence of a difference"

    def sentence(self, metric: str) -> str:
        d, lo, hi = self.difference
        p, plo, phi = self.p_improvement
        welch = "n/a" if self.welch != self.welch else f"{self.welch:.3g}"
        what = {"better": "Tuning helped: the tuned configuration is better than the study file's own",
                "worse": "Tuning did not help: the tuned configuration is worse than the study file's own",
                "no evidence of a difference": "No evidence that tuning helped: the tuned configuration and the "
                                               "study file's own cannot be told apart"}[self.answer]
        return (f"{what} at {self.budget:,} steps on seeds {self.tuned.seeds} ({metric}): "
                f"{self.tuned.mean:.1f} vs {self.baseline.mean:.1f}, difference {d:+.1f} [{lo:+.1f}, {hi:+.1f}], "
                f"P(improvement) {p:.2f} [{plo:.2f}, {phi:.2f}], Welch p = {welch}.")


def verdict(tuned: Validated, baseline: Validated) -> Verdict:
    """The difference is always tuned - baseline; P(improvement) is P(a tuned run is better), which for an
    objective to minimise means lower."""
    better, worse = (tuned.values, baseline.values) if tuned.maximize else (baseline.values, tuned.values)
    return Verdict(budget=tuned.budget, tuned=tuned, baseline=baseline,
                   difference=mean_difference_ci(tuned.values, baseline.values),
                   p_improvement=(probability_of_improvement(better, worse),
                                  *probability_of_improvement_ci(better, worse)),
                   welch=welch_p(tuned.values, baseline.values))


def validation_root(cfg: TuneConfig) -> Path:
    """Where validation runs go: the study's own folder, never results/runs (whose folders may be published)."""
    return cfg.study_dir / "validation"


def retrain(cfg: TuneConfig, exp: Experiment, seeds: list[int], workers: int, results: Path, *, trial: int | None,
            tuning_value: float | None, hyperparams: dict, baseline: bool,
            report: Callable[[str], None] = print) -> Validated | None:
    """Train `exp` on `seeds` into the study's validation folder and score each run with the study's objective."""
    root = validation_root(cfg)
    outcomes = run_many([(exp, s) for s in seeds], root, workers=workers, command=cfg.command, long_lived=True)
    ok = sorted((o for o in outcomes if o.ok), key=lambda o: o.seed)
    if not ok:
        report(f"  every validation run failed: {outcomes[0].error}")
        return None
    scores = [cfg.objective.of_run(o.result.path, learning_starts(exp)) for o in ok]  # type: ignore[union-attr]
    v = Validated(trial=trial, tuning_value=tuning_value, hyperparams=hyperparams, config_id=exp.config_id(),
                  seeds=[o.seed for o in ok], values=scores, mean=statistics.fmean(scores), ci=bootstrap_ci(scores),
                  run_dirs=[_shown(o.result.path, results) for o in ok],  # type: ignore[union-attr]
                  baseline=baseline, budget=exp.total_timesteps,
                  final=[o.result.final_mean for o in ok],  # type: ignore[union-attr]
                  maximize=cfg.objective.direction == "maximize",
                  stayed=[stayed_solved(o.result.path, cfg.objective.threshold)  # type: ignore[union-attr]
                          for o in ok] if cfg.objective.threshold is not None else [])
    report(f"  validated {v.mean:.2f} [{v.ci[0]:.2f}, {v.ci[1]:.2f}] over {len(scores)} seeds")
    return v


def stayed_solved(path: Path, threshold: float) -> bool:
    """Whether a run reached `threshold` and every later evaluation and the final one stayed there."""
    curve = pd.read_csv(Path(path) / runfolder.EVALUATIONS)
    returns = curve.loc[curve["timesteps"] > 0, "mean_return"].astype(float).tolist()
    first = next((i for i, r in enumerate(returns) if r >= threshold), None)
    final = json.loads((Path(path) / runfolder.FINAL).read_text())["mean_return"]
    return first is not None and all(r >= threshold for r in returns[first:]) and final >= threshold


def _shown(path: Path, results: Path) -> str:
    try:
        return str(Path(path).relative_to(results))
    except ValueError:
        return str(path)


def validate_top(cfg: TuneConfig, study: optuna.Study, k: int, seeds: list[int], workers: int,
                 results: Path, report: Callable[[str], None] = print,
                 chosen: list[tuple[int, float, dict]] | None = None) -> list[Validated]:
    """Retrain the baseline and the top k distinct tuned configurations on `seeds` (or the `chosen` ones: (trial
    number, tuning value, hyperparameters), e.g. the race's winner); best validated first."""
    assert all(s < TUNING_SEED_BASE for s in seeds), "validation seeds must differ from tuning seeds"
    trials = study.get_trials(deepcopy=False)
    own = next((t for t in trials if is_baseline(t) and t.state == optuna.trial.TrialState.COMPLETE),
               next((t for t in trials if is_baseline(t)), None))  # a retried baseline: the run that finished
    report(f"validating the study file's own configuration (the baseline{f', trial {own.number}' if own else ''}) "
           f"on seeds {seeds[0]}-{seeds[-1]}")
    out = []
    base = retrain(cfg, cfg.base, seeds, workers, results, trial=own.number if own else None,
                   tuning_value=own.value if own is not None and own.value is not None else None,
                   hyperparams=dict(cfg.baseline), baseline=True, report=report)
    if base is not None:
        out.append(base)
    if chosen is None:
        from harness.tuning.racing import candidates

        chosen = [(t.number, float(t.value or 0.0), v) for t, v in candidates(cfg, study, k)]
    for number, value, values in chosen:
        exp = apply_params(cfg.base, values)
        report(f"validating trial {number} (tuning value {value:.2f}) on seeds {seeds[0]}-{seeds[-1]}")
        v = retrain(cfg, exp, seeds, workers, results, trial=number, tuning_value=value,
                    hyperparams=values, baseline=False, report=report)
        if v is not None:
            out.append(v)
    maximize = cfg.objective.direction == "maximize"
    return sorted(out, key=lambda v: v.mean, reverse=maximize)


def best_tuned(validated: list[Validated]) -> Validated | None:
    return next((v for v in validated if not v.baseline), None)


def the_baseline(validated: list[Validated]) -> Validated | None:
    return next((v for v in validated if v.baseline), None)


def at_full_budget(cfg: TuneConfig, validated: list[Validated], full_budget: int | None, workers: int,
                   results: Path, report: Callable[[str], None] = print) -> list[Validated]:
    """The best tuned configuration and the baseline at the study file's own budget, on the validation seeds, when
    tuning used a shorter one: [tuned, baseline], or [] when there is nothing to do."""
    tuned, base = best_tuned(validated), the_baseline(validated)
    if not full_budget or full_budget <= cfg.base.total_timesteps or tuned is None or base is None:
        return []
    out = []
    for v, exp in ((tuned, apply_params(cfg.base, tuned.hyperparams)), (base, cfg.base)):
        exp = dataclasses.replace(exp, total_timesteps=full_budget)
        report(f"{'the baseline' if v.baseline else f'trial {v.trial}'} at the study file's budget, "
               f"{full_budget:,} steps, on seeds {v.seeds[0]}-{v.seeds[-1]}")
        full = retrain(cfg, exp, v.seeds, workers, results, trial=v.trial, tuning_value=v.tuning_value,
                       hyperparams=v.hyperparams, baseline=v.baseline, report=report)
        if full is None:
            return []
        out.append(full)
    return out


def save_validated(path: Path, validated: list[Validated], full: list[Validated] | None = None) -> None:
    data = {"validated": [v.__dict__ for v in validated], "full_budget": [v.__dict__ for v in full or []]}
    write_text(path, json.dumps(data, indent=2) + "\n")


def load_validated(path: Path) -> tuple[list[Validated], list[Validated]]:
    """(validated at the tuning budget, [tuned, baseline] at the study file's budget or [])."""
    if not path.is_file():
        return [], []
    data = json.loads(path.read_text())
    if isinstance(data, list):  # written before the baseline was validated
        data = {"validated": data, "full_budget": []}
    fields = {f.name for f in dataclasses.fields(Validated)}

    def load(d: dict) -> Validated:
        return Validated(**{**{k: v for k, v in d.items() if k in fields}, "ci": tuple(d["ci"])})

    return [load(d) for d in data["validated"]], [load(d) for d in data.get("full_budget", [])]
