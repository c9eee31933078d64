"""`python -m harness.perf interrupts`: how often a Ctrl-C just after a command's first line is lost.

A terminal's Ctrl-C is a SIGINT to the whole process group. The case a timed test can only sample once: a command
that trains (a study, `harness.tune rooms_qlearning --trials 6`, and two runs, `harness.train rooms_a2c --seeds
1-2`, each into a scratch folder) started as from a terminal (SIGINT handled, its own process group), and the group
sent SIGINT the moment the command prints its first line, when it starts its forkserver and asks it for its
workers. Repeated `--repeats` times a command: how many ended "interrupted" (exit 130), and how many ran on to the
end (exit 0: the Ctrl-C was lost). Run it beside other work as well as alone: the losses it found came under load.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Callable

from harness.common.paths import PROJECT_ROOT

Emit = Callable[[str], None]
COMMANDS = (["harness.tune", "rooms_qlearning", "--trials", "6"], ["harness.train", "rooms_a2c", "--seeds", "1-2"])
"""What test_train_cli's Ctrl-C test interrupts: a study, and runs in worker processes."""


def ctrl_c_after_first_line(command: list[str], results: str) -> tuple[int, str]:
    """One try: the command's exit status and the last line of its stderr."""
    def as_from_a_terminal() -> None:
        signal.signal(signal.SIGINT, signal.SIG_DFL)  # a shell's background job would have it ignored
        os.setpgrp()

    proc = subprocess.Popen([sys.executable, "-m", *command], cwd=PROJECT_ROOT, text=True,
                            env={**os.environ, "HARNESS_RESULTS": results, "PYTHONUNBUFFERED": "1"},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=as_from_a_terminal)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")), daemon=True)  # type: ignore[union-attr]
    reader.start()
    while not lines and proc.poll() is None:
        time.sleep(0.05)
    try:
        os.killpg(proc.pid, signal.SIGINT)
    except ProcessLookupError:  # it ended before its first line could be answered
        pass
    err = proc.stderr.read()  # type: ignore[union-attr]
    proc.wait()
    reader.join(timeout=30)
    return proc.returncode, (err.strip().splitlines() or [""])[-1]


def interrupts_section(repeats: int, emit: Emit) -> dict[str, dict[int, int]]:
    emit("## Ctrl-C just after a command's first line (harness.perf interrupts)")
    emit("")
    emit(f"Each command into a scratch folder, started as from a terminal; SIGINT to its process group as its first "
         f"line is printed; {repeats} tries a command. Exit 130 with \"interrupted\" is right; exit 0 means the "
         "Ctrl-C was lost and the command trained to its end.")
    emit("")
    emit("| command | exit status | tries | its last line on stderr |")
    emit("|---|---|---|---|")
    found: dict[str, dict[int, int]] = {}
    for command in COMMANDS:
        name = f"python -m {' '.join(command)}"
        codes: Counter[int] = Counter()
        last: dict[int, str] = {}
        for i in range(repeats):
            with tempfile.TemporaryDirectory(prefix="harness-interrupts-") as tmp:
                code, line = ctrl_c_after_first_line(command, tmp)
            codes[code] += 1
            last.setdefault(code, line)
            print(f"  {command[0]}, try {i + 1}/{repeats}: exit {code} {line}", flush=True)
        for code, n in sorted(codes.items()):
            emit(f"| `{name}` | {code} | {n} | {last[code] or '(none)'} |")
        found[name] = dict(codes)
    emit("")
    emit("Lost (exit 0): " + "; ".join(f"`{name}` {codes.get(0, 0)} of {repeats}" for name, codes in found.items())
         + ".")
    return found
