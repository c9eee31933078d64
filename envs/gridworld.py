"""Grid worlds from a layout: the 4x3 world of lecture notes 004 (Russell & Norvig) and the six-state grid of lecture notes 002.

A layout is rows separated by newlines or '/', cells separated by spaces:
    .   free cell            #   wall
    S   start cell (free)    a number, e.g. +1 or -1 or 100: a terminal cell paying that reward on entry
Each step from a non-terminal cell pays `living_reward`; entering a terminal cell also pays its reward and ends
the episode. A move goes the intended way with probability 1 - noise and each perpendicular way with noise / 2;
moving into a wall or off the grid leaves the agent where it is. Start: uniform over the S cells (or over every
free cell if there is none). Actions follow FrozenLake: 0 left, 1 down, 2 right, 3 up.
"""
from __future__ import annotations

import numpy as np

from envs.tabular import TabularEnv

LEFT, DOWN, RIGHT, UP = 0, 1, 2, 3
MOVES = {LEFT: (0, -1), DOWN: (1, 0), RIGHT: (0, 1), UP: (-1, 0)}
ARROWS = {LEFT: "←", DOWN: "↓", RIGHT: "→", UP: "↑"}
PERPENDICULAR = {LEFT: (UP, DOWN), RIGHT: (UP, DOWN), UP: (LEFT, RIGHT), DOWN: (LEFT, RIGHT)}

PRESETS = {
    # Lecture notes 004: wall at column 2, row 2 counting from the bottom-left; +1 top-right, -1 below it; start bottom-left.
    "russell_norvig": {"layout": ". . . +1 / . # . -1 / S . . .", "noise": 0.2, "living_reward": -0.04},
    # Lecture notes 002: S1 S2 S3 / S4 S5 S6, +100 at S6, deterministic moves, no living reward; episodes start in S1.
    "six_state": {"layout": "S . . / . . +100", "noise": 0.0, "living_reward": 0.0},
    # Lecture notes 002's "another grid world": the flag (+1) top-right, the fire (-1) below it, on the 4x3 grid of
    # the CS188 gridworld.py its run command uses; moves as in its worked updates (deterministic), step penalty 0.
    "flag_fire": {"layout": ". . . +1 / . # . -1 / S . . .", "noise": 0.0, "living_reward": 0.0},
}


def parse_layout(layout: str) -> list[list[str]]:
    rows = [r.split() for r in layout.replace("/", "\n").strip().splitlines() if r.strip()]
    if not rows or any(len(r) != len(rows[0]) for r in rows):
        raise ValueError(f"layout rows must all have the same number of cells, got {[len(r) for r in rows]}")
    for r in rows:
        for cell in r:
            if cell not in (".", "#", "S") and not _is_number(cell):
                raise ValueError(f"layout cell {cell!r} is not one of '.', '#', 'S' or a number (terminal reward)")
    return rows


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


class GridWorldEnv(TabularEnv):

    def __init__(self, layout: str = "russell_norvig", noise: float | None = None,
                 living_reward: float | None = None, render_mode: str | None = None):
        preset = PRESETS.get(layout)
        if preset is None and "." not in layout and "S" not in layout:
            raise ValueError(f"unknown layout preset {layout!r}; presets: {', '.join(PRESETS)} (or a layout string)")
        self.preset = layout if preset else None
        grid = parse_layout(preset["layout"] if preset else layout)
        noise = float((preset or {}).get("noise", 0.0) if noise is None else noise)
        living_reward = float((preset or {}).get("living_reward", 0.0) if living_reward is None else living_reward)
        if not 0.0 <= noise <= 1.0:
            raise ValueError(f"noise must be in [0, 1], got {noise}")
        self.grid, self.noise, self.living_reward = grid, noise, living_reward
        # the discount each preset is taught with: Russell & Norvig use 1, lecture notes 002's six-state grid 0.5 and
        # its flag-and-fire grid 0.9
        self.default_gamma = {"russell_norvig": 1.0, "six_state": 0.5, "flag_fire": 0.9}.get(layout, 0.99)
        self.nrow, self.ncol = len(grid), len(grid[0])
        self.cells = [(r, c) for r in range(self.nrow) for c in range(self.ncol) if grid[r][c] != "#"]
        self.index = {rc: i for i, rc in enumerate(self.cells)}
        self.terminal_reward = {i: float(grid[r][c]) for i, (r, c) in enumerate(self.cells) if _is_number(grid[r][c])}
        starts = [i for i, (r, c) in enumerate(self.cells) if grid[r][c] == "S"]
        if not starts:
            starts = [i for i in range(len(self.cells)) if i not in self.terminal_reward]
        if not starts:
            raise ValueError("layout has no free cell to start from")
        isd = np.zeros(len(self.cells))
        isd[starts] = 1.0 / len(starts)
        super().__init__(self._model(), isd, render_mode, action_names=["left", "down", "right", "up"])

    def _move(self, s: int, a: int) -> int:
        r, c = self.cells[s]
        dr, dc = MOVES[a]
        nxt = (r + dr, c + dc)
        return self.index.get(nxt, s)  # walls and the edge are absent from the index: stay put

    def _model(self):
        P = {}
        for s in range(len(self.cells)):
            P[s] = {}
            for a in MOVES:
                if s in self.terminal_reward:
                    P[s][a] = [(1.0, s, 0.0, True)]
                    continue
                outcomes: dict[int, float] = {}
                for direction, prob in [(a, 1.0 - self.noise), *[(p, self.noise / 2) for p in PERPENDICULAR[a]]]:
                    if prob > 0:
                        nxt = self._move(s, direction)
                        outcomes[nxt] = outcomes.get(nxt, 0.0) + prob
                P[s][a] = [(prob, nxt, self.living_reward + self.terminal_reward.get(nxt, 0.0),
                            nxt in self.terminal_reward) for nxt, prob in outcomes.items()]
        return P

    def state_label(self, s: int) -> str:
        r, c = self.cells[s]
        return f"{r},{c}"

    def grid_picture(self, cell_text) -> str:
        """Rows of text, one cell each: walls as '#', terminals as their reward, others as cell_text(state)."""
        out = []
        for r in range(self.nrow):
            row = []
            for c in range(self.ncol):
                if self.grid[r][c] == "#":
                    row.append("#")
                else:
                    s = self.index[(r, c)]
                    row.append(f"{self.terminal_reward[s]:+g}" if s in self.terminal_reward else cell_text(s))
            out.append(" ".join(f"{x:>6}" for x in row))
        return "\n".join(out)

    def _cell_colours(self) -> np.ndarray:
        img = np.full((self.nrow, self.ncol, 3), 235, dtype=np.uint8)
        for r in range(self.nrow):
            for c in range(self.ncol):
                if self.grid[r][c] == "#":
                    img[r, c] = (60, 60, 60)
                elif (s := self.index[(r, c)]) in self.terminal_reward:
                    img[r, c] = (60, 180, 75) if self.terminal_reward[s] > 0 else (220, 60, 60)
        r, c = self.cells[self.s]
        img[r, c] = (40, 90, 220)
        return img

    def _render_text(self) -> str:
        pic = self.grid_picture(lambda s: "A" if s == self.s else ".")
        if self.s in self.terminal_reward:
            pic += f"\n(agent in terminal cell {self.state_label(self.s)})"
        return pic + "\n"
