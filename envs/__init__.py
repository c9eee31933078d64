"""The course's worlds as Gymnasium environments, registered on `import envs` as course/<Name>-v0.

    course/Rooms-v0               lecture notes 000's five-room house escape
    course/GridWorld-v0           grid worlds: layout="russell_norvig" (lecture notes 004's 4x3) or "six_state" (lecture notes 002)
    course/Bandit-v0              lecture notes 000's k-armed bandit; the time limit is `pulls`
    course/RecyclingRobot-v0      lecture notes 003's recycling robot (continuing; cut at 100 steps)
    course/Knapsack-v0            lecture notes 000's treasure knapsack; the time limit is the number of items
    course/MountainCarTabular-v0  MountainCar-v0 through DiscretizeObservation (10 x 10 cells, lecture notes 002)
    course/CartPoleTabular-v0     CartPole-v1 through DiscretizeObservation
Every one but the two discretised envs has an exact model `env.unwrapped.P` for harness.course.dp.
"""
from __future__ import annotations

import gymnasium as gym
from gymnasium.wrappers import TimeLimit

from envs.bandit import BanditEnv
from envs.gridworld import GridWorldEnv
from envs.knapsack import KnapsackEnv
from envs.recycling import RecyclingRobotEnv
from envs.rooms import RoomsEnv
from envs.tabular import TabularEnv
from envs.wrappers import DiscretizeObservation

__all__ = ["BanditEnv", "GridWorldEnv", "KnapsackEnv", "RecyclingRobotEnv", "RoomsEnv", "TabularEnv",
           "DiscretizeObservation"]


def make_bandit(**kwargs) -> gym.Env:
    env = BanditEnv(**kwargs)
    return TimeLimit(env, max_episode_steps=env.pulls)


def make_knapsack(**kwargs) -> gym.Env:
    env = KnapsackEnv(**kwargs)
    return TimeLimit(env, max_episode_steps=len(env.items))


def make_mountaincar_tabular(bins: int | list[int] = 10, **kwargs) -> gym.Env:
    return DiscretizeObservation(gym.make("MountainCar-v0", **kwargs), bins=bins)


CARTPOLE_BOUNDS = ([-2.4, -3.0, -0.21, -3.5], [2.4, 3.0, 0.21, 3.5])


def make_cartpole_tabular(bins: int | list[int] = (1, 1, 6, 12), low=None, high=None, **kwargs) -> gym.Env:
    low = CARTPOLE_BOUNDS[0] if low is None else low
    high = CARTPOLE_BOUNDS[1] if high is None else high
    return DiscretizeObservation(gym.make("CartPole-v1", **kwargs), bins=list(bins), low=low, high=high)


def _register() -> None:
    specs = [
        ("course/Rooms-v0", RoomsEnv, 20),
        ("course/GridWorld-v0", GridWorldEnv, 100),
        ("course/Bandit-v0", make_bandit, None),
        ("course/RecyclingRobot-v0", RecyclingRobotEnv, 100),
        ("course/Knapsack-v0", make_knapsack, None),
        ("course/MountainCarTabular-v0", make_mountaincar_tabular, None),
        ("course/CartPoleTabular-v0", make_cartpole_tabular, None),
    ]
    for env_id, entry, limit in specs:
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry, max_episode_steps=limit)


_register()
