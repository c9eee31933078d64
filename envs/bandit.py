"""The k-armed bandit of lecture notes 000: `pulls` coins (default 100) per episode, one pull per step.

Bernoulli arms (default: the seed's four arms with success rates 40%, 50%, 60%, 30%; reward 1 on a win) or
Gaussian arms (Sutton & Barto's 10-armed testbed: means drawn from N(0, 1) with `instance_seed`, rewards
N(mean, 1)). There is one state; `P` holds each arm's expected reward, so the DP optimum is pulls x best mean,
and `regret(returns)` is how far a return falls short of it. `info["regret"]` is the episode's pseudo-regret so
far, sum over pulls of (best mean - pulled arm's mean): the training runs' Monitor files log it per episode.
"""
from __future__ import annotations

import numpy as np

from envs.tabular import TabularEnv

SEED_ARMS = [0.4, 0.5, 0.6, 0.3]


class BanditEnv(TabularEnv):
    def __init__(self, probs: list[float] | None = None, arms: str = "bernoulli", k: int = 10,
                 instance_seed: int = 0, pulls: int = 100, render_mode: str | None = None):
        if arms == "bernoulli":
            means = list(SEED_ARMS if probs is None else probs)
            if len(means) < 2 or not all(0.0 <= p <= 1.0 for p in means):
                raise ValueError(f"probs must be at least 2 success probabilities in [0, 1], got {means}")
        elif arms == "gaussian":
            if probs is not None:
                raise ValueError("probs is for Bernoulli arms; Gaussian arms draw their means from instance_seed")
            if int(k) < 2:
                raise ValueError(f"k must be >= 2, got {k}")
            means = np.random.default_rng(instance_seed).normal(0.0, 1.0, int(k)).tolist()
        else:
            raise ValueError(f"arms must be 'bernoulli' or 'gaussian', got {arms!r}")
        if int(pulls) < 1:
            raise ValueError(f"pulls must be >= 1, got {pulls}")
        self.arms, self.means, self.pulls = arms, [float(m) for m in means], int(pulls)
        self.best_mean = max(self.means)
        self.default_gamma = 0.99
        P = {0: {a: [(1.0, 0, m, False)] for a, m in enumerate(self.means)}}
        super().__init__(P, np.array([1.0]), render_mode, action_names=[f"arm {a + 1}" for a in range(len(means))])
        self.last_reward: float | None = None
        self.episode_regret = 0.0

    def reset(self, *, seed=None, options=None):
        obs, info = super().reset(seed=seed, options=options)
        self.episode_regret = 0.0
        return obs, {**info, "regret": 0.0}

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        mean = self.means[int(action)]
        self.episode_regret += self.best_mean - mean
        # the episode's pseudo-regret so far (expected, not sampled): SB3's Monitor logs it per episode; and whether
        # this pull was of a best arm (the testbed's "% optimal action")
        info["regret"], info["optimal"] = self.episode_regret, mean == self.best_mean
        return obs, reward, terminated, truncated, info

    def _sample_reward(self, s, a, s_next, expected):
        if self.arms == "bernoulli":
            r = float(self.np_random.random() < self.means[a])
        else:
            r = float(self.np_random.normal(self.means[a], 1.0))
        self.last_reward = r
        return r

    @property
    def optimal_return(self) -> float:
        return self.pulls * self.best_mean

    def regret(self, episode_return: float) -> float:
        """Expected-optimal return minus the return obtained over one episode of `pulls` pulls."""
        return self.optimal_return - episode_return

    def _render_text(self) -> str:
        if self.lastaction is None:
            return f"{len(self.means)} {self.arms} arms, {self.pulls} pulls\n"
        return f"pulled arm {self.lastaction + 1}: reward {self.last_reward:g}\n"
