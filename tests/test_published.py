"""The README's published block: the summary of shipped configurations and the benchmark targets, met or missed.

The table comes from real run folders: a subset of the committed published runs, copied to a scratch results root
(cartpole_ppo left out, so a target is "not run"), with RL Zoo's re-run of the classic rows (results/published/zoo).
The figures expected are the ones the published README block states for the same runs.
"""
import shutil
from pathlib import Path

import pytest

from harness.common.errors import UserError
from harness.reports import readme_block
from harness.reports.rows import load_board

PUBLISHED = Path(__file__).resolve().parent.parent / "results" / "published" / "runs"
PICK = ["cartpole_dqn", "cartpole_a2c", "cartpole_random", "lunarlander_dqn", "lunarlander_a2c", "lunarlander_ppo",
        "gridworld_a2c", "gridworld_qlearning", "gridworld_random", "gridworld_value_iteration"]


@pytest.fixture(scope="module")
def df(tmp_path_factory):
    results = tmp_path_factory.mktemp("published")
    for name in PICK:
        shutil.copytree(PUBLISHED / name, results / "runs" / name)
    shutil.copytree(PUBLISHED.parent / "zoo", results / "zoo")
    (results / "studies" / "cartpole_dqn").mkdir(parents=True)  # the committed study's pick: its tuned row
    shutil.copy(PUBLISHED.parent / "studies" / "cartpole_dqn" / "best.toml", results / "studies" / "cartpole_dqn")
    board = load_board(results, warn=pytest.fail).df
    board.attrs["results"] = results
    return board


def test_the_table_holds_tuned_configurations_beside_the_shipped_one(df):
    dqn = df[df["experiment"] == "cartpole_dqn"]
    assert len(dqn) == 2 and "555db8c46e" in set(dqn["config"])  # the shipped one and the committed study's pick


def test_targets_say_met_or_missed_with_the_figures(df):
    lines = "\n".join(readme_block.targets(df, df.attrs["results"]))
    assert "| CartPole-v1 DQN: final eval >= 475 in >= 4 of 5 seeds | 4 of 5 seeds (IQM 500.0 [244.0, 500.0]) | yes |" \
        in lines
    assert "| CartPole-v1 A2C: final eval >= 475 in >= 4 of 5 seeds | 4 of 5 seeds (IQM 500.0 [347.9, 500.0]) | yes |" \
        in lines
    assert "| CartPole-v1 cartpole_ppo: final eval >= 475 in >= 4 of 5 seeds | not run | no |" in lines
    assert "| CartPole-v1 PPO (100,000 steps) beside RL Zoo's own code re-run here | not run | - |" in lines
    assert ("| LunarLander-v3 PPO (1,000,000 steps) beside RL Zoo's own code re-run here, seeds 0-4 | IQM ours 264.2 "
            "[259.8, 267.9], RL Zoo 264.2 [259.8, 267.9]; ours - RL Zoo +0.0 [-6.0, +6.0], Welch p 1.00; the same "
            "score on 5 of 5 seeds; reported by RL Zoo (LunarLander-v2, 1 seed): 242.1, below our CI | "
            "the same, seed for seed |") in lines
    assert ("| LunarLander-v3 A2C (200,000 steps) beside RL Zoo's own code re-run here, seeds 0-4 | IQM ours 49.5 "
            "[19.7, 79.2], RL Zoo 49.5 [19.7, 79.2];") in lines
    assert "reported by RL Zoo (LunarLander-v2, 1 seed): 155.8, above our CI | the same, seed for seed |" in lines
    assert "| LunarLander-v3 DQN (100,000 steps) beside RL Zoo's own code re-run here, seeds 0-9 | " in lines
    assert "the same score on 10 of 10 seeds; reported by RL Zoo (LunarLander-v2, 1 seed): 154.4" in lines
    assert ("| course/GridWorld-v0 (layout=russell_norvig): best learner >= 99% of the DP optimum (0.7053) | "
            "gridworld_a2c 0.7053 = 100.00% | yes |") in lines
    assert "value_iteration" not in lines  # a planner is not a learner


def test_a_target_without_rl_zoos_runs_says_so_and_keeps_its_reported_figure(df):
    lines = readme_block.targets(df, df.attrs["results"] / "nowhere")
    ppo = next(t for t in lines if t.startswith("| LunarLander-v3 PPO (1,000,000 steps) beside RL Zoo"))
    assert ppo == ("| LunarLander-v3 PPO (1,000,000 steps) beside RL Zoo's own code re-run here | IQM ours 264.2 "
                   "[259.8, 267.9], 5 seeds; RL Zoo not re-run here (python -m harness.perf zoo); reported by RL Zoo "
                   "(LunarLander-v2, 1 seed): 242.1, below our CI | - |")


