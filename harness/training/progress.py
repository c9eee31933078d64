"""Progress of a batch of runs: done / running / failed counts and an ETA from what earlier runs took.

A job's expected wall time is the median wall time of complete runs of the same configuration already in the
results (other seeds); else of the same env and algorithm, else of the same algorithm, scaled by the step
budget; else the median of what this batch has finished so far. The ETA spreads the remaining expected time over the workers.
"""
from __future__ import annotations

import json
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from harness.common.format import duration
from harness.experiment.experiment import Experiment
from harness.training import runfolder

if TYPE_CHECKING:
    from harness.training.pool import Outcome, Running


@dataclass
class PastRun:
    name: str
    config_id: str
    env_id: str
    algo: str
    timesteps: int
    wall: float


def past_runs(results: Path) -> list[PastRun]:
    """Wall times of the complete runs under `results` (meta.json only: cheap)."""
    out = []
    for path in runfolder.iter_run_dirs(results):
        if not runfolder.is_complete(path):
            continue
        try:
            m = json.loads((path / runfolder.META).read_text())
            out.append(PastRun(m["name"], m["config_id"], m["env_id"], m["algo"], int(m["timesteps"]),
                               float(m["wall_seconds"])))
        except (OSError, ValueError, KeyError, TypeError):
            continue  # the reports warn about corrupt folders; an estimate can do without them
    return out


def estimate(exp: Experiment, past: list[PastRun]) -> float | None:
    same = [p.wall for p in past if p.name == exp.name and p.config_id == exp.config_id()]
    if same:
        return statistics.median(same)
    for match in (lambda p: p.env_id == exp.env_id and p.algo == exp.algo, lambda p: p.algo == exp.algo):
        alike = [p.wall * exp.total_timesteps / p.timesteps for p in past if match(p) and p.timesteps > 0]
        if alike:
            return statistics.median(alike)
    return None


@dataclass
class Tracker:
    jobs: list[tuple[Experiment, int]]
    workers: int
    past: list[PastRun] = field(default_factory=list)
    started: float = field(default_factory=time.monotonic)
    done: int = 0
    skipped: int = 0
    failed: int = 0
    running: dict[tuple[str, str, int], Running] = field(default_factory=dict)
    finished_walls: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._expected = {self._key(e, s): estimate(e, self.past) for e, s in self.jobs}
        self._pending = set(self._expected)

    @staticmethod
    def _key(exp: Experiment, seed: int) -> tuple[str, str, int]:
        return exp.name, exp.config_id(), seed

    def start(self, job: Running) -> None:
        key = self._key(job.exp, job.seed)
        self._pending.discard(key)
        self.running[key] = job

    def finish(self, o: Outcome) -> None:
        key = self._key(o.exp, o.seed)
        self._pending.discard(key)
        self.running.pop(key, None)
        if not o.ok:
            self.failed += 1
        elif o.result is not None and o.result.skipped:
            self.skipped += 1
        else:
            self.done += 1
            self.finished_walls.append(o.result.wall_seconds if o.result is not None else 0.0)

    def _running(self) -> tuple[list[tuple[tuple[str, str, int], Running]], list[tuple[str, str, int]]]:
        """(the jobs running, those handed out but waiting): a pool gives each worker its next batch before it
        ends the last, so more jobs are out than workers run; the oldest `workers` of them are the ones running
        (the ETA counted the waiting ones as half done: "ETA 3s" with a run still to start)."""
        out = sorted(self.running.items(), key=lambda kv: kv[1].started)
        return out[:max(self.workers, 1)], [key for key, _ in out[max(self.workers, 1):]]

    def eta(self, now: float | None = None) -> float | None:
        """Seconds until every job is done, or None while nothing is known to estimate from."""
        now = time.monotonic() if now is None else now
        fallback = statistics.median(self.finished_walls) if self.finished_walls else None

        def expected(key: tuple[str, str, int]) -> float | None:
            e = self._expected.get(key)
            return e if e is not None else fallback

        running, queued = self._running()
        left = 0.0
        for key in [*self._pending, *queued]:
            e = expected(key)
            if e is None:
                return None
            left += e
        for key, job in running:
            e = expected(key)
            if e is None:
                return None
            left += max(e - (now - job.started), 0.0)
        return left / max(self.workers, 1)

    def line(self, now: float | None = None) -> str:
        now = time.monotonic() if now is None else now
        total = len(self.jobs)
        finished = self.done + self.skipped + self.failed
        eta = self.eta(now)
        running, queued = self._running()
        parts = [f"{finished}/{total} finished ({self.done} trained, {self.skipped} already complete)",
                 f"{len(running)} running" + (f", {len(queued)} queued" if queued else ""), f"{self.failed} failed",
                 f"elapsed {duration(now - self.started)}",
                 "ETA " + (f"≈ {duration(eta)}" if eta is not None else "unknown yet")]
        return " · ".join(parts)

    def running_lines(self, now: float | None = None) -> list[str]:
        now = time.monotonic() if now is None else now
        running, _ = self._running()
        return [f"  running {name} seed {seed} ({duration(now - job.started)})"
                for (name, _, seed), job in sorted(running)]
