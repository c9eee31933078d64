"""The recycling robot of lecture notes 003 (Sutton & Barto, example 3.3): battery high or low; search, wait or recharge.

From high: search keeps it high with probability alpha (else low), paying r_search; wait stays high paying
r_wait; recharge stays high paying 0. From low: search keeps it low with probability beta, paying r_search, and
otherwise the battery dies: the robot is rescued (battery back to high) and pays `rescue` (-3); wait stays low
paying r_wait; recharge goes to high paying 0. A continuing task, cut by the time limit.
"""
from __future__ import annotations

import numpy as np

from envs.tabular import TabularEnv

HIGH, LOW = 0, 1
SEARCH, WAIT, RECHARGE = 0, 1, 2


class RecyclingRobotEnv(TabularEnv):
    def __init__(self, alpha: float = 0.7, beta: float = 0.4, r_search: float = 2.0, r_wait: float = 1.0,
                 rescue: float = -3.0, render_mode: str | None = None):
        for name, p in (("alpha", alpha), ("beta", beta)):
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {p}")
        self.alpha, self.beta = float(alpha), float(beta)
        self.default_gamma = 0.9
        self.r_search, self.r_wait, self.rescue = float(r_search), float(r_wait), float(rescue)
        P = {
            HIGH: {
                SEARCH: [(alpha, HIGH, r_search, False), (1 - alpha, LOW, r_search, False)],
                WAIT: [(1.0, HIGH, r_wait, False)],
                RECHARGE: [(1.0, HIGH, 0.0, False)],
            },
            LOW: {
                SEARCH: [(beta, LOW, r_search, False), (1 - beta, HIGH, rescue, False)],
                WAIT: [(1.0, LOW, r_wait, False)],
                RECHARGE: [(1.0, HIGH, 0.0, False)],
            },
        }
        P = {s: {a: [t for t in ts if t[0] > 0] for a, ts in acts.items()} for s, acts in P.items()}
        super().__init__(P, np.array([1.0, 0.0]), render_mode, action_names=["search", "wait", "recharge"])

    def state_label(self, s: int) -> str:
        return "high" if s == HIGH else "low"
