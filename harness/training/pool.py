"""The one pool: every batch of runs goes through `run_many` — `harness.train --seeds`, a benchmark suite's jobs,
a tuning trial's seeds and the validation of tuned configurations.

Each job is one `run(experiment, seed)`. With several jobs and workers, each runs in its own process (forked
from a server that has imported torch once: `harness.common.processes`; one torch thread, set by `run`), at most `workers` at a time, except small runs (a course agent on a course world:
`is_small`), which run up to BATCH_RUNS to a task on `workers` long-lived processes, each still its own run folder
with its `complete` marker, a failing one failing alone; a single job, or any number with one worker, runs in
this process unless `processes=True`. A child's result is its run folder; an error comes back as one line (the
traceback goes into the run folder as traceback.txt, and meta.json says `status = "failed"`); a process that died
without a word (killed, out of memory) is recorded with its exit code. Either way the other jobs go on, unless the
batch is in lock-step.

**Lock-step** (what a tuning trial needs to prune its seeds together): with `lockstep`, every job runs at once and
each pauses after every evaluation; when all the jobs still training have reported their k-th evaluation,
`lockstep(step, means)` is called with the step and their mean returns, and its answer goes to all of them: True,
train on; False, stop now (each run then ends early, is evaluated and marked complete). A failing job stops the
whole batch (the others are killed), and an exception raised by `lockstep` ends the batch the same way.
"""
from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, Protocol

from harness.common import processes
from harness.common.errors import UserError
from harness.common.fileio import write_text
from harness.experiment.experiment import Experiment
from harness.training import runfolder
from harness.training.callbacks import StopWhen
from harness.training.run import RunResult, read_result, run

TRACEBACK = "traceback.txt"


@dataclass(frozen=True)
class Job:
    """One run to make: an experiment and a seed, into its usual run folder unless `path` says otherwise."""

    exp: Experiment
    seed: int
    path: Path | None = None
    """Run folder; default `<results>/runs/<name>/<config-id>/seed_<seed>` (tuning trials keep theirs apart)."""
    save_model: bool = True
    """Write model.zip (tuning trials do not: thousands of models nobody loads)."""
    stop_when: StopWhen | None = None
    """End this run early when an evaluation meets the rule (tuning for time: a solved seed stops alone)."""

    def folder(self, results: Path) -> Path:
        return Path(self.path) if self.path is not None else runfolder.run_dir(results, self.exp, self.seed)


@dataclass
class Outcome:
    """How a job ended: its result (the run folder's figures) or one line saying why it failed."""

    exp: Experiment
    seed: int
    result: RunResult | None = None
    error: str | None = None
    worker: str | None = None
    """Which Dask worker made the run (suites on a cluster); None for this machine's pool."""
    shipped: int = 0
    """Bytes of run-folder files a cluster worker sent home (0 for this machine's pool)."""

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
    job: Job | None = None
    conn: Connection | None = None
    evals: list[tuple[int, float]] = field(default_factory=list)  # lock-step: evaluations not yet answered
    done: bool = False  # the child said its run ended (complete, or with `error`)
    error: str | None = None


class LockStep(Protocol):
    def __call__(self, step: int, means: list[float]) -> bool:
        """Called when every job still training has reported its evaluation at `step`; False stops them all."""
        ...


def failure(exc: Exception, job: Job, results: Path) -> str:
    """How a run that raised `exc` is reported: the error in one line, and (for a bug, not a UserError, which may be
    about a folder not the run's) its traceback written into the run folder as traceback.txt, named in the line.
    Called inside the `except` that caught it, in whichever process ran it."""
    message = f"{type(exc).__name__}: {exc}"
    path = job.folder(results)
    if not isinstance(exc, UserError) and path.is_dir():
        write_text(path / TRACEBACK, traceback.format_exc())
        message += f" (traceback: {path / TRACEBACK})"
    return message


def _child(job: Job, results: Path, force: bool, command: str | None, conn: Connection, lockstep: bool) -> None:
    """A worker process: one run; tells the parent how it ended (and, in lock-step, each evaluation)."""

    def hook(timesteps: int, mean: float) -> bool:
        conn.send(("eval", timesteps, mean))
        return conn.recv() == "go"

    try:
        processes.child_ready()
        run(job.exp, job.seed, results, force=force, command=command, path=job.path, save_model=job.save_model,
            on_evaluation=hook if lockstep else None, stop_when=job.stop_when)
        conn.send(("done",))
    except KeyboardInterrupt:
        raise SystemExit(130) from None
    except (BrokenPipeError, EOFError, ConnectionResetError):  # the parent is gone (killed): nobody to tell
        raise SystemExit(1) from None
    except Exception as exc:  # noqa: BLE001 - reported to the parent; the traceback goes into the run folder
        message = failure(exc, job, results)
        try:
            conn.send(("error", message))
        except (BrokenPipeError, EOFError, ConnectionResetError):
            pass
        raise SystemExit(1) from None
    finally:
        conn.close()


