"""`harness.perf verdict-ci`: how often each way of drawing the verdict's interval says "different" when nothing is.

harness.tune's verdict ("tuning helped", "no evidence", "did not help") is decided by whether the 95% confidence
interval of mean(tuned) - mean(baseline), over the validation seeds (6 in make run), lies above zero, below it or
around it; the ablation's factors, the tuners table and the benchmark targets decide the same way. So the
interval's coverage is the verdict's false-positive rate: with nothing to find, a 95% interval should leave out
zero in 5% of studies (2.5% on each side). This measures it by simulation, for the independent-samples percentile
bootstrap (what harness.reports.stats used until the verdict became Welch's) and Welch's t interval
(`harness.reports.stats.mean_difference_ci`), at 6 and 12 seeds a side, on score distributions like this study's:

- a normal null (both sides N(150, 40): the baseline's level and spread on seeds 20-31);
- the committed study's own baseline (its six validated scores on seeds 0-5, results/published/studies/cartpole_dqn/
  validation.json), resampled on both sides;
- an unequal-spread null: the baseline's N(150, 40) against a pick that is good on half the seeds and poor on the
  rest (half N(60, 30), half N(240, 30)), the same mean: what seed 10's pick looked like;
- an effect that is there (+80: N(150, 40) against N(230, 80)), where the rate is the interval's power.

Each rate is over `repeats` simulated studies, with its exact 95% CI (Clopper-Pearson). Nothing is trained.

`harness.perf compare-rule` asks the same of harness.compare's "A > B" at 5 and 10 seeds a side: its rule before
(the percentile bootstrap CI of P(improvement) leaving out 0.5) and now (the verdict's Welch's t), on these cases
and a null with ties at CartPole's cap of 500.
"""
from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import stats

from harness.common.paths import PROJECT_ROOT
from harness.reports.stats import BOOTSTRAP_SEED, N_RESAMPLES, mean_difference_ci, rate_ci

Emit = Callable[[str], None]
Draw = Callable[[np.random.Generator, int], np.ndarray]
SIMULATION_SEED = 20261221


def percentile_difference_ci(a: np.ndarray, b: np.ndarray, confidence: float = 0.95) -> tuple[float, float, float]:
    """The verdict's interval before the switch: the independent-samples percentile bootstrap (scipy.stats.bootstrap,
    N_RESAMPLES, fixed seed), kept here to be measured against."""
    diff = float(a.mean() - b.mean())
    res = stats.bootstrap((a, b), lambda x, y, axis=-1: np.mean(x, axis=axis) - np.mean(y, axis=axis),
                          confidence_level=confidence, n_resamples=N_RESAMPLES, method="percentile",
                          vectorized=True, rng=np.random.default_rng(BOOTSTRAP_SEED))
    return diff, float(res.confidence_interval.low), float(res.confidence_interval.high)


Interval = Callable[[np.ndarray, np.ndarray], tuple[float, float, float]]
METHODS: dict[str, Interval] = {
    "percentile bootstrap (before)": percentile_difference_ci,
    "Welch's t (now)": lambda a, b: mean_difference_ci(a, b),
}


def normal(mean: float, sd: float) -> Draw:
    return lambda rng, n: rng.normal(mean, sd, n)


def bimodal(low: tuple[float, float], high: tuple[float, float]) -> Draw:
    """Each seed good or poor with probability 1/2: N(*high) or N(*low)."""
    def draw(rng: np.random.Generator, n: int) -> np.ndarray:
        good = rng.random(n) < 0.5
        return np.where(good, rng.normal(*high, n), rng.normal(*low, n))
    return draw


def resample(values: list[float]) -> Draw:
    pool = np.asarray(values, dtype=float)
    return lambda rng, n: rng.choice(pool, n)


def committed_baseline() -> list[float]:
    """The committed make-run study's baseline, validated on seeds 0-5."""
    data = json.loads((PROJECT_ROOT / "results" / "published" / "studies" / "cartpole_dqn" / "validation.json")
                      .read_text())
    return next(v["values"] for v in data["validated"] if v["baseline"])


@dataclass(frozen=True)
class Case:
    name: str
    tuned: Draw
    baseline: Draw
    effect: bool
    """True: the tuned side is better, so the rate is power; False: a null, so the rate is false positives."""


def cases() -> list[Case]:
    base = committed_baseline()
    return [
        Case("null: both N(150, 40)", normal(150, 40), normal(150, 40), False),
        Case(f"null: both the committed baseline's scores ({', '.join(f'{v:.0f}' for v in base)}), resampled",
             resample(base), resample(base), False),
        Case("null, unequal spread: half N(60, 30) half N(240, 30) against N(150, 40)", bimodal((60, 30), (240, 30)),
             normal(150, 40), False),
        Case("effect +80: N(230, 80) against N(150, 40)", normal(230, 80), normal(150, 40), True),
    ]


def rates(case: Case, n: int, repeats: int, seed: int = SIMULATION_SEED,
          methods: dict[str, Interval] | None = None) -> dict[str, tuple[int, int]]:
    """Per method (default METHODS), (studies whose interval lies above 0, studies whose interval lies below 0), of
    `repeats`; every method is asked about the same simulated studies."""
    methods = METHODS if methods is None else methods
    rng = np.random.default_rng([seed, n])
    out = {m: [0, 0] for m in methods}
    for _ in range(repeats):
        a, b = case.tuned(rng, n), case.baseline(rng, n)
        for m, ci in methods.items():
            _, lo, hi = ci(a, b)
            out[m][0] += lo > 0
            out[m][1] += hi < 0
    return {m: (above, below) for m, (above, below) in out.items()}


