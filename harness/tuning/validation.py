"""Validation of a study's chosen configurations on fresh seeds, beside the study file's own configuration.

The chosen tuned configurations (the race's winner, or the top-k trials) and the baseline (the study file's own
configuration at the tuning budget) are retrained on the validation seeds (default 0-4, never used by any trial)
through harness.tuning.scoring, into the study's own folder (results/studies/<study>/validation/runs/...). The
verdict compares the best validated tuned configuration with the baseline on those seeds, and is decided here,
once; best.toml holds whichever validated higher. When the tuning budget is shorter than the study file's, both are
also trained at the study file's budget, since that is what a user runs next.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from harness.common import format as fmt
from harness.experiment.experiment import Experiment
from harness.experiment.seeds import TUNING_SEED_BASE
from harness.reports.stats import (
    mean_difference_ci,
    probability_of_improvement,
    probability_of_improvement_ci,
    side_of_zero,
    welch_p,
)
from harness.tuning import scoring
from harness.tuning.config import TuneConfig
from harness.tuning.scoring import Scored
from harness.tuning.space import apply_params
from harness.tuning.study import Candidate


@dataclass(kw_only=True)
class Validated(Scored):
    """One configuration retrained on the validation seeds."""

    trial: int | None
    """The trial that found it (the baseline: its trial 0, or None when the space could not hold it)."""
    tuning_value: float | None
    """Its value in the study (on tuning seeds); None for a baseline that was not a trial."""
    baseline: bool = False
    """The study file's own configuration (what tuning must beat)."""
    maximize: bool = True
    """The objective's direction: False when lower is better (seconds or steps to a threshold)."""


