"""The classic rows beside RL Zoo's own code (`python -m harness.perf zoo`): both sides trained and scored alike,
resumable, the comparison's verdict, and what the leaderboard's targets say about it."""
import json
import os

import pytest
from conftest import run_here
from stable_baselines3.common.utils import LinearSchedule

from harness.experiment import build_experiment
from harness.experiment.hyperparams import LinearToZero, sb3_hyperparams
from harness.reports.zoo import REPORTED, compare


def test_the_verdict_says_what_the_difference_ci_allows():
    ours = {s: 200.0 + s for s in range(5)}
    assert compare("lunarlander_dqn", ours, {s: 100.0 + s for s in range(5)}).verdict == "above"
    assert compare("lunarlander_dqn", ours, {s: 300.0 + s for s in range(5)}).verdict == "below"
    wide = {0: 50.0, 1: 350.0, 2: 100.0, 3: 300.0, 4: 200.0}
    c = compare("lunarlander_dqn", ours, wide)
    assert c.verdict == "cannot be told apart" and 0.5 < c.welch <= 1.0
    assert compare("lunarlander_dqn", {0: 1.0}, {0: 2.0}).verdict == "too few seeds to tell"
    only_common = compare("lunarlander_dqn", {0: 1.0, 1: 2.0, 7: 9.0}, {0: 1.0, 1: 2.0, 3: 5.0})
    assert only_common.seeds == [0, 1]  # pooled over the seeds both sides have, and it says which
    assert only_common.same_text == "2 of 2" and c.same == 0
    assert only_common.verdict == "the same, seed for seed"  # stronger than any interval
    assert set(REPORTED) == {f"{env}_{algo}" for env in ("cartpole", "lunarlander") for algo in ("dqn", "a2c", "ppo")}


def test_rl_zoos_lin_x_is_x_times_the_progress_remaining_computed_as_rl_zoo_does():
    exp = build_experiment("cartpole_ppo")
    lr = sb3_hyperparams(exp)["learning_rate"]
    assert isinstance(lr, LinearToZero) and lr(1.0) == 1e-3 and lr(0.0) == 0.0
    progress = [1 - k / 3125 for k in range(3126)]  # PPO's updates over 100,000 steps of 8 x 32
    assert all(lr(p) == p * 1e-3 for p in progress)  # rl_zoo3's SimpleLinearSchedule, bit for bit
    sb3 = LinearSchedule(1e-3, 0.0, 1.0)  # what {linear = [1e-3, 0]} builds: the same line, other roundings
    assert any(sb3(p) != lr(p) for p in progress)


def test_bad_rows_are_refused_in_one_line(tmp_path, monkeypatch, capsys):
    res = run_here("harness.perf", "zoo", "--rows", "cartpole_dqx", "--results", str(tmp_path), monkeypatch=monkeypatch,
                   capsys=capsys)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [
        "error: bad --rows 'cartpole_dqx': cartpole_dqx; allowed: cartpole_dqn, cartpole_a2c, cartpole_ppo, "
        "lunarlander_dqn, lunarlander_a2c, lunarlander_ppo"]
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
def test_the_bench_trains_rl_zoos_code_and_ours_and_writes_both_rows(tmp_path, monkeypatch, capsys):
    try:
        import rl_zoo3  # noqa: F401
    except ImportError:
        if os.environ.get("CI"):  # make setup installs the zoo extra: in CI its absence is a failure, like PostgreSQL's
            pytest.fail("RL Zoo is required in CI (pip install -e '.[zoo]')")
        pytest.skip("RL Zoo is not installed (pip install -e '.[zoo]')")
    # one seed: RL Zoo's side is a process per run (rl_zoo3.train imports torch and SB3 each time)
    args = ("harness.perf", "zoo", "--rows", "cartpole_dqn,cartpole_ppo", "--seeds", "0", "--timesteps", "2000",
            "--results", str(tmp_path))
    res = run_here(*args, monkeypatch=monkeypatch, capsys=capsys)  # RL Zoo's side is its own process per run
    assert res.returncode == 0, res.stderr
    for seed in (0,):  # RL Zoo's run: its own command, its config, our final evaluation, the marker
        run = tmp_path / "zoo" / "cartpole_dqn@2000" / f"seed_{seed}"
        meta, final = json.loads((run / "meta.json").read_text()), json.loads((run / "final.json").read_text())
        assert (run / "complete").is_file() and meta["status"] == "complete"
        assert meta["command"].startswith(f"-m rl_zoo3.train --algo dqn --env CartPole-v1 --seed {seed} -n 2000")
        assert "net_arch=[256, 256]" in (run / "zoo_config.yml").read_text()  # RL Zoo's own hyperparameters
        assert final["episodes"] == 20 and final["final_eval_seed"] == 2_000_000 + seed
        # SB3's logger folder inside the run's (without $SB3_LOGDIR, each learn() left an empty /tmp/SB3-<date>)
        assert (run / "rl_zoo" / "sb3_logger").is_dir()
        ours = next((tmp_path / "runs" / "cartpole_dqn").glob(f"*/seed_{seed}"))
        assert json.loads((ours / "final.json").read_text())["episodes"] == 20
    bench = (tmp_path / "bench.md").read_text()
    row = next(line for line in bench.splitlines() if line.startswith("| cartpole_dqn | 2,000 steps | 0 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[3] != "not run" and cells[4] != "not run"  # both sides' IQM and CI
    assert cells[-1] == "500 (50,000 steps; reported by RL Zoo, 1 seed)"
    for name in ("cartpole_dqn", "cartpole_ppo"):
        per_seed = next(line for line in bench.splitlines() if line.startswith(f"| {name} | ") and "steps" not in line)
        zoo_side, our_side = (c.strip().split(", ") for c in per_seed.strip("|").split("|")[1:3])
        assert len(zoo_side) == len(our_side) == 1
        # SB3 through RL Zoo's code and through ours, same seed, same CPU: the same policy, the same score (PPO's
        # linear schedules included: {linear_to_zero = x} rounds as RL Zoo's lin_x does)
        assert zoo_side == our_side, name
    again = run_here(*args, monkeypatch=monkeypatch, capsys=capsys)  # resumable: read back, nothing is trained
    assert again.returncode == 0 and "all 4 runs already complete (read back; nothing trained)" in again.stdout
    assert "[1/" not in again.stdout


def test_each_row_is_planned_on_its_shipped_configurations_seeds():
    """The classic suite also holds cartpole_dqn's tuned configuration (best.toml, seeds 10-14) under the row's name;
    the row beside RL Zoo is the study file's own configuration, on its seeds (it once read back "not run")."""
    from harness.perf.zoo import ROWS, planned_seeds

    plan = planned_seeds(list(ROWS), None)
    assert plan["cartpole_dqn"] == [0, 1, 2, 3, 4] and plan["lunarlander_dqn"] == list(range(10))
    assert planned_seeds(["cartpole_dqn"], [7]) == {"cartpole_dqn": [7]}
