"""Statistics against hand-computed cases."""
import numpy as np
import pytest

from harness.reports.stats import (
    bootstrap_ci,
    iqm,
    mean_difference_ci,
    probability_of_improvement,
    probability_of_improvement_ci,
    stratified_bootstrap_ci,
    welch_p,
)


def test_iqm_is_the_mean_of_the_middle_half():
    # sorted: -100 1 2 3 4 5 6 100; trimming 2 from each end leaves 2 3 4 5
    assert iqm([1, 2, 3, 4, 5, 6, 100, -100]) == pytest.approx(3.5)
    assert iqm([5, 5, 5, 5]) == 5


def test_probability_of_improvement_counts_pairs():
    # pairs: 3>1, 3>2, 3<5, 5>1, 5>2, 5=5 -> 4 wins and a tie: (4 + 0.5) / 6
    assert probability_of_improvement([3, 5], [1, 2, 5]) == pytest.approx(4.5 / 6)
    assert probability_of_improvement([1, 2], [3, 4]) == 0.0
    assert probability_of_improvement([7], [7]) == 0.5


def test_the_bootstrap_kept_to_measure_against_is_the_bootstrap_of_one_score_per_resample(monkeypatch):
    """P(improvement)'s interval before Newcombe's (harness.perf.verdict_ci, for p-improvement-ci and compare-rule):
    scored all at once, the resamples give the numbers scoring each resample alone (by counting pairs) gives."""
    from scipy import stats

    import harness.perf.verdict_ci as module

    monkeypatch.setattr(module, "N_RESAMPLES", 1000)  # 200 resamples: the one-at-a-time reference is slow

    def pairs(x, y):  # P(X > Y) + P(X = Y) / 2 by counting every pair
        return float(np.mean([(a > b) + 0.5 * (a == b) for a in x for b in y]))

    rng = np.random.default_rng(3)
    for x, y in [(rng.normal(200, 50, 6).round(), rng.normal(180, 50, 6).round()), ([3, 5, 5, 9], [1, 5, 7]),
                 (rng.normal(0, 1, 40), rng.normal(0.3, 1, 30))]:
        res = stats.bootstrap((np.asarray(x, float), np.asarray(y, float)), pairs, confidence_level=0.95,
                              n_resamples=200, method="percentile", vectorized=False,
                              rng=np.random.default_rng(module.BOOTSTRAP_SEED))
        assert module.bootstrap_improvement_ci(x, y) == (res.confidence_interval.low, res.confidence_interval.high)
        assert probability_of_improvement(x, y) == pytest.approx(pairs(x, y), abs=1e-12)


@pytest.mark.parametrize("x,y", [([18.6, 18.7], [11.8, 11.9]), ([1, 2], [3, 4]), ([500] * 5, [500] * 5),
                                 ([5, 6, 7, 8], [1, 2, 3, 6]), ([3, 5, 5, 9], [1, 5, 7]),
                                 (list(range(10)), [0.5, 2.5, 4.5, 6.5, 8.5])])
def test_the_probability_of_improvements_ci_is_every_value_newcombes_rule_allows(x, y):
    """Newcombe's method 5, by brute force: the interval is the set of theta in [0, 1] with (p - theta)^2 <=
    z^2 V(theta), V the Hanley-McNeil variance at N = (n + m) / 2, found here on a grid of 200,001 points."""
    from scipy import stats

    n, m, p = len(x), len(y), probability_of_improvement(x, y)
    theta = np.linspace(0, 1, 200_001)
    big = (n + m) / 2 - 1
    var = theta * (1 - theta) / (n * m) * (1 + big * (1 - theta) / (2 - theta) + big * theta / (1 + theta))
    allowed = theta[(p - theta) ** 2 <= stats.norm.ppf(0.975) ** 2 * var + 1e-15]
    lo, hi = probability_of_improvement_ci(x, y)
    assert (lo, hi) == pytest.approx((allowed.min(), allowed.max()), abs=1e-5)
    assert 0 <= lo <= p <= hi <= 1 and lo < hi  # never a point: 2 runs beating 2 was [1.00, 1.00]
    flipped = probability_of_improvement_ci(y, x)  # the other side's view is the same interval, mirrored
    assert flipped == pytest.approx((1 - hi, 1 - lo), abs=1e-9)


def test_the_probability_of_improvements_ci_holds_the_truth_as_often_as_it_says_where_the_bootstrap_did_not():
    """Seeded: 300 comparisons of N(2, 1) against N(0, 1) at 5 seeds a side (true P 0.921). Newcombe's holds it in
    about 96% (harness.perf p-improvement-ci), the percentile bootstrap used before in about 65%."""
    from scipy import stats

    from harness.perf.verdict_ci import bootstrap_improvement_ci

    truth, rng = stats.norm.cdf(2 / np.sqrt(2)), np.random.default_rng(7)
    held = {"newcombe": 0, "bootstrap": 0}
    for _ in range(300):
        x, y = rng.normal(2, 1, 5), rng.normal(0, 1, 5)
        for name, ci in (("newcombe", probability_of_improvement_ci), ("bootstrap", bootstrap_improvement_ci)):
            lo, hi = ci(x, y)
            held[name] += lo <= truth <= hi
    assert held["newcombe"] / 300 >= 0.92 and held["bootstrap"] / 300 <= 0.8, held


