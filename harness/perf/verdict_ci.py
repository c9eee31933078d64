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


METHODS: dict[str, Callable[[np.ndarray, np.ndarray], tuple[float, float, float]]] = {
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


def rates(case: Case, n: int, repeats: int, seed: int = SIMULATION_SEED) -> dict[str, tuple[int, int]]:
    """Per method, (studies whose interval lies above 0, studies whose interval lies below 0), of `repeats`."""
    rng = np.random.default_rng([seed, n])
    out = {m: [0, 0] for m in METHODS}
    for _ in range(repeats):
        a, b = case.tuned(rng, n), case.baseline(rng, n)
        for m, ci in METHODS.items():
            _, lo, hi = ci(a, b)
            out[m][0] += lo > 0
            out[m][1] += hi < 0
    return {m: (above, below) for m, (above, below) in out.items()}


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
    for case in cases():
        for n in sizes:
            for m, (above, below) in rates(case, n, repeats).items():
                lo, hi = rate_ci(above, repeats)
                elo, ehi = rate_ci(above + below, repeats)
                emit(f"| {case.name} | {n} | {m} | {above / repeats:.1%} [{lo:.1%}, {hi:.1%}] | "
                     f"{(above + below) / repeats:.1%} [{elo:.1%}, {ehi:.1%}] |")
    emit("")
    emit("Goal: under every null, \"either side\" within 5% (its CI holding 5%), and \"above 0\" within 2.5%.")
