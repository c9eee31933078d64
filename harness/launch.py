"""Run several (experiment, seed) pairs: in this process, or one spawned process per pair (one torch thread each),
at most `workers` at a time.

A child process's result is its run folder; an error comes back as one line (the traceback goes into the run
folder, and meta.json says `status = "failed"`); a process that died without a word (killed, out of memory) is
recorded with its exit code. Either way the other runs go on.
"""
from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from harness import runfolder
from harness.config import Experiment
from harness.errors import UserError, interrupt_on_sigterm
from harness.fileio import write_text
from harness.run import RunResult, read_result, run


@dataclass
class Outcome:
    exp: Experiment
    seed: int
    result: RunResult | None = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.result is not None


@dataclass
class Running:
    """A job that has started: what it is and since when (time.monotonic())."""

    exp: Experiment
    seed: int
    started: float = field(default_factory=time.monotonic)
    process: multiprocessing.process.BaseProcess | None = None


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


TRACEBACK = "traceback.txt"


def _work(exp: Experiment, seed: int, results: Path, force: bool, command: str | None, errors) -> None:
    import torch

    torch.set_num_threads(1)
    interrupt_on_sigterm()
    try:
        run(exp, seed, results, force=force, command=command)
    except KeyboardInterrupt:
        raise SystemExit(130) from None
    except Exception as exc:  # noqa: BLE001 - reported to the parent; the traceback goes into the run folder
        message = f"{type(exc).__name__}: {exc}"
        path = runfolder.run_dir(results, exp, seed)
        if not isinstance(exc, UserError) and path.is_dir():  # a UserError may be about a folder not ours
            write_text(path / TRACEBACK, traceback.format_exc())
            message += f" (traceback: {path / TRACEBACK})"
        errors.put((exp.name, exp.config_id(), seed, message))
        raise SystemExit(1) from None


def _child_outcome(exp: Experiment, seed: int, results: Path, exitcode: int | None, error: str | None) -> Outcome:
    path = runfolder.run_dir(results, exp, seed)
    if exitcode == 0 and runfolder.is_complete(path):
        return Outcome(exp, seed, result=read_result(path, skipped=False))
    return Outcome(exp, seed, error=error or f"training process died with exit code {exitcode}")


def run_many(
    jobs: list[tuple[Experiment, int]],
    results: Path,
    *,
    workers: int,
    force: bool = False,
    command: str | None = None,
    progress_bar: bool = False,
    processes: bool | None = None,
    report: Callable[[Outcome], None] = lambda o: None,
    on_start: Callable[[Running], None] = lambda r: None,
    poll: Callable[[], None] = lambda: None,
) -> list[Outcome]:
    """Run every job; a failing job is recorded with its error and the others go on. Complete runs are skipped
    (no process is started) unless `force`. `report` sees each outcome as it arrives, `on_start` each job as it
    starts, `poll` is called about once a second while jobs run (to refresh a display).

    `processes=None` runs a single job (or any number with one worker) in this process and more as separate
    processes; True always uses separate processes (a crash then costs one run, not the batch)."""
    outcomes: list[Outcome] = []
    todo: list[tuple[Experiment, int]] = []
    for exp, seed in jobs:
        path = runfolder.run_dir(results, exp, seed)
        if runfolder.is_complete(path) and not force:
            outcome = Outcome(exp, seed, result=read_result(path, skipped=True))
            outcomes.append(outcome)
            report(outcome)
        else:
            todo.append((exp, seed))

    if processes is None:
        processes = len(todo) > 1 and workers > 1
    if not processes:
        for exp, seed in todo:
            on_start(Running(exp, seed))
            try:
                outcome = Outcome(exp, seed, result=run(exp, seed, results, force=force, command=command,
                                                        progress_bar=progress_bar))
            except Exception as exc:  # noqa: BLE001 - recorded and reported; the other seeds go on
                outcome = Outcome(exp, seed, error=f"{type(exc).__name__}: {exc}")
            outcomes.append(outcome)
            report(outcome)
        return outcomes

    ctx = multiprocessing.get_context("spawn")
    errors = ctx.SimpleQueue()
    messages: dict[tuple[str, str, int], str] = {}
    queue = list(todo)
    running: list[Running] = []
    try:
        while queue or running:
            while queue and len(running) < max(workers, 1):
                exp, seed = queue.pop(0)
                proc = ctx.Process(target=_work, args=(exp, seed, results, force, command, errors),
                                   name=f"{exp.name}-seed{seed}")
                proc.start()
                job = Running(exp, seed, process=proc)
                running.append(job)
                on_start(job)
            for job in [j for j in running if not j.process.is_alive()]:
                job.process.join()
                running.remove(job)
                while not errors.empty():
                    name, config_id, seed, message = errors.get()
                    messages[(name, config_id, seed)] = message
                error = messages.get((job.exp.name, job.exp.config_id(), job.seed))
                outcome = _child_outcome(job.exp, job.seed, results, job.process.exitcode, error)
                outcomes.append(outcome)
                report(outcome)
            if running:
                poll()
                multiprocessing.connection.wait([j.process.sentinel for j in running], timeout=1.0)
    except KeyboardInterrupt:
        # Ctrl-C reached the children too (one process group); `kill` of this process alone did not: after a
        # moment, stop them the same way (SIGTERM -> KeyboardInterrupt there), so every folder says interrupted
        for job in running:
            job.process.join(timeout=5)
        for job in running:
            if job.process.is_alive():
                job.process.terminate()
        for job in running:
            job.process.join(timeout=30)
            if job.process.is_alive():
                job.process.kill()
        raise
    return outcomes
