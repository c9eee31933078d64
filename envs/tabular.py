"""Shared base of the course's worlds: a finite MDP with its exact model.

`P[s][a]` is a list of `(prob, next_state, reward, terminated)`, the convention gymnasium's toy-text envs
(FrozenLake, Taxi, CliffWalking) expose, so one dynamic-programming solver (harness.course.dp) serves ours and theirs.
Rewards in `P` are expected rewards; an env whose rewards are random (the bandits) samples them in `step`.
"""
from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

Transition = tuple[float, int, float, bool]


class TabularEnv(gym.Env):
    """A discrete MDP: subclasses fill `P`, `initial_state_distrib` and labels, and may override `_sample_reward`."""

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}
    CELL = 32  # pixels per cell in rgb_array pictures

    def __init__(self, P: dict[int, dict[int, list[Transition]]], initial_state_distrib: np.ndarray,
                 render_mode: str | None = None, action_names: list[str] | None = None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.P = P
        self.nS = len(P)
        self.nA = len(P[0])
        isd = np.asarray(initial_state_distrib, dtype=float)
        if isd.shape != (self.nS,) or not np.isclose(isd.sum(), 1.0) or (isd < 0).any():
            raise ValueError("initial_state_distrib must be a probability vector over the states")
        self.initial_state_distrib = isd
        self.observation_space = spaces.Discrete(self.nS)
        self.action_space = spaces.Discrete(self.nA)
        self.render_mode = render_mode
        self.action_names = action_names or [str(a) for a in range(self.nA)]
        self.s = 0
        self.lastaction: int | None = None
        _check_model(P, self.nS, self.nA)

    # ---- gymnasium API ---------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.s = int(self.np_random.choice(self.nS, p=self.initial_state_distrib))
        self.lastaction = None
        return self.s, {"prob": 1.0}

    def step(self, action):
        action = int(action)
        if not 0 <= action < self.nA:
            raise ValueError(f"action must be in 0..{self.nA - 1}, got {action}")
        transitions = self.P[self.s][action]
        i = 0 if len(transitions) == 1 else _categorical(self.np_random, [t[0] for t in transitions])
        prob, s_next, reward, terminated = transitions[i]
        reward = self._sample_reward(self.s, action, s_next, reward)
        self.s, self.lastaction = int(s_next), action
        return self.s, float(reward), bool(terminated), False, {"prob": float(prob)}  # plain floats: SB3 deep-copies infos

    def render(self):
        if self.render_mode == "ansi":
            return self._render_text()
        if self.render_mode == "rgb_array":
            return self._render_rgb()
        return None

    # ---- for subclasses ---------------------------------------------------------------------------------------
    def _sample_reward(self, s: int, a: int, s_next: int, expected: float) -> float:
        return expected

    def _render_text(self) -> str:
        last = "" if self.lastaction is None else f" (last action: {self.action_names[self.lastaction]})"
        return f"state {self.state_label(self.s)}{last}\n"

    def _cell_colours(self) -> np.ndarray:
        """(rows, cols, 3) uint8 colours, one cell per state; the default is a row of states, the agent's blue."""
        img = np.full((1, self.nS, 3), 230, dtype=np.uint8)
        img[0, self.s] = (40, 90, 220)
        return img

    def _render_rgb(self) -> np.ndarray:
        cells = self._cell_colours()
        img = np.repeat(np.repeat(cells, self.CELL, axis=0), self.CELL, axis=1)
        img[:: self.CELL, :] = img[:, :: self.CELL] = 120  # grid lines
        return img

    def state_label(self, s: int) -> str:
        """How reports and `harness.solve --format json` name a state."""
        return str(s)


def _categorical(rng: np.random.Generator, probs: list[float]) -> int:
    if len(probs) == 1:
        return 0
    return int(np.searchsorted(np.cumsum(probs), rng.random() * sum(probs), side="right").clip(0, len(probs) - 1))


def _check_model(P, nS: int, nA: int) -> None:
    for s in range(nS):
        if len(P[s]) != nA:
            raise ValueError(f"P[{s}] has {len(P[s])} actions, expected {nA}")
        for a in range(nA):
            total = sum(t[0] for t in P[s][a])
            if not np.isclose(total, 1.0):
                raise ValueError(f"P[{s}][{a}] probabilities sum to {total}, not 1")
            for _, s2, _, _ in P[s][a]:
                if not 0 <= s2 < nS:
                    raise ValueError(f"P[{s}][{a}] leads to state {s2}, outside 0..{nS - 1}")
