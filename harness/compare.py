"""python -m harness.compare NAME NAME [NAME ...]: experiments on one env, side by side, with tests.

For each pair: Welch's t-test p-value and the probability of improvement (Mann-Whitney U / (n m), rliable's
definition) with a 95% bootstrap CI, over the per-seed final scores; and a learning-curve plot.
"""
from __future__ import annotations

import itertools
import re
import sys

from harness import board
from harness.errors import ArgumentParser, UserError, cli
from harness.paths import RESULTS_ENV_VAR, results_dir
from harness.plots import learning_curves
from harness.stats import probability_of_improvement, probability_of_improvement_ci, welch_p

MIN_SEEDS = 5


def compare(results, names: list[str], warn=print) -> tuple[list[str], object]:
    groups = [g for g in board.collect(results, warn=warn).values() if g.name in names and g.runs]
    missing = [n for n in names if n not in {g.name for g in groups}]
    if missing:
        raise UserError(f"no complete runs of {', '.join(missing)} under {results}/runs "
                        f"(train with python -m harness.train {missing[0]} --seeds 0-4)")
    envs = sorted({g.env for g in groups})
    if len(envs) > 1:
        raise UserError(f"refusing to compare different envs: {'; '.join(envs)}")
    lines = []
    for g in groups:
        if len(g.runs) < MIN_SEEDS:
            lines.append(f"warning: {g.name} [{g.config_id}] has only {len(g.runs)} seed(s); "
                         f"conclusions need at least {MIN_SEEDS}")
    df = board.table(results, env=envs[0], warn=lambda m: None)
    df = df[df["experiment"].isin(names)]
    lines.append("")
    for a, b in itertools.combinations(groups, 2):
        x, y = [board.score(r) for r in a.runs], [board.score(r) for r in b.runs]
        p = probability_of_improvement(x, y)
        lo, hi = probability_of_improvement_ci(x, y)
        first, second, p_show, lo_show, hi_show = (a, b, p, lo, hi) if p >= 0.5 else (b, a, 1 - p, 1 - hi, 1 - lo)
        lines.append(f"{_algo(first)} > {_algo(second)} on {envs[0]}: P(improvement) {p_show:.2f} "
                     f"[{lo_show:.2f}, {hi_show:.2f}], Welch p = {welch_p(x, y):.3g}, "
                     f"{len(first.runs)} vs {len(second.runs)} seeds ({first.name} vs {second.name})")
    return lines, (df, groups, envs[0])


def _algo(g) -> str:
    return g.algo.upper() if ":" not in g.algo else g.algo


@cli
def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m harness.compare", description=__doc__.split("\n\n")[0])
    p.add_argument("names", nargs="+", help="experiment names (two or more) with runs on the same env")
    p.add_argument("--results", metavar="DIR", help=f"results root (default: ${RESULTS_ENV_VAR} or results/)")
    args = p.parse_args(argv)
    if len(args.names) < 2:
        raise UserError("give at least two experiment names to compare")
    results = results_dir(args.results)
    lines, (df, groups, env) = compare(results, args.names, warn=lambda m: print(f"warning: {m}", file=sys.stderr))
    cols = ["experiment", "config", "algo", "family", "seeds", "mean", "std", "iqm", "iqm_low", "iqm_high",
            "normalised_iqm", "steps_to_reference", "never_reached", "wall_s", "fps"]
    print(df[cols].to_markdown(index=False, floatfmt=".2f"))
    for line in lines:
        print(line)
    slug = re.sub(r"[^A-Za-z0-9_]+", "_", "_vs_".join(args.names))
    ref = df["reference"].dropna().iloc[0] if df["reference"].notna().any() else None
    path = learning_curves(board.curves(groups), f"{env}", results / "plots" / f"compare_{slug}.png", ref)
    print(f"learning curves: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
