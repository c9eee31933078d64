"""harness.perf verdict-ci: the verdict's interval measured by simulation (seeded, so these figures repeat)."""
from harness.perf import verdict_ci


def test_welchs_interval_holds_its_rate_where_the_bootstrap_does_not():
    null = verdict_ci.cases()[0]  # both sides N(150, 40)
    assert not null.effect
    got = verdict_ci.rates(null, 6, 400)
    boot, welch = got["percentile bootstrap (before)"], got["Welch's t (now)"]
    assert sum(welch) / 400 <= 0.08          # about 5%: both sides together
    assert sum(boot) > sum(welch)            # the bootstrap's interval is too narrow at 6 seeds a side
    assert verdict_ci.rates(null, 6, 400) == got  # seeded


def test_the_section_prints_a_row_per_case_size_and_interval():
    lines: list[str] = []
    verdict_ci.verdict_ci_section(lines.append, repeats=10)
    rows = [line for line in lines if line.startswith("| ") and not line.startswith("| case")]
    assert len(rows) == len(verdict_ci.cases()) * 2 * len(verdict_ci.METHODS)
    assert any("the committed baseline's scores (" in r for r in rows)  # read from the committed study


def test_p_improvements_section_prints_a_row_per_case_size_and_interval_with_the_true_p():
    from harness.perf import p_improvement

    lines: list[str] = []
    p_improvement.p_improvement_section(lines.append, repeats=5, sizes=((3, 3), (5, 10)))
    rows = [line for line in lines if line.startswith("| ") and not line.startswith("| case")]
    assert len(rows) == len(p_improvement.cases()) * 2 * len(p_improvement.METHODS)
    assert rows[0].startswith("| N(0, 1) against N(0, 1) | 0.500 | 3 vs 3 | percentile bootstrap (before) |")
    ties = p_improvement.cases()[-1]  # P(X > Y) + P(X = Y) / 2 by a million draws; by hand about 0.65
    assert abs(ties.truth - 0.65) < 0.01
    assert p_improvement.coverage(ties, (5, 5), 20) == p_improvement.coverage(ties, (5, 5), 20)  # seeded


def test_p_improvement_ci_is_a_named_simulation_section():
    from harness.perf.command import LONG, SECTIONS, SIMULATIONS

    assert "p-improvement-ci" in SECTIONS and "p-improvement-ci" in SIMULATIONS and "p-improvement-ci" in LONG
