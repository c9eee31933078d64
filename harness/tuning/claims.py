"""What a study's report shows that is measured from its trials rather than decided by a stage: Optuna's parameter
importances, and the claim of lecture notes 004 looked for in the trials (SLM Lab's tuning of its CartPole DQN
found one hidden layer of 64 tanh units, a learning rate near 0.02 and exploration annealed over ~10 episodes
beating 50 or 100). The second is exploratory: TPE's trials are adaptive samples, so its groups are confounded; the
designed ablation (harness.tuning.ablation) is the test."""
from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from harness.experiment.evaluations import learning_starts
from harness.reports.stats import mean_difference_ci, side_of_zero
from harness.tuning.config import TuneConfig

NOTES004_PARAMS = {"policy_kwargs.net_arch", "policy_kwargs.activation_fn", "learning_rate", "exploration_fraction"}


@dataclass
class Importances:
    """optuna.importance over the complete trials (PED-ANOVA, Optuna 5's default), with Optuna's own caveats."""

    values: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    """Optuna's warnings while it computed them."""
    error: str = ""
    """Why there are none (too few trials, no variance)."""
    complete: int = 0
    """Complete trials they were computed from."""


def importances(study: optuna.Study) -> Importances | None:
    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    complete = len(trials)
    if complete < 3:
        return None
    if len({t.value for t in trials}) == 1:  # Optuna would rank the parameters as equal: there is nothing to rank
        return Importances(error=f"every complete trial scored {trials[0].value:.2f}, so no parameter explains a "
                                 "difference", complete=complete)
    try:
        with warnings.catch_warnings(record=True) as said:  # Optuna's own caveats go into the report, not
            warnings.simplefilter("always")                # onto the command's output
            values = optuna.importance.get_param_importances(study)
    except (ValueError, RuntimeError) as exc:
        return Importances(error=str(exc), complete=complete)
    return Importances(dict(values), [str(w.message) for w in said if issubclass(w.category, UserWarning)],
                       complete=complete)


def random_episode_length(env_id: str = "CartPole-v1", episodes: int = 200, seed: int = 0) -> float:
    """Mean episode length of the uniformly random policy: how many steps an early, exploring episode lasts."""
    import gymnasium as gym

    env = gym.make(env_id)
    env.action_space.seed(seed)
    lengths = []
    for i in range(episodes):
        env.reset(seed=seed + i)
        n, done = 0, False
        while not done:
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            n, done = n + 1, term or trunc
        lengths.append(n)
    return float(np.mean(lengths))


@dataclass
class Group:
    """One part of the claim: trials with the claimed setting against those without (or the compared ones)."""

    label: str
    n_with: int
    n_without: int
    pruned_with: int
    pruned_without: int
    mean_with: float | None = None
    mean_without: float | None = None
    difference: tuple[float, float, float] | None = None
    """mean with - mean without, with its 95% bootstrap CI; None when either side has fewer than 2 trials."""

    @property
    def pattern(self) -> str:
        if self.difference is None:
            return ""
        return {1: "higher with it", -1: "lower with it", 0: "no clear pattern"}[side_of_zero(self.difference)]


@dataclass
class Exploratory:
    steps: int
    learning_starts: int
    episode_length: float
    groups: list[Group]


def notes004_applies(cfg: TuneConfig) -> bool:
    """Whether the space holds every parameter of the claim, so the trials can be grouped by it."""
    return NOTES004_PARAMS <= {p.name for p in cfg.spec.params}


def notes004(study: optuna.Study, cfg: TuneConfig, episode_length: float) -> Exploratory:
    """Each part of lecture notes 004's claim in the study's complete trials: the claimed group's mean objective
    against the rest, with the 95% CI of the difference (Welch's t)."""
    trials = [t for t in study.trials if t.state == TrialState.COMPLETE]
    pruned = [t for t in study.trials if t.state == TrialState.PRUNED]
    steps, start = cfg.base.total_timesteps, learning_starts(cfg.base)

    def anneal_episodes(t: FrozenTrial) -> float:  # counted where it acts: after learning starts
        return max(0.0, t.params["exploration_fraction"] * steps - start) / episode_length

    def anything(t: FrozenTrial) -> bool:
        return True

    parts: list[tuple[str, Callable[[FrozenTrial], bool], Callable[[FrozenTrial], bool]]] = [
        ("a single hidden layer of 64 units", lambda t: t.params["policy_kwargs.net_arch"] == "[64]", anything),
        ("tanh activations", lambda t: t.params["policy_kwargs.activation_fn"] == "tanh", anything),
        ("a learning rate near 0.02 (0.01-0.04)", lambda t: 0.01 <= t.params["learning_rate"] <= 0.04, anything),
        # as the claim says: ~10 episodes against 50-100, not against everything else
        ("exploration annealed over about 10 episodes after learning starts (0-25, not none) rather than 50-100",
         lambda t: 0 < anneal_episodes(t) <= 25,
         lambda t: 0 < anneal_episodes(t) <= 25 or 50 <= anneal_episodes(t) <= 100),
    ]
    groups = []
    for label, has, compared in parts:
        a = [float(t.value or 0.0) for t in trials if has(t)]
        b = [float(t.value or 0.0) for t in trials if not has(t) and compared(t)]
        g = Group(label, len(a), len(b), sum(has(t) for t in pruned), sum(not has(t) and compared(t) for t in pruned))
        if len(a) >= 2 and len(b) >= 2:
            g.mean_with, g.mean_without = float(np.mean(a)), float(np.mean(b))
            g.difference = mean_difference_ci(a, b)
        groups.append(g)
    return Exploratory(steps, start, episode_length, groups)
