"""Run several (experiment, seed) pairs: in this process for one, or as parallel processes (one torch thread each)."""
from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from harness import runfolder
from harness.config import Experiment
from harness.run import RunResult, run


@dataclass
class Outcome:
    exp: Experiment
    seed: int
    result: RunResult | None = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.result is not None


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _work(exp: Experiment, seed: int, results: Path, force: bool, command: str | None) -> RunResult:
    import torch

    torch.set_num_threads(1)
    return run(exp, seed, results, force=force, command=command)


def run_many(
    jobs: list[tuple[Experiment, int]],
    results: Path,
    *,
    workers: int,
    force: bool = False,
    command: str | None = None,
    progress_bar: bool = False,
    report: Callable[[Outcome], None] = lambda o: None,
) -> list[Outcome]:
    """Run every job; a failing job is recorded with its error and the others go on. `report` sees each outcome
    as it arrives. Complete runs are skipped (not even a process is started) unless `force`."""
    outcomes: list[Outcome] = []
    todo: list[tuple[Experiment, int]] = []
    for exp, seed in jobs:
        path = runfolder.run_dir(results, exp, seed)
        if runfolder.is_complete(path) and not force:
            outcome = Outcome(exp, seed, result=run(exp, seed, results))  # reads the folder, trains nothing
            outcomes.append(outcome)
            report(outcome)
        else:
            todo.append((exp, seed))

    if len(todo) <= 1 or workers <= 1:
        for exp, seed in todo:
            try:
                outcome = Outcome(exp, seed, result=run(exp, seed, results, force=force, command=command,
                                                        progress_bar=progress_bar))
            except Exception as exc:  # noqa: BLE001 - recorded and reported; the other seeds go on
                outcome = Outcome(exp, seed, error=f"{type(exc).__name__}: {exc}")
            outcomes.append(outcome)
            report(outcome)
        return outcomes

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=ctx) as pool:
        pending: dict[Future, tuple[Experiment, int]] = {
            pool.submit(_work, exp, seed, results, force, command): (exp, seed) for exp, seed in todo
        }
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    exp, seed = pending.pop(fut)
                    exc = fut.exception()
                    outcome = (Outcome(exp, seed, result=fut.result()) if exc is None
                               else Outcome(exp, seed, error=f"{type(exc).__name__}: {exc}"))
                    outcomes.append(outcome)
                    report(outcome)
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    return outcomes
