"""A throwaway Dask cluster on loopback (tests and `harness.perf cluster`): `dask scheduler` and N `dask worker`
processes, each its own OS process, every one bound to 127.0.0.1, no dashboards, one thread per worker. Its logs,
worker folders and Dask's scratch space live in one folder, removed by `stop()` when `start` made it (a test passes
its own tmp_path, which pytest keeps for a failure's post-mortem)."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from harness.common.paths import PROJECT_ROOT


@dataclass
class LoopbackCluster:
    address: str
    root: Path
    scheduler: subprocess.Popen
    workers: list[subprocess.Popen] = field(default_factory=list)
    owns_root: bool = False
    """`root` was made by `start` (a temporary folder), so `stop` removes it."""

    def kill_worker(self, index: int) -> None:
        """SIGKILL one worker process: no goodbye to the scheduler, as when a machine dies."""
        self.workers[index].send_signal(signal.SIGKILL)
        self.workers[index].wait()

    def stop(self) -> None:
        for proc in [*self.workers, self.scheduler]:
            if proc.poll() is None:
                proc.terminate()
        for proc in [*self.workers, self.scheduler]:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if self.owns_root:
            shutil.rmtree(self.root, ignore_errors=True)


def _python_m(module: str, *args: str, log: Path) -> subprocess.Popen:
    # Dask's scratch space (the scheduler's too: /tmp/dask-scratch-space by default) inside the cluster's folder
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False", "PYTHONUNBUFFERED": "1",
           "DASK_TEMPORARY_DIRECTORY": str(log.parent)}
    return subprocess.Popen([sys.executable, "-m", module, *args], cwd=PROJECT_ROOT, env=env,
                            stdout=open(log, "wb"), stderr=subprocess.STDOUT)


def start(n_workers: int = 2, timeout: float = 60.0, root: Path | None = None) -> LoopbackCluster:
    """Start the scheduler, then `n_workers` workers, and wait until the scheduler has them all. `root`: the
    cluster's folder (default a temporary one, removed by `stop`)."""
    owns = root is None
    root = Path(tempfile.mkdtemp(prefix="harness-dask-")) if root is None else root
    root.mkdir(parents=True, exist_ok=True)
    info = root / "scheduler.json"
    scheduler = _python_m("distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                          "--scheduler-file", str(info), log=root / "scheduler.log")
    deadline = time.monotonic() + timeout
    while not info.is_file():
        if scheduler.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"dask scheduler did not start: {(root / 'scheduler.log').read_text()[-2000:]}")
        time.sleep(0.2)
    time.sleep(0.2)  # the file is written whole, but give it a moment
    address = json.loads(info.read_text())["address"]
    cluster = LoopbackCluster(address=address, root=root, scheduler=scheduler, owns_root=owns)
    for i in range(n_workers):
        cluster.workers.append(_python_m(
            "distributed.cli.dask_worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
            "--host", "127.0.0.1", "--name", f"worker-{i}", "--local-directory", str(root / f"worker-{i}"),
            log=root / f"worker-{i}.log"))
    from distributed import Client

    with Client(address, timeout=timeout, set_as_default=False) as client:
        client.wait_for_workers(n_workers, timeout=timeout)
    return cluster
