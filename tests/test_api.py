"""harness.api, as a notebook uses it (examples/course.ipynb runs it in a Jupyter kernel; here in the test's own
process): train two course agents on three seeds, then read the runs, curves, leaderboard, comparison and picture
back, with the numbers the lecture notes give for the rooms world."""
import pytest

from harness import api
from harness.common.errors import UserError


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    results = tmp_path_factory.mktemp("api") / "results"
    q = api.train("rooms_qlearning", seeds="0-2", results=results)
    r = api.train("rooms_random", seeds=range(3), results=results)
    return results, q, r


def test_train_returns_one_row_per_seed_and_skips_complete_runs(trained):
    results, q, r = trained
    assert list(q["seed"]) == [0, 1, 2] and not q["skipped"].any()
    assert (q["score"] == 100.0).all()  # Q-learning's greedy policy reaches the goal: lecture notes 000's 100
    assert (r["score"] < 100.0).all()
    again = api.train("rooms_qlearning", seeds=[0, 1, 2], results=results)
    assert again["skipped"].all() and list(again["score"]) == list(q["score"])


def test_runs_curves_and_the_leaderboard_read_the_same_runs(trained):
    results, q, _ = trained
    runs = api.runs(results)
    assert sorted(set(runs["experiment"])) == ["rooms_qlearning", "rooms_random"] and runs["complete"].all()
    assert list(api.runs(results, name="rooms_qlearning")["score"]) == list(q["score"])
    curves = api.curves(results, name="rooms_qlearning")
    assert set(curves["seed"]) == {0, 1, 2} and curves["timesteps"].min() == 0
    for read in (api.runs, api.curves):  # a misspelt name: one line with a suggestion, not an empty table
        with pytest.raises(UserError, match=r"no run folder of 'rooms_qlearnin'.*did you mean.*rooms_qlearning"):
            read(results, name="rooms_qlearnin")
    board = api.leaderboard(results)
    assert set(board["experiment"]) == {"rooms_qlearning", "rooms_random"}
    assert set(board["seeds"]) == {3}


def test_compare_says_who_is_ahead_and_the_picture_draws_both(trained):
    results, _, _ = trained
    c = api.compare("rooms_qlearning", "rooms_random", results=results)
    assert c.lines[-1].startswith("QLEARNING > RANDOM on course/Rooms-v0: P(QLEARNING > RANDOM) 1.00"), c.lines
    assert "3 vs 3 seeds" in c.lines[-1] and "has only 3 seed(s)" in c.lines[0]  # and it says 3 seeds are few
    assert set(c.df["experiment"]) == {"rooms_qlearning", "rooms_random"}
    ax = api.plot_curves(results)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("rooms_qlearning" in x for x in labels) and any("rooms_random" in x for x in labels)
    board_reference = api.leaderboard(results)["reference"].dropna().iloc[0]
    assert f"reference ({board_reference:.4g})" in labels, labels  # the dashed line says its value (it said "reference")
    with pytest.raises(UserError, match="give at least two experiment names"):
        api.compare("rooms_qlearning", results=results)
    with pytest.raises(UserError, match="no run folder of 'nothing_here' on course/Rooms-v0"):
        api.plot_curves(results, names=["nothing_here"])
    # a misspelt name beside a right one is refused, not silently left out of the picture
    with pytest.raises(UserError, match=r"no run folder of 'rooms_qlearnin' on .*did you mean.*rooms_qlearning"):
        api.plot_curves(results, names=["rooms_random", "rooms_qlearnin"])


def test_experiments_lists_every_study_file():
    df = api.experiments()
    assert {"rooms_qlearning", "cartpole_dqn", "lunarlander_ppo"} <= set(df["name"])
    assert df.set_index("name").loc["cartpole_dqn", "algo"] == "dqn"
