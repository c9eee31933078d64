"""The course's tabular methods as harness agents."""
from __future__ import annotations

import numpy as np
from gymnasium import spaces

from harness.course import dp
from harness.course.agent import Agent


def _n_states(agent: Agent, name: str) -> int:
    if not isinstance(agent.observation_space, spaces.Discrete):
        raise ValueError(f"{name} needs a Discrete observation space, got {agent.observation_space}; "
                         "discretise continuous envs first (e.g. course/MountainCarTabular-v0)")
    return int(agent.observation_space.n)


def check_episode_schedule(decay_episodes: list[int] | None, decay_rate: float | None) -> None:
    if decay_episodes is not None and decay_rate is not None:
        raise ValueError("give epsilon_decay_episodes (linear per episode) or epsilon_decay_rate (multiplicative "
                         "per episode), not both")
    if decay_episodes is not None and (not isinstance(decay_episodes, (list, tuple)) or len(decay_episodes) != 2
                                       or not all(isinstance(e, int) and e >= 0 for e in decay_episodes)
                                       or decay_episodes[1] < decay_episodes[0]):
        raise ValueError(f"epsilon_decay_episodes must be [first, last] episodes (0 <= first <= last), got "
                         f"{decay_episodes!r}")
    if decay_rate is not None and not 0.0 < decay_rate <= 1.0:
        raise ValueError(f"epsilon_decay_rate must be in (0, 1], got {decay_rate!r}")


class _TableAgent(Agent):
    """An agent with a table of action values `q` (states x actions), acting epsilon-greedily while it learns
    (`current_epsilon()`; greedy ties broken at random, lecture notes 000) and greedily when evaluated (ties towards
    the lowest action, so evaluations are deterministic)."""

    q: np.ndarray

    def current_epsilon(self) -> float:
        raise NotImplementedError

    def choose(self, obs: int) -> int:
        if self.rng.random() < self.current_epsilon():
            return int(self.rng.integers(self.action_space.n))
        return self.argmax_random_ties(self.q[obs])

    def greedy(self, obs: int) -> int:
        return int(np.argmax(self.q[obs]))


class QLearning(_TableAgent):
    """Tabular Q-learning with the lecture notes' update, q <- (1 - alpha) q + alpha (r + gamma max_a' q(s', a')),
    and epsilon-greedy exploration from `exploration_initial_eps` to `exploration_final_eps`: by default linearly
    over the first `exploration_fraction` of the step budget (SB3 DQN's names and schedule); per episode, as
    lecture notes 002 write it, with `epsilon_decay_episodes = [first, last]` (linear, after each of those
    episodes) or `epsilon_decay_rate` (multiplied after every episode), when exploration_fraction is unused. Greedy ties are broken at random
    while learning (lecture notes 000) and towards the lowest action when evaluated, so evaluations are deterministic."""

    def __init__(self, policy, env, seed: int | None = None, device: str = "cpu", verbose: int = 0,
                 learning_rate: float = 0.1, gamma: float = 0.99, exploration_initial_eps: float = 1.0,
                 exploration_final_eps: float = 0.05, exploration_fraction: float = 0.5, q_init: float = 0.0,
                 epsilon_decay_episodes: list[int] | None = None, epsilon_decay_rate: float | None = None):
        super().__init__(policy, env, seed=seed)
        check_episode_schedule(epsilon_decay_episodes, epsilon_decay_rate)
        self.epsilon_decay_episodes = None if epsilon_decay_episodes is None else [int(e) for e in epsilon_decay_episodes]
        self.epsilon_decay_rate = epsilon_decay_rate
        for name, v in (("learning_rate", learning_rate), ("gamma", gamma), ("exploration_initial_eps",
                        exploration_initial_eps), ("exploration_final_eps", exploration_final_eps),
                        ("exploration_fraction", exploration_fraction)):
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {v}")
        self.learning_rate, self.gamma, self.q_init = learning_rate, gamma, q_init
        self.exploration_initial_eps, self.exploration_final_eps = exploration_initial_eps, exploration_final_eps
        self.exploration_fraction = exploration_fraction
        self.q = None
        if env is not None:
            self.q = np.full((_n_states(self, "qlearning"), self.action_space.n), float(q_init))

    @property
    def epsilon(self) -> float:
        """The exploration rate now, by the schedule."""
        return self.current_epsilon()

    def current_epsilon(self) -> float:
        per_episode = self.per_episode(self.exploration_initial_eps, self.exploration_final_eps,
                                       self.epsilon_decay_episodes, self.epsilon_decay_rate)
        if per_episode is not None:
            return per_episode
        return self.linear(self.exploration_initial_eps, self.exploration_final_eps, self.exploration_fraction)

    def update(self, obs: int, action: int, reward: float, next_obs: int, terminated: bool) -> None:
        target = reward + (0.0 if terminated else self.gamma * self.q[next_obs].max())
        self.q[obs, action] += self.learning_rate * (target - self.q[obs, action])


