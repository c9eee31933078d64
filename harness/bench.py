"""python -m harness.bench: the old name of `python -m harness.perf` (performance figures), kept working."""
from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    sys.stderr.write("note: harness.bench is now harness.perf (performance figures; harness.benchmark runs suites)\n")
    from harness.perf.command import main as perf

    return perf(argv)


if __name__ == "__main__":
    raise SystemExit(main())
