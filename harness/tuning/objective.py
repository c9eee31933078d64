"""What a tuning study maximises (or minimises), computed from run folders.

    [objective]
    metric = "last_evals"     # mean of the last `last` periodic evaluations (default; robust to one lucky eval)
    last = 3
    direction = "maximize"

Other metrics: "final" (the run's final evaluation, `final_eval_episodes` episodes of the last policy) and
"mean_evals" (the mean over every periodic evaluation: area under the learning curve, rewarding speed).
Evaluations of an untrained policy (step 0, and up to DQN's learning_starts) never count.

Tuning for time (SLM Lab's "efficiency"), always minimised:

    [objective]
    metric = "seconds_to"     # CPU seconds of the run's process to the end of its first evaluation >= threshold
    threshold = 475           # (or "steps_to": env steps to it)
    limit = 30                # seconds (steps) after which an unsolved run stops and counts as unsolved
    stay = true               # solved means: from that evaluation on, every evaluation and the final one >= it

A run that reaches the threshold within `limit` scores its seconds (steps); one that does not scores
`limit * (1 + shortfall)`, shortfall = (threshold - best evaluation) / |threshold| >= 0, so every unsolved run ranks
after every solved one, and closer misses first. Trial runs stop at their first evaluation >= threshold (nothing
more to learn about them) or at the limit, and are not pruned. With `stay = true` a run is solved at the first
evaluation from which it stays solved to the end of its budget (the final evaluation included): trial runs then
train their whole budget (stopping only past the limit while below the threshold), and a configuration that
solves fast and then falls over loses to one that solves a little later and holds. CPU seconds, not wall: on an idle core with one torch
thread they are the wall time, and they do not grow when several trials share the machine; validation retrains
at the full budget, so whether a configuration stays solved is seen there.

A trial's value is the mean over its seeds; each seed's value is recorded in the trial's user attributes.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from harness.common.errors import UserError
from harness.training import runfolder

if TYPE_CHECKING:  # SB3 and torch, imported only when a run is to stop early
    from harness.training.callbacks import StopWhen

METRICS = ("last_evals", "final", "mean_evals", "seconds_to", "steps_to")
TIME_METRICS = ("seconds_to", "steps_to")


@dataclass(frozen=True)
class Objective:
    """The study file's [objective] table."""

    metric: str = "last_evals"
    """last_evals (mean of the last `last` periodic evaluations), final (the final evaluation of the last policy)
    or mean_evals (mean of every periodic evaluation: the area under the learning curve)."""
    last: int = 3
    """How many periodic evaluations last_evals averages."""
    direction: str = "maximize"
    """maximize or minimize (seconds_to and steps_to: always minimize)."""
    threshold: float | None = None
    """seconds_to / steps_to: the mean evaluation return that counts as solved."""
    limit: float | None = None
    """seconds_to / steps_to: CPU seconds (env steps) after which an unsolved run stops and scores as unsolved."""
    stay: bool = False
    """seconds_to / steps_to: count a run solved only from the evaluation on which it stays solved to the end."""

    @property
    def for_time(self) -> bool:
        return self.metric in TIME_METRICS

    def describe(self) -> str:
        if self.metric == "last_evals":
            what = f"the mean of the last {self.last} evaluations"
        elif self.metric == "final":
            what = "the final evaluation of the last policy"
        elif self.metric == "mean_evals":
            what = "the mean of all evaluations (area under the learning curve)"
        else:
            unit = "CPU seconds" if self.metric == "seconds_to" else "env steps"
            what = f"the {unit} to the first evaluation >= {self.threshold:g}"
        if self.for_time:
            what += (" from which every evaluation and the final one stay >= it" if self.stay else "")
            what += f"; unsolved within {self.limit:,g}: {self.limit:,g} x (1 + shortfall)"
        return f"{self.direction} the mean over seeds of {what}"

    def stop_when(self) -> StopWhen | None:
        """How a tuning trial's run may stop early: solved, or past the limit (time metrics only)."""
        from harness.training.callbacks import StopWhen

        if not self.for_time:
            return None
        assert self.threshold is not None and self.limit is not None
        solved = None if self.stay else self.threshold  # staying solved is only known at the end
        spare = self.threshold if self.stay else None
        if self.metric == "seconds_to":
            return StopWhen(reward=solved, cpu_seconds=self.limit, unless_at=spare)
        return StopWhen(reward=solved, timesteps=int(self.limit), unless_at=spare)

    def to_threshold(self, curve: pd.DataFrame, clock: list | None, trained_after: int = 0,
                     final: dict | None = None) -> float:
        """seconds_to / steps_to of one run from its evaluations (and meta.json's eval_clock for seconds; with
        `stay`, final.json's final evaluation)."""
        assert self.threshold is not None and self.limit is not None
        curve = curve[curve["timesteps"] > max(trained_after, 0)]
        if curve.empty:
            raise ValueError(f"no evaluation after training started (step {trained_after:,})")
        if self.metric == "seconds_to":
            if not clock:
                raise ValueError("no eval_clock in meta.json (a run made before evaluations were timed)")
            cpu = {int(t): float(c) for t, _, c in clock}
            cost = curve["timesteps"].map(lambda t: cpu.get(int(t), math.inf))
        else:
            cost = curve["timesteps"].astype(float)
        solved = curve["mean_return"].astype(float) >= self.threshold
        if self.stay:  # solved from here to the end: every later evaluation too, and the final one
            held = solved[::-1].cummin()[::-1]
            final_ok = final is not None and float(final["mean_return"]) >= self.threshold
            solved = held & final_ok
        within = solved & (cost <= self.limit)
        if within.any():
            return float(cost[within].iloc[0])
        best = float(curve["mean_return"].max())
        shortfall = max(0.0, (self.threshold - best) / max(abs(self.threshold), 1e-9))
        return float(self.limit * (1 + shortfall))

    def of_curve(self, curve: pd.DataFrame, final: dict | None = None, trained_after: int = 0) -> float:
        """The metric of one run. Periodic evaluations at or before `trained_after` (step 0, DQN's learning_starts)
        judge an untrained policy and never count."""
        if self.for_time:
            raise ValueError(f"{self.metric} needs the run's clock: use of_run")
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
        if self.for_time:
            meta_path = path / runfolder.META
            clock = json.loads(meta_path.read_text()).get("eval_clock") if meta_path.is_file() else None
            value = self.to_threshold(curve, clock, trained_after, final)
        else:
            value = self.of_curve(curve, final, trained_after)
        if not math.isfinite(value):
            raise ValueError(f"objective is {value}")
        return value

    def better(self, a: float, b: float) -> bool:
        return a > b if self.direction == "maximize" else a < b


