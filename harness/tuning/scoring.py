"""The one job the race, validation and ablation share: train these configurations on these seeds and score every
run with the study's objective; one record type (`Scored`) and one JSON codec for what they keep.

Runs go through the one pool on long-lived worker processes into the stage's folder of the study
(results/studies/<study>/<stage>/runs/...), never results/runs (whose folders may be published): a fresh clone
trains them, and a command that stops part-way resumes from the runs that completed.
"""
from __future__ import annotations

import dataclasses
import json
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import pandas as pd

from harness.experiment.evaluations import learning_starts
from harness.experiment.experiment import Experiment
from harness.reports.stats import bootstrap_ci
from harness.training import runfolder
from harness.training.pool import run_many
from harness.tuning.config import TuneConfig

PROGRESS_SECONDS = 15.0


@dataclass(kw_only=True)
class Scored:
    """One configuration, trained on a list of seeds and scored by the study's objective."""

    hyperparams: dict[str, Any]
    """The searched values, under dotted SB3 names."""
    config_id: str
    seeds: list[int] = field(default_factory=list)
    """The seeds that finished, in the order they were asked for."""
    values: list[float]
    """The objective of each run, in seed order."""
    mean: float
    ci: tuple[float, float]
    """95% bootstrap CI of the mean over the seeds."""
    final: list[float] = field(default_factory=list)
    """Each run's final evaluation (the leaderboard's score), beside the objective."""
    run_dirs: list[str] = field(default_factory=list)
    """The run folders, relative to the results root."""
    budget: int = 0
    """Env steps per run."""
    stayed: list[bool] = field(default_factory=list)
    """Objectives with a threshold: per run, whether every evaluation after the first at or above it, and the final
    evaluation, stayed there."""


def score(cfg: TuneConfig, exps: Sequence[Experiment], seeds: Sequence[int], stage: str, workers: int,
          report: Callable[[str], None] = print) -> dict[str, Scored]:
    """Train every distinct configuration of `exps` on every seed into `<study>/<stage>/` and score each run.
    Returns a record per config-id holding the runs that finished (a failed run is reported and left out). Each
    run trained says how far the stage is, with an ETA (`progress.Tracker`), at most every PROGRESS_SECONDS: a stage
    of DQN runs takes many minutes, one of tabular runs seconds."""
    from harness.training.progress import Tracker, past_runs

    distinct = {exp.config_id(): exp for exp in exps}
    results_root = cfg.study_dir.parent.parent
    jobs = [(exp, s) for exp in distinct.values() for s in seeds]
    tracker = Tracker(jobs, workers, past=past_runs(cfg.study_dir / stage))

    said = [time.monotonic()]

    def finished(o: Any) -> None:
        tracker.finish(o)
        if o.ok and o.result is not None and not o.result.skipped and time.monotonic() - said[0] >= PROGRESS_SECONDS:
            said[0] = time.monotonic()
            report(f"  {stage}: {tracker.line()}")

    outcomes = run_many(jobs, cfg.study_dir / stage, workers=workers, command=cfg.command, long_lived=True,
                        report=finished, on_start=tracker.start)
    by_config: dict[str, dict[int, Any]] = {}
    for o in outcomes:
        if o.ok and o.result is not None:
            by_config.setdefault(o.exp.config_id(), {})[o.seed] = o.result
        else:
            report(f"  {stage} run failed: {o.exp.config_id()} seed {o.seed}: {o.error}")
    threshold = cfg.spec.objective.threshold
    out = {}
    for cid, exp in distinct.items():
        done = by_config.get(cid, {})
        runs = [(s, done[s]) for s in seeds if s in done]
        if not runs:
            continue
        values = [cfg.spec.objective.of_run(r.path, learning_starts(exp)) for _, r in runs]
        out[cid] = Scored(hyperparams={}, config_id=cid, seeds=[s for s, _ in runs], values=values,
                          mean=statistics.fmean(values), ci=bootstrap_ci(values),
                          final=[r.final_mean for _, r in runs], run_dirs=[shown(r.path, results_root) for _, r in runs],
                          budget=exp.total_timesteps,
                          stayed=[stayed_solved(r.path, threshold) for _, r in runs] if threshold is not None else [])
    return out


def stayed_solved(path: Path, threshold: float) -> bool:
    """Whether a run reached `threshold` and every later evaluation and the final one stayed there."""
    curve = pd.read_csv(Path(path) / runfolder.EVALUATIONS)
    returns = curve.loc[curve["timesteps"] > 0, "mean_return"].astype(float).tolist()
    first = next((i for i, r in enumerate(returns) if r >= threshold), None)
    final = json.loads((Path(path) / runfolder.FINAL).read_text())["mean_return"]
    return first is not None and all(r >= threshold for r in returns[first:]) and final >= threshold


def shown(path: Path, root: Path) -> str:
    """A path relative to `root` where it lies under it (as reports show it), else as it is."""
    try:
        return str(Path(path).relative_to(root))
    except ValueError:
        return str(path)


R = TypeVar("R", bound=Scored)


def as_record(cls: type[R], scored: Scored, **extra: Any) -> R:
    """`scored` as a stage's own record (`Validated`, `Entrant`, `Cell`), with the stage's fields in `extra`."""
    fields = {f.name: getattr(scored, f.name) for f in dataclasses.fields(Scored)}
    return cls(**{**fields, **extra})


# ---- the codec: every record a stage keeps, as JSON and back ----------------------------------------------------

def encode(records: Sequence[Scored]) -> list[dict[str, Any]]:
    return [dataclasses.asdict(r) for r in records]


def decode(cls: type[R], items: Sequence[dict[str, Any]]) -> list[R]:
    """Records of type `cls` from JSON; keys it does not know (an older or newer file) are ignored, missing ones
    take their defaults."""
    names = {f.name for f in dataclasses.fields(cls)}
    return [cls(**{**{k: v for k, v in d.items() if k in names}, "ci": tuple(d["ci"])}) for d in items]


def write(path: Path, data: dict[str, Any]) -> None:
    from harness.common.fileio import write_text

    write_text(path, json.dumps(data, indent=2, default=str) + "\n")


def read(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.is_file() else None