def _emit_rates(studies: list[Case], sizes: tuple[int, ...], repeats: int, methods: dict[str, Interval],
                emit: Emit) -> None:
    """A row per (case, seeds a side, method): how often its interval lay above 0, and on either side, with exact
    95% CIs of the rates."""
    for case in studies:
        for n in sizes:
            for m, (above, below) in rates(case, n, repeats, methods=methods).items():
                lo, hi = rate_ci(above, repeats)
                elo, ehi = rate_ci(above + below, repeats)
                emit(f"| {case.name} | {n} | {m} | {above / repeats:.1%} [{lo:.1%}, {hi:.1%}] | "
                     f"{(above + below) / repeats:.1%} [{elo:.1%}, {ehi:.1%}] |")


def verdict_ci_section(emit: Emit, repeats: int = 2000, sizes: tuple[int, ...] = (6, 12)) -> None:
    emit("## The verdict's interval: how often it says \"different\" (harness.perf verdict-ci)")
    emit("")
    emit(f"Simulated studies ({repeats:,} per row, seeded): each draws the tuned and the baseline scores on n seeds a "
         "side and asks each interval of mean(tuned) - mean(baseline) (95%) whether it lies above 0 (\"tuning "
         "helped\") or below it. Under a null the rate above 0 should be 2.5% and the two sides together 5%; under "
         "the effect, the rate above 0 is the power. Exact 95% CIs of the rates.")
    emit("")
    emit("| case | seeds a side | interval | above 0 [95% CI] | either side [95% CI] |")
    emit("|---|---|---|---|---|")
    _emit_rates(cases(), sizes, repeats, METHODS, emit)
    emit("")
    emit("Goal: under every null, \"either side\" within 5% (its CI holding 5%), and \"above 0\" within 2.5%.")


def bootstrap_improvement_ci(x: np.ndarray, y: np.ndarray, confidence: float = 0.95) -> tuple[float, float]:
    """P(improvement)'s interval before Newcombe's (harness.reports.stats until `harness.perf p-improvement-ci`
    measured it): the percentile bootstrap, each side resampled on its own (scipy.stats.bootstrap, N_RESAMPLES / 5
    resamples, fixed seed), (0.5, 0.5) when every score is the same; kept here to be measured against."""
    from harness.reports.stats import _fraction_better

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if len(x) < 2 or len(y) < 2:
        return (float("nan"), float("nan"))
    if len(np.unique(np.concatenate([x, y]))) < 2:
        return (0.5, 0.5)
    res = stats.bootstrap((x, y), _fraction_better, confidence_level=confidence, n_resamples=N_RESAMPLES // 5,
                          method="percentile", vectorized=True, rng=np.random.default_rng(BOOTSTRAP_SEED))
    return (float(res.confidence_interval.low), float(res.confidence_interval.high))


def improvement_interval(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """harness.compare's rule before it took the verdict's: P(a > b) with its percentile bootstrap CI, less 0.5, so
    that "above 0" is "A > B" as for a difference."""
    from harness.reports.stats import probability_of_improvement

    p = probability_of_improvement(a, b)
    lo, hi = bootstrap_improvement_ci(a, b)
    return p - 0.5, lo - 0.5, hi - 0.5


COMPARE_METHODS: dict[str, Interval] = {
    "P(improvement), percentile bootstrap (before)": improvement_interval,
    "Welch's t, the verdict's (now)": lambda a, b: mean_difference_ci(a, b),
}


def capped(p_top: float, top: float, mean: float, sd: float) -> Draw:
    """A score at the env's cap with probability p_top, else N(mean, sd) below it: CartPole's 500, with ties."""
    def draw(rng: np.random.Generator, n: int) -> np.ndarray:
        return np.where(rng.random(n) < p_top, top, np.minimum(rng.normal(mean, sd, n), top))
    return draw


def compare_cases() -> list[Case]:
    """The verdict's cases, and a null with ties at a cap (two algorithms that both often solve CartPole)."""
    return [*cases(), Case("null with ties: both 500 w.p. 0.6, else N(300, 100)", capped(0.6, 500, 300, 100),
                           capped(0.6, 500, 300, 100), False)]


def compare_rule_section(emit: Emit, repeats: int = 2000, sizes: tuple[int, ...] = (5, 10)) -> None:
    """harness.compare's "A > B" against its "no evidence", asked of the same simulated pairs of algorithms: how
    often each rule claims an order when there is none, and how often it finds one that is there."""
    emit("## harness.compare's order: how often it says \"A > B\" (harness.perf compare-rule)")
    emit("")
    emit(f"Simulated comparisons ({repeats:,} per row, seeded): each draws two configurations' scores on n seeds a "
         "side (5: a student's `--seeds 0-4`; 10: the published LunarLander rows) and asks each rule whether one is "
         "ahead. *Before*: an order where the percentile bootstrap 95% CI of P(improvement) leaves out 0.5; *now*: "
         "where Welch's 95% interval of the difference of the means leaves out 0, the rule harness.tune's verdict, "
         "the ablation, the tuners table and the benchmark targets decide by. Under a null an order should be "
         "claimed in 5% of comparisons; under the effect, the rate above 0 is the power. Exact 95% CIs of the rates.")
    emit("")
    emit("| case | seeds a side | rule | A > B [95% CI] | an order either way [95% CI] |")
    emit("|---|---|---|---|---|")
    _emit_rates(compare_cases(), sizes, repeats, COMPARE_METHODS, emit)
    emit("")
    emit("Goal: under every null, \"an order either way\" within 5% (its CI holding 5%).")
