"""python -m harness.compare NAME NAME [NAME ...]: experiments on one env, side by side, with tests.

For each pair: Welch's t-test p-value and the probability of improvement (Mann-Whitney U / (n m), rliable's
definition) with a 95% bootstrap CI, over the per-seed final scores; and a learning-curve plot.
"""
from __future__ import annotations

import re
import sys
from typing import TYPE_CHECKING

from harness.common.cli import ArgumentParser, add_results_flags, cli
from harness.common.errors import UserError
from harness.common.format import count
from harness.common.paths import describe, results_dir
from harness.experiment.files import check_known

if TYPE_CHECKING:
    import pandas as pd


def make_parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m harness.compare", description=__doc__.split("\n\n")[0])
    p.add_argument("names", nargs="+", metavar="NAME[@CONFIG]",
                   help="experiments (two or more) with runs on the same env: NAME is the study file's own "
                        "configuration, NAME@CONFIG another one (e.g. a tuned configuration's config-id)")
    p.add_argument("--wide", action="store_true",
                   help="every column of the rows (mean, std, steps to the reference, wall time, fps, ...)")
    add_results_flags(p, "the run folders compared")
    return p


@cli
def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    if len(args.names) < 2:
        raise UserError("give at least two experiment names to compare")
    results = results_dir(args.results, args.published)
    check_known(args.names, results)  # a typo is refused before pandas and the training stack are imported
    from harness.reports.compare import compare
    from harness.reports.plots import learning_curves
    from harness.reports.rows import curves, untrained

    print(f"comparing runs of {describe(results)}")
    c = compare(results, args.names, warn=lambda m: print(f"warning: {m}", file=sys.stderr))
    if args.wide:
        cols = ["experiment", "config", "algo", "family", "seeds", "mean", "std", "iqm", "iqm_low", "iqm_high",
                "normalised_iqm", "steps_to_reference", "never_reached", "wall_s", "fps"]
        print(c.df[cols].to_markdown(index=False, floatfmt=".2f"))
    else:
        print(compact_table(c.df))
    for line in c.lines:
        print(line)
    slug = re.sub(r"[^A-Za-z0-9_]+", "_", "_vs_".join(args.names))[:120]
    ref = c.df["reference"].dropna().iloc[0] if c.df["reference"].notna().any() else None
    out = results_dir(args.results) / "plots"  # your workspace even with --published: the published set is read-only
    path = learning_curves(curves(c.groups), f"{c.env}", out / f"compare_{slug}.png", ref, untrained(c.groups))
    print(f"learning curves: {path}")
    return 0


def compact_table(df: pd.DataFrame) -> str:
    """The rows in a few columns that fit 80 characters: score IQM with its CI and every seed's score (one number
    per run: the exact return where the env has a model, marked *)."""
    lines = []
    for r in df.itertuples():
        exact = "*" if r.score_is_exact else ""
        normalised = (f", normalised {r.normalised_iqm:.2f}" if r.normalised_iqm is not None
                      and r.normalised_iqm == r.normalised_iqm else "")
        lines.append(f"{r.experiment}@{r.config} ({r.algo}, {count(r.seeds, 'seed')})")
        lines.append(f"  IQM {r.iqm:.4g}{exact} [{r.iqm_low:.4g}, {r.iqm_high:.4g}]{normalised}; per seed: "
                     + ", ".join(f"{x:.4g}" for x in r.scores))
    if df["score_is_exact"].any():
        lines.append("(* = exact expected return from the env's model; --wide for every column)")
    else:
        lines.append("(--wide for every column)")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
