"""python -m harness.list: every experiment in studies/, with its env, algorithm and budget."""
from __future__ import annotations

from harness.common.cli import ArgumentParser, cli


def make_parser() -> ArgumentParser:
    return ArgumentParser(prog="python -m harness.list", description=__doc__)


@cli
def main(argv: list[str] | None = None) -> int:
    make_parser().parse_args(argv)
    from rich.console import Console

    from harness.experiment.listing import experiments_table

    table, broken = experiments_table()
    Console(width=200).print(table)
    return 1 if broken else 0


if __name__ == "__main__":
    raise SystemExit(main())
