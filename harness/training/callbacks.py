"""SB3 callbacks the harness trains with: SB3's EvalCallback, recording every evaluation to the run folder."""
from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from harness.common.fileio import write_text
from harness.training.runfolder import EVAL_COLUMNS

# on_evaluation(timesteps, mean_return) -> False stops training (tuning uses it to prune; it may also raise).
EvaluationHook = Callable[[int, float], "bool | None"]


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

    def __init__(self, csv_path: Path, on_evaluation: EvaluationHook | None = None):
        super().__init__()
        self.csv_path = Path(csv_path)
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
        self.rows.append(row)
        write_text(self.csv_path, pd.DataFrame(self.rows, columns=EVAL_COLUMNS).to_csv(index=False))
        if self.on_evaluation is not None and self.on_evaluation(row["timesteps"], row["mean_return"]) is False:
            self.stopped = True
        return not self.stopped
