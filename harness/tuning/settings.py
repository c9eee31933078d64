"""How a study is run: the study file's `[tune]` table, overridden by the command's flags. Checked here, once.

    [tune]
    trials = 30                # finished trials (complete + pruned) of the study, all workers together
    seeds_per_trial = 3
    race = 4                   # the 4 best distinct tuned trials re-scored on racing seeds; the race's winner is validated
    race_seeds = 4
    top_k = 3                  # without a race: the top 3 trials by tuning value are validated
    validation_seeds = "0-4"
    timesteps = 20_000         # per run, trials and validation alike (best.toml records it)
    enqueue = ["claim"]        # trial 1: the study file's configuration with the [ablation] claim's values

The stages, in order: trials (Optuna) -> race -> validation (the winner and the baseline, paired on the same fresh
seeds) -> ablation -> outputs. harness.tuning.workflow runs each once.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from harness.common.errors import UserError
from harness.experiment.experiment import PARAMS_EXPERIMENT_FIELDS
from harness.experiment.seeds import parse_reporting_seeds

SAMPLERS = ("tpe", "random", "qmc")
PRUNERS = ("median", "halving", "hyperband", "none")
ENQUEUE = ("claim",)


@dataclass
class TuneSettings:
    """The fields of `[tune]`; each but `experiment` (see `--set`) is also a flag of `harness.tune`
    (`seeds_per_trial` is `--seeds-per-trial`)."""

    trials: int = 30
    """Finished trials (complete + pruned) the study should reach, all workers and machines together."""
    seeds_per_trial: int = 3
    """Seeds each trial trains, in lock-step; the trial's value is the mean of their objectives."""
    top_k: int = 3
    """Without a race: distinct configurations (best trials first) retrained on the validation seeds; 0 = no
    validation. With a race, the race's winner alone is validated (beside the baseline)."""
    race: int = 0
    """Racing: the `race` best distinct tuned trials (COMPLETE, by tuning value) are each retrained on the same
    `race_seeds` racing seeds, and the one with the best mean there is validated. A trial's value on its own few
    seeds is mostly seed noise, so the best trial is often the luckiest (the winner's curse); the race picks on
    seeds nothing was chosen on. 0 = no race."""
    race_seeds: int = 4
    """Racing seeds per candidate (>= 2; the same seeds for every candidate, derived from the study)."""
    startup_trials: int = 10
    """Trials the TPE sampler draws at random before it models the space (Optuna's n_startup_trials)."""
    prune_warmup: int | None = None
    """Env steps before which no trial is pruned (None: DQN's learning_starts plus one evaluation)."""
    prune_startup: int = 5
    """Trials that must finish before the median pruner prunes any (Optuna's n_startup_trials)."""
    validation_seeds: str = "0-4"
    """Seeds of the validation runs (a seed spec); never a tuning seed."""
    sampler: str = "tpe"
    """Optuna sampler: tpe (multivariate, constant liar), random or qmc."""
    pruner: str = "median"
    """Optuna pruner on the across-seed mean at each evaluation: median, halving, hyperband or none."""
    timeout: float | None = None
    """Seconds after which no new trial starts (None: no limit)."""
    timesteps: int | None = None
    """Env steps per run for trials and validation alike (None: the experiment's total_timesteps)."""
    sampler_seed: int = 0
    """Seed of the sampler; worker i of this command uses sampler_seed + i."""
    full_budget: bool = True
    """When `timesteps` is below the study file's own total_timesteps, also train the baseline and the best tuned
    configuration there on the validation seeds (what a user runs next)."""
    ablation: bool = True
    """Run the study file's [ablation] design (if it has one) after validation."""
    enqueue: list[str] = dataclasses.field(default_factory=list)
    """Configurations tried right after trial 0, before the sampler draws any (Optuna's `enqueue_trial`): "claim",
    the study file's own configuration with every [ablation.factors] parameter at the claim's value. A prior
    worth testing, tried once like any trial; the space is not narrowed."""
    experiment: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Experiment fields every run of the study uses on top of the study file's [experiment] (its evaluation
    schedule: eval_freq, eval_episodes, eval_envs, final_eval_episodes, n_envs); best.toml records them, so
    `harness.train NAME --params best.toml` runs what was validated. `--set` on the command line comes after."""

    @property
    def validation_seed_list(self) -> list[int]:
        return parse_reporting_seeds(self.validation_seeds, "validation seeds")


FIELDS = [f.name for f in dataclasses.fields(TuneSettings)]


def choice(value: Any, allowed: tuple[str, ...], what: str) -> str:
    if value not in allowed:
        raise UserError(f"unknown {what} {value!r}; allowed: {', '.join(allowed)}")
    return str(value)


def resolve_settings(table: dict[str, Any], flags: dict[str, Any]) -> TuneSettings:
    """The study file's [tune] table, then every flag that was given (not None), checked."""
    unknown = set(table) - set(FIELDS)
    if unknown:
        raise UserError(f"[tune]: unknown key(s) {', '.join(sorted(unknown))}; allowed: {', '.join(FIELDS)}")
    values = {**table, **{k: v for k, v in flags.items() if k in FIELDS and v is not None}}
    s = TuneSettings(**values)
    for key in ("full_budget", "ablation"):
        if not isinstance(getattr(s, key), bool):
            raise UserError(f"[tune] {key} must be true or false, got {getattr(s, key)!r}")
    for key, low in (("trials", 1), ("seeds_per_trial", 1), ("top_k", 0), ("race", 0), ("race_seeds", 2),
                     ("startup_trials", 0), ("prune_startup", 0)):
        value = getattr(s, key)
        if not isinstance(value, int) or isinstance(value, bool) or value < low:
            raise UserError(f"--{key.replace('_', '-')} must be an integer >= {low}, got {value!r}")
    s.sampler = choice(s.sampler, SAMPLERS, "sampler")
    s.pruner = choice(s.pruner, PRUNERS, "pruner")
    if s.prune_warmup is not None and (not isinstance(s.prune_warmup, int) or isinstance(s.prune_warmup, bool)
                                       or s.prune_warmup < 0):
        raise UserError(f"[tune] prune_warmup must be an integer >= 0 (env steps), got {s.prune_warmup!r}")
    if not isinstance(s.enqueue, list) or any(e not in ENQUEUE for e in s.enqueue):
        raise UserError(f"[tune] enqueue must be a list of {', '.join(ENQUEUE)}, got {s.enqueue!r}")
    allowed = [f for f in PARAMS_EXPERIMENT_FIELDS if f != "total_timesteps"]
    if not isinstance(s.experiment, dict) or set(s.experiment) - set(allowed):
        bad = sorted(set(s.experiment) - set(allowed)) if isinstance(s.experiment, dict) else [repr(s.experiment)]
        raise UserError(f"[tune] experiment: cannot set {', '.join(bad)}; allowed: {', '.join(allowed)} "
                        "(the budget is [tune] timesteps)")
    if s.timeout is not None and s.timeout <= 0:
        raise UserError(f"--timeout must be > 0, got {s.timeout}")
    s.validation_seeds = str(s.validation_seeds)
    s.validation_seed_list  # noqa: B018 - parsed now, so a bad spec fails before any trial runs
    return s
