"""The first hour of a newcomer, on a fresh clone: the README's commands train, tune, report and replay into the
workspace, and leave every tracked file as it was (the published benchmark is only read with --published)."""
import os
import subprocess
import sys

import pytest
from conftest import ROOT

# trials only (no race, no validation: tests/test_tune.py checks those): a study of the published study's name goes
# to the workspace and leaves the published one alone
TINY_TUNE = ["--trials", "2", "--timesteps", "600", "--set", "eval_freq=200", "--set", "eval_episodes=2",
             "--set", "final_eval_episodes=2", "--set", "learning_starts=100", "--set", "gradient_steps=16", "--seeds-per-trial", "1",
             "--race", "0", "--top-k", "0", "--no-full-budget", "--no-ablation", "--pruner", "none"]


@pytest.mark.slow
def test_fresh_clone_walk_trains_and_leaves_the_tree_clean(tmp_path):
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True, timeout=120)
    env = {k: v for k, v in os.environ.items() if k != "HARNESS_RESULTS"}  # the defaults, as a newcomer has them

    def run(*args: str) -> subprocess.CompletedProcess:
        proc = subprocess.run([sys.executable, "-m", *args], cwd=clone, env=env, capture_output=True, text=True,
                              timeout=600)
        assert proc.returncode == 0, f"{args}: {proc.stdout}\n{proc.stderr}"
        return proc

    published = sorted((clone / "results" / "published" / "runs" / "rooms_qlearning").glob("*/seed_0/complete"))
    assert published  # the published benchmark has this run; the workspace must not reuse it
    train = run("harness.train", "rooms_qlearning", "--seeds", "0-1")
    assert "already complete" not in train.stdout
    assert len(list((clone / "results" / "runs" / "rooms_qlearning").glob("*/seed_*/complete"))) == 2
    tune = run("harness.tune", "cartpole_dqn", *TINY_TUNE)
    assert "Did tuning help" not in tune.stderr
    assert (clone / "results" / "studies" / "cartpole_dqn" / "report.md").is_file()
    board = run("harness.leaderboard")
    assert "your workspace" in board.stdout and "rooms_qlearning" in board.stdout
    run("harness.enjoy", "rooms_qlearning", "--episodes", "1")
    run("harness.compare", "--published", "rooms_qlearning", "rooms_random")  # reads the published runs
    status = subprocess.run(["git", "status", "--porcelain"], cwd=clone, capture_output=True, text=True, check=True)
    assert status.stdout == "", status.stdout  # no tracked file changed, nothing untracked left visible
