"""RL benchmark harness: experiments from `studies/*.toml`, trained by SB3, recorded as run folders in `results/`."""
import os as _os
import sys as _sys


def _interrupted(kind, value, tb, _previous=_sys.excepthook):  # noqa: ANN001 - sys.excepthook's signature
    """Ctrl-C before a command's own handler runs (while Python imports torch, in it or in a process it started):
    the command's one line, "interrupted", instead of a traceback of whatever was importing; a child process
    prints nothing (its parent says it). Anything else: the usual traceback."""
    if not issubclass(kind, KeyboardInterrupt):
        return _previous(kind, value, tb)
    if not _CHILD:
        _sys.stderr.write("interrupted\n")
    return None


# A process a command started: spawned by multiprocessing, or forked from its forkserver (which imports harness
# for its children: harness.common.processes).
_CHILD = "--multiprocessing-fork" in _sys.argv or (_sys.argv[:1] == ["-c"] and "multiprocessing.forkserver" in _sys.modules)

# Only when the harness runs as a command (`python -m harness...`, whose argv[0] is "-m" while the package is
# imported; the `harness` console script) or as a process one started: a notebook or a script that imports
# harness keeps its own excepthook.
if _sys.argv[:1] == ["-m"] or _os.path.basename(_sys.argv[0] if _sys.argv else "") == "harness" or _CHILD:
    _sys.excepthook = _interrupted
    # Here, not only in `cli`: a command module may import torch as it loads (harness.tune does, through SB3),
    # before its `cli` wrapper runs, and a Ctrl-C inside torch's C++ initialisation aborts the process (exit -6)
    from harness.common.interrupts import shield_torch_import as _shield_torch_import

    _shield_torch_import()
