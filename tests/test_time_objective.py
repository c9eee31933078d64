"""Tuning for time: seconds/steps to a threshold, unsolved runs ranked last, solved seeds stopping alone; and batched
evaluation (eval_envs), which makes evaluations cheap enough for a time objective to mean learning time."""
import json
from pathlib import Path

import pandas as pd
import pytest

from harness.common.errors import UserError
from harness.experiment import build_experiment
from harness.experiment.experiment import Experiment
from harness.training.callbacks import StopWhen
from harness.training.run import run
from harness.tuning.objective import parse_objective
from harness.tuning.validation import Validated, verdict

ROOT = Path(__file__).resolve().parent.parent
CURVE = pd.DataFrame({"timesteps": [0, 1000, 2000, 3000, 4000], "mean_return": [500.0, 100.0, 480.0, 200.0, 500.0]})
CLOCK = [[0, 0.5, 0.4], [1000, 2.0, 1.8], [2000, 4.0, 3.9], [3000, 6.0, 5.5], [4000, 8.0, 7.7]]


def test_seconds_and_steps_to_the_threshold_rank_every_unsolved_run_last():
    secs = parse_objective({"metric": "seconds_to", "threshold": 475, "limit": 30})
    assert secs.direction == "minimize" and secs.for_time
    assert secs.to_threshold(CURVE, CLOCK) == pytest.approx(3.9)  # step 0 (untrained) never counts
    steps = parse_objective({"metric": "steps_to", "threshold": 475, "limit": 10_000})
    assert steps.to_threshold(CURVE, None) == 2000
    # never solved: limit x (1 + shortfall), above any solved value, closer misses first
    miss = CURVE.assign(mean_return=[0.0, 100.0, 380.0, 200.0, 237.5])
    assert secs.to_threshold(miss, CLOCK) == pytest.approx(30 * (1 + 95 / 475))
    assert secs.to_threshold(miss.assign(mean_return=0.0), CLOCK) == pytest.approx(60)
    # solved only after the limit: unsolved, but the closest kind
    late = parse_objective({"metric": "seconds_to", "threshold": 475, "limit": 3})
    assert late.to_threshold(CURVE, CLOCK) == pytest.approx(3.0)
    with pytest.raises(ValueError, match="eval_clock"):
        secs.to_threshold(CURVE, None)


def test_with_stay_a_run_is_solved_only_from_where_it_holds_to_the_end():
    stay = parse_objective({"metric": "seconds_to", "threshold": 475, "limit": 30, "stay": True})
    assert stay.to_threshold(CURVE, CLOCK, final={"mean_return": 500.0}) == pytest.approx(7.7)  # 480 fell to 200
    assert stay.to_threshold(CURVE, CLOCK, final={"mean_return": 300.0}) >= 30  # the final evaluation fell over
    rule = stay.stop_when()
    assert rule is not None and rule.reward is None  # a solved run trains on: staying is only known at the end
    assert rule(5000, 100.0, 31.0) and not rule(5000, 480.0, 31.0) and not rule(5000, 100.0, 10.0)


@pytest.mark.parametrize("table,message", [
    ({"metric": "seconds_to", "limit": 30}, "needs threshold"),
    ({"metric": "seconds_to", "threshold": 475}, "needs limit"),
    ({"metric": "steps_to", "threshold": 475, "limit": 0}, "limit must be > 0"),
    ({"metric": "seconds_to", "threshold": 475, "limit": 30, "direction": "maximize"}, "is minimised"),
    ({"metric": "last_evals", "threshold": 475}, "belong to metric seconds_to or steps_to"),
    ({"metric": "seconds_to", "threshold": 475, "limit": 30, "stay": "yes"}, "stay must be true or false"),
])
def test_bad_time_objectives(table, message):
    with pytest.raises(UserError, match=message):
        parse_objective(table)


