"""SLM Lab's metrics (kengz/SLM-Lab, slm_lab/experiment/analysis.py), as small pure functions over a learning curve.

With R_i the evaluation return at checkpoint i, t_i its env steps (or gradient updates) and R_rand the random
policy's return, the local strength is str_i = R_i - R_rand, and
    strength            = mean_i str_i
    sample efficiency   = sum_i (str_i / t_i) / sum_i (1 / t_i)    over checkpoints with t_i > 0, t = env steps
    training efficiency = the same with t = gradient updates
    stability           = 1 - | sum_i min(str_{i+1} - str_i, 0) / sum_{i<N} str_i |
    consistency         = 1 - 2 sum_i std_j(str_ij) / sum_i mean_j(str_ij)   across seeds j (checkpoints shared)
SLM Lab's docstring and code disagree on efficiency: the docstring divides by sum_i 1/t_i (a 1/t-weighted mean
of strength, in units of return, rewarding strength that comes early), the code by sum_i str_i (units of
1/steps, and undefined or sign-flipped when an agent is no better than random, sum str ~ 0 or < 0). We follow
the docstring: it reads as a return.

Where each is defined (else nan, shown blank): efficiency only when the mean strength is above 0 (an agent no better
than random has no learning to be efficient at); stability only when sum_{i<N} str_i > 0 and consistency only when
sum_i mean_j str_ij > 0 (ratios over strength: a negative denominator flips their sign and breaks their range, as
in LunarLander A2C's stability -2.39 and consistency 7.68 before this rule).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def strength(returns: ArrayLike, random_return: float) -> float:
    return float(np.mean(np.asarray(returns, dtype=float) - random_return))


def efficiency(returns: ArrayLike, ts: ArrayLike, random_return: float) -> float:
    strs = np.asarray(returns, dtype=float) - random_return
    ts = np.asarray(ts, dtype=float)
    keep = ts > 0
    if not keep.any() or strs.mean() <= 0:
        return float("nan")
    return float(np.sum(strs[keep] / ts[keep]) / np.sum(1.0 / ts[keep]))


def stability(returns: ArrayLike, random_return: float) -> float:
    strs = np.asarray(returns, dtype=float) - random_return
    if len(strs) < 2:
        return float("nan")
    drops = np.minimum(np.diff(strs), 0.0)
    denom = strs[:-1].sum()
    return float(1 - abs(drops.sum() / denom)) if denom > 0 else float("nan")


def consistency(curves: ArrayLike, random_return: float) -> float:
    """`curves`: (seeds, checkpoints) returns at shared checkpoints."""
    strs = np.asarray(curves, dtype=float) - random_return
    if strs.ndim != 2 or strs.shape[0] < 2:
        return float("nan")
    denom = strs.mean(axis=0).sum()
    return float(1 - 2 * strs.std(axis=0).sum() / denom) if denom > 0 else float("nan")
