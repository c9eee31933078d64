"""The one way the harness starts processes: multiprocessing's forkserver, with what every run needs imported once.

A run in a freshly spawned process pays seconds of CPU before its first step (torch and SB3 imported, then
torch's optimiser imports torch._dynamo on first use): more than a 600-step run trains, and a tuning trial starts
one process per seed. A forkserver imports all that once per command and forks each child from it
(`python -m harness.perf startup` measures both ways; results/published/bench.md has the figures: about half
the wall and the CPU for four tiny runs). A child
starts as a spawned one does, from a clean single-threaded server, not from this process's state: the runs it
makes are the same, seed for seed (tests/data/tiny_study.json pins it). Where a platform has no forkserver
(Windows), processes are spawned.
"""
from __future__ import annotations

import multiprocessing
from multiprocessing.context import ForkServerContext, SpawnContext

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
    return ctx
