"""Indiana Jones's treasure knapsack of lecture notes 000, decided one item at a time.

Items are `[weight, value]` pairs (default: golden idol 3/4, peacock's eye 4/5, lost ark 7/8) and the bag holds
`capacity` (default 7). At step i the agent takes (1) or skips (0) item i; taking an item that does not fit skips
it and pays `overweight_reward` (default 0). The episode ends after the last item. Random instances: `n_items`
with `instance_seed` (weights 1-10, values 1-10, capacity half the total weight). State = (item, capacity left),
numbered i * (capacity + 1) + left, plus one terminal state.
"""
from __future__ import annotations

import numpy as np

from envs.tabular import TabularEnv

SEED_ITEMS = [[3, 4], [4, 5], [7, 8]]  # golden idol, peacock's eye, lost ark
SEED_CAPACITY = 7
SKIP, TAKE = 0, 1


class KnapsackEnv(TabularEnv):
    def __init__(self, items: list[list[float]] | None = None, capacity: int | None = None,
                 n_items: int | None = None, instance_seed: int = 0, overweight_reward: float = 0.0,
                 render_mode: str | None = None):
        if n_items is not None:
            if items is not None:
                raise ValueError("give either items or n_items (a random instance), not both")
            if int(n_items) < 1:
                raise ValueError(f"n_items must be >= 1, got {n_items}")
            rng = np.random.default_rng(instance_seed)
            items = rng.integers(1, 11, size=(int(n_items), 2)).tolist()
            capacity = int(sum(w for w, _ in items) // 2) if capacity is None else capacity
        items = SEED_ITEMS if items is None else items
        capacity = SEED_CAPACITY if capacity is None else capacity
        if not items or any(len(it) != 2 for it in items):
            raise ValueError(f"items must be a non-empty list of [weight, value] pairs, got {items}")
        if any(int(w) != w or w < 0 for w, _ in items):
            raise ValueError(f"item weights must be non-negative integers, got {[w for w, _ in items]}")
        if int(capacity) != capacity or capacity < 0:
            raise ValueError(f"capacity must be a non-negative integer, got {capacity}")
        self.items = [(int(w), float(v)) for w, v in items]
        self.capacity = int(capacity)
        self.default_gamma = 1.0  # episodes end after the last item
        n, C = len(self.items), self.capacity
        self.terminal = n * (C + 1)
        P = {}
        for i in range(n):
            w, v = self.items[i]
            last = i == n - 1
            for left in range(C + 1):
                s = i * (C + 1) + left
                nxt = lambda cap, i=i, last=last: self.terminal if last else (i + 1) * (C + 1) + cap  # noqa: E731
                take = ([(1.0, nxt(left - w), v, last)] if w <= left
                        else [(1.0, nxt(left), float(overweight_reward), last)])
                P[s] = {SKIP: [(1.0, nxt(left), 0.0, last)], TAKE: take}
        P[self.terminal] = {SKIP: [(1.0, self.terminal, 0.0, True)], TAKE: [(1.0, self.terminal, 0.0, True)]}
        isd = np.zeros(len(P))
        isd[C] = 1.0  # item 0, full capacity
        super().__init__(P, isd, render_mode, action_names=["skip", "take"])

    def state_label(self, s: int) -> str:
        if s == self.terminal:
            return "done"
        i, left = divmod(s, self.capacity + 1)
        return f"item {i}, {left} left"

    def _render_text(self) -> str:
        if self.s == self.terminal:
            return "all items decided\n"
        i, left = divmod(self.s, self.capacity + 1)
        w, v = self.items[i]
        return f"item {i} (weight {w}, value {v:g}); capacity left {left}\n"
