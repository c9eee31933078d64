"""The 10-armed testbed's pieces: an instance per run seed, per-step records of reward and optimal action."""
import json

import numpy as np
import pytest

from harness.common.errors import UserError
from harness.experiment import build_experiment
from harness.training.run import run

TESTBED = ["env_kwargs.arms=gaussian", "env_kwargs.instance_seed=run", "env_kwargs.pulls=200", "eval_freq=0",
           "final_eval_episodes=1"]


def test_each_run_draws_its_own_instance_and_records_every_step(results):
    exp = build_experiment("bandit_epsilon_greedy", timesteps=200, sets=TESTBED)
    a, b = run(exp, 0, results), run(exp, 1, results)
    assert a.path.parent == b.path.parent  # one configuration, two instances
    metas = [json.loads((r.path / "meta.json").read_text()) for r in (a, b)]
    assert [m["env_kwargs"]["instance_seed"] for m in metas] == [0, 1]
    optima = [json.loads((r.path / "final.json").read_text())["exact"]["optimal_return"] for r in (a, b)]
    assert optima[0] != optima[1]
    steps = np.load(a.path / "steps.npz")
    assert steps["reward"].shape == (200, 1) and steps["optimal"].shape == (200, 1)
    assert steps["optimal"].dtype == bool and 0 < steps["optimal"].mean() <= 1
    # the same seed gives the same instance and the same pulls
    again = run(exp, 0, results / "again")
    assert np.array_equal(np.load(again.path / "steps.npz")["reward"], steps["reward"])


def test_instance_seed_accepts_an_integer_or_run_only():
    with pytest.raises(UserError, match='must be an integer or "run"'):
        build_experiment("bandit_epsilon_greedy", sets=["env_kwargs.arms=gaussian", "env_kwargs.instance_seed=mine"],
                         check_env=True)


@pytest.mark.slow
def test_the_testbed_suite_writes_figure_2_2_and_its_numbers(results, monkeypatch, capsys):
    import pandas as pd
    from conftest import run_here

    proc = run_here("harness.benchmark", "testbed", "--seeds", "0-15", "--no-leaderboard", results=results,
                    monkeypatch=monkeypatch, capsys=capsys)
    assert proc.returncode == 0, proc.stderr
    root = results / "testbed"
    folders = sorted(root.glob("runs/testbed_*/*/seed_*"))
    assert len(folders) == 48 and all((f / "complete").is_file() and (f / "steps.npz").is_file() for f in folders)
    table = pd.read_csv(root / "plots" / "testbed.csv")
    assert list(table.columns) == ["experiment", "epsilon", "step", "mean_reward", "pct_optimal_action", "runs"]
    assert len(table) == 3 * 1000 and set(table["runs"]) == {16} and sorted(set(table["epsilon"])) == [0.0, 0.01, 0.1]
    # the CSV is the runs' own records: recompute one point from the folders
    eps01 = [f for f in folders if f.parts[-3] == "testbed_eps0_1"]
    at_500 = np.mean([np.load(f / "steps.npz")["optimal"][499, 0] for f in eps01]) * 100
    row = table[(table["experiment"] == "testbed_eps0_1") & (table["step"] == 500)]
    assert float(row["pct_optimal_action"].iloc[0]) == pytest.approx(at_500)
    assert (root / "plots" / "testbed.png").stat().st_size > 10_000
    assert "at step 1000 average reward" in proc.stdout
    record = json.loads((root / "benchmarks" / "testbed.json").read_text())
    assert record["trained"] == 48 and {j["worker"] for j in record["jobs"]} == {"local"}


def test_the_rooms_q_table_in_the_lectures_normalised_form(monkeypatch, capsys):
    from conftest import run_here

    proc = run_here("harness.solve", "course/Rooms-v0", "--format", "lecture", monkeypatch=monkeypatch, capsys=capsys)
    assert proc.returncode == 0, proc.stderr
    rows = {line.split()[0]: line.split()[1:7] for line in proc.stdout.splitlines()[3:9]}
    assert rows["1"][5] == "100" and rows["3"][1] == "80"  # lecture notes 000: Q(1,5) = 100, Q(3,1) = 80
    assert rows["0"] == ["-", "-", "-", "-", "80", "-"] and rows["3"][2] == "51"


def test_the_living_reward_figure_and_its_bad_input(tmp_path, monkeypatch, capsys):
    from conftest import run_here

    def run_cli(*args):  # the command's main in this process: a picture and two refusals need no process
        return run_here(*args, monkeypatch=monkeypatch, capsys=capsys)

    out = tmp_path / "living.png"
    proc = run_cli("harness.solve", "course/GridWorld-v0", "--living-rewards", "0,-0.04,-0.5,-2", "--plot", str(out))
    assert proc.returncode == 0 and out.stat().st_size > 10_000, proc.stderr
    bad = run_cli("harness.solve", "course/Rooms-v0", "--living-rewards", "0,-1", "--plot", str(tmp_path / "x.png"))
    assert bad.returncode == 2 and "grid worlds with a living reward" in bad.stderr
    bad = run_cli("harness.solve", "course/GridWorld-v0", "--living-rewards", "0,nope", "--plot", str(out))
    assert bad.returncode == 2 and "numbers separated by commas" in bad.stderr


@pytest.mark.parametrize("name,sets", [
    ("gridworld_qlearning", ["eval_freq=500"]),               # time-limit truncations and terminal cells
    ("rooms_qlearning", ["eval_freq=500"]),
    ("recycling_qlearning", ["eval_freq=500"]),
    ("bandit_epsilon_greedy", ["eval_freq=500", "env_kwargs.arms=gaussian"]),  # float32 rewards, steps.npz
    ("knapsack_random", ["eval_freq=500"]),
])
def test_the_single_env_fast_path_makes_the_same_run_as_dummy_vec_env(name, sets, tmp_path, monkeypatch):
    """Learning and the final evaluation on one env, stepped directly, against DummyVecEnv and SB3's evaluate_policy:
    the same files (final.json holds every final episode's return and the exact scores, whose tie-breaking draws
    come after the evaluation's)."""
    import pandas as pd

    from harness.course import agent

    exp = build_experiment(name, timesteps=2000, sets=sets)
    fast = run(exp, 3, tmp_path / "fast")
    monkeypatch.setattr(agent, "FAST_SINGLE_ENV", False)
    slow = run(exp, 3, tmp_path / "slow")
    for f in ("evaluations.csv", "final.json"):
        assert (fast.path / f).read_text() == (slow.path / f).read_text(), f
    monitors = [pd.read_csv(sorted((r.path / "monitor").glob("*.csv"))[0], skiprows=1).drop(columns="t")
                for r in (fast, slow)]
    pd.testing.assert_frame_equal(*monitors)
    if (slow.path / "steps.npz").is_file():
        a, b = np.load(fast.path / "steps.npz"), np.load(slow.path / "steps.npz")
        assert all(np.array_equal(a[k], b[k]) for k in b.files)
