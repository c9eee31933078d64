"""Exact solutions of finite MDPs given as `P[s][a] = [(prob, next_state, reward, terminated), ...]` — the
convention of gymnasium's toy-text envs (FrozenLake, Taxi, CliffWalking) and of the course envs in `envs/`.

    value_iteration(model, gamma)          V*, Q*, a greedy optimal policy (discounted, infinite horizon)
    policy_evaluation(model, policy, gamma) V of a deterministic policy
    q_from_v(model, V, gamma)               Q from V
    policy_return(model, policy, horizon)   expected undiscounted return of a policy from the start distribution
                                            within `horizon` steps: what an evaluation of that policy measures
    optimal_return(model, horizon)          the best such return any policy can get (finite-horizon DP): the
                                            "optimum" learners are scored against
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np


@dataclass
class Model:
    """Dense arrays of a finite MDP: `R[s, a]` expected reward, `T[s, a, s']` probability of moving to s' and
    going on (transitions that terminate are left out, so T rows sum to 1 - P(terminate)), `isd` start distribution."""

    R: np.ndarray
    T: np.ndarray
    isd: np.ndarray

    @property
    def n_states(self) -> int:
        return self.R.shape[0]

    @property
    def n_actions(self) -> int:
        return self.R.shape[1]


def model_from_P(P: Any, isd: Any = None) -> Model:
    """Dense arrays from a toy-text model `P[s][a] = [(prob, next_state, reward, terminated), ...]`."""
    nS, nA = len(P), len(P[0])
    R = np.zeros((nS, nA))
    T = np.zeros((nS, nA, nS))
    for s in range(nS):
        for a in range(nA):
            for prob, s2, r, terminated in P[s][a]:
                R[s, a] += prob * r
                if not terminated:
                    T[s, a, s2] += prob
    isd = np.full(nS, 1.0 / nS) if isd is None else np.asarray(isd, dtype=float)
    return Model(R=R, T=T, isd=isd)


def has_model(env: gym.Env) -> bool:
    return hasattr(env.unwrapped, "P")


def model_of(env: gym.Env) -> Model:
    """The exact model of a gymnasium env exposing `unwrapped.P` (and `initial_state_distrib`, as toy-text does)."""
    u = env.unwrapped
    if not hasattr(u, "P"):
        raise ValueError(f"{env.spec.id if env.spec else u} has no exact model (env.unwrapped.P)")
    return model_from_P(u.P, getattr(u, "initial_state_distrib", None))


def time_limit(env: gym.Env) -> int | None:
    """The episode step limit of an env: its spec's max_episode_steps or a TimeLimit wrapper's."""
    e = env
    while True:
        if isinstance(e, gym.wrappers.TimeLimit):
            return e._max_episode_steps
        if not isinstance(e, gym.Wrapper):
            break
        e = e.env
    return env.spec.max_episode_steps if env.spec is not None else None


def terminal_states(model: Model) -> np.ndarray:
    """States where nothing can happen any more: every action ends the episode and pays nothing (a reached goal,
    a hole). No decision is made there."""
    return (model.T.sum(axis=2).sum(axis=1) == 0) & np.all(model.R == 0, axis=1)


def q_from_v(model: Model, V: np.ndarray, gamma: float) -> np.ndarray:
    return model.R + gamma * model.T @ V


def value_iteration(model: Model, gamma: float, theta: float = 1e-10,
                    max_iterations: int = 1_000_000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """V*, Q* and the greedy policy (lowest action index among ties). gamma = 1 is allowed when every policy
    ends its episodes (e.g. a living cost and reachable terminals); otherwise it may not converge."""
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1], got {gamma}")
    V = np.zeros(model.n_states)
    for _ in range(max_iterations):
        Q = q_from_v(model, V, gamma)
        V_new = Q.max(axis=1)
        if np.max(np.abs(V_new - V)) < theta:
            V = V_new
            break
        V = V_new
    else:
        raise RuntimeError(f"value iteration did not converge in {max_iterations} sweeps (gamma={gamma})")
    Q = q_from_v(model, V, gamma)
    return V, Q, greedy(Q)


def greedy(Q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Greedy actions; ties (within tol) go to the lowest action index, so results are reproducible."""
    best = Q.max(axis=1, keepdims=True)
    return np.argmax(Q >= best - tol, axis=1)


