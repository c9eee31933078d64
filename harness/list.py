"""python -m harness.list: every experiment in studies/, with its env, algorithm and budget."""
from __future__ import annotations

import sys

from harness.common.cli import ArgumentParser, cli, console


def make_parser() -> ArgumentParser:
    return ArgumentParser(prog="python -m harness.list", description=__doc__)


@cli
def main(argv: list[str] | None = None) -> int:
    make_parser().parse_args(argv)
    from harness.experiment.listing import experiments_table

    out = console()
    table, broken = experiments_table(out.width)
    out.print(table)
    for reason in broken:  # the whole reason, however narrow the terminal: the table's column cuts it
        print(f"invalid: {reason}", file=sys.stderr)
    return 2 if broken else 0  # a broken study file is bad input


if __name__ == "__main__":
    raise SystemExit(main())
