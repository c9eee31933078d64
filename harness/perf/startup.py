"""The startup section: what a run in its own process costs before it trains, spawned or forked from a forkserver.

    python -m harness.perf startup [--repeats N]

Each measurement is a fresh command (`python -m harness.perf.startup METHOD`), so a forkserver's own start is
paid inside it, as a command pays it once: four tiny runs (cartpole_dqn, 600 steps, the tests' tiny budget), two
processes at a time as a tuning trial's seeds run, each run in its own child started by multiprocessing's
`spawn` (what the harness did before) or by `harness.common.processes` (a forkserver that imported torch, SB3 and
torch._dynamo once). The figures: the batch's wall seconds and the CPU seconds of its processes (each child's,
plus the forkserver's own), median over repeats.
"""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from harness.common.paths import PROJECT_ROOT

RUNS, AT_ONCE = 4, 2
TINY = ["eval_freq=200", "eval_episodes=2", "final_eval_episodes=2", "learning_starts=100"]


def _child(seed: int, results: str, cpu: Any) -> None:
    from harness.experiment import build_experiment
    from harness.training.run import run

    run(build_experiment("cartpole_dqn", timesteps=600, sets=TINY), seed, Path(results), save_model=False)
    cpu.put(time.process_time())  # this process's CPU from its start (a forked child's: from its fork)


def _server_cpu() -> float:
    """CPU seconds of this command's forkserver so far (its imports), read from /proc."""
    from multiprocessing import forkserver

    pid = forkserver._forkserver._forkserver_pid  # type: ignore[attr-defined]
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def batch(method: str) -> dict[str, float]:
    """Four tiny runs, two child processes at a time, started by `method` (spawn or forkserver)."""
    import multiprocessing

    from harness.common import processes

    ctx = processes.context() if method == "forkserver" else multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for first in range(0, RUNS, AT_ONCE):
            procs = [ctx.Process(target=_child, args=(seed, tmp, queue)) for seed in range(first, first + AT_ONCE)]
            for p in procs:
                p.start()
            for p in procs:
                p.join()
                if p.exitcode:
                    raise RuntimeError(f"a {method} child exited with {p.exitcode}")
    wall = time.perf_counter() - start
    cpu = sum(queue.get() for _ in range(RUNS)) + (_server_cpu() if method == "forkserver" else 0.0)
    return {"wall": wall, "cpu": cpu}


def startup_section(repeats: int, emit: Callable[[str], None]) -> None:
    measured: dict[str, list[dict[str, float]]] = {"spawn": [], "forkserver": []}
    for _ in range(repeats):
        for method in measured:  # alternating, each a fresh command
            out = subprocess.run([sys.executable, "-m", "harness.perf.startup", method], cwd=PROJECT_ROOT,
                                 capture_output=True, text=True, check=True).stdout
            measured[method].append(json.loads(out.strip().splitlines()[-1]))
    emit(f"## Process start-up ({RUNS} runs of cartpole_dqn at 600 steps, {AT_ONCE} child processes at a time)")
    emit("")
    emit("| children started by | batch wall s (median) | CPU s of the children and server (median) | CPU s per run | repeats |")
    emit("|---|---|---|---|---|")
    for method, xs in measured.items():
        wall, cpu = statistics.median(x["wall"] for x in xs), statistics.median(x["cpu"] for x in xs)
        label = "spawn (before)" if method == "spawn" else "forkserver with torch preloaded (now)"
        emit(f"| {label} | {wall:.1f} | {cpu:.1f} | {cpu / RUNS:.1f} | {len(xs)} |")
    spawn, fork = (statistics.median(x["wall"] for x in measured[m]) for m in ("spawn", "forkserver"))
    emit("")
    emit(f"The forkserver's batch takes {fork / spawn:.2f}x the spawned one's wall time (its own start included).")


if __name__ == "__main__":
    print(json.dumps(batch(sys.argv[1])))
