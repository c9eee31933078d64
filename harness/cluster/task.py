"""What a Dask worker runs: one `run(experiment, seed)` into a scratch folder of its own, returned as the run
folder's files, so workers need no filesystem shared with the client. The scratch folder is removed either way;
a worker that dies mid-run leaves nothing anywhere the client reads (Dask runs the task again elsewhere)."""
from __future__ import annotations

import shutil
import socket
import tempfile
import traceback
from pathlib import Path
from typing import Any

from harness.experiment.experiment import Experiment
from harness.training.callbacks import StopWhen

TRACEBACK = "traceback.txt"


def pack(folder: Path) -> dict[str, bytes]:
    """Every file under `folder`, by its path relative to it."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def train_remote(exp: Experiment, seed: int, command: str | None, save_model: bool = True,
                 stop_when: StopWhen | None = None) -> dict[str, Any]:
    """Train one run on this worker; returns {files, error, worker, host}. A failing run returns its error and
    whatever its folder held (meta.json says failed, traceback.txt why) rather than raising: Dask would retry a
    raise, and a run that fails on one worker fails on every other."""
    from harness.training.run import run

    try:
        from distributed import get_worker

        worker = get_worker().address
    except (ImportError, ValueError):
        worker = "not a worker"
    scratch = Path(tempfile.mkdtemp(prefix="harness-task-"))
    folder = scratch / "run"
    error = None
    try:
        try:
            run(exp, seed, scratch, command=command, path=folder, save_model=save_model, stop_when=stop_when)
        except Exception as exc:  # noqa: BLE001 - sent home as the run's error
            error = f"{type(exc).__name__}: {exc}"
            if folder.is_dir():
                (folder / TRACEBACK).write_text(traceback.format_exc())
        files = pack(folder) if folder.is_dir() else {}
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return {"files": files, "error": error, "worker": worker, "host": socket.gethostname()}
