"""The client side of a suite on Dask: every (experiment, seed) one task, each finished run's files written under
this machine's results/ atomically, progress as the local pool gives it.

- Complete runs are skipped before anything is submitted, so an interrupted suite resumes.
- A task is one `run()` on a worker (harness.cluster.task). A worker that dies mid-run takes its half-trained run
  with it; the scheduler gives the task to another worker (Dask's own rescheduling, up to its
  `distributed.scheduler.allowed-failures`), and only a finished task's files ever reach results/, once.
- A run folder arrives whole or not at all: its files are written into a hidden folder beside it, `complete`
  last, and renamed into place.
- A scheduler that goes away mid-suite ends the command with one line naming it (UserError, exit 2) within
  LOST_AFTER seconds; the runs already home stay.
"""
from __future__ import annotations

import shutil
import time
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import CancelledError
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING, Any

from harness.common.errors import UserError
from harness.common.fileio import sync_filesystem
from harness.experiment.experiment import Experiment
from harness.training import runfolder
from harness.training.pool import Job, Outcome, Running, skip_complete
from harness.training.run import read_result

if TYPE_CHECKING:
    from distributed import Client, Future

LOST_AFTER = 5.0
"""Seconds without a connection to the scheduler before the suite gives up on it."""


def unpack(files: dict[str, bytes], target: Path) -> None:
    """Write a run folder's files to `target` atomically: readers see the old folder or the whole new one."""
    target = Path(target)
    parent = target.parent
    parent.mkdir(parents=True, exist_ok=True)
    tag = uuid.uuid4().hex[:8]
    incoming = parent / f".incoming-{target.name}-{tag}"
    incoming.mkdir()
    try:
        for rel in sorted(files, key=lambda name: name == runfolder.COMPLETE):  # the marker last
            parts = PurePosixPath(rel).parts
            if PurePosixPath(rel).is_absolute() or ".." in parts or not parts:
                raise ValueError(f"refusing a file outside the run folder: {rel!r}")
            path = incoming.joinpath(*parts)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(files[rel])
        sync_filesystem(incoming)  # on disk before the rename makes it a result
        trash = None
        if target.exists():
            trash = parent / f".replaced-{target.name}-{tag}"
            target.rename(trash)
        incoming.rename(target)
        if trash is not None:
            shutil.rmtree(trash, ignore_errors=True)
    except BaseException:
        shutil.rmtree(incoming, ignore_errors=True)
        raise


def _key(job: Job) -> str:
    return f"run-{job.exp.name}-{job.exp.config_id()}-seed{job.seed}-{uuid.uuid4().hex[:8]}"


def run_on_cluster(
    jobs: Sequence[Job | tuple[Experiment, int]],
    results: Path,
    client: Client,
    *,
    address: str,
    force: bool = False,
    command: str | None = None,
    report: Callable[[Outcome], None] = lambda o: None,
    on_start: Callable[[Running], None] = lambda r: None,
    poll: Callable[[], None] = lambda: None,
) -> list[Outcome]:
    """Run every job on the cluster behind `client`; the same contract as harness.training.pool.run_many (complete
    runs skipped unless `force`, a failing run recorded with its error while the others go on)."""
    from distributed import wait
    from distributed.comm.core import CommClosedError

    from harness.cluster.task import train_remote

    outcomes, todo = skip_complete(jobs, results, force, report)
    futures: dict[Future, Job] = {}
    for job in todo:
        fut = client.submit(train_remote, job.exp, job.seed, command, job.save_model, job.stop_when,
                            key=_key(job), pure=False, retries=0)
        futures[fut] = job
    by_key: dict[Any, Future] = {f.key: f for f in futures}
    pending = set(futures)
    started: set[str] = set()
    lost_since: float | None = None
    try:
        while pending:
            lost = False
            try:
                with client.as_current():  # distributed.wait looks for "the current client"
                    done, _ = wait(list(pending), timeout=1.0, return_when="FIRST_COMPLETED")
            except TimeoutError:
                done = set()
            except CancelledError:  # FuturesCancelledError: "scheduler-connection-lost" cancels every future
                done, lost = set(), True
            if lost or client.status != "running":
                lost_since = lost_since or time.monotonic()
                if lost or time.monotonic() - lost_since >= LOST_AFTER:
                    raise _lost(address, len(outcomes), len(pending))
                continue
            lost_since = None
            for fut in done:
                try:
                    outcome = _bring_home(fut, futures[fut], results)
                except CommClosedError:  # the scheduler went while this run's files were fetched (not a disk error)
                    raise _lost(address, len(outcomes), len(pending)) from None
                pending.discard(fut)
                outcomes.append(outcome)
                report(outcome)
            _note_started(client, by_key, futures, pending, started, on_start)
            poll()
    except BaseException:
        if client.status == "running":
            client.cancel(list(pending))
        raise
    return outcomes


def _lost(address: str, home: int, pending: int) -> UserError:
    return UserError(f"lost the Dask scheduler at {address} ({home} of {home + pending} runs are home and kept); "
                     "run the command again to resume")


def _note_started(client: Client, by_key: dict[Any, Future], futures: dict[Future, Job], pending: set[Future],
                  started: set[str], on_start: Callable[[Running], None]) -> None:
    """Tell the tracker about tasks a worker has begun (the scheduler's `processing`), once each."""
    try:
        processing = client.processing()
    except (OSError, TimeoutError):
        return
    for _worker, keys in processing.items():
        for key in keys:
            fut = by_key.get(key)
            if fut is not None and fut in pending and key not in started:
                started.add(key)
                job = futures[fut]
                on_start(Running(job.exp, job.seed, job=job))


def _bring_home(fut: Future, job: Job, results: Path) -> Outcome:
    path = job.folder(results)
    if fut.status != "finished":  # KilledWorker (every worker it ran on died), cancelled
        try:
            exc = fut.exception()
        except BaseException as err:  # noqa: BLE001 - a cancelled future raises instead of returning it
            exc = err
        return Outcome(job.exp, job.seed, error=f"{type(exc).__name__}: {exc}")
    answer = fut.result()
    with runfolder.lock(path):
        unpack(answer["files"], path)
    worker = f"{answer['worker']} ({answer['host']})"
    if answer["error"] is not None:
        where = f" (traceback: {path / 'traceback.txt'})" if "traceback.txt" in answer["files"] else ""
        return Outcome(job.exp, job.seed, error=f"{answer['error']}{where} [on {worker}]", worker=worker)
    return Outcome(job.exp, job.seed, result=read_result(path, skipped=False), worker=worker,
                   shipped=sum(len(b) for b in answer["files"].values()))
