"""The five-room house escape of lecture notes 000: rooms 0-4, room 5 is outside (the goal). Action a = go to room a."""
from __future__ import annotations

import numpy as np

from envs.tabular import TabularEnv

# R[s][a]: reward for moving from room s to room a; -1 = no door (lecture notes 000's reward matrix).
SEED_R = [
    [-1, -1, -1, -1, 0, -1],
    [-1, -1, -1, 0, -1, 100],
    [-1, -1, -1, 0, -1, -1],
    [-1, 0, 0, -1, 0, -1],
    [0, -1, -1, 0, -1, 100],
    [-1, 0, -1, -1, 0, 100],
]
NO_DOOR = -1


class RoomsEnv(TabularEnv):
    """Rooms: a move through a door goes to that room with the matrix's reward; a move through no door leaves
    the agent where it is with `no_door_reward`. The episode ends on reaching room `goal`. Start: uniform over
    every room but the goal."""

    def __init__(self, R: list[list[float]] | None = None, goal: int = 5, no_door_reward: float = 0.0,
                 render_mode: str | None = None):
        R = SEED_R if R is None else R
        n = len(R)
        if n < 2 or any(len(row) != n for row in R):
            raise ValueError(f"R must be a square matrix with at least 2 rooms, got {len(R)} rows")
        if not 0 <= goal < n:
            raise ValueError(f"goal must be a room in 0..{n - 1}, got {goal}")
        self.R, self.goal = [list(map(float, row)) for row in R], goal
        self.default_gamma = 0.8  # lecture notes 000's worked example
        P = {}
        for s in range(n):
            P[s] = {}
            for a in range(n):
                if s == goal:  # absorbing; never reached in an episode, kept for the solver
                    P[s][a] = [(1.0, s, 0.0, True)]
                elif R[s][a] == NO_DOOR:
                    P[s][a] = [(1.0, s, float(no_door_reward), False)]
                else:
                    P[s][a] = [(1.0, a, float(R[s][a]), a == goal)]
        isd = np.array([0.0 if s == goal else 1.0 for s in range(n)])
        super().__init__(P, isd / isd.sum(), render_mode, action_names=[f"go to {a}" for a in range(n)])

    def _render_text(self) -> str:
        doors = [a for a in range(len(self.R)) if self.R[self.s][a] != NO_DOOR and a != self.s]
        where = "outside" if self.s == self.goal else f"in room {self.s}, doors to rooms {doors}"
        last = "" if self.lastaction is None else f" (last action: go to {self.lastaction})"
        return f"{where}{last}\n"