def _as_job(job: Job | tuple[Experiment, int]) -> Job:
    return job if isinstance(job, Job) else Job(*job)


def skip_complete(jobs: Sequence[Job | tuple[Experiment, int]], results: Path, force: bool,
                  report: Callable[[Outcome], None]) -> tuple[list[Outcome], list[Job]]:
    """(outcomes of the jobs whose run folder is already complete, each reported; the jobs left to run). With
    `force` nothing is skipped. Every pool (this machine's, a Dask cluster's) starts with it."""
    outcomes: list[Outcome] = []
    todo: list[Job] = []
    for job in map(_as_job, jobs):
        path = job.folder(results)
        if runfolder.is_complete(path) and not force:
            outcome = Outcome(job.exp, job.seed, result=read_result(path, skipped=True))
            outcomes.append(outcome)
            report(outcome)
        else:
            todo.append(job)
    return outcomes, todo


def run_many(
    jobs: Sequence[Job | tuple[Experiment, int]],
    results: Path,
    *,
    workers: int,
    force: bool = False,
    command: str | None = None,
    progress_bar: bool = False,
    processes: bool | None = None,
    lockstep: LockStep | None = None,
    report: Callable[[Outcome], None] = lambda o: None,
    on_start: Callable[[Running], None] = lambda r: None,
    poll: Callable[[], None] = lambda: None,
    long_lived: bool = False,
) -> list[Outcome]:
    """Run every job; a failing job is recorded with its error and the others go on (in lock-step, it ends the
    batch). Complete runs are skipped (no process is started) unless `force`. `report` sees each outcome as it
    arrives, `on_start` each job as it starts, `poll` is called about once a second while jobs run (to refresh a
    display).

    `processes=None` runs a single job (or any number with one worker) in this process and more as separate
    processes; True always uses separate processes (a crash then costs one run, not the batch).

    `long_lived=True` runs every job (not in lock-step) on `workers` long-lived processes, one run per task, as
    small runs always are: Python, torch and SB3 start once per worker instead of once per run (about 4 s of a
    CartPole DQN run's 40). Tuning's race, validation and ablation use it; a worker that dies (killed, out of
    memory) then fails the runs not yet finished, not only its own."""
    outcomes, todo = skip_complete(jobs, results, force, report)
    if processes is None:
        processes = len(todo) > 1 and (workers > 1 or lockstep is not None)
    if lockstep is not None and processes and len(todo) > workers:
        raise ValueError(f"lock-step needs every job running at once: {len(todo)} jobs, {workers} workers")
    if lockstep is not None and not processes and len(todo) > 1:
        raise ValueError("lock-step with several jobs needs processes")
    if not processes:
        for job in todo:
            outcome = _in_process(job, results, force, command, progress_bar, lockstep, on_start)
            outcomes.append(outcome)
            report(outcome)
        return outcomes
    batched = [j for j in todo if lockstep is None and (long_lived or is_small(j.exp))]
    if batched:  # many per worker process: Python and torch start once per worker, not once per run
        small = all(is_small(j.exp) for j in batched)
        outcomes += _in_batches(batched, results, workers, force, command, report, on_start, poll,
                                size=None if small else 1)
        taken = {id(j) for j in batched}
        todo = [j for j in todo if id(j) not in taken]
    return outcomes + _in_children(todo, results, workers, force, command, lockstep, report, on_start, poll)


SMALL_FAMILIES = ("tabular", "planner", "random")
BATCH_RUNS = 100
"""At most this many small runs per task a worker process is given (progress is reported as each task ends)."""


def is_small(exp: Experiment) -> bool:
    """A run that needs no process of its own: a course agent (tabular, planner, random) on a course world. SB3
    runs and anything on gymnasium's envs keep one process each, so a crash or a leak costs one run."""
    from harness.experiment.algorithms import family

    return exp.env_id.startswith("course/") and family(exp.algo) in SMALL_FAMILIES


def _run_batch(jobs: list[Job], results: Path, force: bool,
               command: str | None) -> list[tuple[int, str | None, RunResult | None]]:
    """A worker process's task: the runs one after another, each failing alone; (index, error or None, result) each
    (the result comes back with it, so this process need not read every run folder again)."""
    out: list[tuple[int, str | None, RunResult | None]] = []
    for i, job in enumerate(jobs):
        try:
            result = run(job.exp, job.seed, results, force=force, command=command, path=job.path,
                         save_model=job.save_model, stop_when=job.stop_when)
            out.append((i, None, result))
        except Exception as exc:  # noqa: BLE001 - reported with the run; the batch goes on
            out.append((i, failure(exc, job, results), None))
    return out


