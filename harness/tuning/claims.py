"""The claim of lecture notes 004, tested on a study's trials: SLM Lab's tuning of its CartPole DQN found one hidden
layer of 64 tanh units, a learning rate near 0.02 and exploration annealed over ~10 episodes beating 50 or 100."""
from __future__ import annotations

import numpy as np
import optuna
from optuna.trial import TrialState

from harness.reports.stats import mean_difference_ci
from harness.tuning.study import TuneConfig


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


def notes004_verdicts(study: optuna.Study, cfg: TuneConfig) -> list[str]:
    """Test each part of lecture notes 004's SLM Lab claim against the study's complete trials: the claimed group's mean
    objective against the rest, with a 95% bootstrap CI of the difference. supported = CI above 0."""
    names = {p.name for p in cfg.params}
    needed = {"policy_kwargs.net_arch", "policy_kwargs.activation_fn", "learning_rate", "exploration_fraction"}
    if not needed <= names:
        return []
    trials = [t for t in study.trials if t.state == TrialState.COMPLETE]
    pruned = [t for t in study.trials if t.state == TrialState.PRUNED]
    from harness.experiment.evaluations import learning_starts

    ep_len = random_episode_length(cfg.base.env_id)
    steps = cfg.base.total_timesteps
    start = learning_starts(cfg.base)

    def anneal_episodes(t: optuna.trial.FrozenTrial) -> float:  # counted where it acts: after learning starts
        return max(0.0, t.params["exploration_fraction"] * steps - start) / ep_len

    def anything(t: optuna.trial.FrozenTrial) -> bool:
        return True

    parts = [
        ("a single hidden layer of 64 units", lambda t: t.params["policy_kwargs.net_arch"] == "[64]", anything),
        ("tanh activations", lambda t: t.params["policy_kwargs.activation_fn"] == "tanh", anything),
        ("a learning rate near 0.02 (0.01-0.04)", lambda t: 0.01 <= t.params["learning_rate"] <= 0.04, anything),
        # as the claim says: ~10 episodes against 50-100, not against everything else
        ("exploration annealed over about 10 episodes after learning starts (0-25, not none) rather than 50-100",
         lambda t: 0 < anneal_episodes(t) <= 25,
         lambda t: 0 < anneal_episodes(t) <= 25 or 50 <= anneal_episodes(t) <= 100),
    ]
    lines = ["## Exploratory: the claim of lecture notes 004 in the tuning trials", "",
             "**Caveat: not a test.** TPE samples adaptively, so these groups of trials are confounded (a setting "
             "that did well early is sampled with the other settings it did well with); the verdicts of the claim "
             "come from the designed ablation above, where one factor changes at a time. Lecture notes 004 report "
             "that SLM Lab's tuning of its CartPole DQN found one hidden layer of 64 tanh units, a learning rate near "
             "0.02 and exploration annealed over ~10 episodes beating 50 or 100. Here: the mean objective of trials "
             "with the claimed setting minus that of the others (for the anneal, of those annealing over 50-100 "
             "episodes), with a 95% bootstrap CI. Anneal length in episodes = (exploration_fraction x "
             f"{steps:,} steps - learning_starts {start:,}) / {ep_len:.1f} steps per episode (the random policy's "
             "mean episode length, 200 seeded episodes): SB3 acts at random until learning starts, so only the "
             "anneal after it acts (0 when it ends before).", "",
             "| setting | trials with / without | pruned with / without | mean with | mean without | difference [95% CI] | pattern |",
             "|---|---|---|---|---|---|---|"]
    for label, has, compared in parts:
        a = [float(t.value or 0.0) for t in trials if has(t)]
        b = [float(t.value or 0.0) for t in trials if not has(t) and compared(t)]
        pa, pb = sum(has(t) for t in pruned), sum(not has(t) and compared(t) for t in pruned)
        if len(a) < 2 or len(b) < 2:
            lines.append(f"| {label} | {len(a)} / {len(b)} | {pa} / {pb} | | | too few trials | |")
            continue
        d, lo, hi = mean_difference_ci(a, b)
        verdict = "higher with it" if lo > 0 else "lower with it" if hi < 0 else "no clear pattern"
        lines.append(f"| {label} | {len(a)} / {len(b)} | {pa} / {pb} | {np.mean(a):.1f} | {np.mean(b):.1f} | "
                     f"{d:+.1f} [{lo:+.1f}, {hi:+.1f}] | {verdict} |")
    return lines + [""]
