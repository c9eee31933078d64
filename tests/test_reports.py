"""Leaderboard and compare: they read run folders only, skip corrupt ones, and refuse what cannot be compared."""

import numpy as np
import pandas as pd
import pytest
from conftest import run_cli, run_here, run_main

from harness.experiment import build_experiment
from harness.reports import rows as board
from harness.training.pool import run_many
from harness.training.run import run


@pytest.fixture(scope="module")
def course_results(tmp_path_factory):
    results = tmp_path_factory.mktemp("reports")
    jobs = [(build_experiment(n, sets=["eval_episodes=2", "final_eval_episodes=3"]), s)
            for n in ("rooms_qlearning", "rooms_random", "rooms_value_iteration", "knapsack_qlearning")
            for s in range(3)]
    outcomes = run_many(jobs, results, workers=1)
    assert all(o.ok for o in outcomes)
    # an incomplete run and a corrupt one, as crashes leave them
    incomplete = outcomes[0].result.path.parent / "seed_9"
    incomplete.mkdir()
    for f in ("experiment.toml", "meta.json"):
        (incomplete / f).write_text((outcomes[0].result.path / f).read_text())
    corrupt = outcomes[0].result.path.parent / "seed_8"
    corrupt.mkdir()
    (corrupt / "experiment.toml").write_text("not toml [")
    return results


def test_table_rows_statistics_and_baselines(course_results):
    warnings = []
    df = board.table(course_results, warn=warnings.append)
    assert any("seed_8" in w for w in warnings)                      # corrupt: named, skipped
    rooms = df[df["env"] == "course/Rooms-v0"].set_index("experiment")
    assert set(rooms.index[:2]) == {"rooms_qlearning", "rooms_value_iteration"} and rooms.index[2] == "rooms_random"
    assert list(rooms["iqm"]) == pytest.approx([100, 100, 64.3996], abs=1e-4)  # the optimum twice, then random
    q = rooms.loc["rooms_qlearning"]
    assert q["seeds"] == 3 and q["incomplete"] == 1                    # seed_9 counted apart, not as a result
    assert q["reference"] == pytest.approx(100) and q["reference_kind"] == "DP optimum within the time limit"
    assert q["normalised_iqm"] == pytest.approx(1.0)
    assert rooms.loc["rooms_random"]["normalised_iqm"] == pytest.approx(0.0)
    assert q["family"] == "tabular" and rooms.loc["rooms_value_iteration"]["family"] == "planner"


@pytest.mark.slow
def test_leaderboard_command_writes_md_csv_html_and_pictures(course_results, monkeypatch, capsys):
    proc = run_here("harness.leaderboard", results=course_results, monkeypatch=monkeypatch, capsys=capsys)
    assert proc.returncode == 0, proc.stderr
    assert "seed_8" in proc.stderr
    for name in ("leaderboard.md", "leaderboard.csv", "leaderboard.html"):
        assert (course_results / name).is_file()
    assert "## course/Rooms-v0" in (course_results / "leaderboard.md").read_text()
    assert len(pd.read_csv(course_results / "leaderboard.csv")) == 4
    page = (course_results / "leaderboard.html").read_text()
    # per env: learning curves + final-score intervals; no across-env pictures: these runs' configurations are
    # short-budget overrides, not the shipped ones, and aggregates pool shipped configurations only (and say so)
    assert page.count("data:image/png;base64,") == 2 * 2 and "<table" in page
    assert "they pool the shipped configuration of each experiment only" in page
    assert sorted(p.name for p in (course_results / "plots").glob("*.png")) == [
        "curves_course_knapsack_v0.png", "curves_course_rooms_v0.png",
        "intervals_course_knapsack_v0.png", "intervals_course_rooms_v0.png"]
    only = run_here("harness.leaderboard", "--env", "course/Knapsack-v0", "--min-seeds", "3", results=course_results, monkeypatch=monkeypatch, capsys=capsys)
    assert only.returncode == 0 and "Rooms" not in only.stdout.split("written:")[0]


