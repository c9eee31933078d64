"""python -m harness.leaderboard [--env ENV] [--min-seeds N]: results/leaderboard.{md,csv,html} + results/plots/*.png

One row per (env, experiment, configuration), sorted within each env by IQM; statistics as harness.reports.rows
describes; pictures per env and across envs. Reads run folders only. Prints the best configuration per env and
where the full tables are.
"""
from __future__ import annotations

import sys
from pathlib import Path

from harness.common.cli import ArgumentParser, add_results_flags, cli
from harness.common.errors import UserError
from harness.common.format import count
from harness.common.paths import describe, results_dir


def make_parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m harness.leaderboard", description=__doc__.split("\n\n")[0])
    p.add_argument("--env", help="only this env (an env id, or its label with kwargs)")
    p.add_argument("--min-seeds", type=int, default=1, help="leave out rows with fewer complete seeds")
    add_results_flags(p, "the run folders read and where the leaderboard goes")
    p.add_argument("--readme", metavar="FILE", help="also fill FILE's <!-- published:start/end --> block with the "
                                                   "summary table, the benchmark targets and the suite's record")
    return p


@cli
def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    if args.min_seeds < 1:
        raise UserError(f"--min-seeds must be >= 1, got {args.min_seeds}")
    from harness.reports import readme_block
    from harness.reports.page import write_leaderboard
    from harness.reports.rows import load_board

    results = results_dir(args.results, args.published)
    if args.readme:
        readme_block.check_readme(Path(args.readme))  # before anything is written
    board = load_board(results, args.env, args.min_seeds, warn=lambda m: print(f"warning: {m}", file=sys.stderr))
    out = write_leaderboard(board, results)
    if args.readme:
        readme_block.update_readme(Path(args.readme), board.df, results)
        out["readme"] = Path(args.readme)
    from harness.common.cli import console
    from harness.reports.summary import best_rows

    shown = console()
    shown.print(best_rows(board.df))
    shown.print(f"{count(len(board.df), 'row')} over {count(board.df['env'].nunique(), 'env')}, from the run folders of "
                f"{describe(results)}")
    shown.print(f"written: {', '.join(str(p) for p in out.values())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
