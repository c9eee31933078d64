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
    assert c.lines[-1].startswith("QLEARNING > RANDOM on course/Rooms-v0: mean 100.0 vs "), c.lines
    assert "P(QLEARNING > RANDOM) 1.00" in c.lines[-1], c.lines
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


@pytest.mark.slow
def test_tune_from_python_answers_and_a_finished_study_reads_back(tmp_path, capsys):
    """api.tune is harness.tune from a notebook: the same stages and files, the answer returned as data; api.study
    reads it back without training; a setting that is no flag of harness.tune is refused by name."""
    small = {"trials": 2, "seeds_per_trial": 1, "validation_seeds": "0-1", "race": 0, "top_k": 1, "ablation": False}
    tuned = api.tune("rooms_qlearning", results=tmp_path, workers=1, **small)
    said = capsys.readouterr().out
    assert tuned.answer in ("better", "worse", "no evidence of a difference")
    assert tuned.verdict.split(":")[0] in said and tuned.verdict.endswith(".")  # what the command prints
    assert sorted(tuned.validated.configuration) == ["baseline", "tuned"]
    assert all(len(s) == 2 for s in tuned.validated.per_seed) and len(tuned.trials) == 2
    assert tuned.best.is_file() and tuned.report.read_text().startswith("# Study rooms_qlearning")
    assert tuned.folder == tmp_path / "studies" / "rooms_qlearning"
    again = api.study("rooms_qlearning", results=tmp_path)
    assert again.verdict == tuned.verdict and again.validated.equals(tuned.validated)
    assert api.train("rooms_qlearning", seeds=0, params=tuned.best, results=tmp_path).score.notna().all()
    with pytest.raises(UserError, match="unknown tuning setting.s. trial; allowed: trials, budget"):
        api.tune("rooms_qlearning", results=tmp_path, trial=3)
    with pytest.raises(UserError, match="--trials must be an integer >= 1, got 0"):
        api.tune("rooms_qlearning", results=tmp_path, trials=0)
    with pytest.raises(UserError, match="no study 'rooms_dqn'"):
        api.study("rooms_dqn", results=tmp_path)


@pytest.mark.slow
def test_tune_at_a_scripts_top_level_says_to_guard_it(tmp_path):
    """A student's script calling api.tune without `if __name__ == "__main__":`: each tuning worker imports the
    script again. The worker refuses to run a study from inside itself and says what to write; the study stops with
    one error, where it once validated the baseline beside no tuned trial and answered nothing."""
    import os
    import subprocess
    import sys

    from conftest import ROOT

    script = tmp_path / "my_study.py"
    script.write_text("from harness import api\n\napi.tune('rooms_qlearning', trials=2, seeds_per_trial=1, "
                      "validation_seeds='0-1', race=0, top_k=1, ablation=False, workers=1)\n")
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "HARNESS_RESULTS": str(tmp_path / "results"), "PYTHONPATH": str(ROOT)})
    assert done.returncode == 1, done.stdout + done.stderr
    assert ("api.tune ran while a worker process was importing your script: put the call under "
            '`if __name__ == "__main__":`') in done.stderr
    assert "RuntimeError: every tuning worker failed (exit status [1]" in done.stderr
    assert "validating" not in done.stdout
