"""Agents that fail on purpose, for the tests of what a batch does when one of its runs fails."""
import os

import numpy as np

from harness.course import Agent


class _Tabular(Agent):
    def __init__(self, policy, env, seed=None, device="cpu", verbose=0):
        super().__init__(policy, env, seed=seed)

    def choose(self, obs):
        return 0

    def greedy(self, obs):
        return 0

    def update(self, obs, action, reward, next_obs, terminated):
        pass


class Raises(_Tabular):
    """Raises an exception during training: the run's meta.json records it."""

    def update(self, obs, action, reward, next_obs, terminated):
        raise RuntimeError("this agent always fails")


class Dies(_Tabular):
    """Kills its own process mid-training without a word, as the OOM killer would."""

    def update(self, obs, action, reward, next_obs, terminated):
        os._exit(int(np.uint8(9)))
