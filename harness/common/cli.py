"""The conventions every command follows: usage errors and UserErrors as one line with exit status 2, Ctrl-C and
`kill` (SIGTERM) as an interruption (exit 130) that marks runs interrupted, bugs with their traceback."""
from __future__ import annotations

import argparse
import functools
import math
import signal
import sys
from collections.abc import Callable
from types import FrameType
from typing import TYPE_CHECKING, Any, NoReturn

if TYPE_CHECKING:
    from rich.console import Console

from harness.common.errors import EXIT_USAGE, UserError
from harness.common.interrupts import shield_torch_import

INVOKED_AS = "python -m harness."
"""How the user named the command: `harness COMMAND` sets it to "harness " (harness/__main__.py), so usage lines and
errors name the command as it was typed."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (what was wrong, where to look) and exit status 2, and the program
    named as the user typed it (`python -m harness.train` or `harness train`)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        prog = kwargs.get("prog")
        if isinstance(prog, str) and prog.startswith("python -m harness."):
            kwargs["prog"] = INVOKED_AS + prog[len("python -m harness."):]
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message} (see --help)\n")
        raise SystemExit(EXIT_USAGE)


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def interrupt_on_sigterm() -> None:
    """`kill PID` (SIGTERM) stops a command the way Ctrl-C does: runs are marked interrupted, records written."""
    signal.signal(signal.SIGTERM, _raise_interrupt)


def _redeliver_lost_interrupts(unraisable: object) -> None:
    """sys.unraisablehook: a Ctrl-C that lands in a callback Python cannot raise from (a weakref callback such as
    importlib's module-lock cleanup, a __del__) is printed as "Exception ignored in ..." and lost, and the command
    ran on to its end. Here it is raised again in the main thread, where `cli` turns it into "interrupted"."""
    import _thread
    import threading

    if issubclass(getattr(unraisable, "exc_type", type(None)), KeyboardInterrupt):
        # from another thread, once this hook has returned: raised here, it would be swallowed again. Through a
        # signal Python handles: a command started in the background by a shell ignores SIGINT (it came by SIGTERM).
        # Sent to the main thread itself, as a terminal's Ctrl-C usually lands, so a main thread blocked in a call
        # (a sleep, a wait on a child) wakes to it; interrupt_main only marks it, for after that call returns
        signum = next((s for s in (signal.SIGINT, signal.SIGTERM) if callable(signal.getsignal(s))), None)
        if signum is None:  # neither is handled by Python: mark it, as interrupt_main does for SIGINT
            threading.Timer(0.05, _thread.interrupt_main).start()
        else:
            threading.Timer(0.05, signal.pthread_kill, args=(threading.main_thread().ident, signum)).start()
    else:
        sys.__unraisablehook__(unraisable)  # type: ignore[arg-type]


def cli(main: Callable[..., int | None]) -> Callable[..., int]:
    """Wrap a CLI entry point: UserError -> one line on stderr and exit 2; Ctrl-C or SIGTERM -> exit 130. Bugs keep
    tracebacks."""

    @functools.wraps(main)
    def wrapper(*args: object, **kwargs: object) -> int:
        interrupt_on_sigterm()
        sys.unraisablehook = _redeliver_lost_interrupts
        shield_torch_import()
        try:
            return main(*args, **kwargs) or 0
        except UserError as exc:
            sys.stderr.write(f"error: {exc}\n")
            return EXIT_USAGE
        except KeyboardInterrupt:
            sys.stderr.write("interrupted\n")
            return 130
        except BrokenPipeError:  # the reader went away (`| head -1`): what it wanted, it has; end quietly
            _silence_stdout()
            return 0

    return wrapper


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that Python's flush at exit does not fail again on the closed pipe."""
    import os

    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())


def console(**kwargs: object) -> Console:
    """The rich Console commands print with: on a closed pipe it raises BrokenPipeError (ended quietly by `cli`)
    where rich's own exits with status 1; to a file or pipe its tables are 100 columns wide (or $COLUMNS), not rich's 80, and lines of text are never
    broken (soft wrap), so a log holds each line whole."""
    from rich.console import Console as RichConsole

    class _Console(RichConsole):
        def on_broken_pipe(self) -> None:
            self.quiet = True
            raise BrokenPipeError

    import os

    if not sys.stdout.isatty():
        if "width" not in kwargs and "COLUMNS" not in os.environ:
            kwargs["width"] = 100  # tables
        kwargs.setdefault("soft_wrap", True)  # lines of text stay whole: a pipe or a log is not a terminal to fit
    return _Console(**kwargs)  # type: ignore[arg-type]


def add_results_flags(p: argparse.ArgumentParser, what: str = "where outputs go") -> None:
    """--results DIR and --published: the results root a command reads and writes (see harness.common.paths)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--results", default=None, metavar="DIR",
                   help=f"{what} (default: $HARNESS_RESULTS, else your workspace results/, which git ignores)")
    g.add_argument("--published", action="store_true",
                   help="the published benchmark, results/published/ (committed) instead of your workspace")


def step_count(text: str) -> int:
    """An argparse type for a number of env steps as people write them: 20000, 20_000 or 2e4 (what `--set
    total_timesteps=2e4` and SB3's `learn(2e4)` take); a fraction or a word is refused (the range is checked later,
    with the experiment's other fields) and so is a count below 1, here, before the command imports torch."""
    try:
        value = float(text)  # takes 20_000 too
    except ValueError:
        value = math.nan
    if not value.is_integer():
        raise argparse.ArgumentTypeError(f"expected a whole number of steps, e.g. 20000, 20_000 or 2e4, got {text!r}")
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected at least 1 step, got {text!r}")
    return int(value)


def default_workers() -> int:
    """The cores this process may use: the default number of worker processes (`--workers`)."""
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def command_line(module: str, argv: list[str] | None) -> str:
    """The command as a user would retype it (`python -m harness.train cartpole_dqn --seeds 0-4`), recorded in run
    folders and suite records."""
    import shlex

    return shlex.join(["python", "-m", module, *(sys.argv[1:] if argv is None else argv)])