@pytest.mark.slow
def test_compare_line_and_refusals(course_results, monkeypatch, capsys):
    proc = run_here("harness.compare", "rooms_qlearning", "rooms_random", results=course_results, monkeypatch=monkeypatch, capsys=capsys)
    assert proc.returncode == 0, proc.stderr
    assert "QLEARNING > RANDOM on course/Rooms-v0: mean 100.0 vs " in proc.stdout
    assert "(Welch's 95% CI), P(QLEARNING > RANDOM) 1.00" in proc.stdout
    assert "3 vs 3 seeds" in proc.stdout and "only 3 seed(s)" in proc.stdout
    mixed = run_here("harness.compare", "rooms_qlearning", "knapsack_qlearning", results=course_results, monkeypatch=monkeypatch, capsys=capsys)
    assert mixed.returncode == 2 and "refusing to compare different envs" in mixed.stderr
    unknown = run_here("harness.compare", "rooms_qlearning", "nope", results=course_results, monkeypatch=monkeypatch, capsys=capsys)
    assert unknown.returncode == 2 and "no experiment 'nope'" in unknown.stderr
    # a misspelt name is said first, before another name's missing runs (cartpole_dqn has none here)
    typo = run_here("harness.compare", "cartpole_dqn", "cartpole_dqm", results=course_results, monkeypatch=monkeypatch,
                    capsys=capsys)
    assert typo.returncode == 2 and "no experiment 'cartpole_dqm' (did you mean: cartpole_dqn" in typo.stderr


def test_no_runs_is_a_clear_error(tmp_path, monkeypatch, capsys):
    from harness.leaderboard import main

    code, _, err = run_main(main, results=tmp_path, monkeypatch=monkeypatch, capsys=capsys)
    assert code == 2 and "no run folders" in err and len(err.splitlines()) == 1


@pytest.mark.slow
def test_enjoy_plays_text_and_records_a_gif(course_results, tmp_path, monkeypatch, capsys):
    proc = run_here("harness.enjoy", "rooms_qlearning", "--episodes", "2", results=course_results, monkeypatch=monkeypatch, capsys=capsys)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert sum(line.startswith("episode ") for line in lines) == 2 and "mean return 100.00 over 2 episodes" in lines
    assert "in room" in proc.stdout and "--- episode 2, step 0" in lines and "action: go to 5" in lines
    gif = tmp_path / "rooms.gif"
    rec = run_here("harness.enjoy", "rooms_qlearning", "--record", str(gif), results=course_results, monkeypatch=monkeypatch, capsys=capsys)
    assert rec.returncode == 0, rec.stderr
    import imageio.v3 as iio

    frames = iio.imread(gif, index=None)
    assert frames.ndim == 4 and frames.shape[0] >= 3 and frames.std() > 0
    missing = run_here("harness.enjoy", "rooms_dqn", results=course_results, monkeypatch=monkeypatch, capsys=capsys)
    assert missing.returncode == 2 and "no complete run of rooms_dqn seed 0" in missing.stderr
    assert "python -m harness.train rooms_dqn --seeds 0" in missing.stderr


