"""Dynamic programming against every worked number in lecture notes 000-004, brute force, and gymnasium's FrozenLake."""
import itertools

import gymnasium as gym
import numpy as np
import pytest
from conftest import run_here

import envs  # noqa: F401
from envs.gridworld import DOWN, LEFT, RIGHT, UP
from harness.course import dp


def solve(env_id, gamma, **kwargs):
    env = gym.make(env_id, **kwargs)
    model = dp.model_of(env)
    return (env, model, *dp.value_iteration(model, gamma))


def test_rooms_seed_000_worked_example():
    _, model, V, Q, pi = solve("course/Rooms-v0", 0.8)
    assert Q[1, 5] == pytest.approx(100) and Q[3, 1] == pytest.approx(80)   # the seed's two worked updates
    assert Q[4, 5] == pytest.approx(100) and Q[0, 4] == pytest.approx(80) and Q[2, 3] == pytest.approx(64)
    assert list(pi[:5]) == [4, 5, 3, 1, 5]
    assert dp.optimal_return(model, 50) == pytest.approx(100)


def test_six_state_grid_seed_002_fixed_point():
    env, _, V, Q, _ = solve("course/GridWorld-v0", 0.5, layout="six_state")
    u = env.unwrapped
    S = {f"S{i + 1}": u.index[(i // 3, i % 3)] for i in range(6)}
    expected = {  # lecture notes 002's final table, with the lecture notes' README's correction Q(S2, A25) = 50
        ("S1", RIGHT): 25, ("S1", DOWN): 25, ("S2", LEFT): 12.5, ("S2", RIGHT): 50, ("S2", DOWN): 50,
        ("S3", LEFT): 25, ("S3", DOWN): 100, ("S4", UP): 12.5, ("S4", RIGHT): 50, ("S5", LEFT): 25,
        ("S5", UP): 25, ("S5", RIGHT): 100,
    }
    for (s, a), q in expected.items():
        assert Q[S[s], a] == pytest.approx(q), (s, a)


def test_russell_norvig_utilities():
    env, model, V, _, pi = solve("course/GridWorld-v0", 1.0)
    u = env.unwrapped
    textbook = {(0, 0): 0.812, (0, 1): 0.868, (0, 2): 0.918, (1, 0): 0.762, (1, 2): 0.660,
                (2, 0): 0.705, (2, 1): 0.655, (2, 2): 0.611, (2, 3): 0.388}
    for rc, v in textbook.items():
        assert V[u.index[rc]] == pytest.approx(v, abs=1e-3), rc
    assert pi[u.index[(2, 3)]] == LEFT and pi[u.index[(1, 2)]] == UP


def brute_force_knapsack(items, capacity):
    best = 0.0
    for take in itertools.product([0, 1], repeat=len(items)):
        w = sum(t * it[0] for t, it in zip(take, items))
        if w <= capacity:
            best = max(best, sum(t * it[1] for t, it in zip(take, items)))
    return best


def test_knapsack_default_optimum_is_9():
    env = gym.make("course/Knapsack-v0")
    assert dp.optimal_return(dp.model_of(env), dp.time_limit(env)) == pytest.approx(9)


@pytest.mark.parametrize("seed", range(8))
def test_knapsack_matches_brute_force(seed):
    env = gym.make("course/Knapsack-v0", n_items=7, instance_seed=seed)
    u = env.unwrapped
    model = dp.model_of(env)
    expected = brute_force_knapsack(u.items, u.capacity)
    assert dp.optimal_return(model, dp.time_limit(env)) == pytest.approx(expected)
    _, _, pi = dp.value_iteration(model, 1.0)
    assert dp.policy_return(model, pi, dp.time_limit(env)) == pytest.approx(expected)


def test_bandit_optimum_is_pulls_times_best_mean():
    env = gym.make("course/Bandit-v0", pulls=100)
    assert dp.optimal_return(dp.model_of(env), dp.time_limit(env)) == pytest.approx(60)


def test_recycling_robot_prefers_recharging_when_low():
    _, model, V, Q, pi = solve("course/RecyclingRobot-v0", 0.9)
    assert list(pi) == [0, 2]  # search when high, recharge when low (alpha 0.7, beta 0.4, rescue -3)
    assert Q[1, 0] < Q[1, 2]
    # Bellman optimality holds at the fixed point
    assert np.allclose(V, (model.R + 0.9 * model.T @ V).max(axis=1))


def test_frozenlake_against_gymnasium_sampling():
    """V* from our solver equals a Monte-Carlo estimate of the greedy policy in gymnasium's own FrozenLake."""
    env = gym.make("FrozenLake-v1")
    model = dp.model_of(env)
    V, Q, pi = dp.value_iteration(model, 1.0, theta=1e-12)
    exact = dp.policy_return(model, pi, 100)
    assert exact == pytest.approx(dp.optimal_return(model, 100), abs=0.01)
    assert V[0] == pytest.approx(0.8235, abs=1e-3)  # known value of the 4x4 slippery lake's start, gamma 1
    env.reset(seed=0)
    wins = 0
    for _ in range(3000):
        s, _ = env.reset()
        done = False
        while not done:
            s, r, term, trunc, _ = env.step(int(pi[s]))
            done = term or trunc
        wins += r
    assert wins / 3000 == pytest.approx(exact, abs=0.03)


def test_policy_evaluation_matches_value_iteration():
    _, model, V, _, pi = solve("course/RecyclingRobot-v0", 0.9)
    assert np.allclose(dp.policy_evaluation(model, pi, 0.9), V)


def test_solve_cli_prints_policy_picture(monkeypatch, capsys):
    proc = run_here("harness.solve", "course/GridWorld-v0", "--set", "layout=russell_norvig", monkeypatch=monkeypatch,
                    capsys=capsys)
    assert proc.returncode == 0, proc.stderr
    assert "→      →      →     +1" in proc.stdout and "↑      #      ↑     -1" in proc.stdout
    assert "best possible 0.7053" in proc.stdout


def test_solve_cli_json_labels_and_gymnasium_envs(monkeypatch, capsys):
    import json

    def run_cli(*args):  # the command's main in this process (`python -m harness solve` has its own test)
        return run_here(*args, monkeypatch=monkeypatch, capsys=capsys)

    proc = run_cli("harness.solve", "course/GridWorld-v0", "--set", "layout=six_state", "--format", "json")
    data = json.loads(proc.stdout)
    assert data["Q"]["0,1"]["down"] == pytest.approx(50) and data["policy"]["1,2"] is None
    for env_id in ("FrozenLake-v1", "CliffWalking-v1", "Taxi-v4"):
        proc = run_cli("harness.solve", env_id, "--format", "json")
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout)["V"]
    bad = run_cli("harness.solve", "CartPole-v1")
    assert bad.returncode == 2 and "no exact model" in bad.stderr and len(bad.stderr.splitlines()) == 1
    bad = run_cli("harness.solve", "course/GridWorld-v0", "--set", "layout=nowhere")
    assert bad.returncode == 2 and "unknown layout preset" in bad.stderr
    bad = run_cli("harness.solve", "course/Rooms-v0", "--gamma", "2")
    assert bad.returncode == 2 and bad.stderr.strip() == "error: gamma must be in [0, 1] (a discount factor), got 2.0"


def test_solve_from_python_names_the_argument_not_the_flag():
    from harness import api
    from harness.common.errors import UserError

    with pytest.raises(UserError, match=r"^gamma must be in \[0, 1\] \(a discount factor\), got 2.0$"):
        api.solve("course/Rooms-v0", gamma=2.0)


def test_solve_at_gamma_1_prints_a_policy_that_reaches_the_goal_in_time():
    """At gamma = 1 every action that never falls in a hole ties at V* = 1, even walking into a wall forever; the
    printed policy breaks the ties for the time limit, so it reaches the best possible where a tied policy can."""
    from harness.course.solution import format_text
    from harness.course.solution import solve as solve_env

    env = gym.make("FrozenLake-v1", is_slippery=False)
    model = dp.model_of(env)
    _, Q, lowest_index = dp.value_iteration(model, 1.0)
    assert dp.policy_return(model, lowest_index, 100) == 0.0  # "left" at the start: a wall, forever
    result = solve_env(env, gamma=1.0)
    assert result["policy_return"] == pytest.approx(1.0) == result["optimal_return"]
    assert "none found reaches it" not in format_text(env, result)

    slippery = gym.make("FrozenLake-v1", map_name="8x8")
    result = solve_env(slippery, gamma=1.0)
    model = dp.model_of(slippery)
    names = list(next(iter(result["Q"].values())))
    chosen = np.array([names.index(a) if a else 0 for a in result["policy"].values()])
    _, Q, _ = dp.value_iteration(model, 1.0)
    assert all(Q[s, chosen[s]] >= Q[s].max() - 1e-9 for s in range(model.n_states))  # still optimal at gamma 1
    assert 0.5 < result["policy_return"] < result["optimal_return"] == pytest.approx(0.6407, abs=1e-4)
    assert "none found reaches it" in format_text(slippery, result)  # said plainly, not left to the reader
