"""The course's algorithms through the harness: convergence to Q*, SB3 on a course env, plug-in agents."""
import json
import re
import sys

import gymnasium as gym
import numpy as np
import pytest
from conftest import ROOT, run_main

import envs  # noqa: F401
from harness.course import QLearning, dp
from harness.experiment import build_experiment
from harness.experiment.envs import make_envs
from harness.training.run import run


def q_star(env_id, gamma, **kwargs):
    model = dp.model_of(gym.make(env_id, **kwargs))
    return model, dp.value_iteration(model, gamma)[1]


def reachable_mask(model):
    """(state, action) pairs Q-learning can visit: non-terminal states."""
    return ~dp.terminal_states(model)


@pytest.mark.parametrize("env_id,kwargs,gamma,steps", [
    ("course/Rooms-v0", {}, 0.8, 20_000),
    ("course/GridWorld-v0", {"layout": "six_state"}, 0.5, 10_000),
])
def test_qlearning_converges_to_q_star(env_id, kwargs, gamma, steps):
    env = make_envs(env_id, kwargs, 1, seed=0)
    agent = QLearning(None, env, seed=0, learning_rate=1.0, gamma=gamma, exploration_initial_eps=1.0,
                      exploration_final_eps=1.0)  # deterministic envs + alpha 1 + full exploration: exact Q*
    agent.learn(steps)
    model, Q = q_star(env_id, gamma, **kwargs)
    live = reachable_mask(model)
    np.testing.assert_allclose(agent.q[live], Q[live], atol=1e-6)


def test_qlearning_six_state_table_from_seed_002():
    env = make_envs("course/GridWorld-v0", {"layout": "six_state"}, 1, seed=1)
    agent = QLearning(None, env, seed=1, learning_rate=1.0, gamma=0.5, exploration_final_eps=1.0)
    agent.learn(5_000)
    u = gym.make("course/GridWorld-v0", layout="six_state").unwrapped
    s2, s5 = u.index[(0, 1)], u.index[(1, 1)]
    assert agent.q[s2, 1] == pytest.approx(50)   # Q(S2, A25): the fixed point (the slides print 25)
    assert agent.q[s5, 2] == pytest.approx(100)  # Q(S5, A56)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["rooms_dqn", "rooms_ppo"])
def test_sb3_reaches_the_optimum_on_rooms(name, results):
    exp = build_experiment(name, sets=["eval_episodes=5"])
    res = run(exp, seed=0, results=results)
    final = json.loads((res.path / "final.json").read_text())
    assert final["exact"]["optimal_return"] == pytest.approx(100)
    assert final["exact"]["policy_return"] == pytest.approx(100)
    assert final["mean_return"] == pytest.approx(100)


def test_value_iteration_takes_no_steps_and_is_optimal(results):
    res = run(build_experiment("gridworld_value_iteration"), seed=0, results=results)
    final = json.loads((res.path / "final.json").read_text())
    meta = json.loads((res.path / "meta.json").read_text())
    assert final["timesteps"] == 0 and meta["timesteps"] == 0 and not meta["stopped_early"]
    assert final["exact"]["policy_return"] == pytest.approx(final["exact"]["optimal_return"])
    assert final["exact"]["optimal_return"] == pytest.approx(0.7053, abs=1e-4)


def test_random_agent_is_the_zero_line(results):
    res = run(build_experiment("knapsack_random"), seed=0, results=results)
    exact = json.loads((res.path / "final.json").read_text())["exact"]
    assert exact["normalised_score"] == pytest.approx(0.0)
    assert exact["random_return"] == pytest.approx(5.5)  # the mean of the 8 take/skip plans' values, by hand


def test_epsilon_greedy_finds_the_best_arm(results):
    res = run(build_experiment("bandit_epsilon_greedy"), seed=0, results=results)
    exact = json.loads((res.path / "final.json").read_text())["exact"]
    assert exact["policy_return"] == pytest.approx(60) and exact["optimal_return"] == pytest.approx(60)


