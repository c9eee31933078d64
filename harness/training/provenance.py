"""What a run records about how it was made: package versions, git commit, machine."""
from __future__ import annotations

import functools
import importlib.metadata
import os
import platform
import socket
import subprocess

from harness.common.paths import PROJECT_ROOT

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
    """Commit of the project checkout and whether it had uncommitted changes outside results/ (None outside a git
    checkout)."""
    def git(*args: str) -> str | None:
        try:
            res = subprocess.run(["git", *args], cwd=PROJECT_ROOT, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return res.stdout.strip() if res.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    # outputs are not source: runs written into results/ (the published ones are tracked) do not make it dirty
    status = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)results")
    return {"commit": commit, "dirty": bool(status) if status is not None else None}


def machine() -> dict[str, object]:
    return {"host": socket.gethostname(), "pid": os.getpid(), "platform": platform.platform(),
            "cpus": os.cpu_count()}


def machine_description() -> dict[str, object]:
    """CPU model, cores available to this process, memory: what a wall-clock figure needs beside it."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in open("/proc/cpuinfo", encoding="utf-8"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    try:
        mem_gb = round(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30, 1)
    except (ValueError, OSError, AttributeError):
        mem_gb = None
    return {"cpu": cpu, "cores": cores, "memory_gb": mem_gb, "platform": platform.platform(),
            "host": socket.gethostname()}


def describe_machine(m: dict[str, object] | None = None) -> str:
    m = m or machine_description()
    mem = f", {m['memory_gb']:g} GB RAM" if m.get("memory_gb") else ""
    return f"{m['cores']} cores of {m['cpu']}{mem}, {m['platform']}"
