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
