"""Statistics for reports, on top of scipy.stats. Fixed bootstrap seed, so reports are reproducible."""
from __future__ import annotations

import numpy as np
from scipy import stats

BOOTSTRAP_SEED = 0
N_RESAMPLES = 10_000


def bootstrap_ci(values, statistic=np.mean, confidence: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap CI of `statistic` over `values` (scipy.stats.bootstrap, fixed seed). With fewer than
    two distinct values the interval is the point itself."""
    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        return (float("nan"), float("nan"))
    if len(np.unique(x)) < 2:
        v = float(statistic(x))
        return (v, v)
    res = stats.bootstrap((x,), statistic, confidence_level=confidence, n_resamples=N_RESAMPLES,
                          method="percentile", rng=np.random.default_rng(BOOTSTRAP_SEED))
    return (float(res.confidence_interval.low), float(res.confidence_interval.high))


def mean_difference_ci(a, b, confidence: float = 0.95) -> tuple[float, float, float]:
    """(mean(a) - mean(b), CI low, CI high): independent-samples percentile bootstrap, fixed seed."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    diff = float(a.mean() - b.mean())
    if len(a) < 2 or len(b) < 2:
        return diff, float("nan"), float("nan")
    res = stats.bootstrap((a, b), lambda x, y, axis=-1: np.mean(x, axis=axis) - np.mean(y, axis=axis),
                          confidence_level=confidence, n_resamples=N_RESAMPLES, method="percentile",
                          vectorized=True, rng=np.random.default_rng(BOOTSTRAP_SEED))
    return diff, float(res.confidence_interval.low), float(res.confidence_interval.high)