def finite_horizon_q(model: Model, horizon: int) -> np.ndarray:
    """Q_H(s, a): the best expected undiscounted return of taking a in s with `horizon` steps left, then acting
    optimally for the steps that remain (backward induction)."""
    V = np.zeros(model.n_states)
    for _ in range(horizon - 1):
        V = (model.R + model.T @ V).max(axis=1)
    return model.R + model.T @ V


def tie_break(Q: np.ndarray, by: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Greedy actions of Q; among Q's ties the greedy ones of `by` (then the lowest index)."""
    tied = Q >= Q.max(axis=1, keepdims=True) - tol
    masked = np.where(tied, by, -np.inf)
    return np.argmax(masked >= masked.max(axis=1, keepdims=True) - tol, axis=1)


def best_tied_policy(Q: np.ndarray, model: Model, horizon: int, tol: float = 1e-9,
                     max_work: float = 2e9) -> np.ndarray:
    """Among the policies greedy for Q (every action within tol of the best), one with a high expected return
    within `horizon` steps. At gamma = 1 many actions tie at V* = P(reach the goal eventually), while only some
    reach it within the time limit. Ties are broken by the finite-horizon value, or by the value discounted at
    1 - 1/horizon (sooner is better), whichever start does better; then one state's action at a time is switched
    while that raises the return (coordinate ascent; skipped when it would cost more than `max_work`
    multiply-adds). A local optimum over Q's greedy policies: `optimal_return` says what any policy can do."""
    soon, _ = _discounted_q(model, 1.0 - 1.0 / horizon)
    starts = [tie_break(Q, finite_horizon_q(model, horizon), tol), tie_break(Q, soon, tol)]
    policy = max(starts, key=lambda p: policy_return(model, p, horizon))
    tied = Q >= Q.max(axis=1, keepdims=True) - tol
    choices = [(s, np.flatnonzero(tied[s])) for s in range(model.n_states) if tied[s].sum() > 1]
    if not choices or sum(len(a) for _, a in choices) * horizon * model.n_states ** 2 > max_work:
        return policy
    best = policy_return(model, policy, horizon)
    improved = True
    while improved:
        improved = False
        for s, actions in choices:
            for a in actions:
                if a == policy[s]:
                    continue
                trial = policy.copy()
                trial[s] = a
                value = policy_return(model, trial, horizon)
                if value > best + 1e-12:
                    policy, best, improved = trial, value, True
    return policy


def _discounted_q(model: Model, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    _, Q, policy = value_iteration(model, gamma)
    return Q, policy


def policy_evaluation(model: Model, policy: np.ndarray, gamma: float) -> np.ndarray:
    """Exact V of a deterministic policy: solves (I - gamma T_pi) V = R_pi."""
    idx = np.arange(model.n_states)
    T_pi = model.T[idx, policy]
    R_pi = model.R[idx, policy]
    return np.linalg.solve(np.eye(model.n_states) - gamma * T_pi, R_pi)


def policy_return(model: Model, policy: np.ndarray, horizon: int) -> float:
    """Expected undiscounted return of a stationary policy from the start distribution, over at most `horizon`
    steps. `policy` is an action per state, or a (states, actions) matrix of action probabilities."""
    policy = np.asarray(policy)
    if policy.ndim == 1:
        idx = np.arange(model.n_states)
        T_pi, R_pi = model.T[idx, policy], model.R[idx, policy]
    else:
        T_pi, R_pi = np.einsum("sa,sat->st", policy, model.T), (policy * model.R).sum(axis=1)
    V = np.zeros(model.n_states)
    for _ in range(horizon):
        V = R_pi + T_pi @ V
    return float(model.isd @ V)


def optimal_return(model: Model, horizon: int) -> float:
    """The highest expected undiscounted return any policy can get from the start distribution within `horizon`
    steps (backward induction; the optimal policy may depend on the steps left)."""
    V = np.zeros(model.n_states)
    for _ in range(horizon):
        V = (model.R + model.T @ V).max(axis=1)
    return float(model.isd @ V)
