"""`harness.perf p-improvement-ci`: how often the 95% interval of P(improvement) holds the true value.

Every comparison in the harness quotes P(improvement), the chance that a run of one side beats a run of the other
(Mann-Whitney U / (n m), ties half: rliable's probability of improvement), with a 95% interval: harness.compare's
sentence, harness.tune's verdict, the leaderboard's value-based against policy-gradient pairs. Until this section it
was the percentile bootstrap of the statistic, resampling each side; with a handful of seeds a side the bootstrap
cannot reach past the sample's own extremes (2 runs against 2 that all beat the others give [1.00, 1.00]), so it
is too narrow. This measures, by simulation, how often each interval holds the true P, for:

- the percentile bootstrap (before; `harness.perf.verdict_ci.bootstrap_improvement_ci`, kept to be measured
  against);
- Newcombe's score interval (now; `harness.reports.stats.probability_of_improvement_ci`: Newcombe 2006, "Confidence
  intervals for an effect size measure based on the Mann-Whitney statistic. Part 2", method 5, the Hanley-McNeil
  variance with both sizes replaced by their mean, inverted as Wilson's interval of a rate is).

Cases with a known P: two normals a shift apart (P = Phi(shift / sqrt(2))), and scores with ties at a cap (CartPole's
500), whose P is computed from a million draws. Sizes: 3 seeds a side, 5 (a student's `--seeds 0-4`), 6 (make run's
validation), 10, and 5 against 10 (a family pooling more runs than the other). Each rate is over `repeats` seeded
simulated comparisons, with its exact 95% CI (Clopper-Pearson). Nothing is trained.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import stats

from harness.perf.verdict_ci import Draw, bootstrap_improvement_ci, capped, normal
from harness.reports.stats import probability_of_improvement_ci, rate_ci

Emit = Callable[[str], None]
PInterval = Callable[[np.ndarray, np.ndarray], tuple[float, float]]
SIMULATION_SEED = 20261225


METHODS: dict[str, PInterval] = {
    "percentile bootstrap (before)": bootstrap_improvement_ci,
    "Newcombe's score interval (now)": lambda x, y: probability_of_improvement_ci(x, y),
}


@dataclass(frozen=True)
class Case:
    name: str
    first: Draw
    second: Draw
    truth: float
    """P(a run of `first` beats a run of `second`), ties half."""


def true_p(first: Draw, second: Draw, draws: int = 1_000_000, seed: int = SIMULATION_SEED) -> float:
    """P(X > Y) + P(X = Y) / 2 from `draws` independent pairs (for cases without a closed form)."""
    rng = np.random.default_rng([seed, 1])
    x, y = first(rng, draws), second(rng, draws)
    return float(np.mean(x > y) + 0.5 * np.mean(x == y))


def cases() -> list[Case]:
    shifts = [Case(f"N({d}, 1) against N(0, 1)", normal(d, 1), normal(0, 1), float(stats.norm.cdf(d / np.sqrt(2))))
              for d in (0, 1, 2, 3)]
    top, low = capped(0.6, 500, 300, 100), capped(0.3, 500, 300, 100)
    return [*shifts,
            Case("ties at a cap: 500 w.p. 0.6, else N(300, 100) capped, against 500 w.p. 0.3", top, low,
                 true_p(top, low))]


SIZES: tuple[tuple[int, int], ...] = ((3, 3), (5, 5), (6, 6), (10, 10), (5, 10))


def coverage(case: Case, sizes: tuple[int, int], repeats: int, methods: dict[str, PInterval] | None = None,
             seed: int = SIMULATION_SEED) -> dict[str, tuple[int, float]]:
    """Per method: (comparisons whose interval held the true P, the intervals' mean width), of `repeats`; every
    method is asked about the same simulated comparisons."""
    methods = METHODS if methods is None else methods
    n, m = sizes
    rng = np.random.default_rng([seed, n, m])
    held = {k: 0 for k in methods}
    width = {k: 0.0 for k in methods}
    for _ in range(repeats):
        x, y = case.first(rng, n), case.second(rng, m)
        for k, ci in methods.items():
            lo, hi = ci(x, y)
            held[k] += bool(lo <= case.truth <= hi)
            width[k] += hi - lo
    return {k: (held[k], width[k] / repeats) for k in methods}


def p_improvement_section(emit: Emit, repeats: int = 2000, sizes: tuple[tuple[int, int], ...] = SIZES) -> None:
    emit("## P(improvement)'s interval: how often it holds the true value (harness.perf p-improvement-ci)")
    emit("")
    emit(f"Simulated comparisons ({repeats:,} per row, seeded): each draws two sides' scores, computes P(improvement) "
         "(Mann-Whitney U / (n m), ties half) and asks each 95% interval whether it holds the case's true P. "
         "*Before*: the percentile bootstrap, each side resampled; *now*: Newcombe's score interval (2006, method "
         "5). A 95% interval should hold the truth in 95% of comparisons. Exact 95% CIs of the rates.")
    emit("")
    emit("| case | true P | seeds a side | interval | held the true P [95% CI] | mean width |")
    emit("|---|---|---|---|---|---|")
    for case in cases():
        for size in sizes:
            for k, (held, width) in coverage(case, size, repeats).items():
                lo, hi = rate_ci(held, repeats)
                emit(f"| {case.name} | {case.truth:.3f} | {size[0]} vs {size[1]} | {k} | {held / repeats:.1%} "
                     f"[{lo:.1%}, {hi:.1%}] | {width:.2f} |")
    emit("")
    emit("Goal: every row of the interval now holds the true P in at least 93% of comparisons (a 95% interval, "
         "allowing for the discreteness of U at a few seeds a side).")