def _worker_init() -> None:
    try:
        processes.child_ready()
    except KeyboardInterrupt:  # a Ctrl-C held while this worker started: end it quietly (the parent says it)
        os._exit(130)


def _in_batches(jobs: list[Job], results: Path, workers: int, force: bool, command: str | None,
                report: Callable[[Outcome], None], on_start: Callable[[Running], None],
                poll: Callable[[], None], size: int | None = None) -> list[Outcome]:
    """Small runs in batches of at most BATCH_RUNS (or `size`) on `workers` long-lived processes. Two batches per worker are
    given out at a time, so a worker finds its next batch waiting when it ends one, rather than idling while this
    process records the last (its jobs count as running from then)."""
    import concurrent.futures as cf

    size = size or max(1, min(BATCH_RUNS, -(-len(jobs) // (max(workers, 1) * 4))))
    batches = [jobs[i:i + size] for i in range(0, len(jobs), size)]
    outcomes: list[Outcome] = []
    ctx = processes.context()
    executor = processes.process_pool(ctx, workers, _worker_init)
    waiting: dict[cf.Future, list[Job]] = {}

    def submit() -> None:
        batch = batches.pop(0)
        for job in batch:
            on_start(Running(job.exp, job.seed, job=job))
        waiting[executor.submit(_run_batch, batch, results, force, command)] = batch

    try:
        with processes.starting(ctx):  # the executor starts its processes as work is submitted
            while batches and len(waiting) < 2 * max(workers, 1):
                submit()
        while waiting:
            done, _ = cf.wait(list(waiting), timeout=1.0, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                for outcome in _batch_outcomes(fut, waiting.pop(fut)):
                    outcomes.append(outcome)
                    report(outcome)
                if batches:
                    submit()
            poll()
    except BaseException:
        # Ctrl-C reached the workers too (one process group) and their runs say interrupted; `kill` of this
        # process alone did not: stop them the same way (SIGTERM -> KeyboardInterrupt in the run)
        for fut in waiting:
            fut.cancel()
        procs = list(getattr(executor, "_processes", {}).values())  # the executor has no public handle
        # no more batches: each worker exits once its current one has ended (else an interrupted worker waits
        # for work that never comes, and the joins below wait out their timeouts)
        executor.shutdown(wait=False, cancel_futures=True)
        processes.stop_processes(procs)
        raise
    finally:
        executor.shutdown(wait=False, cancel_futures=True)
    return outcomes


def _batch_outcomes(fut: Any, batch: list[Job]) -> list[Outcome]:
    """What a finished batch says of each of its jobs; a batch whose worker died fails each of its jobs."""
    try:
        answers = fut.result()
    except Exception as exc:  # noqa: BLE001 - the worker process died (BrokenProcessPool)
        answers = [(i, died(f"{type(exc).__name__}: {exc}"), None) for i in range(len(batch))]
    return [Outcome(batch[i].exp, batch[i].seed, result=result) if error is None and result is not None
            else Outcome(batch[i].exp, batch[i].seed, error=error or "no complete run folder")
            for i, error, result in answers]


def died(how: str) -> str:
    """The one-line error of a run whose process died under it (killed, out of memory, a crash in C)."""
    return f"the training process died ({how}); its run folder is not complete: re-run to train it again"


def _in_process(job: Job, results: Path, force: bool, command: str | None, progress_bar: bool,
                lockstep: LockStep | None, on_start: Callable[[Running], None]) -> Outcome:
    on_start(Running(job.exp, job.seed, job=job))
    hook = (lambda t, m: lockstep(t, [m])) if lockstep is not None else None
    try:
        result = run(job.exp, job.seed, results, force=force, command=command, progress_bar=progress_bar,
                     path=job.path, save_model=job.save_model, on_evaluation=hook, stop_when=job.stop_when)
    except Exception as exc:  # noqa: BLE001 - recorded and reported; the other seeds go on
        if lockstep is not None:
            raise
        return Outcome(job.exp, job.seed, error=failure(exc, job, results))
    return Outcome(job.exp, job.seed, result=result)


def _in_children(todo: list[Job], results: Path, workers: int, force: bool, command: str | None,
                 lockstep: LockStep | None, report: Callable[[Outcome], None], on_start: Callable[[Running], None],
                 poll: Callable[[], None]) -> list[Outcome]:
    """Each job in a process of its own, at most `workers` at a time (in lock-step: all at once)."""
    pool = _Children(results, force, command, lockstep, report)
    queue = list(todo)
    try:
        while queue or pool.running:
            while queue and len(pool.running) < max(workers, 1):
                on_start(pool.start(queue.pop(0)))
            pool.reap()
            if lockstep is not None:
                _lockstep_rounds(pool.running, lockstep)
            if pool.running:
                poll()
                pool.wait()
    except KeyboardInterrupt:
        # Ctrl-C reached the children too (one process group); `kill` of this process alone did not: after a
        # moment, stop them the same way (SIGTERM -> KeyboardInterrupt there), so every folder says interrupted
        processes.stop_processes([j.process for j in pool.running if j.process is not None])
        raise
    except BaseException:  # a lock-step callback gave up on the batch (a diverged trial): nothing else is wanted
        for j in pool.running:
            if j.process is not None:
                j.process.kill()
                j.process.join()
        raise
    finally:
        for j in pool.running:
            if j.conn is not None:
                j.conn.close()
    return pool.outcomes


class _Children:
    """The runs of `_in_children` that are running, and the outcomes of those that ended."""

    def __init__(self, results: Path, force: bool, command: str | None, lockstep: LockStep | None,
                 report: Callable[[Outcome], None]):
        self.results, self.force, self.command, self.lockstep, self.report = results, force, command, lockstep, report
        self.ctx = processes.context()
        self.running: list[Running] = []
        self.outcomes: list[Outcome] = []

    def start(self, job: Job) -> Running:
        parent, child = self.ctx.Pipe()
        proc = processes.process(self.ctx, _child, (job, self.results, self.force, self.command, child,
                                                     self.lockstep is not None),
                                 name=f"{job.exp.name}-seed{job.seed}", daemon=self.lockstep is not None)
        with processes.starting(self.ctx):
            proc.start()
        child.close()
        started = Running(job.exp, job.seed, process=proc, job=job, conn=parent)
        self.running.append(started)
        return started

    def reap(self) -> None:
        """Read what the children said; record those that ended (in lock-step, one failure ends the batch)."""
        for r in self.running:
            _drain(r)
        if self.lockstep is not None:  # a seed that said it failed ends the batch now, before another round
            for r in [j for j in self.running if j.error is not None][:1]:
                self.fail_batch(r)
        for r in [j for j in self.running if j.process is not None and not j.process.is_alive()]:
            if r not in self.running:  # stopped with a failed lock-step batch just now
                continue
            _drain(r)
            if self.lockstep is not None and (r.error is not None or r.process.exitcode != 0):  # type: ignore[union-attr]
                self.fail_batch(r)
            else:
                self.finish(r)

    def wait(self) -> None:
        """Until a child says something or ends, or a second has passed."""
        waitables: list[Any] = [j.conn for j in self.running if j.conn is not None and not j.done]
        waitables += [j.process.sentinel for j in self.running if j.process is not None]
        multiprocessing.connection.wait(waitables, timeout=1.0)

    def finish(self, job: Running, error: str | None = None) -> None:
        assert job.process is not None and job.job is not None
        job.process.join()
        self.running.remove(job)
        if job.conn is not None:
            job.conn.close()
        path = job.job.folder(self.results)
        if error is None and job.process.exitcode == 0 and runfolder.is_complete(path):
            outcome = Outcome(job.exp, job.seed, result=read_result(path, skipped=False))
        else:
            outcome = Outcome(job.exp, job.seed,
                              error=error or job.error or died(f"exit code {job.process.exitcode}"))
        self.outcomes.append(outcome)
        self.report(outcome)

    def fail_batch(self, failed: Running) -> None:
        """Lock-step: one seed failed, so the batch has failed; the others are killed, never complete."""
        self.finish(failed)
        for other in list(self.running):
            if other.process is not None:
                other.process.kill()
            self.finish(other, error=f"stopped: seed {failed.seed} failed")


def _drain(job: Running) -> None:
    """Read what a child has said so far."""
    conn = job.conn
    if conn is None or job.done:
        return
    try:
        while conn.poll():
            msg: tuple[Any, ...] = conn.recv()
            if msg[0] == "eval":
                job.evals.append((int(msg[1]), float(msg[2])))
            elif msg[0] == "done":
                job.done = True
            else:
                job.done, job.error = True, str(msg[1])
    except (EOFError, OSError):  # the child is gone; its exit code says the rest
        job.done = True


def _lockstep_rounds(running: list[Running], lockstep: LockStep) -> None:
    """Answer every complete round of evaluations: all jobs still training have reported one more."""
    while True:
        waiting = [j for j in running if not j.done]
        if not waiting or not all(len(j.evals) > 0 for j in waiting):
            return
        step = waiting[0].evals[0][0]
        go = lockstep(step, [j.evals[0][1] for j in waiting])
        for j in waiting:
            j.evals.pop(0)
            try:
                j.conn.send("go" if go else "stop")  # type: ignore[union-attr]
            except (BrokenPipeError, OSError):
                pass  # it died meanwhile: the next pass records how