def test_lower_is_better_in_the_verdict_of_a_time_objective():
    def v(values, baseline):
        return Validated(trial=None, tuning_value=None, hyperparams={}, config_id="x", seeds=[0, 1, 2, 3, 4],
                         values=values, mean=sum(values) / 5, ci=(0, 0), run_dirs=[], baseline=baseline,
                         budget=1, maximize=False)

    said = verdict(v([4.0, 5.0, 4.5, 5.5, 5.0], False), v([9.0, 10.0, 9.5, 10.5, 11.0], True))
    assert said.answer == "better" and said.difference[0] < 0 and said.p_improvement[0] == 1.0


def test_stop_when_ends_a_run_at_its_rule_and_meta_has_each_evaluations_clock(results):
    exp = build_experiment("gridworld_qlearning", timesteps=5000, sets=["eval_freq=500"])
    res = run(exp, 0, results, stop_when=StopWhen(timesteps=1500))
    meta = json.loads((res.path / "meta.json").read_text())
    curve = pd.read_csv(res.path / "evaluations.csv")
    assert meta["stopped_early"] and curve["timesteps"].max() == 1500 and meta["timesteps"] == 1500
    assert [row[0] for row in meta["eval_clock"]] == curve["timesteps"].tolist()
    assert all(wall >= 0 and cpu >= 0 for _, wall, cpu in meta["eval_clock"])


def test_batched_evaluation_plays_the_same_number_of_episodes_reproducibly(tmp_path):
    sets = ["eval_freq=500", "eval_episodes=4", "final_eval_episodes=6", "eval_envs=4"]
    exp = build_experiment("cartpole_ppo", timesteps=1000, sets=sets + ["n_steps=64", "batch_size=64"])
    a, b = run(exp, 3, tmp_path / "a"), run(exp, 3, tmp_path / "b")
    meta = json.loads((a.path / "meta.json").read_text())
    assert meta["evaluation"]["envs"] == 4 and meta["evaluation"]["final_envs"] == 4
    curve = pd.read_csv(a.path / "evaluations.csv")
    assert all(len(r.split()) == 4 for r in curve["returns"])
    assert len(json.loads((a.path / "final.json").read_text())["returns"]) == 6
    pd.testing.assert_frame_equal(curve, pd.read_csv(b.path / "evaluations.csv"))
    assert (a.path / "final.json").read_text() == (b.path / "final.json").read_text()


def test_eval_envs_at_its_old_value_leaves_every_published_config_id_as_it_was():
    folders = list((ROOT / "results" / "published" / "runs").glob("*/*/seed_0"))
    assert len(folders) > 30
    import tomllib

    before = 0
    for seed0 in folders:
        d = tomllib.loads((seed0 / "experiment.toml").read_text())
        if "eval_envs" not in d:  # made before the field existed
            before += 1
            assert Experiment.from_dict(d).config_id() == seed0.parent.name, seed0
    assert before > 10  # the published runs made before eval_envs existed were checked, not skipped
    exp = build_experiment("cartpole_dqn")
    assert build_experiment("cartpole_dqn", sets=["eval_envs=1"]).config_id() == exp.config_id()
    assert build_experiment("cartpole_dqn", sets=["eval_envs=5"]).config_id() != exp.config_id()


def test_every_objective_describes_itself():
    said = {
        "maximize the mean over seeds of the mean of the last 3 evaluations": {},
        "maximize the mean over seeds of the final evaluation of the last policy": {"metric": "final"},
        "maximize the mean over seeds of the mean of all evaluations (area under the learning curve)":
            {"metric": "mean_evals"},
        "minimize the mean over seeds of the mean of the last 5 evaluations":
            {"metric": "last_evals", "last": 5, "direction": "minimize"},
        "minimize the mean over seeds of the env steps to the first evaluation >= 475; unsolved within 50,000: "
        "50,000 x (1 + shortfall)": {"metric": "steps_to", "threshold": 475, "limit": 50_000},
    }
    for words, table in said.items():
        assert parse_objective(table).describe() == words
