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
             "--set", "final_eval_episodes=2", "--set", "learning_starts=100", "--seeds-per-trial", "1",
             "--race", "0", "--top-k", "0", "--no-full-budget", "--no-ablation", "--pruner", "none"]


@pytest.mark.slow
def test_fresh_clone_walk_trains_and_leaves_the_tree_clean(tmp_path):
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True, timeout=120)
    env = {k: v for k, v in os.environ.items() if k != "HARNESS_RESULTS"}  # the defaults, as a newcomer has them

    logs = tmp_path / "logs"
    logs.mkdir()

    def start(*args: str) -> tuple[str, subprocess.Popen]:
        name = args[0].split(".")[1]  # into files, not pipes: a command running beside others never blocks on output
        with open(logs / f"{name}.out", "w") as out, open(logs / f"{name}.err", "w") as err:
            return name, subprocess.Popen([sys.executable, "-m", *args], cwd=clone, env=env, stdout=out, stderr=err)

    def done(started: tuple[str, subprocess.Popen]) -> subprocess.CompletedProcess:
        name, proc = started
        proc.wait(timeout=600)
        out, err = (logs / f"{name}.out").read_text(), (logs / f"{name}.err").read_text()
        assert proc.returncode == 0, f"{name}: {out}\n{err}"
        return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)

    published = sorted((clone / "results" / "published" / "runs" / "rooms_qlearning").glob("*/seed_0/complete"))
    assert published  # the published benchmark has this run; the workspace must not reuse it
    # the commands that need nothing from each other at once (two cores), then those that read the trained runs
    train, tune, compare = (start("harness.train", "rooms_qlearning", "--seeds", "0-1"),
                            start("harness.tune", "cartpole_dqn", *TINY_TUNE),
                            start("harness.compare", "--published", "rooms_qlearning", "rooms_random"))  # published runs
    assert "already complete" not in done(train).stdout
    assert len(list((clone / "results" / "runs" / "rooms_qlearning").glob("*/seed_*/complete"))) == 2
    assert "Did tuning help" not in done(tune).stderr
    assert (clone / "results" / "studies" / "cartpole_dqn" / "report.md").is_file()
    done(compare)
    board, enjoy = start("harness.leaderboard"), start("harness.enjoy", "rooms_qlearning", "--episodes", "1")
    board_out = done(board).stdout
    assert "your workspace" in board_out and "rooms_qlearning" in board_out
    done(enjoy)
    status = subprocess.run(["git", "status", "--porcelain"], cwd=clone, capture_output=True, text=True, check=True)
    assert status.stdout == "", status.stdout  # no tracked file changed, nothing untracked left visible