def test_summary_shows_shipped_configurations_only(df):
    table = readme_block.summary_table(df)
    cartpole = next(line for line in table.splitlines() if line.startswith("| CartPole-v1"))
    cells = [c.strip() for c in cartpole.strip("|").split("|")]
    assert cells[1:4] == ["500 [244, 500] (1.06)", "500 [347.9, 500] (1.06)", ""]  # DQN (shipped only), A2C, PPO
    assert "21.62 [19.15, 22.62] (0.00)" in cells
    header = table.splitlines()[0]
    assert header.index("DQN") < header.index("A2C") < header.index("PPO") < header.index("tabular (qlearning)") \
        < header.index("planner (value_iteration)") < header.index("random")


def test_readme_block_is_replaced_and_the_rest_kept(df, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\n{readme_block.START}\nold\n{readme_block.END}\n\n## after\n")
    readme_block.update_readme(readme, df, tmp_path)
    text = readme.read_text()
    assert text.startswith("# title\n") and text.endswith("## after\n") and "\nold\n" not in text
    assert "| target | ours | met? |" in text and "no record of suite `full`" in text
    readme.write_text("# no block\n")
    with pytest.raises(UserError, match="no <!-- published:start --> ... <!-- published:end --> block"):
        readme_block.check_readme(readme)


def test_slm_metrics_are_blank_for_a_row_no_better_than_random(tmp_path):
    for name in ("lunarlander_a2c", "lunarlander_random"):
        shutil.copytree(PUBLISHED / name, tmp_path / "runs" / name)
    board = load_board(tmp_path, warn=pytest.fail).df
    a2c = board[board["experiment"] == "lunarlander_a2c"].iloc[0]
    assert a2c["strength"] < 0  # LunarLander A2C: -55.7, worse than the random policy on average over its curve
    for metric in ("sample_efficiency", "training_efficiency", "stability", "consistency"):
        assert a2c[metric] is None or a2c[metric] != a2c[metric], metric  # blank, not -489 / -2.39 / 7.68


def test_aggregates_pool_the_shipped_configurations_only(df):
    from harness.reports.aggregate import aggregates
    from harness.reports.rows import shipped

    agg = aggregates(shipped(df))
    dqn = agg.by_algo[agg.by_algo["algo"] == "dqn"].iloc[0]
    assert dqn["runs"] == 5  # cartpole_dqn's shipped configuration; its tuned one (5 runs) is not pooled
    assert aggregates(df).by_algo.set_index("algo").loc["dqn", "runs"] == 10  # what pooling everything gives


def test_rows_say_what_their_configuration_is(df):
    dqn = df[df["experiment"] == "cartpole_dqn"].set_index("config")["configuration"]
    assert dqn["555db8c46e"] == "shipped"
    tuned = [v for k, v in dqn.items() if k != "555db8c46e"]
    assert len(tuned) == 1 and tuned[0].startswith("tuned by harness.tune cartpole_dqn "
                                                   "(studies/cartpole_dqn/best.toml); 20,000 steps (study file 50,000); ")


def test_a_finite_horizon_reference_no_stationary_policy_reaches_says_its_cap(tmp_path):
    shutil.copytree(PUBLISHED / "recycling_qlearning", tmp_path / "runs" / "recycling_qlearning")
    row = load_board(tmp_path, warn=pytest.fail).df.iloc[0]
    assert row["reference"] == pytest.approx(154.43, abs=0.01)
    assert "the best stationary policy gets 154.2" in row["reference_kind"] and "stop at 0.9967" in row["reference_kind"]


def test_two_shipped_experiments_of_one_kind_share_a_cell_each_named_with_its_budget(tmp_path):
    """mountaincar_qlearning (400,000 steps) and mountaincar_qlearning_notes (80 episodes, lecture notes 002 as
    written) are both tabular Q-learning on one env: the README's cell shows both, not whichever came last; and a
    DP optimum below 0 is judged by the way from random to it, not by a ratio that a worse score makes > 100%."""
    for name in ("mountaincar_qlearning", "mountaincar_qlearning_notes", "flagfire_qlearning_cs188"):
        shutil.copytree(PUBLISHED / name, tmp_path / "runs" / name)
    df = load_board(tmp_path, warn=pytest.fail).df
    table = readme_block.summary_table(df)
    row = next(line for line in table.splitlines() if "MountainCarTabular" in line)
    assert "(mountaincar_qlearning, 400,000 steps)" in row and "(mountaincar_qlearning_notes, 80 episodes)" in row
    assert "-200 [-200, -200]" in row  # 80 episodes never reach the flag
    target = next(t for t in readme_block.targets(df) if "living_reward=-0.3" in t)
    assert "99% of the way from random to the DP optimum" in target and "= 99.96% | yes |" in target
