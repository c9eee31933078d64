"""Run folders: `results/runs/<name>/<config-id>/seed_<k>/`, each describing itself.

    experiment.toml   the resolved experiment (SB3 hyperparameter names, plain values)
    meta.json         seed, eval seeds, package versions, git commit, command line, host, start/end, wall, FPS, status
    evaluations.csv   one row per evaluation: timesteps, gradient updates so far, mean/std return, mean/std episode
                      length, the episode returns (a function of experiment and seed alone: no clock; meta.json's
                      `eval_clock` has each evaluation's [timesteps, wall seconds, CPU seconds] since the run started)
    monitor/          SB3 Monitor CSVs of the training envs (one per env; git keeps only the bandit's, for its regret)
    steps.npz         bandits only: every training step's reward and whether its arm was a best one (arrays of shape
                      (steps, n_envs): `reward`, `optimal`)
    final.json        final evaluation of the last policy: mean/std return over `final_eval_episodes` episodes
    model.zip         the trained model (ignored by git)
    complete          written last; a folder without it is not a result
"""
from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import socket
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from harness.common.errors import UserError
from harness.experiment.experiment import Experiment
from harness.experiment.files import read_toml

COMPLETE = "complete"
EXPERIMENT = "experiment.toml"
META = "meta.json"
EVALUATIONS = "evaluations.csv"
FINAL = "final.json"
STEPS = "steps.npz"
MODEL = "model.zip"
MONITOR_DIR = "monitor"
TENSORBOARD_DIR = "tensorboard"  # only when the experiment says tensorboard = true
EVAL_COLUMNS = ["timesteps", "updates", "mean_return", "std_return", "mean_length", "std_length", "returns"]


def runs_root(results: Path) -> Path:
    return Path(results) / "runs"


def run_dir(results: Path, exp: Experiment, seed: int) -> Path:
    return runs_root(results) / exp.name / exp.config_id() / f"seed_{seed}"


def is_complete(path: Path) -> bool:
    return (Path(path) / COMPLETE).is_file()


@contextlib.contextmanager
def lock(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on run folder `path` while training into it: a second command asked to train the
    same (experiment, config, seed) at the same time is refused instead of both writing one folder. The lock
    (flock on a file beside the folder) goes with the process, however it ends."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lock_path = path.parent / f".{path.name}.lock"
    with open(lock_path, "a+", encoding="utf-8") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "another process"
            raise UserError(f"{path} is being trained by {holder} right now; wait for it or stop it") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
        fh.flush()
        try:
            yield
        finally:
            fh.seek(0)
            fh.truncate()
            fcntl.flock(fh, fcntl.LOCK_UN)


def reset(path: Path) -> None:
    """Empty a run folder before (re)training into it, so nothing stale from an interrupted run survives."""
    path = Path(path)
    if path.exists():
        shutil.rmtree(path)
    path.mkdir(parents=True)


@dataclass
class Run:
    """A run folder read back from disk."""

    path: Path
    experiment: Experiment
    """The resolved experiment it was trained with (experiment.toml)."""
    meta: dict[str, Any]
    """meta.json: seed, evaluation seeds, versions, commit, command, machine, times, FPS, status."""
    final: dict[str, Any]
    """final.json: the final evaluation (and `exact` on envs with a model); empty until the run has one."""
    complete: bool
    """The `complete` marker is there (and so is final.json): the run is a result."""
    _evaluations: pd.DataFrame | None = field(default=None, repr=False, compare=False)

    @property
    def seed(self) -> int:
        return int(self.meta["seed"])

    def evaluations(self) -> pd.DataFrame:
        """evaluations.csv, read once per Run (reports over thousands of runs ask several times); a copy each call,
        so a caller may change it."""
        if self._evaluations is None:
            path = self.path / EVALUATIONS
            self._evaluations = pd.read_csv(path) if path.is_file() else _NO_EVALUATIONS
        return self._evaluations.copy(deep=False)


_NO_EVALUATIONS = pd.DataFrame(columns=EVAL_COLUMNS)  # runs with no periodic evaluation (eval_freq = 0)


def load_run(path: Path) -> Run:
    """Read one run folder. Raises ValueError (naming the folder) if it is corrupt."""
    path = Path(path)
    try:
        exp = Experiment.from_dict(read_toml(path / EXPERIMENT, "experiment file"))
        meta = json.loads((path / META).read_text())
        final = json.loads((path / FINAL).read_text()) if (path / FINAL).is_file() else {}
    except Exception as exc:  # corrupt folders are reported, never crash a report
        raise ValueError(f"corrupt run folder {path}: {exc}") from exc
    complete = is_complete(path) and bool(final)
    return Run(path=path, experiment=exp, meta=meta, final=final, complete=complete)


def iter_run_dirs(results: Path) -> Iterator[Path]:
    root = runs_root(results)
    if root.is_dir():
        yield from sorted(p for p in root.glob("*/*/seed_*") if p.is_dir())
