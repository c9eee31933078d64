"""Exact scores for envs with a model: what the trained policy is worth, next to the optimum and a random policy.

For an env exposing `unwrapped.P` (every course env, FrozenLake, Taxi, CliffWalking) the expected return of the
trained agent's deterministic policy is computed exactly from the model, with no sampling noise, over the env's
time limit. Run folders record it in final.json beside the DP optimum, so reports can show "% of optimal".
"""
from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from harness.course import dp


def policy_matrix(agent: Any, n_states: int, n_actions: int) -> np.ndarray:
    """(states, actions) action probabilities of the agent's evaluation policy: its own if it declares them
    (`action_probabilities`, e.g. the random agent), else one-hot of `predict(s, deterministic=True)`."""
    if hasattr(agent, "action_probabilities"):
        return np.asarray(agent.action_probabilities(n_states), dtype=float)
    actions, _ = agent.predict(np.arange(n_states), deterministic=True)
    pi = np.zeros((n_states, n_actions))
    pi[np.arange(n_states), np.asarray(actions).reshape(-1)] = 1.0
    return pi


def exact_scores(env_id: str, env_kwargs: dict[str, Any], agent: Any) -> dict[str, Any] | None:
    """The exact expected returns within the env's time limit of the agent's policy, of the best possible policy
    and of the uniformly random one, with `normalised_score` = (policy - random) / (optimal - random) and
    `fraction_of_optimal` = policy / optimal (when optimal > 0). None when the env has no model or time limit."""
    env = gym.make(env_id, **env_kwargs)
    try:
        horizon = dp.time_limit(env)
        if not dp.has_model(env) or horizon is None:
            return None
        model = dp.model_of(env)
        optimal = dp.optimal_return(model, horizon)
        uniform = np.full((model.n_states, model.n_actions), 1.0 / model.n_actions)
        random_return = dp.policy_return(model, uniform, horizon)
        pi = policy_matrix(agent, model.n_states, model.n_actions)
        ours = dp.policy_return(model, pi, horizon)
        span = optimal - random_return
        out = {
            "horizon": horizon, "optimal_return": optimal, "random_return": random_return, "policy_return": ours,
            "normalised_score": (ours - random_return) / span if abs(span) > 1e-12 else None,
            "fraction_of_optimal": ours / optimal if optimal > 1e-12 else None,
        }
        if np.all(pi.max(axis=1) == 1.0):  # deterministic: the action in every state, for the policy pictures
            out["greedy_actions"] = pi.argmax(axis=1).astype(int).tolist()
        return out
    finally:
        env.close()
