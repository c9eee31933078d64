"""`python -m harness.perf interrupts`: how often a Ctrl-C just after `harness.tune`'s first line is lost.

A terminal's Ctrl-C is a SIGINT to the whole process group. The case a timed test can only sample once: a study
(`harness.tune rooms_qlearning --trials 6`, into a scratch folder) started as from a terminal (SIGINT handled, its
own process group), and the group sent SIGINT the moment the command prints its first line, when it starts its
forkserver and asks it for its workers. Repeated `--repeats` times: how many ended "interrupted" (exit 130), and
how many ran on to the end (exit 0: the Ctrl-C was lost). Run it beside other work as well as alone: the loss it
found came under load.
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
COMMAND = ["harness.tune", "rooms_qlearning", "--trials", "6"]


def ctrl_c_after_first_line(results: str) -> tuple[int, str]:
    """One try: the command's exit status and the last line of its stderr."""
    def as_from_a_terminal() -> None:
        signal.signal(signal.SIGINT, signal.SIG_DFL)  # a shell's background job would have it ignored
        os.setpgrp()

    proc = subprocess.Popen([sys.executable, "-m", *COMMAND], cwd=PROJECT_ROOT, text=True,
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


def interrupts_section(repeats: int, emit: Emit) -> dict[int, int]:
    emit("## Ctrl-C just after harness.tune's first line (harness.perf interrupts)")
    emit("")
    emit(f"`python -m {' '.join(COMMAND)}` into a scratch folder, started as from a terminal; SIGINT to its process "
         f"group as its first line is printed; {repeats} tries. Exit 130 with \"interrupted\" is right; exit 0 "
         "means the Ctrl-C was lost and the study ran to its end.")
    emit("")
    codes: Counter[int] = Counter()
    last: dict[int, str] = {}
    for i in range(repeats):
        with tempfile.TemporaryDirectory(prefix="harness-interrupts-") as tmp:
            code, line = ctrl_c_after_first_line(tmp)
        codes[code] += 1
        last.setdefault(code, line)
        print(f"  try {i + 1}/{repeats}: exit {code} {line}", flush=True)
    emit("| exit status | tries | its last line on stderr |")
    emit("|---|---|---|")
    for code, n in sorted(codes.items()):
        emit(f"| {code} | {n} | {last[code] or '(none)'} |")
    emit("")
    emit(f"Lost (exit 0): {codes.get(0, 0)} of {repeats}.")
    return dict(codes)