@dataclass
class Verdict:
    """Tuned against the study file's own configuration at one budget, on the same validation seeds."""

    budget: int
    tuned: Validated
    baseline: Validated
    difference: tuple[float, float, float]
    """mean(tuned) - mean(baseline), with its 95% CI (Welch's t: stats.mean_difference_ci): the CI decides the answer."""
    p_improvement: tuple[float, float, float]
    """P(a tuned run beats a baseline run), with its 95% bootstrap CI."""
    welch: float

    @property
    def answer(self) -> str:
        """better, worse, or no evidence of a difference (the CI of the difference decides)."""
        side = side_of_zero(self.difference) * (1 if self.tuned.maximize else -1)  # lower is better: flipped
        return {1: "better", -1: "worse", 0: "no evidence of a difference"}[side]

    def sentence(self, metric: str) -> str:
        d, lo, hi = self.difference
        p, plo, phi = self.p_improvement
        welch = "n/a (no spread)" if self.welch != self.welch else f"{self.welch:.3g}"
        what = {"better": "Tuning helped: the tuned configuration is better than the study file's own",
                "worse": "Tuning did not help: the tuned configuration is worse than the study file's own",
                "no evidence of a difference": "No evidence that tuning helped: the tuned configuration and the "
                                               "study file's own cannot be told apart"}[self.answer]
        if len({*self.tuned.values, *self.baseline.values}) == 1:  # a world both solve on every seed, say
            what = ("No evidence that tuning helped: the tuned configuration and the study file's own scored the "
                    f"same, {self.tuned.mean:.1f} on every seed: nothing to tell apart")
        return (f"{what} at {self.budget:,} steps on seeds {fmt.seeds(self.tuned.seeds)} ({metric}): "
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


@dataclass
class Validation:
    """What the validation stage decided: the configurations it retrained (best validated first), the verdict,
    and the same at the study file's own budget when that was asked for."""

    validated: list[Validated]
    full: list[Validated] = dataclasses.field(default_factory=list)
    """[tuned, baseline] at the study file's own budget, or []."""
    verdict: Verdict | None = dataclasses.field(init=False, default=None)
    """The best tuned configuration against the baseline, decided once when the validation is made (or read)."""
    full_verdict: Verdict | None = dataclasses.field(init=False, default=None)
    """The same at the study file's own budget, when it was measured."""

    def __post_init__(self) -> None:
        tuned, base = self.best_tuned, self.baseline
        self.verdict = verdict(tuned, base) if tuned is not None and base is not None else None
        self.full_verdict = verdict(*self.full) if len(self.full) == 2 else None

    @property
    def best_tuned(self) -> Validated | None:
        return next((v for v in self.validated if not v.baseline), None)

    @property
    def baseline(self) -> Validated | None:
        return next((v for v in self.validated if v.baseline), None)

    @property
    def winner(self) -> Validated | None:
        """What best.toml holds: the best validated configuration, tuned or the baseline."""
        return self.validated[0] if self.validated else None



def retrain(cfg: TuneConfig, entries: Sequence[tuple[Experiment, dict[str, Any]]], seeds: Sequence[int],
            workers: int, report: Callable[[str], None] = print) -> list[Validated]:
    """Train each (experiment, Validated fields) on `seeds` into the study's validation folder and score it; an
    entry none of whose runs finished is reported and left out."""
    scored = scoring.score(cfg, [exp for exp, _ in entries], seeds, "validation", workers, report)
    out = []
    for exp, extra in entries:
        got = scored.get(exp.config_id())
        if got is None:
            report(f"  every validation run of {exp.config_id()} failed")
            continue
        v = scoring.as_record(Validated, got, **extra, maximize=cfg.maximize)
        report(f"  {'the baseline' if v.baseline else f'trial {v.trial}'}: validated {v.mean:.2f} "
               f"[{v.ci[0]:.2f}, {v.ci[1]:.2f}] over {len(v.values)} seeds")
        out.append(v)
    return out


def validate(cfg: TuneConfig, baseline: Candidate | None, chosen: Sequence[Candidate], workers: int,
             report: Callable[[str], None] = print) -> Validation:
    """Retrain the baseline (the study file's own configuration; `baseline` is its trial, if it was one) and the
    `chosen` tuned configurations on the validation seeds; then, when asked, the best tuned one and the baseline at
    the study file's own budget."""
    seeds = cfg.settings.validation_seed_list
    assert all(s < TUNING_SEED_BASE for s in seeds), "validation seeds must differ from tuning seeds"
    report(f"validating the study file's own configuration (the baseline"
           f"{f', trial {baseline.trial}' if baseline else ''}) and "
           f"{', '.join(f'trial {c.trial} (tuning value {c.tuning_value:.2f})' for c in chosen) or 'no tuned trial'}"
           f" on seeds {seeds[0]}-{seeds[-1]}")
    own = {"trial": baseline.trial if baseline else None,
           "tuning_value": baseline.tuning_value if baseline else None,
           "hyperparams": dict(cfg.spec.baseline), "baseline": True}
    entries = [(cfg.base, own)] + [(apply_params(cfg.base, c.hyperparams),
                                   {"trial": c.trial, "tuning_value": c.tuning_value, "hyperparams": c.hyperparams})
                                  for c in chosen]
    validated = sorted(retrain(cfg, entries, seeds, workers, report), key=lambda v: v.mean, reverse=cfg.maximize)
    return Validation(validated, at_full_budget(cfg, validated, workers, report))


def at_full_budget(cfg: TuneConfig, validated: list[Validated], workers: int,
                   report: Callable[[str], None] = print) -> list[Validated]:
    """The best tuned configuration and the baseline at the study file's own budget, on the validation seeds, when
    tuning used a shorter one and [tune] full_budget asks for it: [tuned, baseline], or []."""
    tuned = next((v for v in validated if not v.baseline), None)
    base = next((v for v in validated if v.baseline), None)
    budget = cfg.full_budget_steps
    if budget is None or tuned is None or base is None:
        return []
    report(f"trial {tuned.trial} and the baseline at the study file's budget, {budget:,} steps, on seeds "
           f"{tuned.seeds[0]}-{tuned.seeds[-1]}")
    entries = [(dataclasses.replace(apply_params(cfg.base, v.hyperparams) if not v.baseline else cfg.base,
                                    total_timesteps=budget),
                {"trial": v.trial, "tuning_value": v.tuning_value, "hyperparams": v.hyperparams,
                 "baseline": v.baseline})
               for v in (tuned, base)]
    full = retrain(cfg, entries, tuned.seeds, workers, report)
    return full if len(full) == 2 else []


def encode(v: Validation) -> dict[str, Any]:
    return {"validated": scoring.encode(v.validated), "full_budget": scoring.encode(v.full)}


def decode(data: dict[str, Any] | list | None) -> Validation:
    if data is None:
        return Validation([])
    if isinstance(data, list):  # written before the baseline was validated
        data = {"validated": data, "full_budget": []}
    return Validation(scoring.decode(Validated, data["validated"]), scoring.decode(Validated, data.get("full_budget", [])))
