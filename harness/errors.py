"""Errors a user can cause, and the one-line, exit-status-2 way the command-line tools report them."""
from __future__ import annotations

import argparse
import difflib
import functools
import sys
from collections.abc import Callable, Iterable

EXIT_USAGE = 2


class UserError(Exception):
    """A mistake in what the user asked for (a name, a value, a path). Reported as one line, exit status 2."""


def suggest(name: str, choices: Iterable[str], n: int = 3) -> str:
    """' (did you mean: a, b?)' for the closest choices, or '' if none is close."""
    close = difflib.get_close_matches(name, list(choices), n=n, cutoff=0.5)
    return f" (did you mean: {', '.join(close)}?)" if close else ""


class ArgumentParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (what was wrong, where to look) and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see --help)\n")
        raise SystemExit(EXIT_USAGE)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def interrupt_on_sigterm() -> None:
    """`kill PID` (SIGTERM) stops a command the way Ctrl-C does: runs are marked interrupted, records written."""
    import signal

    signal.signal(signal.SIGTERM, _raise_interrupt)


def cli(main: Callable[..., int | None]) -> Callable[..., int]:
    """Wrap a CLI entry point: UserError -> one line on stderr and exit 2; Ctrl-C or SIGTERM -> exit 130. Bugs keep
    tracebacks."""

    @functools.wraps(main)
    def wrapper(*args, **kwargs) -> int:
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
