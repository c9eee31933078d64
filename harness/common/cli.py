"""The conventions every command follows: usage errors and UserErrors as one line with exit status 2, Ctrl-C and
`kill` (SIGTERM) as an interruption (exit 130) that marks runs interrupted, bugs with their traceback."""
from __future__ import annotations

import argparse
import functools
import signal
import sys
from collections.abc import Callable
from types import FrameType
from typing import NoReturn

from harness.common.errors import EXIT_USAGE, UserError


class ArgumentParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (what was wrong, where to look) and exit status 2."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message} (see --help)\n")
        raise SystemExit(EXIT_USAGE)


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def interrupt_on_sigterm() -> None:
    """`kill PID` (SIGTERM) stops a command the way Ctrl-C does: runs are marked interrupted, records written."""
    signal.signal(signal.SIGTERM, _raise_interrupt)


def cli(main: Callable[..., int | None]) -> Callable[..., int]:
    """Wrap a CLI entry point: UserError -> one line on stderr and exit 2; Ctrl-C or SIGTERM -> exit 130. Bugs keep
    tracebacks."""

    @functools.wraps(main)
    def wrapper(*args: object, **kwargs: object) -> int:
        interrupt_on_sigterm()
        try:
            return main(*args, **kwargs) or 0
        except UserError as exc:
            sys.stderr.write(f"error: {exc}\n")
            return EXIT_USAGE
        except KeyboardInterrupt:
            sys.stderr.write("interrupted\n")
            return 130

    return wrapper


def default_workers() -> int:
    """The cores this process may use: the default number of worker processes (`--workers`)."""
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def command_line(module: str, argv: list[str] | None) -> str:
    """The command as a user would retype it (`python -m harness.train cartpole_dqn --seeds 0-4`), recorded in run
    folders and suite records."""
    import shlex

    return shlex.join(["python", "-m", module, *(sys.argv[1:] if argv is None else argv)])
