"""The one way the harness starts processes: multiprocessing's forkserver, with what every run needs imported once.

A run in a freshly spawned process pays seconds of CPU before its first step (torch and SB3 imported, then
torch's optimiser imports torch._dynamo on first use): more than a 600-step run trains, and a tuning trial starts
one process per seed. A forkserver imports all that once per command and forks each child from it
(`python -m harness.perf startup` measures both ways; results/published/bench.md has the figures: about half
the wall and the CPU for four tiny runs). A child
starts as a spawned one does, from a clean single-threaded server, not from this process's state: the runs it
makes are the same, seed for seed (tests/data/tiny_study.json pins it). Where a platform has no forkserver
(Windows), processes are spawned.

Ctrl-C: a terminal sends SIGINT to the whole process group, children too. A child must not print the traceback of
whatever it was importing when it came, so every child starts with SIGINT blocked and takes it in `child_ready`,
once it can end quietly (a Ctrl-C that came meanwhile is raised there). A blocked signal mask survives fork and exec,
so the block is set in the thread that starts the forkserver (or a spawned child) while it does: the server keeps it,
and passes it on to every child it forks. SIGINT is never ignored in the command itself: an ignored SIGINT that
another thread of the process takes is discarded, which lost Ctrl-Cs (the command ran on to its end). Blocked in the
starting thread only, a Ctrl-C meanwhile either goes to another thread, whose handler raises it in the main thread as
always, or stays pending and is raised as the block ends; the command keeps its own Ctrl-C throughout, also while it
waits seconds for the server's imports before the first child exists.
"""
from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import multiprocessing.process
import multiprocessing.util
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from multiprocessing.context import ForkServerContext, SpawnContext
from typing import Any

PRELOAD = [
    "harness.training.run",   # torch, SB3, gymnasium, the harness's experiments and run folders
    "torch._dynamo",          # imported by torch.optim's first optimizer: 4-7 s of CPU otherwise, per process
    "harness.tuning.worker",  # Optuna and the tuning worker's loop
    "envs",                   # the course's worlds, registered
]


def context() -> ForkServerContext | SpawnContext:
    """The multiprocessing context for every child process the harness starts."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)  # only read when this process's forkserver starts (once)
    from multiprocessing import forkserver, resource_tracker

    # first, outside the window below: its start blocks SIGINT and then unblocks it, which would end the window early
    resource_tracker.ensure_running()
    with sigint_blocked():  # the server inherits the block, and passes it on to every child (until `child_ready`)
        forkserver.ensure_running()  # returns at once; the server imports PRELOAD before it forks the first child
        # inside the window: a Ctrl-C held meanwhile is raised as it ends, and the server must be stopped then too
        pid: int | None = getattr(forkserver._forkserver, "_forkserver_pid", None)  # no public way to ask
        if pid is not None and pid not in _STOPPED_AT_EXIT:
            _STOPPED_AT_EXIT.add(pid)
            multiprocessing.util.Finalize(None, _stop_server, args=(pid,), exitpriority=0)
    return ctx


_STOPPED_AT_EXIT: set[int] = set()


def start_early() -> None:
    """For a command that is about to train: start its forkserver now, before the command's own imports (torch and
    SB3, to check the study file: seconds of CPU), so the server imports PRELOAD on the other core meanwhile rather
    than after them (about 3 s of wall less for a command that trains briefly, on two cores). A command that ends
    without training (bad input, every seed complete, Ctrl-C) stops the server as it exits (`_stop_server`)."""
    context()


def process(ctx: ForkServerContext | SpawnContext, target: Callable[..., Any], args: tuple = (),
            **kwargs: Any) -> multiprocessing.process.BaseProcess:
    """A child process of `ctx` (not started) running `target(*args)` with its parent's environment of now
    (`InParentEnv`): the one way the harness makes a child process."""
    return ctx.Process(target=InParentEnv(target), args=args, **kwargs)


def process_pool(ctx: ForkServerContext | SpawnContext, workers: int, initializer: Callable[[], Any]) -> Any:
    """A ProcessPoolExecutor of `ctx` whose workers start with their parent's environment of now (`InParentEnv`)
    and then run `initializer`, and end quietly when stopped between tasks (`_PoolContext`): the one way the
    harness makes a pool of processes."""
    import concurrent.futures as cf

    pool_ctx: Any = _PoolContext(ctx)  # ctx itself to the executor, but for the processes it makes
    return cf.ProcessPoolExecutor(max_workers=max(workers, 1), mp_context=pool_ctx,
                                  initializer=InParentEnv(initializer))


def _quiet_between_tasks(self: multiprocessing.process.BaseProcess) -> None:
    """A pool worker's run: concurrent.futures' worker loop, but a Ctrl-C or SIGTERM (KeyboardInterrupt, from
    `child_ready`) or its parent's pipe closing (EOFError) while it waits for its next task ends it quietly with
    status 130. Inside a task an interruption is the task's (its run writes `interrupted`; the executor sends it back
    as the task's exception), so only a worker waiting for work gets here, and it has nothing to say: multiprocessing
    would print its traceback (issue 32's session found one per idle worker on every Ctrl-C near a stage's end)."""
    try:
        multiprocessing.process.BaseProcess.run(self)
    except (KeyboardInterrupt, EOFError):
        os._exit(130)


class _QuietSpawnProcess(multiprocessing.context.SpawnProcess):
    run = _quiet_between_tasks


if hasattr(multiprocessing.context, "ForkServerProcess"):  # not on Windows, whose processes are spawned
    class _QuietForkServerProcess(multiprocessing.context.ForkServerProcess):
        run = _quiet_between_tasks


class _PoolContext:
    """`ctx` as ProcessPoolExecutor uses it, but making its worker processes `_Quiet...Process`es (the executor
    takes a context, not a process class)."""

    def __init__(self, ctx: ForkServerContext | SpawnContext):
        self._ctx = ctx
        self._process: type = _QuietForkServerProcess if isinstance(ctx, ForkServerContext) else _QuietSpawnProcess

    def Process(self, *args: Any, **kwargs: Any) -> multiprocessing.process.BaseProcess:  # noqa: N802 - its name
        return self._process(*args, **kwargs)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._ctx, name)


class InParentEnv:
    """A child's target (or a process pool's initializer) that first takes the environment its parent has now.

    A forkserver's child inherits the server's environment, which is the parent's when the server started: a
    variable set since (`os.environ["PGPASSWORD"] = ...` in a notebook between two studies, a test's monkeypatch)
    would not reach it. Wrap every target in this; it is pickled with the child's arguments, so it carries the
    parent's environment at the moment the child is asked for. (What a preloaded module read at its import, such as
    torch's thread variables, stays as the server had it.)"""

    def __init__(self, target: Callable[..., Any]):
        self.target = target
        self.env = dict(os.environ)

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if os.environ != self.env:
            os.environ.clear()
            os.environ.update(self.env)
        return self.target(*args, **kwargs)


def _stop_server(pid: int) -> None:
    """At this process's exit (a command's, or a tuning worker's), its forkserver goes too. It would go by itself
    once it reads that nobody is left, but not while it is still importing PRELOAD: a command interrupted in its
    first seconds would leave it importing for seconds more, holding the command's stdout open (`| tee` waits). The
    children it forked are not its to end: each watches its own parent (`exit_with_parent`)."""
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGTERM)


