"""Where the test suite's CPU goes, from a py-spy sample of the whole suite and every process it starts.

    pip install py-spy    # not a project dependency: a sampling profiler, for this one question
    py-spy record --subprocesses --nonblocking --format raw -r 50 -o suite.txt -- \\
        python -m pytest -q -n auto --dist loadgroup -p no:cacheprovider
    python tests/suite_profile.py suite.txt

It prints the share of the samples spent importing modules (all processes), the share of each kind of process (the
pytest-xdist workers, the forkservers and the runs they fork, each command a test starts, RL Zoo's and Dask's
processes) with the part of it that was importing, and the modules whose imports cost most. py-spy's sampling slows
the suite (by about a third here), so read shares, not seconds.
"""
from __future__ import annotations

import collections
import re
import sys
from dataclasses import dataclass, field

_FRAME = re.compile(r"^(?P<func>.*) \((?P<file>.*?)(?::\d+)?\)$")
_PROCESS = re.compile(r'^process \d+:"(?P<cmd>.*?)"?$')


@dataclass
class Profile:
    total: int = 0
    importing: int = 0
    by_kind: collections.Counter = field(default_factory=collections.Counter)
    importing_by_kind: collections.Counter = field(default_factory=collections.Counter)
    by_module: collections.Counter = field(default_factory=collections.Counter)
    """Samples inside each top-level import (the first module a non-import frame asked for)."""


def kind(cmd: str) -> str:
    """A process's kind from its command line."""
    if "forkserver import main" in cmd:
        return "forkserver (its imports, and the runs it forks)"
    if "exec(eval(sys.stdin.readline()))" in cmd:
        return "pytest-xdist worker (in-process tests)"
    if "-m pytest" in cmd or "pytest/__main__" in cmd:
        return "pytest (the controller)"
    m = re.search(r"-m ([\w.]+)", cmd) or re.search(r"(\S+\.py)\b", cmd)
    return f"command: {m.group(1)}" if m else f"other: {cmd[:60] or '(its command line was not read)'}"


def _short(path: str) -> str:
    return path.split("site-packages/")[-1]


def _frames(stack: str) -> list[str]:
    """A stack's frames: split at ';', except inside a process frame's quoted command line (python -c "a;b")."""
    frames: list[str] = []
    for piece in stack.split(";"):
        if frames and frames[-1].startswith("process ") and frames[-1].count('"') % 2:
            frames[-1] += ";" + piece
        else:
            frames.append(piece)
    return frames


def read(lines) -> Profile:
    """Samples from py-spy's raw format: one line per distinct stack, `frame;frame;...;frame COUNT`, outermost
    first, each process of a tree a `process PID:"command line"` frame before its own frames."""
    p = Profile()
    for line in lines:
        stack, _, count = line.rstrip("\n").rpartition(" ")
        if not count.isdigit() or not stack:
            continue
        n = int(count)
        frames = _frames(stack)
        procs = [i for i, f in enumerate(frames) if f.startswith("process ")]
        own = frames[procs[-1] + 1:] if procs else frames
        m = _PROCESS.match(frames[procs[-1]]) if procs else None
        k = kind(m.group("cmd")) if m else "unknown"
        p.total += n
        p.by_kind[k] += n
        first = next((i for i, f in enumerate(own) if f.startswith("_find_and_load ")), None)
        if first is None:
            continue
        p.importing += n
        p.importing_by_kind[k] += n
        module = next((_FRAME.match(f) for f in own[first:] if f.startswith("<module> ")), None)
        p.by_module[_short(module.group("file")) if module else "?"] += n
    return p


def report(p: Profile, top: int = 15) -> list[str]:
    def pct(n: int) -> str:
        return f"{100 * n / p.total:5.1f}%" if p.total else "  n/a"

    out = [f"{p.total:,} samples; importing modules: {pct(p.importing)} of them", "",
           "share   of it importing   process kind"]
    for k, n in p.by_kind.most_common(top):
        out.append(f"{pct(n)}  {pct(p.importing_by_kind[k])}            {k}")
    out += ["", "share   top-level import (the first module a running frame asked for)"]
    for mod, n in p.by_module.most_common(top):
        out.append(f"{pct(n)}  {mod}")
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python tests/suite_profile.py SUITE.txt (py-spy record --format raw)", file=sys.stderr)
        return 2
    try:
        with open(argv[0], errors="replace") as f:
            profile = read(f)
    except OSError as exc:
        print(f"cannot read {argv[0]}: {exc.strerror}", file=sys.stderr)
        return 2
    print("\n".join(report(profile)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