def test_welch_matches_the_formula():
    x, y = np.array([1.0, 2.0, 3.0, 4.0]), np.array([2.0, 4.0, 6.0, 8.0, 10.0])
    vx, vy = x.var(ddof=1) / len(x), y.var(ddof=1) / len(y)
    t = (x.mean() - y.mean()) / np.sqrt(vx + vy)
    dof = (vx + vy) ** 2 / (vx ** 2 / (len(x) - 1) + vy ** 2 / (len(y) - 1))
    from scipy import stats

    assert welch_p(x, y) == pytest.approx(2 * stats.t.sf(abs(t), dof))
    assert np.isnan(welch_p([1.0], [2.0, 3.0]))


def test_the_verdicts_interval_is_welchs_and_agrees_with_its_p():
    """mean_difference_ci decides every verdict: Welch's t interval, by the formula; it leaves out 0 exactly when
    Welch's p is under 0.05 (the committed study once said "helped" beside p = 0.088 from a percentile bootstrap)."""
    from scipy import stats

    d, lo, hi = mean_difference_ci([10, 11, 12], [1, 2, 3])  # se sqrt(1/3 + 1/3), 4 degrees of freedom
    half = stats.t.ppf(0.975, 4) * np.sqrt(2 / 3)
    assert d == pytest.approx(9) and (lo, hi) == pytest.approx((9 - half, 9 + half))
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, b = rng.normal(1.0, 1.0, 6), rng.normal(0.0, 1.5, 6)
        _, lo, hi = mean_difference_ci(a, b)
        assert (lo > 0 or hi < 0) == (welch_p(a, b) < 0.05)
    assert mean_difference_ci([9.4] * 6, [9.4] * 6) == (0.0, 0.0, 0.0)   # both constant: the point itself
    d, lo, hi = mean_difference_ci([500.0] * 6, [100, 200, 300, 150, 120, 130])  # one constant: the other's spread
    assert lo < d < hi and lo > 0
    assert all(np.isnan(v) for v in mean_difference_ci([1.0], [2.0, 3.0])[1:])


def test_bootstrap_intervals_are_reproducible_and_contain_the_estimate():
    x = [1.0, 3.0, 2.0, 5.0, 4.0]
    lo, hi = bootstrap_ci(x)
    assert lo <= np.mean(x) <= hi and (lo, hi) == bootstrap_ci(x)
    assert bootstrap_ci([2.0, 2.0]) == (2.0, 2.0)
    lo, hi = stratified_bootstrap_ci([[1, 2, 3, 4], [10, 11, 12, 13]])
    assert lo <= iqm([1, 2, 3, 4, 10, 11, 12, 13]) <= hi
    lo, hi = probability_of_improvement_ci([5, 6, 7, 8], [1, 2, 3, 6])
    assert 0 <= lo <= probability_of_improvement([5, 6, 7, 8], [1, 2, 3, 6]) <= hi <= 1


def test_slm_lab_metrics_by_hand():
    from harness.reports import slm_metrics as m

    returns, ts = [10, 30, 20, 40], [0, 100, 200, 400]  # random policy returns 10: strengths 0, 20, 10, 30
    assert m.strength(returns, 10) == pytest.approx(15)
    # docstring efficiency over t > 0: (20/100 + 10/200 + 30/400) / (1/100 + 1/200 + 1/400) = 0.325 / 0.0175
    assert m.efficiency(returns, ts, 10) == pytest.approx(0.325 / 0.0175)
    # drops: only 20 -> 10 (-10); denominator 0 + 20 + 10 = 30
    assert m.stability(returns, 10) == pytest.approx(1 - 10 / 30)
    curves = [[10, 30], [10, 50]]  # strengths [0, 20] and [0, 40]: std per checkpoint 0 and 10, means 0 and 30
    assert m.consistency(curves, 10) == pytest.approx(1 - 2 * 10 / 30)


def _group(name, algo, scores):
    from pathlib import Path

    from harness.experiment.experiment import Experiment
    from harness.reports.rows import Group
    from harness.training.runfolder import Run

    exp = Experiment(name=name, env_id="CartPole-v1", algo=algo, total_timesteps=1)
    runs = [Run(path=Path(f"/x/{name}/seed_{i}"), experiment=exp, meta={"seed": i}, final={"mean_return": s},
                complete=True) for i, s in enumerate(scores)]
    return Group("CartPole-v1", name, "abc", algo, runs)


