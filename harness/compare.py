"""python -m harness.compare NAME NAME [NAME ...]: experiments on one env, side by side, with tests.

For each pair: Welch's t-test p-value and the probability of improvement (Mann-Whitney U / (n m), rliable's
definition) with a 95% bootstrap CI, over the per-seed final scores; and a learning-curve plot.
"""
from __future__ import annotations

import itertools
import re
import sys

from harness import board
from harness.config import build_experiment
from harness.errors import ArgumentParser, UserError, cli
from harness.paths import RESULTS_ENV_VAR, results_dir
from harness.plots import learning_curves
from harness.stats import probability_of_improvement, probability_of_improvement_ci, welch_p

MIN_SEEDS = 5


def select(groups: list, spec: str, results) -> object:
    """NAME -> the runs of the study file's own configuration (else the only configuration there is);
    NAME@CONFIG -> that configuration (a prefix of its config-id is enough)."""
    name, _, config = spec.partition("@")
    mine = [g for g in groups if g.name == name and g.runs]
    if not mine:
        raise UserError(f"no complete runs of {name} under {results}/runs "
                        f"(train with python -m harness.train {name} --seeds 0-4)")
    ids = ", ".join(f"{name}@{g.config_id}" for g in mine)
    if config:
        chosen = [g for g in mine if g.config_id.startswith(config)]
        if len(chosen) != 1:
            raise UserError(f"{spec}: {'no' if not chosen else 'more than one'} configuration matches; there are {ids}")
        return chosen[0]
    if len(mine) == 1:
        return mine[0]
    try:
        own = build_experiment(name).config_id()
    except UserError:
        own = None
    chosen = [g for g in mine if g.config_id == own]
    if not chosen:
        raise UserError(f"{name} has runs of several configurations and none is the study file's own; "
                        f"name one: {ids}")
    return chosen[0]


def compare(results, names: list[str], warn=print) -> tuple[list[str], object]:
    collected = list(board.collect(results, warn=warn).values())
    groups = [select(collected, spec, results) for spec in names]
    if len({(g.name, g.config_id) for g in groups}) < len(groups):
        raise UserError("the same configuration is named twice")
    envs = sorted({g.env for g in groups})
    if len(envs) > 1:
        raise UserError(f"refusing to compare different envs: {'; '.join(envs)}")
    lines = []
    for g in groups:
        if len(g.runs) < MIN_SEEDS:
            lines.append(f"warning: {g.name} [{g.config_id}] has only {len(g.runs)} seed(s); "
                         f"conclusions need at least {MIN_SEEDS}")
    df = board.table(results, env=envs[0], warn=lambda m: None)
    chosen = {(g.name, g.config_id) for g in groups}
    df = df[[(n, c) in chosen for n, c in zip(df["experiment"], df["config"])]]
    lines.append("")
    for a, b in itertools.combinations(groups, 2):
        x, y = [board.score(r) for r in a.runs], [board.score(r) for r in b.runs]
        p = probability_of_improvement(x, y)
        lo, hi = probability_of_improvement_ci(x, y)
        first, second, p_show, lo_show, hi_show = (a, b, p, lo, hi) if p >= 0.5 else (b, a, 1 - p, 1 - hi, 1 - lo)
        lines.append(f"{_algo(first)} > {_algo(second)} on {envs[0]}: P(improvement) {p_show:.2f} "
                     f"[{lo_show:.2f}, {hi_show:.2f}], Welch p = {welch_p(x, y):.3g}, "
                     f"{len(first.runs)} vs {len(second.runs)} seeds ({_label(first)} vs {_label(second)})")
    return lines, (df, groups, envs[0])


def _label(g) -> str:
    return f"{g.name}@{g.config_id}"


def _algo(g) -> str:
    return g.algo.upper() if ":" not in g.algo else g.algo


@cli
def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m harness.compare", description=__doc__.split("\n\n")[0])
    p.add_argument("names", nargs="+", metavar="NAME[@CONFIG]",
                   help="experiments (two or more) with runs on the same env: NAME is the study file's own "
                        "configuration, NAME@CONFIG another one (e.g. a tuned configuration's config-id)")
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
    slug = re.sub(r"[^A-Za-z0-9_]+", "_", "_vs_".join(args.names))[:120]
    ref = df["reference"].dropna().iloc[0] if df["reference"].notna().any() else None
    path = learning_curves(board.curves(groups), f"{env}", results / "plots" / f"compare_{slug}.png", ref)
    print(f"learning curves: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
