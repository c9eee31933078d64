"""The course's own algorithms, with the same protocol the harness uses for SB3 models.

    qlearning        tabular Q-learning (seeds 000 and 002)
    epsilon_greedy   sample-average epsilon-greedy bandit agent (seed 000)
    value_iteration  plans on the env's exact model, zero env steps: the optimum line
    random           uniformly random actions: the zero line

A student's own agent subclasses `Agent` and is used with `--algo package.module:ClassName`.
"""
from harness.agents.base import Agent
from harness.agents.tabular import EpsilonGreedy, QLearning, RandomAgent, ValueIterationAgent

__all__ = ["Agent", "EpsilonGreedy", "QLearning", "RandomAgent", "ValueIterationAgent"]
