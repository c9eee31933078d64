"""Statistics for reports, on top of scipy.stats. Fixed bootstrap seed, so reports are reproducible."""
from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy import stats

Values = Sequence[float] | np.ndarray
"""Scores: a list of floats or a 1-d array."""
BOOTSTRAP_SEED = 0
N_RESAMPLES = 10_000


def bootstrap_ci(values: Values, statistic: Callable[..., Any] = np.mean, confidence: float = 0.95,
                 n_resamples: int = N_RESAMPLES) -> tuple[float, float]:
    """Percentile bootstrap CI of `statistic` over `values` (scipy.stats.bootstrap, fixed seed). With fewer than
    two distinct values the interval is the point itself."""
    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        return (float("nan"), float("nan"))
    if len(np.unique(x)) < 2:
        v = float(statistic(x))
        return (v, v)
    res = stats.bootstrap((x,), statistic, confidence_level=confidence, n_resamples=n_resamples,
                          method="percentile", rng=np.random.default_rng(BOOTSTRAP_SEED))
    return (float(res.confidence_interval.low), float(res.confidence_interval.high))


def mean_difference_ci(a: Values, b: Values, confidence: float = 0.95) -> tuple[float, float, float]:
    """(mean(a) - mean(b), CI low, CI high): Welch's t interval (scipy.stats.ttest_ind with equal_var=False), which
    leaves out 0 exactly when welch_p < 1 - confidence. This interval decides every verdict (validation, the
    ablation, the tuners table, the benchmark targets). It was the independent-samples percentile bootstrap until
    `harness.perf verdict-ci` measured that at 6 seeds a side it leaves out 0 in about 10% of studies with nothing to
    find, twice its 5%; Welch's holds 5%. Both sides constant: the point itself; a side of one: nan."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    diff = float(a.mean() - b.mean()) if len(a) and len(b) else float("nan")
    if len(a) < 2 or len(b) < 2:
        return diff, float("nan"), float("nan")
    if np.var(a) == 0 and np.var(b) == 0:
        return diff, diff, diff
    with warnings.catch_warnings():  # one constant side is fine for Welch's (its df come from the other); scipy warns
        warnings.simplefilter("ignore", RuntimeWarning)
        ci = stats.ttest_ind(a, b, equal_var=False).confidence_interval(confidence_level=confidence)
    return diff, float(ci.low), float(ci.high)


def side_of_zero(difference: Sequence[float]) -> int:
    """Where a difference's confidence interval lies: (estimate, low, high) -> +1 above 0, -1 below 0, 0 when it
    holds 0 (no evidence either way)."""
    lo, hi = difference[1], difference[2]
    return 1 if lo > 0 else -1 if hi < 0 else 0


def iqm(values: Values, axis: int | None = None) -> Any:
    """Interquartile mean: the 25% trimmed mean (scipy.stats.trim_mean), rliable's IQM for pooled runs. With `axis`
    it works on batches, which lets scipy.stats.bootstrap vectorise it."""
    if axis is None:
        return float(stats.trim_mean(np.asarray(values, dtype=float), 0.25, axis=None))
    return stats.trim_mean(values, 0.25, axis=axis)


def stratified_bootstrap_ci(groups: Sequence[Values], statistic: Callable[..., Any] = iqm, confidence: float = 0.95) -> tuple[float, float]:
    """CI of `statistic` over the pooled runs of several tasks, resampling runs within each task independently
    (rliable's stratified bootstrap): scipy.stats.bootstrap with one sample per task."""
    groups = [np.asarray(g, dtype=float) for g in groups if len(g)]
    pooled = np.concatenate(groups) if groups else np.array([])
    if len(pooled) == 0:
        return (float("nan"), float("nan"))
    if len(np.unique(pooled)) < 2 or all(len(g) < 2 for g in groups):
        v = float(statistic(pooled))
        return (v, v)
    res = stats.bootstrap(tuple(groups), lambda *xs: statistic(np.concatenate(xs)), confidence_level=confidence,
                          n_resamples=N_RESAMPLES // 5, method="percentile", vectorized=False,
                          rng=np.random.default_rng(BOOTSTRAP_SEED))
    return (float(res.confidence_interval.low), float(res.confidence_interval.high))


def performance_profile(groups: Sequence[Values], taus: Values) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """rliable's performance profile of runs grouped by task: the fraction of pooled runs with score > tau, for
    each tau, with a 95% stratified-bootstrap band (runs resampled within each task; scipy.stats.bootstrap,
    one vector-valued statistic for all taus). Returns (fraction, low, high)."""
    arrays = [np.asarray(g, dtype=float) for g in groups if len(g)]
    taus = np.asarray(taus, dtype=float)

    def frac(*xs: np.ndarray, axis: int = -1) -> np.ndarray:
        x = np.concatenate(xs, axis=axis)
        return np.stack([(x > t).mean(axis=axis) for t in taus], axis=0)

    point = frac(*arrays)
    if len(np.unique(np.concatenate(arrays))) < 2 or all(len(g) < 2 for g in arrays):
        return point, point, point
    # with thousands of pooled runs (the testbed) 2000 resamples pin the band as well as 10,000 do
    resamples = N_RESAMPLES if sum(len(g) for g in arrays) <= 1000 else 2000
    res = stats.bootstrap(tuple(arrays), frac, confidence_level=0.95, n_resamples=resamples, method="percentile",
                          vectorized=True, rng=np.random.default_rng(BOOTSTRAP_SEED))
    return point, np.asarray(res.confidence_interval.low), np.asarray(res.confidence_interval.high)


def probability_of_improvement(x: Values, y: Values) -> float:
    """P(X > Y) + P(X = Y) / 2 for a random run of X against one of Y: Mann-Whitney U / (n m), as rliable defines it."""
    return float(_fraction_better(x, y))


def _fraction_better(x: Any, y: Any, axis: int = -1) -> Any:
    """Mann-Whitney U / (n m) along `axis`: vectorised, so the bootstrap scores all its resamples in one call.
    Only U is used, so the p-value is skipped (method="asymptotic"; U is the same whatever the method)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    u = stats.mannwhitneyu(x, y, alternative="two-sided", method="asymptotic", axis=axis).statistic
    return u / (x.shape[axis] * y.shape[axis])


def welch_p(x: Values, y: Values) -> float:
    """Two-sided p-value of Welch's t-test (scipy.stats.ttest_ind with equal_var=False); nan when undefined."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if len(x) < 2 or len(y) < 2 or (np.var(x) == 0 and np.var(y) == 0):
        return float("nan")
    with warnings.catch_warnings():  # one constant sample (e.g. every seed at 500) is fine for Welch; scipy warns
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(stats.ttest_ind(x, y, equal_var=False).pvalue)


def probability_of_improvement_ci(x: Values, y: Values, confidence: float = 0.95) -> tuple[float, float]:
    """Newcombe's score interval of the probability of improvement (Newcombe 2006, "Confidence intervals for an effect
    size measure based on the Mann-Whitney statistic. Part 2: asymptotic methods and evaluation", method 5): every
    theta whose Hanley-McNeil variance, with both sizes replaced by their mean N, allows the observed value,
    (p - theta)^2 <= z^2 theta (1 - theta) / (n m) [1 + (N - 1)(1 - theta) / (2 - theta) + (N - 1) theta / (1 + theta)],
    the way Wilson's interval of a rate is found. It stays inside [0, 1] and is not [1, 1] when every run of one
    side beats every run of the other. `python -m harness.perf p-improvement-ci` measured it holding the true P in
    94.1-97.6% of simulated comparisons at 3-10 seeds a side (89.8% at P = 0.5 with 3 a side), where the percentile
    bootstrap used before held it in 11.5-95.0% (11.5% at P = 0.98 with 3 a side, 22.8% with 5)."""
    from scipy.optimize import brentq

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    n, m = len(x), len(y)
    if n < 2 or m < 2:
        return (float("nan"), float("nan"))
    p = probability_of_improvement(x, y)
    z2 = float(stats.norm.ppf(0.5 + confidence / 2)) ** 2
    big_n_less_1 = (n + m) / 2 - 1  # N - 1, N the mean of the two sizes

    def outside(theta: float) -> float:  # > 0 where theta is too far from p to be allowed
        var = theta * (1 - theta) / (n * m) * (1 + big_n_less_1 * ((1 - theta) / (2 - theta) + theta / (1 + theta)))
        return (p - theta) ** 2 - z2 * var

    # the allowed set is one interval around p; each end is a root of `outside` between p and 0 or 1 (or p itself
    # when p is 0 or 1, where the variance vanishes)
    eps = 1e-12
    lo = 0.0 if p <= eps else brentq(outside, 0.0, p - eps) if outside(p - eps) < 0 else p
    hi = 1.0 if p >= 1 - eps else brentq(outside, p + eps, 1.0) if outside(p + eps) < 0 else p
    return (float(lo), float(hi))


def rate_ci(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper-Pearson) confidence interval of a rate, `successes` of `trials` (scipy.stats.binomtest):
    how often a procedure finds an effect, from that many independent repeats of it."""
    from scipy.stats import binomtest

    ci = binomtest(successes, trials).proportion_ci(confidence_level=confidence, method="exact")
    return float(ci.low), float(ci.high)