def test_compare_headline_claims_an_order_only_when_welchs_interval_leaves_out_zero():
    """harness.compare decides by the verdict's rule (Welch's interval of the difference of the means), not by the
    bootstrap CI of P(improvement), which at 5 seeds a side claims an order in 7-9% of null comparisons."""
    from harness.reports.compare import headline

    overlapping = headline(_group("a", "a2c", [500, 120, 480, 300, 90]), _group("p", "ppo", [410, 200, 460, 350, 150]),
                           "CartPole-v1")
    assert overlapping.startswith("no evidence of a difference between PPO and A2C on CartPole-v1: mean 314.0 vs "
                                  "298.0, difference +16.0 [")
    apart = headline(_group("a", "a2c", [10, 12, 11, 9, 13]), _group("p", "ppo", [400, 410, 420, 430, 440]),
                     "CartPole-v1")
    assert apart.startswith("PPO > A2C on CartPole-v1: mean 420.0 vs 11.0, difference +409.0 [+389.4, +428.6] "
                            "(Welch's 95% CI), P(PPO > A2C) 1.00 [0.64, 1.00], Welch p = ")
    assert apart.endswith("5 vs 5 seeds (p@abc vs a@abc)")
    # every seed of one above every seed of the other, but the other's spread is wide: the bootstrap CI of
    # P(improvement) was [1.00, 1.00] (the rule before said "A2C > PPO"), Newcombe's is [0.64, 1.00], and Welch's
    # interval holds 0 (tune would say "no evidence" of the same scores)
    separated = headline(_group("a", "a2c", [0.69, 0.67, 0.70, 0.68, 0.71]), _group("p", "ppo", [0.6, -0.9, 0.5, 0.55, -0.4]),
                         "CartPole-v1")
    assert separated.startswith("no evidence of a difference between A2C and PPO"), separated
    assert "P(A2C > PPO) 1.00 [0.64, 1.00]" in separated
    flat = headline(_group("a", "a2c", [5, 5, 5]), _group("p", "ppo", [5, 5, 5]), "CartPole-v1")
    assert "no evidence of a difference" in flat and "Welch p = n/a (no spread)" in flat
    same = headline(_group("shipped", "dqn", [100, 120, 110]), _group("tuned", "dqn", [300, 320, 310]), "CartPole-v1")
    assert same.startswith("tuned@abc > shipped@abc on CartPole-v1: mean 310.0 vs 110.0"), same
    one = headline(_group("a", "a2c", [5]), _group("p", "ppo", [7, 9]), "CartPole-v1")
    assert one.startswith("no evidence of a difference between PPO and A2C") and "no interval (a side of one seed)" in one


def test_slm_lab_metrics_are_blank_where_undefined():
    """An agent worse than random (LunarLander A2C's published curves gave sample efficiency -489, stability -2.39,
    consistency 7.68): efficiency, stability and consistency are undefined, not numbers outside their range."""
    import math

    from harness.reports import slm_metrics as m

    worse = [-300.0, -250.0, -280.0, -200.0]
    ts = [0, 1000, 2000, 3000]
    assert m.strength(worse, -180.0) < 0
    assert math.isnan(m.efficiency(worse, ts, -180.0))
    assert math.isnan(m.stability(worse, -180.0))
    assert math.isnan(m.consistency([worse, [-310.0, -260.0, -240.0, -220.0]], -180.0))
    better = [0.0, 50.0, 40.0, 100.0]
    assert m.efficiency(better, ts, -180.0) > 0 and m.stability(better, -180.0) <= 1
    assert m.consistency([better, [10.0, 60.0, 50.0, 90.0]], -180.0) <= 1


def test_the_rate_of_a_repeated_procedure_has_its_exact_interval():
    from harness.reports.stats import rate_ci

    lo, hi = rate_ci(12, 15)  # Clopper-Pearson, as tables of the binomial give it
    assert (round(lo, 2), round(hi, 2)) == (0.52, 0.96)
    assert rate_ci(5, 5)[1] == 1.0 and rate_ci(0, 5)[0] == 0.0 and 0.47 < rate_ci(7, 8)[0] < 0.48


def test_a_tie_on_every_seed_is_said_as_such_not_as_an_interval_of_nothing():
    """A small world both configurations solve on every validation seed (rooms_qlearning's study, README's first
    tuning command): the verdict says they scored the same, not "cannot be told apart" beside [+0.0, +0.0]."""
    from harness.tuning.validation import Validated, verdict

    def arm(values, baseline):
        return Validated(hyperparams={}, config_id="c", seeds=[0, 1, 2], values=values, mean=float(np.mean(values)),
                         ci=(min(values), max(values)), budget=5000, trial=0 if baseline else 3, tuning_value=None,
                         baseline=baseline)

    tie = verdict(arm([100.0] * 3, False), arm([100.0] * 3, True))
    said = tie.sentence("the mean of the last 3 evaluations")
    assert tie.answer == "no evidence of a difference"
    assert said.startswith("No evidence that tuning helped: the tuned configuration and the study file's own scored "
                           "the same, 100.0 on every seed: nothing to tell apart at 5,000 steps on seeds 0-2")
    assert "Welch p = n/a (no spread)." in said
    spread = verdict(arm([100.0, 90.0, 100.0], False), arm([100.0] * 3, True)).sentence("m")
    assert "cannot be told apart" in spread and "scored the same" not in spread
