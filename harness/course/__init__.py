"""The course room: dynamic programming on exact models (harness.course.dp), exact solutions of an env
(harness.course.solution), and the course's algorithms with the protocol the harness trains:

    qlearning        tabular Q-learning (lecture notes 000 and 002)
    epsilon_greedy   sample-average epsilon-greedy bandit agent (lecture notes 000)
    value_iteration  plans on the env's exact model, zero env steps: the optimum line
    random           uniformly random actions: the zero line

A student's own agent subclasses `Agent` and is used with `--algo package.module:ClassName`.
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from harness.course.agent import Agent
    from harness.course.tabular import EpsilonGreedy, QLearning, RandomAgent, ValueIterationAgent

__all__ = ["Agent", "EpsilonGreedy", "QLearning", "RandomAgent", "ValueIterationAgent"]
_HOME = {"Agent": "harness.course.agent", "EpsilonGreedy": "harness.course.tabular",
         "QLearning": "harness.course.tabular", "RandomAgent": "harness.course.tabular",
         "ValueIterationAgent": "harness.course.tabular"}


def __getattr__(name: str) -> Any:
    """The agents import SB3 (and torch) on first use, so `harness.course.dp` stays light for the reports."""
    if name in _HOME:
        return getattr(importlib.import_module(_HOME[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