def parse_objective(table: dict[str, Any] | None) -> Objective:
    table = dict(table or {})
    keys = ("metric", "last", "direction", "threshold", "limit", "stay")
    unknown = set(table) - set(keys)
    if unknown:
        raise UserError(f"[objective]: unknown key(s) {', '.join(sorted(unknown))}; allowed: {', '.join(keys)}")
    if table.get("metric") in TIME_METRICS:
        if table.setdefault("direction", "minimize") != "minimize":
            raise UserError(f"[objective] metric {table['metric']} is minimised (seconds or steps to the threshold); "
                            f"remove direction = {table['direction']!r}")
        for key in ("threshold", "limit"):
            value = table.get(key)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise UserError(f"[objective] metric {table['metric']} needs {key} = a number, got {value!r}")
        if table["limit"] <= 0:
            raise UserError(f"[objective] limit must be > 0, got {table['limit']!r}")
        if not isinstance(table.get("stay", False), bool):
            raise UserError(f"[objective] stay must be true or false, got {table['stay']!r}")
    elif "threshold" in table or "limit" in table or "stay" in table:
        raise UserError("[objective] threshold, limit and stay belong to metric seconds_to or steps_to; "
                        f"metric is {table.get('metric', 'last_evals')!r}")
    obj = Objective(**table)
    if obj.metric not in METRICS:
        raise UserError(f"[objective] metric must be one of {', '.join(METRICS)}, got {obj.metric!r}")
    if not isinstance(obj.last, int) or isinstance(obj.last, bool) or obj.last < 1:
        raise UserError(f"[objective] last must be an integer >= 1, got {obj.last!r}")
    if obj.direction not in ("maximize", "minimize"):
        raise UserError(f"[objective] direction must be maximize or minimize, got {obj.direction!r}")
    return obj
