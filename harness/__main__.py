"""`harness COMMAND ...` (or `python -m harness COMMAND ...`): one entry point for every command.
`python -m harness.COMMAND ...` works the same."""
from __future__ import annotations

import importlib
import sys

COMMANDS = {
    "train": "train an experiment (studies/NAME.toml) on one or more seeds",
    "tune": "tune an experiment's hyperparameters with Optuna, then validate on fresh seeds",
    "benchmark": "run a benchmark suite (studies/suites/SUITE.toml) and build the leaderboard",
    "leaderboard": "build the leaderboard (md, csv, html, pictures) from the run folders",
    "compare": "compare experiments on one env: probability of improvement, Welch's test, curves",
    "solve": "solve an env with an exact model: V*, Q*, the optimal policy",
    "enjoy": "watch or record a trained run",
    "list": "list the experiments in studies/",
    "perf": "performance figures (speed, tuning power, RL Zoo side by side) -> results/bench.md",
}
MODULES = {"perf": "harness.perf.command", "bench": "harness.bench"}
"""Commands whose module is not harness.COMMAND; `bench` is perf's old name, still accepted."""


def usage() -> str:
    width = max(map(len, COMMANDS))
    lines = ["usage: harness COMMAND [ARGS...]   (or python -m harness.COMMAND [ARGS...])", "", "commands:"]
    lines += [f"  {name:<{width}}  {what}" for name, what in COMMANDS.items()]
    lines += ["", "`harness COMMAND --help` shows a command's options."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] in ("-h", "--help", "help"):
        print(usage())
        return 0
    if not argv:  # as git does: a command is needed; the usage says which, and the status says it was missing
        sys.stderr.write(usage() + "\n")
        return 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS and name not in MODULES:
        from harness.common.errors import suggest

        sys.stderr.write(f"harness: unknown command {name!r}{suggest(name, COMMANDS)}; "
                         f"allowed: {', '.join(COMMANDS)} (see harness --help)\n")
        return 2
    from harness.common import cli

    cli.INVOKED_AS = "harness "  # `harness train --help` says "usage: harness train", not "python -m harness.train"
    module = importlib.import_module(MODULES.get(name, f"harness.{name}"))
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
