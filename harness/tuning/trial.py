"""One tuning trial: sample a configuration, train its seeds through the one pool in lock-step, prune them together.

The seeds run as parallel processes of harness.training.pool, each pausing after every evaluation. When all have
reported, the trial reports their mean to Optuna as the intermediate value for that step and asks the pruner;
the answer goes to every seed. A trial of one seed trains in the tuning worker's own process (long-lived: Python,
torch and SB3 start once per worker, not once per run, about 4 s saved a run). Pruning is never considered before
the warm-up (TuneConfig.prune_warmup).
A seed that crashes or a mean that is not finite fails the trial (FAIL, with the reason); the study goes on.
"""
from __future__ import annotations

import math
import os
import statistics
from pathlib import Path

import numpy as np
import optuna

from harness.experiment.evaluations import learning_starts
from harness.experiment.experiment import Experiment
from harness.experiment.seeds import trial_seeds
from harness.tuning import schedule
from harness.tuning.config import TuneConfig, warmup_steps
from harness.tuning.objective import Objective
from harness.tuning.space import apply_params, sample
from harness.tuning.study import fail_dead


class TrialFailed(Exception):
    """A trial that diverged or crashed: marked FAIL with the reason; the study goes on."""


class PruneInStep:
    """The lock-step callback of a trial: report the across-seed mean at each evaluation, prune all seeds at once."""

    def __init__(self, trial: optuna.Trial, warmup: int, prune: bool = True):
        self.trial, self.warmup, self.prune = trial, warmup, prune
        self.pruned = False
        self.reported = 0

    def __call__(self, step: int, means: list[float]) -> bool:
        mean = float(np.mean(means))
        if not math.isfinite(mean):
            raise TrialFailed(f"diverged: mean return {mean} at step {step}")
        if not self.prune:  # tuning for time: returns are not what the study minimises, so nothing to prune on
            self.reported += 1
            return True
        self.trial.report(mean, step)
        self.reported += 1
        self.pruned = self.pruned or (step >= self.warmup and self.trial.should_prune())
        return not self.pruned


def run_trial(trial: optuna.Trial, exp: Experiment, seeds: list[int], trial_dir: os.PathLike[str] | str,
              objective: Objective, warmup: int, command: str = "") -> list[float]:
    """Train every seed in lock-step, reporting across-seed means; returns the per-seed objective values.
    Raises optuna.TrialPruned when pruned and TrialFailed when a seed crashes or diverges. No pruning before
    `warmup` env steps."""
    from harness.training.pool import Job, run_many

    trial_dir = Path(trial_dir)
    jobs = [Job(exp, seed, path=trial_dir / f"seed_{seed}", save_model=False, stop_when=objective.stop_when())
            for seed in seeds]
    step = PruneInStep(trial, warmup, prune=not objective.for_time)
    try:  # one seed: in this process (a crash then fails the trial here); several: a process each, in lock-step
        outcomes = run_many(jobs, trial_dir, workers=len(jobs), command=command, processes=len(jobs) > 1,
                            lockstep=step)
    except TrialFailed:
        raise
    except Exception as exc:  # noqa: BLE001 - the one in-process seed crashed: the trial fails, the study goes on
        raise TrialFailed(f"seed {seeds[0]}: {type(exc).__name__}: {exc}") from None
    failed = [o for o in outcomes if not o.ok and not (o.error or "").startswith("stopped:")]
    if failed:
        raise TrialFailed(f"seed {failed[0].seed}: {failed[0].error}")
    if step.pruned:
        raise optuna.TrialPruned(f"pruned after {step.reported} evaluations")
    values = []
    for o in sorted(outcomes, key=lambda o: seeds.index(o.seed)):
        try:
            values.append(objective.of_run(o.result.path, learning_starts(exp)))  # type: ignore[union-attr]
        except (ValueError, OSError) as exc:
            raise TrialFailed(f"seed {o.seed}: {exc}") from None
    return values


def train_trial(trial: optuna.Trial, cfg: TuneConfig) -> float:
    """Sample a configuration of the space for `trial`, train its seeds and return its value (the mean of the
    seeds' objectives); the seeds, config-id and per-seed values are recorded on the trial. Under the in-order
    schedule it first waits for its turn (harness.tuning.schedule.wait_turn)."""
    sampler = trial.study.sampler
    if isinstance(sampler, schedule.InOrderSampler):
        waited = schedule.wait_turn(trial.study, trial.number, sampler.window, idle=lambda: fail_dead(trial.study, cfg))
        if waited >= 0.5:
            trial.set_user_attr("waited_s", round(waited, 1))
    values = sample(trial, cfg.spec.params)
    exp = apply_params(cfg.base, values)
    seeds = trial_seeds(cfg.spec.name, trial.number, cfg.settings.trial_seed_count(trial.number),
                        cfg.settings.sampler_seed)
    trial.set_user_attr("seeds", seeds)
    trial.set_user_attr("config_id", exp.config_id())
    given = cfg.settings.prune_warmup  # else the trial's own learning_starts (a searched one counts)
    warmup = warmup_steps(exp) if given is None else given
    try:
        per_seed = run_trial(trial, exp, seeds, cfg.study_dir / "trials" / f"trial_{trial.number:04d}",
                             cfg.spec.objective, warmup, command=cfg.command)
    except TrialFailed as exc:
        trial.set_user_attr("fail_reason", str(exc))
        raise
    trial.set_user_attr("seed_values", per_seed)
    return statistics.fmean(per_seed)
