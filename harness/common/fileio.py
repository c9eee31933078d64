"""Atomic file writes: write to a temporary name in the same folder, then rename over the target.

Durability: by default each write is fsynced before the rename, so after a power cut the file is the old one or the
whole new one. Run folders write their files with `durable=False` and make them durable together with one
`sync_filesystem` just before their `complete` marker: the same promise for the marker (it is only ever on disk
after everything it vouches for), at one journal commit per run instead of one per file (an fsync costs about as
much as a whole small run; see bench.md, section smallruns)."""
from __future__ import annotations

import ctypes
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import tomli_w

_UMASK = os.umask(0)
os.umask(_UMASK)


def write_text(path: Path, text: str, *, durable: bool = True) -> None:
    """Write `text` to `path` atomically: readers see the old file or the whole new one, never half of it.
    `durable`: fsync it before the rename (else the caller syncs, see `sync_filesystem`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600 files; results are meant to be shared
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            if durable:
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_bytes(path: Path, data: bytes) -> None:
    """Write `data` to `path` atomically, as write_text does."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json(path: Path, data: Any, *, durable: bool = True) -> None:
    write_text(path, json.dumps(data, indent=2, sort_keys=True, default=str) + "\n", durable=durable)


def write_toml(path: Path, data: dict[str, Any], header: str = "", *, durable: bool = True) -> None:
    write_text(path, header + tomli_w.dumps(data), durable=durable)


def _syncfs() -> Callable[[int], int] | None:
    try:
        return ctypes.CDLL(None, use_errno=True).syncfs  # Linux (glibc, musl)
    except (AttributeError, OSError):
        return None


_SYNCFS = _syncfs()


def sync_filesystem(path: Path) -> None:
    """Make everything written under folder `path` durable: Linux's syncfs(2) on its filesystem (one journal commit
    for however many files), elsewhere an fsync of every file under `path` and of the folders."""
    path = Path(path)
    fd = os.open(path, os.O_RDONLY)
    try:
        if _SYNCFS is not None and _SYNCFS(fd) == 0:
            return
    finally:
        os.close(fd)
    for item in [*sorted(path.rglob("*")), path]:
        fd = os.open(item, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
