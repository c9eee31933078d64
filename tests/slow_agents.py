"""Agents that take wall time but little CPU, for the tests of workers, pools and kills: what those check is that a
run or trial that is still going when its process dies is failed and done again, not how well it learns.

`SleepyDQN` is SB3's DQN (every hyperparameter of the study files and their search spaces is accepted and checked
as DQN's) whose gradient steps are a sleep: a 2,000-step CartPole run with the study file's 128 gradient steps every
256 env steps takes about 4 s of wall time and about 1 s of CPU, against seconds of CPU for the real updates.
Its scores are an untrained network's.
"""
import time

from stable_baselines3 import DQN

SECONDS_PER_GRADIENT_STEP = 0.003


class SleepyDQN(DQN):
    family = "value-based"

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        self._n_updates += gradient_steps
        time.sleep(SECONDS_PER_GRADIENT_STEP * gradient_steps)
