"""SB3 callbacks the harness trains with: SB3's EvalCallback, recording every evaluation to the run folder."""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from harness.common.fileio import write_text
from harness.training.runfolder import EVAL_COLUMNS

# on_evaluation(timesteps, mean_return) -> False stops training (tuning uses it to prune; it may also raise).
EvaluationHook = Callable[[int, float], "bool | None"]


@dataclass(frozen=True)
class StopWhen:
    """Ends a run early, at the first evaluation whose mean return reaches `reward`, or once the run has taken
    `cpu_seconds` of CPU time or `timesteps` env steps (what tuning for time needs: a solved seed has nothing more
    to say, an unsolved one past the limit neither). Picklable, so a pool's child process can carry it."""

    reward: float | None = None
    cpu_seconds: float | None = None
    timesteps: int | None = None
    unless_at: float | None = None
    """The cpu_seconds / timesteps limits spare a run whose evaluation is at or above this (it may yet stay there)."""

    def __call__(self, timesteps: int, mean_return: float, cpu_seconds: float) -> bool:
        if self.reward is not None and mean_return >= self.reward:
            return True
        if self.unless_at is not None and mean_return >= self.unless_at:
            return False
        return ((self.cpu_seconds is not None and cpu_seconds >= self.cpu_seconds)
                or (self.timesteps is not None and timesteps >= self.timesteps))


class CurveEvalCallback(EvalCallback):
    """SB3's EvalCallback plus an evaluation before the first step (so curves start at t=0) and a clock for the
    time spent evaluating, which the run's training FPS leaves out."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.eval_seconds = 0.0

    def _on_training_start(self) -> None:
        if self.eval_freq > 0:
            self._on_step()  # n_calls == 0, so this evaluates the untrained policy

    def _on_step(self) -> bool:
        due = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
        start = time.perf_counter()
        result = super()._on_step()
        if due:
            self.eval_seconds += time.perf_counter() - start
        return result


class RecordEvaluation(BaseCallback):
    """Runs after each evaluation of its parent EvalCallback: rewrites evaluations.csv and calls the hook."""

    def __init__(self, csv_path: Path, on_evaluation: EvaluationHook | None = None,
                 clocks: tuple[float, float] | None = None, stop_when: StopWhen | None = None):
        super().__init__()
        self.stop_when = stop_when
        self.csv_path = Path(csv_path)
        # (time.perf_counter(), time.process_time()) when the run started: each row says how long it had taken
        self.clocks = clocks or (time.perf_counter(), time.process_time())
        self.clock: list[list[float]] = []  # [timesteps, wall seconds, CPU seconds] at the end of each evaluation
        self.on_evaluation = on_evaluation
        self.rows: list[dict] = []
        self.stopped = False  # True once the hook asked to stop training

    def _on_step(self) -> bool:
        parent = self.parent
        returns = np.asarray(parent.evaluations_results[-1], dtype=float)
        lengths = np.asarray(parent.evaluations_length[-1], dtype=float)
        row = {
            "timesteps": int(parent.evaluations_timesteps[-1]),
            # SB3 counts its gradient updates; a tabular agent makes one update per step
            "updates": int(getattr(self.model, "_n_updates", self.model.num_timesteps)),
            "mean_return": float(returns.mean()),
            "std_return": float(returns.std()),
            "mean_length": float(lengths.mean()),
            "std_length": float(lengths.std()),
            "returns": " ".join(f"{r:.6g}" for r in returns),
        }
        # kept apart from evaluations.csv, which stays a function of (experiment, seed) alone
        steps, mean = int(parent.evaluations_timesteps[-1]), float(returns.mean())
        self.clock.append([steps, round(time.perf_counter() - self.clocks[0], 3),
                           round(time.process_time() - self.clocks[1], 3)])
        self.rows.append(row)
        write_text(self.csv_path, pd.DataFrame(self.rows, columns=EVAL_COLUMNS).to_csv(index=False),
                   durable=False)  # made durable with the rest of the run folder, before `complete`
        if self.on_evaluation is not None and self.on_evaluation(row["timesteps"], row["mean_return"]) is False:
            self.stopped = True
        if self.stop_when is not None and steps > 0 and self.stop_when(steps, mean, self.clock[-1][2]):
            self.stopped = True
        return not self.stopped


class RecordSteps(BaseCallback):
    """Every training step's reward and the env's per-step `info` flags (the bandit's `optimal`: whether the pulled
    arm was a best one), saved compressed as steps.npz when training ends: arrays of shape (steps, n_envs)."""

    def __init__(self, npz_path: Path, flags: tuple[str, ...]):
        super().__init__()
        self.npz_path, self.flags = Path(npz_path), flags
        self.rewards: list[np.ndarray] = []
        self.values: dict[str, list[list[bool]]] = {f: [] for f in flags}

    def _on_step(self) -> bool:
        self.rewards.append(np.asarray(self.locals["rewards"], dtype=np.float32).reshape(-1))
        for f in self.flags:
            self.values[f].append([bool(info.get(f, False)) for info in self.locals["infos"]])
        return True

    def _on_training_end(self) -> None:
        import io

        from harness.common.fileio import write_bytes

        buf = io.BytesIO()
        arrays = {"reward": np.array(self.rewards, dtype=np.float32),
                  **{f: np.array(v, dtype=bool) for f, v in self.values.items()}}
        np.savez_compressed(buf, **arrays)
        write_bytes(self.npz_path, buf.getvalue())