class EpsilonGreedy(_TableAgent):
    """Lecture notes 000's bandit agent: sample-average value estimates per (state, arm), exploring with probability
    `epsilon` (constant, or decaying linearly to `exploration_final_eps` over `exploration_fraction` of training
    when that is given, or per episode with `epsilon_decay_episodes` / `epsilon_decay_rate` as QLearning). No bootstrapping: meant for bandits, where there is one state."""

    saved_arrays = ("q", "n")

    def __init__(self, policy, env, seed: int | None = None, device: str = "cpu", verbose: int = 0,
                 epsilon: float = 0.1, exploration_final_eps: float | None = None, exploration_fraction: float = 1.0,
                 q_init: float = 0.0, epsilon_decay_episodes: list[int] | None = None,
                 epsilon_decay_rate: float | None = None):
        super().__init__(policy, env, seed=seed)
        check_episode_schedule(epsilon_decay_episodes, epsilon_decay_rate)
        self.epsilon_decay_episodes = None if epsilon_decay_episodes is None else [int(e) for e in epsilon_decay_episodes]
        self.epsilon_decay_rate = epsilon_decay_rate
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1], got {epsilon}")
        self.epsilon, self.q_init = epsilon, q_init
        self.exploration_final_eps, self.exploration_fraction = exploration_final_eps, exploration_fraction
        self.q = self.n = None
        if env is not None:
            shape = (_n_states(self, "epsilon_greedy"), self.action_space.n)
            self.q, self.n = np.full(shape, float(q_init)), np.zeros(shape)

    def current_epsilon(self) -> float:
        per_episode = self.per_episode(self.epsilon, 0.0 if self.exploration_final_eps is None
                                       else self.exploration_final_eps, self.epsilon_decay_episodes,
                                       self.epsilon_decay_rate)
        if per_episode is not None:
            return per_episode
        if self.exploration_final_eps is None:
            return self.epsilon
        return self.linear(self.epsilon, self.exploration_final_eps, self.exploration_fraction)

    def update(self, obs: int, action: int, reward: float, next_obs: int, terminated: bool) -> None:
        self.n[obs, action] += 1
        self.q[obs, action] += (reward - self.q[obs, action]) / self.n[obs, action]


class ValueIterationAgent(Agent):
    """Plans on the env's exact model (`env.unwrapped.P`) by value iteration and acts greedily: zero env steps.
    `gamma` defaults to the env's own `default_gamma` (else 0.99)."""

    def __init__(self, policy, env, seed: int | None = None, device: str = "cpu", verbose: int = 0,
                 gamma: float | None = None, theta: float = 1e-10):
        super().__init__(policy, env, seed=seed)
        if gamma is not None and not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {gamma}")
        self.gamma, self.theta = gamma, theta
        self.q = None
        if env is not None:
            try:
                self.env.get_attr("P", indices=[0])
            except AttributeError:
                raise ValueError(f"value_iteration plans on an exact model (env.unwrapped.P), and "
                                 f"{self.env.get_attr('spec', indices=[0])[0].id} has none; use a course env "
                                 "(python -m harness.solve lists what it can solve)") from None

    def learn(self, total_timesteps: int, callback=None, progress_bar: bool = False, reset_num_timesteps: bool = True):
        (P,) = self.env.get_attr("P", indices=[0])
        gamma = self.gamma
        if gamma is None:
            gamma = self.env.get_attr("default_gamma", indices=[0])[0] if self.env.has_attr("default_gamma") else 0.99
        _, self.q, _ = dp.value_iteration(dp.model_from_P(P), gamma, theta=self.theta)
        self.total_timesteps = 0
        callback = self._setup_callback(callback, False)
        callback.on_training_start(locals(), globals())  # the evaluation at step 0 sees the optimal policy
        callback.on_training_end()
        return self

    def greedy(self, obs: int) -> int:
        return int(dp.greedy(self.q[[obs]])[0])


class RandomAgent(Agent):
    """Uniformly random actions, seeded; learns nothing and takes no training steps."""

    saved_arrays = ()

    def learn(self, total_timesteps: int, callback=None, progress_bar: bool = False, reset_num_timesteps: bool = True):
        callback = self._setup_callback(callback, False)
        callback.on_training_start(locals(), globals())
        callback.on_training_end()
        return self

    def choose(self, obs) -> int:
        return int(self.rng.integers(self.action_space.n))

    greedy = choose

    def action_probabilities(self, n_states: int) -> np.ndarray:
        n = self.action_space.n
        return np.full((n_states, n), 1.0 / n)
