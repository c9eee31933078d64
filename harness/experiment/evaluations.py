"""When an experiment's periodic evaluations happen, and which of them judge a policy that has learned anything.

The first evaluation is at step 0 (the untrained policy, so curves start at t=0); DQN learns nothing before
`learning_starts`. Those evaluations draw the curve but never score a run in tuning: an objective made of them
ranks untrained networks.
"""
from __future__ import annotations

from harness.experiment.experiment import Experiment


def learning_starts(exp: Experiment) -> int:
    """Env steps before the first update: the `learning_starts` hyperparameter (or its SB3 default) where the
    algorithm has one, else 0."""
    if "learning_starts" in exp.hyperparams:
        return int(exp.hyperparams["learning_starts"])
    from harness.experiment.algorithms import get_algo

    params = get_algo(exp.algo).parameters()
    default = params["learning_starts"].default if "learning_starts" in params else 0
    return int(default) if isinstance(default, (int, float)) and not isinstance(default, bool) else 0


def evaluation_steps(exp: Experiment) -> list[int]:
    """Timesteps of the periodic evaluations after step 0 (SB3's EvalCallback counts calls, n_envs steps each)."""
    if not exp.eval_freq:
        return []
    every = max(exp.eval_freq // exp.n_envs, 1) * exp.n_envs
    return list(range(every, exp.total_timesteps + 1, every))


def trained_evaluations(exp: Experiment) -> list[int]:
    """The periodic evaluations of a policy that has been trained: after step 0 and after `learning_starts`."""
    start = learning_starts(exp)
    return [t for t in evaluation_steps(exp) if t > start]


def largest_eval_freq(exp: Experiment, needed: int) -> int | None:
    """The largest eval_freq, as round as it can be (a multiple of 100, else of 10, else any), that leaves at least
    `needed` evaluations after training starts; None when the budget does not exceed learning_starts by `needed`
    steps."""
    import dataclasses

    room = exp.total_timesteps - learning_starts(exp)
    for unit in (100, 10, 1):
        freq = room // needed // unit * unit
        while freq >= max(unit, exp.n_envs):
            if len(trained_evaluations(dataclasses.replace(exp, eval_freq=freq))) >= needed:
                return freq
            freq -= unit
    return None


def too_few_evaluations(exp: Experiment, needed: int = 2) -> str | None:
    """None when the budget leaves at least `needed` evaluations after training starts, else the sentence that
    says so, with the numbers and the fix."""
    have = trained_evaluations(exp)
    if len(have) >= needed:
        return None
    start = learning_starts(exp)
    fix = largest_eval_freq(exp, needed)
    why = (f"{exp.total_timesteps:,} steps with eval_freq {exp.eval_freq:,} leave {len(have)} evaluation(s) after "
           f"training starts (step 0{f' and learning_starts {start:,}' if start else ''} judge an untrained policy)")
    if fix is None:
        return f"{why}; the budget must exceed learning_starts: raise --timesteps"
    return f"{why}; set --set eval_freq={fix} (or raise --timesteps)"
