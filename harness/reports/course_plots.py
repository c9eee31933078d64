"""Pictures for the course's worlds: learned grid-world policies beside the DP optimum, the bandit's regret.

Both read run folders only: the greedy action in every state is in final.json (`exact.greedy_actions`), and the
bandit's per-episode pseudo-regret is a column of the training Monitor files. The DP solution is recomputed from
the env's model (planning, not training).
"""
from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import pandas as pd

import envs  # noqa: F401  (registers the course envs)
from harness.course import dp
from harness.experiment.envs import resolve_env_kwargs
from harness.reports.plots import _save, plt
from harness.reports.stats import bootstrap_ci, iqm

if TYPE_CHECKING:
    from harness.reports.rows import Group
from harness.training import runfolder

ARROWS = {"left": "←", "down": "↓", "right": "→", "up": "↑"}
LARGE = 100
"""Seeds in a row above which a picture's bootstrap band is drawn from fewer points and resamples."""


def is_grid_world(env_id: str, env_kwargs: dict) -> bool:
    env = gym.make(env_id, **resolve_env_kwargs(env_kwargs, 0))
    try:
        return all(hasattr(env.unwrapped, a) for a in ("cells", "grid", "nrow", "ncol", "action_names"))
    finally:
        env.close()


def majority_policy(seed_policies: list[list[int]]) -> tuple[list[int], list[int]]:
    """Per state, the action most seeds chose (ties to the lowest action) and how many seeds chose it."""
    actions, votes = [], []
    for choices in zip(*seed_policies):
        (a, n), = sorted(Counter(choices).items(), key=lambda kv: (-kv[1], kv[0]))[:1]
        actions.append(int(a))
        votes.append(int(n))
    return actions, votes


def optimal_actions(model: Any, actions: list[int], gamma: float) -> list[bool]:
    """Per state, whether `actions[s]` is optimal for the discount `gamma` (within 1e-6 of V*; terminal: True)."""
    V, Q, _ = dp.value_iteration(model, gamma)
    terminal = dp.terminal_states(model)
    return [bool(terminal[s] or Q[s, a] >= V[s] - 1e-6 * (1 + abs(V[s]))) for s, a in enumerate(actions)]


