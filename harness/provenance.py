"""What a run records about how it was made: package versions, git commit, machine."""
from __future__ import annotations

import functools
import importlib.metadata
import os
import platform
import socket
import subprocess

from harness.paths import PROJECT_ROOT

PACKAGES = ("stable-baselines3", "gymnasium", "torch", "numpy", "optuna", "pandas", "scipy", "box2d")


@functools.cache
def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


@functools.cache
def git_state() -> dict[str, object]:
    """Commit of the project checkout and whether it had uncommitted changes (None outside a git checkout)."""
    def git(*args: str) -> str | None:
        try:
            res = subprocess.run(["git", *args], cwd=PROJECT_ROOT, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return res.stdout.strip() if res.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": bool(status) if status is not None else None}


def machine() -> dict[str, object]:
    return {"host": socket.gethostname(), "pid": os.getpid(), "platform": platform.platform(),
            "cpus": os.cpu_count()}
