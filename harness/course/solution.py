"""Exact solutions of an env with a model (the course envs; gymnasium's FrozenLake-v1, CliffWalking, Taxi): V*, Q*,
the greedy optimal policy (as arrows on grid worlds) and the expected undiscounted return within the env's time
limit, for that policy and for the best possible one. What `python -m harness.solve` prints.
"""
from __future__ import annotations

from typing import Any

import gymnasium as gym

from harness.common.errors import UserError
from harness.course import dp

TOY_TEXT_ACTIONS = {
    "FrozenLakeEnv": ["left", "down", "right", "up"],
    "CliffWalkingEnv": ["up", "right", "down", "left"],
    "TaxiEnv": ["south", "north", "east", "west", "pickup", "dropoff"],
}
ARROW_OF = {"left": "←", "down": "↓", "right": "→", "up": "↑"}


def action_names(env: gym.Env) -> list[str]:
    u = env.unwrapped
    names = getattr(u, "action_names", None) or TOY_TEXT_ACTIONS.get(type(u).__name__)
    return list(names) if names else [str(a) for a in range(env.action_space.n)]


def grid_shape(env: gym.Env) -> tuple[int, int] | None:
    """(rows, cols) when states are grid cells numbered row-major (FrozenLake, CliffWalking), else None."""
    u = env.unwrapped
    if type(u).__name__ == "FrozenLakeEnv":
        return u.nrow, u.ncol
    if type(u).__name__ == "CliffWalkingEnv":
        return tuple(u.shape)
    return None


def state_labels(env: gym.Env) -> list[str]:
    u = env.unwrapped
    n = env.observation_space.n
    if hasattr(u, "state_label"):
        return [u.state_label(s) for s in range(n)]
    if (shape := grid_shape(env)) is not None:
        return [f"{s // shape[1]},{s % shape[1]}" for s in range(n)]
    return [str(s) for s in range(n)]


def policy_picture(env: gym.Env, policy: list[int | None]) -> str | None:
    """Arrows on the grid for grid worlds; None for other envs."""
    u = env.unwrapped
    names = action_names(env)
    def arrow(s: int) -> str:
        return "·" if policy[s] is None else ARROW_OF.get(names[policy[s]], names[policy[s]])

    if hasattr(u, "grid_picture"):
        return u.grid_picture(arrow)
    if (shape := grid_shape(env)) is not None:
        desc = getattr(u, "desc", None)
        rows = []
        for r in range(shape[0]):
            cells = []
            for c in range(shape[1]):
                s = r * shape[1] + c
                tile = desc[r][c].decode() if desc is not None else ""
                cells.append(tile if tile in ("H", "G") else arrow(s))
            rows.append(" ".join(f"{x:>2}" for x in cells))
        return "\n".join(rows)
    return None


def solve(env: gym.Env, gamma: float | None = None) -> dict[str, Any]:
    """Everything `harness.solve` prints, as plain data."""
    if not dp.has_model(env):
        raise UserError(f"{env.spec.id if env.spec else env} has no exact model (env.unwrapped.P); "
                        "harness.solve works on the course envs, FrozenLake-v1, CliffWalking and Taxi")
    gamma = getattr(env.unwrapped, "default_gamma", 0.99) if gamma is None else gamma
    if not 0.0 <= gamma <= 1.0:
        raise UserError(f"gamma must be in [0, 1] (a discount factor), got {gamma}")
    model = dp.model_of(env)
    V, Q, policy = dp.value_iteration(model, gamma)
    horizon = dp.time_limit(env)
    if horizon is not None:
        policy = dp.best_tied_policy(Q, model, horizon)
    labels, names = state_labels(env), action_names(env)
    terminal = dp.terminal_states(model)
    out = {
        "env_id": env.spec.id if env.spec else None,
        "gamma": gamma,
        "time_limit": horizon,
        "V": {labels[s]: float(V[s]) for s in range(model.n_states)},
        "Q": {labels[s]: {names[a]: float(Q[s, a]) for a in range(model.n_actions)} for s in range(model.n_states)},
        "policy": {labels[s]: (None if terminal[s] else names[policy[s]]) for s in range(model.n_states)},
        "start_value": float(model.isd @ V),
    }
    if horizon is not None:
        out["policy_return"] = dp.policy_return(model, policy, horizon)
        out["optimal_return"] = dp.optimal_return(model, horizon)
    return out


def format_text(env: gym.Env, result: dict[str, Any]) -> str:
    labels = list(result["V"])
    names = list(next(iter(result["Q"].values())))
    policy = [None if result["policy"][label] is None else names.index(result["policy"][label]) for label in labels]
    lines = [f"{result['env_id']}: gamma {result['gamma']:g}, time limit {result['time_limit']}", ""]
    picture = policy_picture(env, policy)
    if picture:
        lines += ["optimal policy:", picture, ""]
    width = max(len("state"), *(len(label) for label in labels))  # the header's own width counts too
    lines.append(f"{'state':<{width}}  {'V*':>10}  " + "  ".join(f"{'Q*(' + n + ')':>12}" for n in names)
                 + "  policy")
    for label in labels:
        q = result["Q"][label]
        lines.append(f"{label:<{width}}  {result['V'][label]:>10.4f}  " + "  ".join(f"{q[n]:>12.4f}" for n in names)
                     + f"  {result['policy'][label] or '(terminal)'}")
    lines.append("")
    lines.append(f"discounted value of the start distribution: {result['start_value']:.4f}")
    if "policy_return" in result:
        lines.append(f"expected return within {result['time_limit']} steps (undiscounted, from the start "
                     f"distribution): this policy {result['policy_return']:.4f}, best possible "
                     f"{result['optimal_return']:.4f}")
        if result["policy_return"] < result["optimal_return"] - 1e-6:
            lines.append(f"  the best possible needs a policy that changes with the steps left (backward induction "
                         f"over the {result['time_limit']}-step limit); of the policies optimal at gamma "
                         f"{result['gamma']:g} (ties broken for the time limit), none found reaches it.")
    return "\n".join(lines)
