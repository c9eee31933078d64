"""Experiments on one env, side by side, with tests: for each pair, over the per-seed final scores, the difference
of the means with Welch's 95% interval (which decides who is ahead, as it decides harness.tune's verdict), and the
probability of improvement (Mann-Whitney U / (n m), rliable's definition) with a 95% bootstrap CI.

NAME is the study file's own configuration (else the only configuration there is); NAME@CONFIG another one.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from harness.common.errors import UserError
from harness.common.format import count
from harness.experiment.files import check_known, own_config_id
from harness.reports.rows import Group, Warn, collect, compute_rows, score
from harness.reports.stats import (
    mean_difference_ci,
    probability_of_improvement,
    probability_of_improvement_ci,
    side_of_zero,
    welch_p,
)

MIN_SEEDS = 5


def select(groups: list[Group], spec: str, results: Path, notes: list[str] | None = None) -> Group:
    """NAME -> the runs of the study file's own configuration (else the only configuration there is);
    NAME@CONFIG -> that configuration (a prefix of its config-id is enough)."""
    name, _, config = spec.partition("@")
    mine = [g for g in groups if g.name == name and g.runs]
    if not mine:
        check_known([spec], results)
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
    own = own_config_id(name)
    chosen = [g for g in mine if g.config_id == own]
    if not chosen:
        raise UserError(f"{name} has runs of several configurations and none is the study file's own; "
                        f"name one: {ids}")
    if notes is not None:
        others = ", ".join(f"{name}@{g.config_id}" for g in mine if g is not chosen[0])
        notes.append(f"note: {name} is the study file's own configuration {chosen[0].config_id}; its runs of other "
                     f"configurations are not compared ({others}; name one as NAME@CONFIG)")
    return chosen[0]


@dataclass
class Comparison:
    """What `harness.compare` prints and draws."""

    lines: list[str]
    """Warnings, then one line per pair: who is ahead, P(improvement) with its CI, Welch's p, seeds."""
    df: pd.DataFrame
    """The leaderboard rows of the compared configurations."""
    groups: list[Group]
    env: str


def compare(results: Path, names: list[str], warn: Warn = print) -> Comparison:
    """Experiments (NAME or NAME@CONFIG) with runs on one env, pairwise, on their per-seed final scores."""
    collected = collect(results, warn=warn)
    notes: list[str] = []
    check_known(names, results)
    groups = [select(list(collected.values()), spec, results, notes) for spec in names]
    if len({(g.name, g.config_id) for g in groups}) < len(groups):
        raise UserError("the same configuration is named twice")
    envs = sorted({g.env for g in groups})
    if len(envs) > 1:
        raise UserError(f"refusing to compare different envs: {'; '.join(envs)}")
    lines = list(notes)
    for g in groups:
        if len(g.runs) < MIN_SEEDS:
            lines.append(f"warning: {g.name} [{g.config_id}] has only {len(g.runs)} seed(s); "
                         f"conclusions need at least {MIN_SEEDS}")
    chosen = {g.key for g in groups}
    df = compute_rows({k: g for k, g in collected.items() if g.env == envs[0]})  # the env's reference and random
    df = df[[(n, c) in chosen for n, c in zip(df["experiment"], df["config"])]]
    lines.append("")
    for a, b in itertools.combinations(groups, 2):
        lines.append(headline(a, b, envs[0]))
    return Comparison(lines, df, groups, envs[0])


def headline(a: Group, b: Group, env: str) -> str:
    """One sentence on a pair: an order only where Welch's 95% interval of the difference of the means leaves out 0
    (harness.tune's rule: `python -m harness.perf compare-rule` measured that the percentile bootstrap CI of
    P(improvement) leaving out 0.5, the rule before, claims an order in 7-9% of comparisons with nothing to find at
    5 seeds a side), else "no evidence of a difference"; the higher mean first, with the numbers either way. Each
    side is named by its algorithm, or by NAME@CONFIG where both have the same one (a tuned DQN against the
    shipped one)."""
    x, y = [score(r) for r in a.runs], [score(r) for r in b.runs]
    (first, fx), (second, sx) = ((a, x), (b, y)) if np.mean(x) >= np.mean(y) else ((b, y), (a, x))
    diff = mean_difference_ci(fx, sx)
    p = probability_of_improvement(fx, sx)
    plo, phi = probability_of_improvement_ci(fx, sx)
    welch = welch_p(x, y)
    interval = "no interval (a side of one seed)" if np.isnan(diff[1]) else f"[{diff[1]:+.1f}, {diff[2]:+.1f}]"
    one, two = (_algo(first), _algo(second)) if _algo(first) != _algo(second) else (_label(first), _label(second))
    numbers = (f"mean {np.mean(fx):.1f} vs {np.mean(sx):.1f}, difference {diff[0]:+.1f} {interval} (Welch's 95% CI), "
               f"P({one} > {two}) {p:.2f} [{plo:.2f}, {phi:.2f}], "
               f"Welch p = {'n/a (no spread)' if np.isnan(welch) else f'{welch:.3g}'}, "
               f"{len(first.runs)} vs {count(len(second.runs), 'seed')} ({_label(first)} vs {_label(second)})")
    if side_of_zero(diff) > 0:
        return f"{one} > {two} on {env}: {numbers}"
    return f"no evidence of a difference between {one} and {two} on {env}: {numbers}"


def _label(g: Group) -> str:
    return f"{g.name}@{g.config_id}"


def _algo(g: Group) -> str:
    return g.algo.upper() if ":" not in g.algo else g.algo