def grid_policies(env_id: str, env_kwargs: dict, learned: dict[str, list[list[int]]], title: str,
                  path: Path, gammas: dict[str, float] | None = None) -> Path:
    """The DP optimal policy over a heatmap of V*, then each learner's greedy policy (the majority over its seeds)
    over the same heatmap: black arrows where the action is optimal (within 1e-6 of V*), red where it is not. A
    learner whose own discount (`gammas[label]`) differs from the reference's is judged against the optimum for
    its own γ, and its panel says so: its task is another one, not a mistake."""
    env = gym.make(env_id, **env_kwargs)
    u = env.unwrapped
    model = dp.model_of(env)
    gamma = getattr(u, "default_gamma", 0.99)
    V, Q, pi = dp.value_iteration(model, gamma)
    terminal = dp.terminal_states(model)
    env.close()
    values = np.full((u.nrow, u.ncol), np.nan)
    for s, (r, c) in enumerate(u.cells):
        values[r, c] = V[s]
    panels: list[tuple[str, list[int], list[bool] | None, list[int] | None]] = [
        (f"DP optimal (value iteration, γ={gamma:g})", [int(a) for a in pi], None, None)]
    for label, policies in learned.items():
        actions, votes = majority_policy(policies)
        own = (gammas or {}).get(label)
        judged_at = own if own is not None else gamma
        whose = f"\njudged at its own γ={own:g}" if abs(judged_at - gamma) > 1e-12 else ""
        optimal = optimal_actions(model, actions, judged_at)
        free = [s for s in range(model.n_states) if not terminal[s]]
        n_ok = sum(optimal[s] for s in free)
        panels.append((f"{label}\n{n_ok}/{len(free)} states optimal (majority of {len(policies)} seeds){whose}",
                       actions, optimal, votes))
    ncols = min(len(panels), 4)
    nrows = -(-len(panels) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, (1.1 * u.nrow + 1.2) * nrows), squeeze=False)
    lo, hi = np.nanmin(values), np.nanmax(values)
    for ax, (name, actions, optimal, votes) in zip(axes.flat, panels):
        image = ax.imshow(values, cmap="Blues", vmin=lo - 0.1 * (hi - lo + 1e-9), vmax=hi)
        for s, (r, c) in enumerate(u.cells):
            if terminal[s]:
                ax.text(c, r, u.grid[r][c] if u.grid[r][c] not in (".", "S") else "end", ha="center",
                        va="center", fontsize=12, fontweight="bold", color="darkgreen" if V[s] >= 0 else "darkred")
                continue
            ok = True if optimal is None else optimal[s]
            arrow = ARROWS.get(u.action_names[actions[s]], u.action_names[actions[s]])
            ax.text(c, r - 0.08, arrow, ha="center", va="center", fontsize=20, color="black" if ok else "red")
            dark = (V[s] - lo) / (hi - lo + 1e-9) > 0.45  # light text on the darker cells, or it cannot be read
            small = "white" if dark else "dimgray"
            ax.text(c, r + 0.33, f"{V[s]:.3g}", ha="center", va="center", fontsize=7, color=small)
            if votes is not None:
                ax.text(c + 0.45, r - 0.42, f"{votes[s]}", ha="right", va="top", fontsize=6, color=small)
        _walls(ax, u, name, fontsize=8)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.8, label="V* (optimal value)")
    fig.suptitle(f"{title}: greedy policies. Red: not optimal (for V* at γ={gamma:g}, or for the learner's own γ "
                 "where its panel names one); small number: seeds choosing that action", fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


def monitor_episodes(run_path: Path) -> pd.DataFrame:
    """The training episodes of a run (every env's Monitor file), in the order they ended."""
    files = sorted((Path(run_path) / runfolder.MONITOR_DIR).glob("*.monitor.csv"))
    frames = [pd.read_csv(f, skiprows=1) for f in files]
    frames = [f for f in frames if not f.empty]
    if not frames:
        return pd.DataFrame(columns=["r", "l", "t"])
    return pd.concat(frames).sort_values("t", kind="stable").reset_index(drop=True)


def regret_curves(groups: list[Group]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per row with training episodes: (pulls grid, seeds x grid cumulative pseudo-regret)."""
    out = {}
    for g in groups:
        per_seed = []
        for run in g.runs:
            ep = monitor_episodes(run.path)
            if "regret" in ep and len(ep):
                per_seed.append((np.concatenate([[0], ep["l"].cumsum()]), np.concatenate([[0], ep["regret"].cumsum()])))
        if per_seed:
            end = min(x[-1] for x, _ in per_seed)
            grid = np.linspace(0, end, 101)
            out[f"{g.name} [{g.config_id}]"] = (grid, np.array([np.interp(grid, x, y) for x, y in per_seed]))
    return out


def bandit_regret(curves: dict[str, tuple[np.ndarray, np.ndarray]], random_per_pull: float | None, title: str,
                  path: Path) -> Path:
    """Cumulative pseudo-regret over training pulls: IQM across seeds with a 95% bootstrap band."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for label, (x, ys) in curves.items():
        mid = iqm(ys, axis=0)
        line, = ax.plot(x, mid, label=f"{label} (n={len(ys)})")
        if len(ys) > 1:
            # thousands of seeds (the testbed): the band at every 4th point from 1000 resamples draws the same
            # picture in a tenth of the time
            every, resamples = (4, 1000) if len(ys) > LARGE else (1, 2000)
            cols = list(range(1, ys.shape[1], every)) + ([ys.shape[1] - 1] if (ys.shape[1] - 2) % every else [])
            band = np.array([bootstrap_ci(ys[:, j], statistic=iqm, n_resamples=resamples) for j in cols])
            ax.fill_between(x[cols], band[:, 0], band[:, 1], color=line.get_color(), alpha=0.2)
    if random_per_pull is not None and curves:
        end = max(x[-1] for x, _ in curves.values())
        ax.plot([0, end], [0, random_per_pull * end], color="grey", linestyle="--", linewidth=1,
                label="uniformly random policy (expected)")
    ax.set_xlabel("training pulls")
    ax.set_ylabel("cumulative pseudo-regret (IQM over seeds)")
    ax.set_title(f"{title}: regret while learning (0 = always the best arm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    return _save(fig, path)


def living_reward_policies(env_id: str, env_kwargs: dict, rewards: list[float], path: Path,
                           gamma: float | None = None) -> Path:
    """Lecture notes 002's living-reward figure: the optimal policy of a grid world (arrows over a heatmap of V*),
    one panel per living reward, each solved by value iteration at the env's own gamma (1 for the 4x3 world)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(rewards), figsize=(4.2 * len(rewards), 3.6), squeeze=False)
    for ax, reward in zip(axes.flat, rewards):
        env = gym.make(env_id, **{**env_kwargs, "living_reward": reward})
        u = env.unwrapped
        model = dp.model_of(env)
        g = getattr(u, "default_gamma", 0.99) if gamma is None else gamma
        V, Q, _ = dp.value_iteration(model, g)
        pi = dp.greedy(Q)
        terminal = dp.terminal_states(model)
        env.close()
        values = np.full((u.nrow, u.ncol), np.nan)
        for s, (r, c) in enumerate(u.cells):
            values[r, c] = np.nan if terminal[s] else V[s]
        lo, hi = np.nanmin(values), np.nanmax(values)
        if hi - lo < 1e-9:  # every state worth the same (living reward 0 at gamma 1): one colour
            lo, hi = lo - 1.0, hi + 1.0
        ax.imshow(values, cmap="RdYlGn", alpha=0.55, vmin=lo, vmax=hi)  # pale, red low to green high: arrows readable
        for s, (r, c) in enumerate(u.cells):
            if terminal[s]:
                ax.text(c, r, u.grid[r][c], ha="center", va="center", fontsize=12, fontweight="bold",
                        color="darkred" if str(u.grid[r][c]).startswith("-") else "darkgreen",
                        bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8})
                continue
            ties = [a for a in range(Q.shape[1]) if Q[s, a] >= V[s] - 1e-9 * (1 + abs(V[s]))]
            arrow = "".join(str(ARROWS.get(u.action_names[a], u.action_names[a])) for a in ties) if len(ties) > 1 \
                else str(ARROWS.get(u.action_names[pi[s]], u.action_names[pi[s]]))
            ax.text(c, r - 0.08, arrow, ha="center", va="center", fontsize=20 if len(ties) == 1 else 11)
            ax.text(c, r + 0.33, f"{V[s]:.3g}", ha="center", va="center", fontsize=7, color="dimgray")
        _walls(ax, u, f"living reward R(s) = {reward:g}", fontsize=10)
    fig.suptitle(f"{env_id}{' ' + str(env_kwargs) if env_kwargs else ''}: optimal policies by value iteration (γ = "
                 f"{g:g}; several arrows: tied actions; small number: V*)", fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


def _walls(ax: Any, u: Any, title: str, fontsize: int) -> None:
    """A grid panel's finishing: its walls ('#' cells) in grey, no ticks, its title."""
    import matplotlib.pyplot as plt

    for r in range(u.nrow):
        for c in range(u.ncol):
            if u.grid[r][c] == "#":
                ax.add_patch(plt.Rectangle((c - 0.5, r - 0.5), 1, 1, color="dimgray"))
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=fontsize)
