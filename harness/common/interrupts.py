"""Interruptions that land where Python cannot raise them cleanly: while torch imports, or inside a cleanup.

Ctrl-C while torch imports is held until the import has finished, then raised.

torch's C++ extension calls back into Python while it initialises (pybind11). A KeyboardInterrupt raised in one
of those callbacks crosses into C++, where nothing catches it: `terminate called after throwing an instance of
'pybind11::error_already_set'`, and the command dies of SIGABRT (exit -6), its runs not marked interrupted. So
the harness package, as a command loads it (and `cli`, for a command called from Python), puts `TorchImportShield`
first on sys.meta_path: the top-level `import torch` in the main thread runs with SIGINT and SIGTERM noted instead
of raised, and a noted one is raised as KeyboardInterrupt once torch is in. As the package loads, not only in
`cli`: a command module may import torch before its `cli` wrapper runs (harness.tune does, through SB3).

A KeyboardInterrupt raised inside a block whose cleanup then fails comes out as the cleanup's error, the interrupt
only its `__context__`: SIGTERM inside `np.savez` (SB3's EvalCallback writing evaluations.npz) surfaced as
"ValueError: Can't close the ZIP file while there is an open writing handle on it". `interruption_in` finds it.
"""
from __future__ import annotations

import contextlib
import importlib.abc
import importlib.machinery
import signal
import threading
from collections.abc import Iterator, Sequence
from types import ModuleType
from typing import Any


@contextlib.contextmanager
def interrupts_held() -> Iterator[None]:
    """SIGINT and SIGTERM, where Python handles them, noted while the block runs and raised as KeyboardInterrupt
    after it (the main thread only: elsewhere a handler cannot be set, and none runs)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted: list[int] = []
    held = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    held = {s: h for s, h in held.items() if callable(h)}  # an ignored signal stays ignored
    for s in held:
        signal.signal(s, lambda signum, frame: noted.append(signum))
    try:
        yield
    finally:
        for s, h in held.items():
            signal.signal(s, h)
    if noted:
        raise KeyboardInterrupt(f"signal {noted[0]} (held while torch imported)")


class TorchImportShield(importlib.abc.MetaPathFinder):
    """Finds `torch` as the path finder does, and runs its top-level module under `interrupts_held`."""

    def find_spec(self, fullname: str, path: Sequence[str] | None = None,
                  target: ModuleType | None = None) -> importlib.machinery.ModuleSpec | None:
        if fullname != "torch":
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        run = spec.loader.exec_module

        def exec_module(module: Any) -> None:
            with interrupts_held():
                run(module)

        spec.loader.exec_module = exec_module  # type: ignore[method-assign]
        return spec


def shield_torch_import() -> None:
    """Once per process: `import torch` from here on is held against Ctrl-C (a no-op once torch is imported)."""
    import sys

    if "torch" not in sys.modules and not any(isinstance(f, TorchImportShield) for f in sys.meta_path):
        sys.meta_path.insert(0, TorchImportShield())


def interruption_in(exc: BaseException) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt that `exc` is, or that it was raised while handling (its `__cause__` or `__context__`,
    followed back), or None: an error a cleanup raised because an interrupt cut it short is that interrupt."""
    seen: set[int] = set()
    current: BaseException | None = exc
    while current is not None and id(current) not in seen:
        if isinstance(current, KeyboardInterrupt):
            return current
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return None
