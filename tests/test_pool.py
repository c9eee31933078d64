"""The one pool: jobs in lock-step (what a tuning trial's seeds need) and a failing seed stopping its batch."""
import json

import pytest

from harness.experiment import build_experiment
from harness.training.pool import Job, run_many

TINY = ["eval_freq=100", "eval_episodes=2", "final_eval_episodes=2"]


def test_lockstep_answers_each_round_once_all_seeds_reported_and_stop_ends_them_all(tmp_path):
    exp = build_experiment("rooms_qlearning", timesteps=1000, sets=TINY)
    rounds = []

    def step(timesteps, means):
        rounds.append((timesteps, len(means)))
        return len(rounds) < 3  # stop after the third evaluation

    outcomes = run_many([Job(exp, 0), Job(exp, 1)], tmp_path, workers=2, lockstep=step)
    assert rounds == [(0, 2), (100, 2), (200, 2)]  # every round saw both seeds, at the same step
    assert all(o.ok for o in outcomes)
    for o in outcomes:  # stopped early, evaluated and complete: the run folder still describes itself
        meta = json.loads((o.result.path / "meta.json").read_text())
        assert meta["stopped_early"] and meta["status"] == "complete" and meta["timesteps"] < 1000


@pytest.mark.slow
def test_a_failing_seed_stops_its_lockstep_batch(tmp_path):
    good = build_experiment("rooms_qlearning", timesteps=100_000, sets=TINY)
    bad = build_experiment("rooms_qlearning", timesteps=100_000, sets=TINY, algo="tests.crashing_agents:Raises")
    outcomes = {o.seed: o for o in run_many([Job(bad, 0, path=tmp_path / "bad"), Job(good, 1)], tmp_path, workers=2,
                                            lockstep=lambda t, m: True)}
    assert "RuntimeError: this agent always fails" in outcomes[0].error
    assert outcomes[1].error == "stopped: seed 0 failed"  # killed mid-run, never complete
    assert not (outcomes[1].result or None) and not list(tmp_path.glob("runs/*/*/seed_1/complete"))


def test_without_lockstep_a_failure_costs_one_run(tmp_path):
    good = build_experiment("rooms_qlearning", timesteps=500, sets=TINY)
    bad = build_experiment("rooms_qlearning", timesteps=500, sets=TINY, algo="tests.crashing_agents:Raises")
    outcomes = {o.exp.name: o for o in run_many([(bad, 0), (good, 0)], tmp_path, workers=2)}
    assert outcomes["rooms_qlearning"].ok and not outcomes["rooms_qlearning__Raises"].ok
    assert outcomes["rooms_qlearning__Raises"].error.startswith("RuntimeError: this agent always fails (traceback: ")