def test_enjoy_without_a_display_says_so_and_suggests_record(results, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    run(build_experiment("cartpole_ppo", timesteps=64, sets=["n_steps=32", "batch_size=32", "eval_freq=0",
                                                             "final_eval_episodes=1"]), 0, results)
    proc = run_here("harness.enjoy", "cartpole_ppo", "--episodes", "1", results=results, monkeypatch=monkeypatch,
                    capsys=capsys)
    assert proc.returncode == 0, proc.stderr
    assert "no window can open here (no display: $DISPLAY is not set)" in proc.stdout
    assert "--record episodes.gif" in proc.stdout
    # a pygame env drawn off-screen: no error line on success (SDL's display noise, written by the process itself)
    gif = results / "cartpole.gif"
    monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
    monkeypatch.delenv("SDL_VIDEODRIVER", raising=False)
    rec = run_cli("harness.enjoy", "cartpole_ppo", "--episodes", "1", "--record", str(gif), results=results)
    assert rec.returncode == 0 and gif.is_file(), rec.stderr
    assert "error" not in (rec.stdout + rec.stderr).lower(), rec.stderr


@pytest.fixture(scope="module")
def picture_results(tmp_path_factory):
    """Runs on a grid world and on the bandit, for the course pictures."""
    results = tmp_path_factory.mktemp("pictures")
    jobs = [(build_experiment(n, timesteps=t, sets=["final_eval_episodes=3"]), s)
            for n, t in (("sixstate_qlearning", 3_000), ("sixstate_value_iteration", None), ("sixstate_qlearning", 30),
                         ("bandit_epsilon_greedy", 600), ("bandit_random", None))
            for s in range(2)]
    assert all(o.ok for o in run_many(jobs, results, workers=1))
    return results


def test_majority_policy_counts_votes_and_breaks_ties_to_the_lowest_action():
    from harness.reports.course_plots import majority_policy

    assert majority_policy([[0, 1, 2], [0, 1, 3], [1, 1, 3]]) == ([0, 1, 3], [2, 3, 2])
    assert majority_policy([[2], [1]]) == ([1], [1])


def test_greedy_actions_and_regret_are_recorded_and_drawn(picture_results, monkeypatch, capsys):
    from harness.reports.course_plots import regret_curves

    groups = board.collect(picture_results)
    vi = next(g for g in groups.values() if g.name == "sixstate_value_iteration")
    # S1 S2 S3 / S4 S5 S6(+100), actions left/down/right/up: every optimal first move heads right or down
    assert all(a in (1, 2) for a in vi.runs[0].final["exact"]["greedy_actions"][:5])
    bandit = [g for g in groups.values() if g.env == "course/Bandit-v0"]
    curves = regret_curves(bandit)
    assert list(curves) == [f"bandit_epsilon_greedy [{next(g.config_id for g in bandit if g.algo != 'random')}]"]
    (x, ys), = curves.values()
    assert x[0] == 0 and x[-1] == 600 and ys.shape == (2, 101)
    assert (ys[:, 0] == 0).all() and (np.diff(ys, axis=1) >= -1e-12).all()  # regret accumulates, never shrinks
    assert (ys[:, -1] > 0).all() and (ys[:, -1] < 600 * 0.3).all()  # below always pulling the worst arm (0.6-0.3)

    proc = run_here("harness.leaderboard", results=picture_results, monkeypatch=monkeypatch, capsys=capsys)
    assert proc.returncode == 0, proc.stderr
    names = {p.name for p in (picture_results / "plots").glob("*.png")}
    assert {"policies_course_gridworld_v0_layout_six_state.png", "regret_course_bandit_v0.png"} <= names
    md = (picture_results / "leaderboard.md").read_text()
    assert "![greedy policies on course/GridWorld-v0 (layout=six_state)]" in md
    assert "![regret while learning on course/Bandit-v0]" in md


@pytest.mark.slow
def test_compare_picks_a_configuration_by_config_id_when_a_name_has_several(picture_results, monkeypatch, capsys):
    groups = [g for g in board.collect(picture_results).values() if g.name == "sixstate_qlearning"]
    assert len(groups) == 2
    ambiguous = run_here("harness.compare", "sixstate_qlearning", "sixstate_value_iteration", results=picture_results, monkeypatch=monkeypatch, capsys=capsys)
    assert ambiguous.returncode == 2 and "several configurations" in ambiguous.stderr
    assert all(f"sixstate_qlearning@{g.config_id}" in ambiguous.stderr for g in groups)
    long_run = next(g for g in groups if g.runs[0].experiment.total_timesteps == 3_000)
    proc = run_here("harness.compare", f"sixstate_qlearning@{long_run.config_id[:6]}", "sixstate_value_iteration",
                   results=picture_results, monkeypatch=monkeypatch, capsys=capsys)
    assert proc.returncode == 0, proc.stderr
    assert f"sixstate_qlearning@{long_run.config_id}" in proc.stdout
    assert sum(line.startswith("sixstate_qlearning@") for line in proc.stdout.splitlines()) == 1  # the chosen one only


def test_a_grid_learner_is_judged_at_its_own_discount():
    """The Russell-Norvig grid's reference is gamma = 1; value iteration at its own 0.99 plans another (correct)
    policy, which the policies picture must not mark as mistakes."""
    import gymnasium as gym

    import envs  # noqa: F401
    from harness.course import dp
    from harness.reports.course_plots import optimal_actions

    env = gym.make("course/GridWorld-v0", layout="russell_norvig")
    model = dp.model_of(env)
    _, _, planned = dp.value_iteration(model, 0.99)
    actions = [int(a) for a in planned]
    assert all(optimal_actions(model, actions, 0.99))
    assert not all(optimal_actions(model, actions, 1.0))  # what the picture said before: "8/9 states optimal"
