"""What a tuning study maximises (or minimises), computed from run folders.

    [objective]
    metric = "last_evals"     # mean of the last `last` periodic evaluations (default; robust to one lucky eval)
    last = 3
    direction = "maximize"

Other metrics: "final" (the run's final evaluation, `final_eval_episodes` episodes of the last policy) and
"mean_evals" (the mean over every periodic evaluation: area under the learning curve, rewarding speed).
Evaluations of an untrained policy (step 0, and up to DQN's learning_starts) never count.
A trial's value is the mean over its seeds; each seed's value is recorded in the trial's user attributes.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from harness.common.errors import UserError
from harness.training import runfolder

METRICS = ("last_evals", "final", "mean_evals")


@dataclass(frozen=True)
class Objective:
    """The study file's [objective] table."""

    metric: str = "last_evals"
    """last_evals (mean of the last `last` periodic evaluations), final (the final evaluation of the last policy)
    or mean_evals (mean of every periodic evaluation: the area under the learning curve)."""
    last: int = 3
    """How many periodic evaluations last_evals averages."""
    direction: str = "maximize"
    """maximize or minimize."""

    def describe(self) -> str:
        what = {"last_evals": f"the mean of the last {self.last} evaluations",
                "final": "the final evaluation of the last policy",
                "mean_evals": "the mean of all evaluations (area under the learning curve)"}[self.metric]
        return f"{self.direction} the mean over seeds of {what}"

    def of_curve(self, curve: pd.DataFrame, final: dict | None = None, trained_after: int = 0) -> float:
        """The metric of one run. Periodic evaluations at or before `trained_after` (step 0, DQN's learning_starts)
        judge an untrained policy and never count."""
        if self.metric == "final":
            if final is None:
                raise ValueError("no final evaluation")
            return float(final["mean_return"])
        curve = curve[curve["timesteps"] > max(trained_after, 0)]
        if curve.empty:
            raise ValueError(f"no evaluation after training started (step {trained_after:,})")
        values = curve["mean_return"].astype(float)
        if self.metric == "last_evals":
            values = values.iloc[-self.last:]
        return float(values.mean())

    def of_run(self, path: Path, trained_after: int = 0) -> float:
        path = Path(path)
        curve = pd.read_csv(path / runfolder.EVALUATIONS)
        final_path = path / runfolder.FINAL
        final = json.loads(final_path.read_text()) if final_path.is_file() else None
        value = self.of_curve(curve, final, trained_after)
        if not math.isfinite(value):
            raise ValueError(f"objective is {value}")
        return value

    def better(self, a: float, b: float) -> bool:
        return a > b if self.direction == "maximize" else a < b


def parse_objective(table: dict[str, Any] | None) -> Objective:
    table = dict(table or {})
    unknown = set(table) - {"metric", "last", "direction"}
    if unknown:
        raise UserError(f"[objective]: unknown key(s) {', '.join(sorted(unknown))}; allowed: metric, last, direction")
    obj = Objective(**table)
    if obj.metric not in METRICS:
        raise UserError(f"[objective] metric must be one of {', '.join(METRICS)}, got {obj.metric!r}")
    if not isinstance(obj.last, int) or isinstance(obj.last, bool) or obj.last < 1:
        raise UserError(f"[objective] last must be an integer >= 1, got {obj.last!r}")
    if obj.direction not in ("maximize", "minimize"):
        raise UserError(f"[objective] direction must be maximize or minimize, got {obj.direction!r}")
    return obj
