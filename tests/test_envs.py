"""The course's worlds: gymnasium and SB3 env checks, seeding, models, kwargs validation."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import envs  # noqa: F401  (registers course/*)
from envs import DiscretizeObservation

MODEL_ENVS = ["course/Rooms-v0", "course/GridWorld-v0", "course/Bandit-v0", "course/RecyclingRobot-v0",
              "course/Knapsack-v0"]
ALL_ENVS = MODEL_ENVS + ["course/MountainCarTabular-v0", "course/CartPoleTabular-v0"]


@pytest.mark.parametrize("env_id", MODEL_ENVS)
def test_gymnasium_and_sb3_checks_pass(env_id):
    env = gym.make(env_id, render_mode="ansi")
    check_env(env.unwrapped)
    sb3_check_env(env.unwrapped, warn=True)
    env.reset(seed=0)
    assert isinstance(env.render(), str) and env.render()
    assert env.spec is not None and env.spec.id == env_id


@pytest.mark.parametrize("env_id", ALL_ENVS)
def test_registered_with_a_time_limit_and_seeded(env_id):
    from harness.course.dp import time_limit

    env = gym.make(env_id)
    assert time_limit(env) is not None and time_limit(env) > 0

    def trajectory(seed):
        env.reset(seed=seed)
        env.action_space.seed(seed)
        out = []
        for _ in range(30):
            obs, r, term, trunc, _ = env.step(env.action_space.sample())
            out.append((int(obs), float(r)))
            if term or trunc:
                env.reset()
        return out

    assert trajectory(1) == trajectory(1)


def test_steps_follow_the_model():
    """Empirical transition frequencies match P (GridWorld with noise)."""
    env = gym.make("course/GridWorld-v0").unwrapped
    env.reset(seed=0)
    s, a, counts = 8, 3, {}  # cell 2,1 (bottom row), going up: into the wall (stay) w.p. 0.8
    for _ in range(4000):
        env.s = s
        s2, *_ = env.step(a)
        counts[s2] = counts.get(s2, 0) + 1
    for prob, s2, _, _ in env.P[s][a]:
        assert counts[s2] / 4000 == pytest.approx(prob, abs=0.03)


def test_rooms_layout_matches_seed_000():
    env = gym.make("course/Rooms-v0").unwrapped
    assert env.P[1][5] == [(1.0, 5, 100.0, True)]
    assert env.P[0][1] == [(1.0, 0, 0.0, False)]  # no door from 0 to 1: stay
    assert np.allclose(env.initial_state_distrib, [0.2] * 5 + [0])
    assert gym.make("course/Rooms-v0", no_door_reward=-1).unwrapped.P[0][1] == [(1.0, 0, -1.0, False)]


def test_gridworld_presets():
    rn = gym.make("course/GridWorld-v0").unwrapped
    assert (rn.nrow, rn.ncol, rn.noise, rn.living_reward) == (3, 4, 0.2, -0.04)
    assert rn.grid[1][1] == "#" and rn.grid[0][3] == "+1" and rn.grid[1][3] == "-1" and rn.grid[2][0] == "S"
    six = gym.make("course/GridWorld-v0", layout="six_state").unwrapped
    assert (six.nrow, six.ncol, six.noise, six.living_reward) == (2, 3, 0.0, 0.0)
    assert six.terminal_reward == {5: 100.0}
    custom = gym.make("course/GridWorld-v0", layout="S . 5", noise=0.0).unwrapped
    assert custom.P[1][2] == [(1.0, 2, 5.0, True)]


def test_bandit_arms_and_regret():
    env = gym.make("course/Bandit-v0")
    assert env.unwrapped.means == [0.4, 0.5, 0.6, 0.3]
    from harness.course.dp import time_limit

    assert time_limit(gym.make("course/Bandit-v0", pulls=30)) == 30  # the time limit follows `pulls`
    env.reset(seed=0)
    total, steps, done = 0.0, 0, False
    while not done:
        _, r, term, trunc, _ = env.step(2)
        total, steps, done = total + r, steps + 1, term or trunc
    assert steps == 100 and 40 <= total <= 80
    assert env.unwrapped.regret(total) == pytest.approx(60 - total)
    g = gym.make("course/Bandit-v0", arms="gaussian", k=10, instance_seed=3).unwrapped
    assert len(g.means) == 10 and g.means == gym.make("course/Bandit-v0", arms="gaussian", instance_seed=3).unwrapped.means


def test_knapsack_random_instances_are_reproducible():
    a = gym.make("course/Knapsack-v0", n_items=6, instance_seed=4).unwrapped
    b = gym.make("course/Knapsack-v0", n_items=6, instance_seed=4).unwrapped
    assert a.items == b.items and len(a.items) == 6


@pytest.mark.parametrize("env_id,kwargs,message", [
    ("course/GridWorld-v0", {"layout": "nowhere"}, "unknown layout preset"),
    ("course/GridWorld-v0", {"layout": ". . / ."}, "same number of cells"),
    ("course/GridWorld-v0", {"layout": ". x S"}, "layout cell 'x'"),
    ("course/GridWorld-v0", {"noise": 1.5}, "noise must be in [0, 1]"),
    ("course/Bandit-v0", {"probs": [0.5, 1.2]}, "success probabilities"),
    ("course/Bandit-v0", {"arms": "poisson"}, "arms must be"),
    ("course/Bandit-v0", {"pulls": 0}, "pulls must be >= 1"),
    ("course/RecyclingRobot-v0", {"alpha": 2}, "alpha must be a probability"),
    ("course/Knapsack-v0", {"capacity": -1}, "capacity must be"),
    ("course/Knapsack-v0", {"items": [[1, 2, 3]]}, "[weight, value] pairs"),
    ("course/Rooms-v0", {"goal": 9}, "goal must be a room"),
])
def test_bad_kwargs_are_clear_errors(env_id, kwargs, message):
    with pytest.raises(ValueError) as info:
        gym.make(env_id, **kwargs)
    assert message in str(info.value)


def test_discretize_observation():
    env = DiscretizeObservation(gym.make("MountainCar-v0"), bins=10)
    assert env.observation_space.n == 100
    low, high = env.unwrapped.observation_space.low, env.unwrapped.observation_space.high
    assert env.observation(low) == 0 and env.observation(high) == 99
    assert env.observation(low - 5) == 0  # clipped into the end bins
    mid = (low + high) / 2
    assert env.observation(mid) == 5 * 10 + 5
    with pytest.raises(ValueError, match="infinite"):
        DiscretizeObservation(gym.make("CartPole-v1"))