@contextlib.contextmanager
def starting(ctx: ForkServerContext | SpawnContext) -> Iterator[None]:
    """Around starting children of `ctx`. A forkserver's children start with SIGINT blocked already, so this process
    keeps its Ctrl-C (a KeyboardInterrupt here: stop the children started so far). Spawned children inherit the
    signal mask of the thread that starts them, so SIGINT is blocked in it meanwhile (`sigint_blocked`)."""
    if isinstance(ctx, ForkServerContext):
        yield
    else:
        with sigint_blocked():
            yield


def child_ready() -> None:
    """In a child process, once it can handle an interruption: SIGTERM and Ctrl-C raise KeyboardInterrupt from here
    on, and the child ends when the process that started it is gone (`exit_with_parent`). Call it inside the `try`
    that catches KeyboardInterrupt."""
    from harness.common.cli import interrupt_on_sigterm

    exit_with_parent()
    interrupt_on_sigterm()
    signal.signal(signal.SIGINT, signal.default_int_handler)
    if hasattr(signal, "pthread_sigmask"):  # blocked since the forkserver started (`sigint_blocked`): a Ctrl-C that
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # came meanwhile is raised here


def exit_with_parent() -> None:
    """A child ends when the process that started it is gone: SIGKILLed, so it could not stop its children, or
    interrupted while the forkserver was still importing, so the child it had asked for is forked after it left.
    Otherwise the child would train or tune for nobody (holding the command's stdout open). An unfinished run
    folder it leaves is retrained when the command is run again, like any interrupted run."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return
    if multiprocessing.connection.wait([parent.sentinel], timeout=0):  # gone before this child began
        os._exit(130)

    def watch() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()


@contextlib.contextmanager
def sigint_blocked() -> Iterator[None]:
    """SIGINT blocked in this thread meanwhile, and only in it: a process this thread starts inherits the block
    (a signal mask survives fork and exec; `child_ready` lifts it there). SIGINT's handler is left as it is, so a
    Ctrl-C meanwhile is never lost: another thread takes it and Python raises it in the main thread, or it stays
    pending here and is raised as the block ends. (Where there are no signal masks, nothing.)"""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a Ctrl-C that came meanwhile is raised here


def stop_processes(procs: Sequence[Any], grace: float = 5.0) -> None:
    """Stop runs the way Ctrl-C does: a moment (`grace` s) for them to write `interrupted`, then SIGTERM (a
    KeyboardInterrupt in the run), then SIGKILL for any that still do not end."""
    procs = [p for p in procs if p.pid is not None]  # a Ctrl-C may come while the last one was being started
    until = time.monotonic() + grace
    for p in procs:
        p.join(timeout=max(0.0, until - time.monotonic()))
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=30)
        if p.is_alive():
            p.kill()
