"""The lecture notes' runs as written: budgets in episodes, epsilon decayed per episode, the flag-and-fire grid of
lecture notes 002 (its worked updates, its 400-episode run against the exact solution)."""
import json
import re

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from harness.common.errors import UserError
from harness.course import QLearning, dp
from harness.experiment import build_experiment
from harness.experiment.envs import make_envs
from harness.training.run import run

LEFT, DOWN, RIGHT, UP = 0, 1, 2, 3


def test_the_flag_and_fire_worked_updates_of_lecture_notes_002():
    """q([0,2], Right) = 0.7 after the first visit, then q([0,1], Right) = 0.7 (0 + 0.9 x 0.7) = 0.441: the course
    Q-learning agent's update on the world's own transitions, the first moves forced."""
    env = gym.make("course/GridWorld-v0", layout="flag_fire")
    u = env.unwrapped
    agent = QLearning(None, make_envs("course/GridWorld-v0", {"layout": "flag_fire"}, 1, seed=0), seed=0,
                      learning_rate=0.7, gamma=0.9, q_init=0.0)
    assert not agent.q.any()  # Q initialised to 0

    def forced(cell, action):
        env.reset(seed=0)
        u.s = u.index[cell]
        nxt, reward, terminated, _, _ = env.step(action)
        agent.update(u.index[cell], action, float(reward), int(nxt), terminated)
        return reward, terminated

    assert forced((0, 2), RIGHT) == (1.0, True)  # into the flag: +1, the episode ends
    assert agent.q[u.index[(0, 2)], RIGHT] == pytest.approx(0.7)
    assert forced((0, 1), RIGHT) == (0.0, False)  # step penalty 0
    assert agent.q[u.index[(0, 1)], RIGHT] == pytest.approx(0.441)
    assert u.living_reward == 0.0 and u.noise == 0.0 and u.default_gamma == 0.9


def notes_epsilons(episodes: int, start: int, end: int) -> list[float]:
    """Lecture notes 002's MountainCar loop, line for line: epsilon of each episode."""
    epsilon, decay, out = 1.0, 1.0 / (end - start), []
    for episode in range(episodes):
        out.append(max(epsilon, 0.0))  # below 0 it acts as 0: np.random.random() > epsilon always
        if end >= episode >= start:
            epsilon -= decay
    return out


def test_per_episode_epsilon_is_the_notes_schedule_and_multiplicative_decay():
    env = make_envs("course/GridWorld-v0", {"layout": "flag_fire"}, 1, seed=0)
    linear = QLearning(None, env, seed=0, exploration_initial_eps=1.0, exploration_final_eps=0.0,
                       epsilon_decay_episodes=[1, 40])
    mult = QLearning(None, env, seed=0, exploration_initial_eps=1.0, exploration_final_eps=0.01,
                     epsilon_decay_rate=0.9)
    seen_linear, seen_mult = [], []
    for k in range(80):
        linear.num_episodes = mult.num_episodes = k
        seen_linear.append(linear.epsilon)
        seen_mult.append(mult.epsilon)
    np.testing.assert_allclose(seen_linear, notes_epsilons(80, 1, 40), atol=1e-12)
    np.testing.assert_allclose(seen_mult, np.maximum(0.9 ** np.arange(80), 0.01))
    with pytest.raises(ValueError, match="not both"):
        QLearning(None, env, epsilon_decay_episodes=[1, 40], epsilon_decay_rate=0.9)
    with pytest.raises(ValueError, match=r"\[first, last\]"):
        QLearning(None, env, epsilon_decay_episodes=[40, 1])


def test_the_agent_counts_episodes_while_learning():
    env = make_envs("course/GridWorld-v0", {"layout": "flag_fire"}, 1, seed=0)
    agent = QLearning(None, env, seed=0, epsilon_decay_rate=0.99)
    agent.learn(2_000)
    monitor_episodes = len(env.envs[0].get_episode_rewards())
    assert agent.num_episodes == monitor_episodes > 10


def test_the_flag_and_fire_run_is_400_episodes_and_its_greedy_policy_is_the_exact_solution(results):
    exp = build_experiment("flagfire_qlearning")
    assert (exp.total_episodes, exp.total_timesteps, exp.budget()) == (400, 400 * 100, "400 episodes")
    res = run(exp, seed=0, results=results)
    meta = json.loads((res.path / "meta.json").read_text())
    final = json.loads((res.path / "final.json").read_text())
    assert meta["training_episodes"] == 400 and meta["budget"] == "400 episodes"
    assert meta["timesteps"] < exp.total_timesteps  # stopped by the episode count, inside the step cap
    env = gym.make("course/GridWorld-v0", layout="flag_fire")
    u = env.unwrapped
    _, Q, _ = dp.value_iteration(dp.model_of(env), 0.9)  # what harness.solve prints at gamma 0.9
    greedy = final["exact"]["greedy_actions"]
    for s in range(len(greedy)):
        if s not in u.terminal_reward:
            assert Q[s, greedy[s]] == pytest.approx(Q[s].max()), u.state_label(s)
    assert final["exact"]["policy_return"] == pytest.approx(final["exact"]["optimal_return"]) == pytest.approx(1.0)
    learned = QLearning.load(res.path / "model.zip").q  # and its values are the ones harness.solve prints
    live = [s for s in range(len(greedy)) if s not in u.terminal_reward]
    np.testing.assert_allclose(learned[live].max(axis=1), Q[live].max(axis=1), atol=1e-3)


@pytest.mark.slow
def test_the_notes_mountaincar_run_is_80_episodes_and_does_not_reach_the_flag(results):
    exp = build_experiment("mountaincar_qlearning_notes")
    assert (exp.total_episodes, exp.total_timesteps) == (80, 80 * 200)
    res = run(exp, seed=0, results=results)
    meta = json.loads((res.path / "meta.json").read_text())
    final = json.loads((res.path / "final.json").read_text())
    assert meta["training_episodes"] == 80 and meta["timesteps"] <= 16_000
    assert final["mean_return"] == pytest.approx(-200.0)  # 80 episodes: the car never reaches the flag


@pytest.mark.parametrize("experiment,message", [
    ('total_timesteps = 1000\ntotal_episodes = 10', "exactly one budget, total_timesteps (env steps) or "
                                                    "total_episodes (episodes), got total_timesteps and total_episodes"),
    ('eval_freq = 100', "exactly one budget"),
])
def test_a_study_file_gives_exactly_one_budget(tmp_path, experiment, message):
    path = tmp_path / "budget.toml"
    path.write_text(f'[experiment]\nenv_id = "course/Rooms-v0"\nalgo = "qlearning"\n{experiment}\n')
    with pytest.raises(UserError, match=re.escape(message)):
        build_experiment(str(path))


def test_episode_budgets_are_for_the_course_agents(tmp_path):
    path = tmp_path / "dqn_episodes.toml"
    path.write_text('[experiment]\nenv_id = "CartPole-v1"\nalgo = "dqn"\ntotal_episodes = 100\n')
    with pytest.raises(UserError, match="total_episodes: dqn is an SB3 algorithm"):
        build_experiment(str(path))
    steps = build_experiment("flagfire_qlearning", timesteps=5_000)  # --timesteps: a step budget in its place
    assert (steps.total_episodes, steps.total_timesteps, steps.budget()) == (0, 5_000, "5,000 steps")