def test_agent_save_and_load_round_trip(tmp_path):
    env = make_envs("course/Rooms-v0", {}, 1, seed=0)
    agent = QLearning(None, env, seed=0, gamma=0.8, learning_rate=0.5).learn(500)
    agent.save(tmp_path / "m.zip")
    back = QLearning.load(tmp_path / "m.zip")
    np.testing.assert_array_equal(back.q, agent.q)
    assert back.gamma == 0.8 and back.learning_rate == 0.5 and back.num_timesteps == agent.num_timesteps
    states = np.arange(6)
    assert (back.predict(states, deterministic=True)[0] == agent.predict(states, deterministic=True)[0]).all()
    assert back.predict(3, deterministic=True)[0] == agent.predict(3, deterministic=True)[0]


def test_qlearning_refuses_continuous_observations():
    with pytest.raises(ValueError, match="needs a Discrete observation space"):
        QLearning(None, make_envs("CartPole-v1", {}, 1, seed=0))


def readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    m = re.search(r"<!-- example-agent -->\s*```python\n(.*?)```", text, re.S)
    assert m, "README has no example agent block"
    return m.group(1)


def test_readme_example_agent_plugs_in(tmp_path, results):
    code = readme_example()
    assert len(code.strip().splitlines()) <= 25
    (tmp_path / "my_agent.py").write_text(code)
    import os
    import subprocess

    env = {**os.environ, "HARNESS_RESULTS": str(results), "PYTHONPATH": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-m", "harness.train", "rooms_qlearning", "--algo", "my_agent:MyAgent",
                           "--seeds", "0-1", "--workers", "2"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    folders = sorted(results.glob("runs/rooms_qlearning__MyAgent/*/seed_*"))
    assert len(folders) == 2 and all((f / "complete").exists() for f in folders)
    final = json.loads((folders[0] / "final.json").read_text())
    assert final["exact"]["policy_return"] == pytest.approx(100)


def test_bad_plugin_names_are_clear(results, monkeypatch, capsys):
    from harness.train import main

    for algo, message in [("nosuchmodule:Agent", "cannot import nosuchmodule"),
                          ("harness.course:Nope", "has no class Nope"),
                          ("json:JSONDecoder", "lacks learn"), ("qlearnin", "did you mean: qlearning")]:
        code, _, err = run_main(main, "rooms_qlearning", "--algo", algo, results=results, monkeypatch=monkeypatch,
                                capsys=capsys)
        assert code == 2 and message in err, err


def test_a_students_broken_agent_file_is_one_line_naming_the_file_and_line(tmp_path, results, monkeypatch, capsys):
    """A syntax error, a file whose top-level code raises, an agent with no greedy: refused before a run starts."""
    from harness.train import main

    (tmp_path / "typo_agent.py").write_text("from harness.course import Agent\nclass A(Agent)\n    pass\n")
    (tmp_path / "raising_agent.py").write_text("import math\nX = math.sqrt(-1)\n")
    (tmp_path / "lazy_agent.py").write_text("from harness.course import Agent\nclass A(Agent):\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    for algo, message in [("typo_agent:A", "typo_agent.py:2: SyntaxError: expected ':'"),
                          ("raising_agent:A", "importing raising_agent raised ValueError: math domain error "
                                              f"({tmp_path / 'raising_agent.py'}:2)"),
                          ("lazy_agent:A", "A does not define greedy(self, obs) -> action")]:
        code, out, err = run_main(main, "rooms_qlearning", "--algo", algo, "--seeds", "0", results=results,
                                  monkeypatch=monkeypatch, capsys=capsys)
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
        assert "Traceback" not in out + err
    assert not (results / "runs").exists()  # nothing written


def test_one_seed_of_a_crashing_agent_writes_its_traceback_like_two_seeds(results, monkeypatch, capsys):
    from harness.train import main

    code, out, _ = run_main(main, "rooms_qlearning", "--algo", "crashing_agents:Raises", "--seeds", "0",
                            results=results, monkeypatch=monkeypatch, capsys=capsys)
    assert code == 1
    [trace] = results.glob("runs/rooms_qlearning__Raises/*/seed_0/traceback.txt")
    assert "this agent always fails" in trace.read_text() and "crashing_agents.py" in trace.read_text()
    assert "traceback.txt" in out.replace("\n", "")
