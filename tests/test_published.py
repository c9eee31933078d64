"""The README's published block: the summary of shipped configurations and the benchmark targets, met or missed."""
import pandas as pd
import pytest

from harness import published
from harness.config import build_experiment
from harness.errors import UserError


def row(name, env, family, scores, iqm, lo, hi, reference=None, kind=None, config=None, normalised=None):
    exp = build_experiment(name)
    return {"env": env, "experiment": name, "config": config or exp.config_id(), "algo": exp.algo, "family": family,
            "seeds": len(scores), "scores": scores, "iqm": iqm, "iqm_low": lo, "iqm_high": hi,
            "normalised_iqm": normalised, "reference": reference, "reference_kind": kind}


@pytest.fixture
def df():
    return pd.DataFrame([
        row("cartpole_dqn", "CartPole-v1", "value-based", [500, 500, 500, 480, 100], 493.3, 300, 500),
        row("cartpole_dqn", "CartPole-v1", "value-based", [500] * 5, 500, 500, 500, config="tuned00000"),
        row("cartpole_a2c", "CartPole-v1", "policy-gradient", [500, 500, 500, 400, 100], 466.7, 250, 500),
        row("lunarlander_ppo", "LunarLander-v3", "policy-gradient", [250, 260, 265, 270, 240], 258.3, 250, 266),
        row("lunarlander_dqn", "LunarLander-v3", "value-based", [100, 120, 130, 90, 110], 110, 95, 125),
        row("gridworld_qlearning", "course/GridWorld-v0", "tabular", [0.7] * 5, 0.70, 0.70, 0.70, 0.7053,
            "DP optimum", normalised=0.99),
        row("gridworld_random", "course/GridWorld-v0", "random", [-1.55] * 5, -1.55, -1.55, -1.55, 0.7053,
            "DP optimum", normalised=0.0),
    ])


def test_targets_say_met_or_missed_with_the_figures(df):
    lines = "\n".join(published.targets(df))
    assert "DQN: final eval >= 475 in >= 4 of 5 seeds | 4 of 5 seeds (IQM 493.3 [300.0, 500.0]) | yes" in lines
    assert "A2C: final eval >= 475 in >= 4 of 5 seeds | 3 of 5 seeds" in lines and lines.count("| no |") == 2
    assert "cartpole_ppo: final eval >= 475 in >= 4 of 5 seeds | not run | no" in lines
    assert "PPO: beside RL Zoo's 242 (1,000,000 steps, 1 seed) | IQM 258.3 [250.0, 266.0], 5 seeds | above" in lines
    assert "DQN: beside RL Zoo's 154 (100,000 steps, 1 seed) | IQM 110.0 [95.0, 125.0], 5 seeds | below" in lines
    assert "gridworld_qlearning 0.7 = 99.25% | yes" in lines and "gridworld_random" not in lines


def test_summary_shows_shipped_configurations_only(df):
    table = published.summary_table(df)
    assert "493.3 [300, 500]" in table and "500 [500, 500]" not in table  # the tuned row is left to the leaderboard
    header = table.splitlines()[0]
    assert header.index("DQN") < header.index("A2C") < header.index("PPO") < header.index("tabular (qlearning)") \
        < header.index("random")


def test_readme_block_is_replaced_and_the_rest_kept(df, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\n{published.START}\nold\n{published.END}\n\n## after\n")
    published.update_readme(readme, df, tmp_path)
    text = readme.read_text()
    assert text.startswith("# title\n") and text.endswith("## after\n") and "\nold\n" not in text
    assert "| target | ours | met? |" in text and "no record of suite `full`" in text
    readme.write_text("# no block\n")
    with pytest.raises(UserError, match="no <!-- published:start --> ... <!-- published:end --> block"):
        published.check_readme(readme)
