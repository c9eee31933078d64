"""`python -m harness.train` and `python -m harness.list` as a user runs them."""
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from types import SimpleNamespace

import pytest
from conftest import ROOT, files_under, run_cli, run_here, run_main


@pytest.mark.parametrize("args,message", [
    (["cartpol_dqn"], "unknown experiment 'cartpol_dqn' (did you mean: cartpole_dqn"),
    (["cartpole_dqn", "--set", "learning_rat=1e-3"], "unknown hyperparameter 'learning_rat'"),
    (["rooms_random", "--set", "epsilon=0.1"], "unknown hyperparameter 'epsilon' for random"),
    (["rooms_random", "--set", "epsilon=0.1"], "random takes no hyperparameters; [experiment] fields: env_id"),
    (["cartpole_dqn", "--set", "learning_rate"], "malformed --set 'learning_rate'"),
    (["cartpole_dqn", "--set", "policy_kwargs.net_arch=[64,64"], "cannot parse value"),
    (["cartpole_dqn", "--set", "batch_size=big"], "batch_size: expected an integer"),
    (["cartpole_dqn", "--params", "missing/best.toml"], "--params file not found: missing/best.toml"),
    (["cartpole_dqn", "--timesteps", "-100"], "argument --timesteps: expected at least 1 step, got '-100'"),
    (["cartpole_dqn", "--set", "total_timesteps=0"], "total_timesteps must be an integer >= 1, got 0"),
    (["cartpole_dqn", "--set", "final_eval_episodes=0.5"], "final_eval_episodes must be an integer >= 1, got 0.5"),
    (["cartpole_dqn", "--seeds", "4-0"], "range 4-0 is reversed"),
    (["cartpole_dqn", "--workers", "0"], "--workers must be >= 1"),
    (["cartpole_dqn", "--set", "env_id=NoSuchEnv-v0"], "unknown env id 'NoSuchEnv-v0'"),
    (["cartpole_dqn", "--set", "algo=sac"], "unknown algorithm 'sac'"),
    (["cartpole_dqn", "--timesteps", "many"], "expected a whole number of steps, e.g. 20000, 20_000 or 2e4, got 'many'"),
    (["cartpole_dqn", "--timesteps", "2500.5"], "got '2500.5'"),  # 2e4 and 2.5e3 are fine; half a step is not
    (["cartpole_dqn", "--timesteps", "1e-3"], "got '1e-3'"),
    # refused before a run starts: the algorithm is built once on the env (the values it refuses, the envs it
    # cannot work on), a best.toml of another experiment, a best.toml a tuning run has not made yet
    (["cartpole_ppo", "--set", "batch_size=1", "--seeds", "0"], "ppo refuses this configuration on CartPole-v1: "
     "`batch_size` must be greater than 1"),
    # values SB3 takes without a word and trains nonsense with: refused by their range (harness.experiment.ranges.RANGES)
    (["rooms_qlearning", "--set", "gamma=1.5", "--seeds", "0"],
     "gamma = 1.5 is outside the values it can take (a discount factor): from 0 to 1"),
    (["cartpole_dqn", "--set", "learning_rate=-1"], "learning_rate = -1 is outside the values it can take"),
    (["cartpole_dqn", "--set", "batch_size=0"], "batch_size = 0 is outside the values it can take (a number of "
     "transitions): >= 1"),
    (["cartpole_dqn", "--set", "exploration_fraction=2"], "exploration_fraction = 2 is outside"),
    (["cartpole_dqn", "--set", "learning_rate=lin_0.001"], "expected a number or a schedule ({linear = [start, "
     "end]} or {linear_to_zero = start}), got str 'lin_0.001'; RL Zoo's 'lin_0.001' is {linear_to_zero = 0.001} here"),
    (["cartpole_dqn", "--set", "tau=0"], "tau = 0 is outside the values it can take"),
    (["cartpole_dqn", "--set", "gradient_steps=0"], "gradient_steps = 0 is outside the values it can take "
     "(gradient steps per update): >= 1, or -1"),
    (["cartpole_dqn", "--set", "policy_kwargs.net_arch=[-5]"], "has a layer of -5 units: each layer needs >= 1"),
    (["cartpole_ppo", "--set", "policy_kwargs.net_arch={pi=[64], vf=[0]}"], "has a layer of 0 units"),
    (["cartpole_dqn", "--algo", "value_iteration"], "plans on an exact model (env.unwrapped.P)"),
    (["cartpole_dqn", "--algo", "qlearning"], "needs a Discrete observation space"),
    (["rooms_dqn", "--params", "results/published/studies/cartpole_dqn/best.toml"],
     "was tuned for cartpole_dqn, not rooms_dqn"),
    (["cartpole_dqn", "--params", "results/studies/cartpole_dqn_book/best.toml"],
     "`python -m harness.tune cartpole_dqn_book` makes it"),
])
def test_bad_input_one_line_exit_2_nothing_written(args, message, results, monkeypatch, capsys):
    from harness.train import main

    code, out, err = run_main(main, *args, results=results, monkeypatch=monkeypatch, capsys=capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert message in lines[0]
    assert "Traceback" not in err
    assert files_under(results) == []


def test_the_names_read_from_source_are_the_signatures_names():
    """harness.experiment.names reads what each built-in algorithm and policy takes from its source, without
    importing it; the names must be those the imported class's signature gives (a new SB3 that moves or renames a
    constructor fails here, not by refusing a good key)."""
    from harness.experiment import names
    from harness.experiment.algorithms import FAMILIES, get_algo

    assert set(names.ALGORITHM_SOURCES) == set(FAMILIES)
    for algo in FAMILIES:
        assert names.hyperparameter_names(algo) == set(get_algo(algo).parameters()), algo
    for (algo, policy) in names.POLICY_SOURCES:
        assert names.policy_keyword_names(algo, policy) == set(get_algo(algo).policy_parameters(policy)), algo
    assert names.hyperparameter_names("my_agent:MyAgent") is None and names.policy_keyword_names("dqn", "CnnPolicy") is None


@pytest.mark.parametrize("algo,key,meant", [
    ("dqn", "epsilon", "did you mean: exploration_final_eps, exploration_initial_eps?"),  # was: description
    ("dqn", "eps", "did you mean: exploration_final_eps, exploration_initial_eps?"),  # was: n_steps
    ("dqn", "lr", "did you mean: learning_rate?"), ("qlearning", "alpha", "did you mean: learning_rate?"),  # was: none
    ("qlearning", "epsilon_decay", "did you mean: epsilon_decay_rate, epsilon_decay_episodes?"),  # lecture note 004's
    ("ppo", "entropy", "did you mean: ent_coef?"), ("ppo", "lambda", "did you mean: gae_lambda?"),
    ("dqn", "target_update", "did you mean: target_update_interval?"), ("ppo", "n_env", "did you mean: n_envs?"),
    ("dqn", "learning_rat", "did you mean: learning_rate"), ("dqn", "timesteps", "did you mean: total_timesteps?"),
    ("dqn", "hidden_sizes", "net_arch: write policy_kwargs.net_arch=[64, 64]"), ("ppo", "net_arch", "write policy_kwargs.net_arch)"),
    ("dqn", "seed", "RNG seeds are not a hyperparameter: harness.train takes --seeds"),
])
def test_an_unknown_hyperparameter_is_answered_with_the_name_it_means(algo, key, meant):
    """Another library's or the lecture notes' word for a hyperparameter is answered with ours (`epsilon` was
    answered "did you mean: description"), a word of a name with the names it is part of, a typo with look-alikes."""
    from harness.experiment import names

    err = names.unknown_hyperparameter(key, algo, names.hyperparameter_names(algo) or (),
                                       names.policy_keyword_names(algo, "MlpPolicy") or (), "MlpPolicy")
    assert meant in str(err), str(err)
    assert "description" not in str(err).split("; valid")[0], str(err)


@pytest.mark.parametrize("command,args", [
    ("harness.train", ["nosuch"]), ("harness.train", ["rooms_qlearning", "--seeds", "x"]),
    ("harness.train", ["rooms_qlearning", "--workers", "0"]), ("harness.train", ["rooms_qlearning", "--timesteps", "0"]),
    ("harness.train", ["rooms_qlearning", "--set", "n_envs=0"]), ("harness.tune", ["cartpole_dqn", "--set", "eval_freq=-1"]),
    ("harness.train", ["cartpole_dqn", "--set", "learning_rat=1e-3"]), ("harness.tune", ["cartpole_ppo", "--set", "n_step=5"]),
    ("harness.train", ["cartpole_a2c", "--set", "policy_kwargs.ortho_ini=false"]),
    ("harness.train", ["cartpole_dqn", "--algo", "ppo", "--set", "train_freq=4"]),
    ("harness.train", ["rooms_qlearning", "--set", "gama=0.9"]),
    ("harness.tune", ["nosuch"]),
    ("harness.tune", ["cartpole_dqn", "--workers", "0"]), ("harness.tune", ["cartpole_dqn", "--stage-workers", "0"]),
    ("harness.tune", ["cartpole_dqn", "--trials", "0"]), ("harness.tune", ["cartpole_dqn", "--race-seeds", "1"]),
    ("harness.tune", ["cartpole_dqn", "--sampler-seed", "-1"]), ("harness.tune", ["cartpole_dqn", "--validation-seeds", "5"]),
    ("harness.train", ["rooms_qlearning", "--set", "gamma=1.5"]), ("harness.tune", ["cartpole_dqn", "--set", "batch_size=0"]),
    ("harness.train", ["cartpole_dqn", "--set", "policy_kwargs.net_arch=[64, 0]"]),
    ("harness.benchmark", ["nosuch"]), ("harness.benchmark", ["smoke", "--seeds", "x"]),
    ("harness.compare", ["cartpole_dqnn", "cartpole_ppo"]), ("harness.compare", ["cartpole_dqn"])])
def test_a_bad_name_or_flag_is_refused_before_torch_is_imported(command, args, tmp_path):
    """A student's typo is answered at once (0.1-0.9 s), not after torch's few seconds of start-up."""
    code = textwrap.dedent(f"""
        import sys
        from {command} import main
        try:
            code = main({args!r})
        except SystemExit as exc:
            code = exc.code
        print("exit", code, "torch imported:", "torch" in sys.modules)
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT,
                          env={**os.environ, "HARNESS_RESULTS": str(tmp_path)})
    assert "exit 2 torch imported: False" in done.stdout, done.stdout + done.stderr
    assert re.match(rf"(python -m {command}: )?error: ", done.stderr), done.stderr  # argparse names the command
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not any(tmp_path.iterdir())  # nothing written


@pytest.mark.parametrize("text,steps", [("20000", 20_000), ("20_000", 20_000), ("2e4", 20_000), ("2.5e3", 2_500)])
def test_timesteps_as_people_write_them(text, steps):
    """--timesteps takes what --set total_timesteps=2e4 and SB3's learn(2e4) take (it said "invalid int value")."""
    from harness.train import make_parser

    assert make_parser().parse_args(["cartpole_dqn", "--timesteps", text]).timesteps == steps


def test_a_key_set_twice_takes_the_last_value_and_says_so(results, monkeypatch, capsys):
    """A script's base list then its override (the kill tests' eval_freq), or a typo: the last value is used, and
    the command says so (it did not say a word)."""
    proc = run_here("harness.train", "rooms_qlearning", "--seeds", "0", "--set", "gamma=0.99", "--set", "gamma=0.9",
                    results=results, monkeypatch=monkeypatch, capsys=capsys)
    assert proc.returncode == 0, proc.stderr
    assert "note: --set gamma given 2 times (0.99, then 0.9): the last, 0.9, is used" in proc.stdout
    config = next(results.glob("runs/rooms_qlearning/*/seed_0/experiment.toml")).read_text()
    assert "gamma = 0.9\n" in config, config


def test_list_shows_every_experiment(monkeypatch, capsys):
    proc = run_here("harness.list", monkeypatch=monkeypatch, capsys=capsys)
    assert proc.returncode == 0, proc.stderr
    for name, env, algo in [("cartpole_dqn", "CartPole-v1", "dqn"), ("lunarlander_ppo", "LunarLander-v3", "ppo"),
                            ("cartpole_dqn_book", "CartPole-v1", "dqn")]:
        line = next(x for x in proc.stdout.splitlines() if x.split() and x.split()[0] == name)
        assert env in line and algo in line
    assert "1,000,000" in proc.stdout  # LunarLander PPO's budget
    random_row = next(x for x in proc.stdout.splitlines() if x.split() and x.split()[0] == "rooms_random")
    assert [c.strip() for c in random_row.split("│")][3] == "none"  # takes no training steps: its file's total_timesteps is a placeholder


def test_list_with_a_broken_study_file_says_which_file_line_and_why_under_the_table(tmp_path, monkeypatch, capsys):
    from harness import list as list_cli
    from harness.experiment import listing

    (tmp_path / "good.toml").write_text((ROOT / "studies" / "rooms_qlearning.toml").read_text())
    (tmp_path / "broken.toml").write_text('[experiment]\nenv_id = "CartPole-v1"\nalgo = dqn\n')
    monkeypatch.setattr(listing, "STUDIES_DIR", tmp_path)
    assert list_cli.main([]) == 2
    out, err = capsys.readouterr()
    assert "good" in out and "invalid (below)" in out
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("invalid: ") and "studies/broken.toml" in lines[0] and "line 3" in lines[0], lines[0]


@pytest.mark.slow
def test_parallel_seeds_then_rerun_skips_them(results, monkeypatch, capsys):
    args = ["cartpole_ppo", "--seeds", "0-1", "--workers", "2", "--timesteps", "512",
            "--set", "eval_freq=256", "--set", "eval_episodes=2", "--set", "final_eval_episodes=2"]
    proc = run_cli("harness.train", *args, results=results)
    assert proc.returncode == 0, proc.stderr
    seeds = sorted((results / "runs" / "cartpole_ppo").glob("*/seed_*"))
    assert [p.name for p in seeds] == ["seed_0", "seed_1"]
    assert all((p / "complete").is_file() for p in seeds)
    pids = {json.loads((p / "meta.json").read_text())["machine"]["pid"] for p in seeds}
    assert len(pids) == 2  # two processes
    assert json.loads((seeds[0] / "meta.json").read_text())["command"].startswith("python -m harness.train")

    again = run_here("harness.train", *args, results=results, monkeypatch=monkeypatch, capsys=capsys)
    assert again.returncode == 0 and again.stdout.count("already complete") == 2


@pytest.mark.slow
def test_ctrl_c_leaves_an_incomplete_run(results):
    env = {"HARNESS_RESULTS": str(results)}
    import os

    proc = subprocess.Popen([sys.executable, "-m", "harness.train", "cartpole_dqn", "--timesteps", "200000",
                             "--set", "eval_freq=500"], cwd=ROOT, env={**os.environ, **env},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # even from a background shell
    deadline = time.time() + 120
    curve = None
    while time.time() < deadline:
        found = list(results.glob("runs/cartpole_dqn/*/seed_0/evaluations.csv"))
        if found and len(found[0].read_text().splitlines()) >= 3:
            curve = found[0]
            break
        time.sleep(0.2)
    assert curve is not None, "training never reached its second evaluation"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    folder = curve.parent
    assert not (folder / "complete").exists()
    assert json.loads((folder / "meta.json").read_text())["status"] == "interrupted"


def test_one_console_command_lists_and_dispatches_every_command():
    from harness.__main__ import COMMANDS

    proc = run_cli("harness", "--help")
    assert proc.returncode == 0
    for name in ("train", "tune", "benchmark", "leaderboard", "compare", "solve", "enjoy", "list", "perf"):
        assert name in COMMANDS and any(line.split()[:1] == [name] for line in proc.stdout.splitlines())
    old = run_cli("harness", "bench", "--help")  # perf's old name still works, and says the new one
    assert old.returncode == 0 and "harness.bench is now harness.perf" in old.stderr and "usage: harness perf" in old.stdout
    helped = run_cli("harness", "train", "--help")  # the usage names the command as it was typed
    assert helped.returncode == 0 and helped.stdout.startswith("usage: harness train ")
    assert run_cli("harness.train", "--help").stdout.startswith("usage: python -m harness.train ")
    solved = run_cli("harness", "solve", "course/Rooms-v0")
    assert solved.returncode == 0 and "go to 4" in solved.stdout  # the same command as python -m harness.solve
    wrong = run_cli("harness", "trian")
    assert wrong.returncode == 2 and "unknown command 'trian' (did you mean: train" in wrong.stderr
    bare = run_cli("harness")  # as git does: no command is a usage error
    assert bare.returncode == 2 and "usage: harness COMMAND" in bare.stderr and not bare.stdout


@pytest.mark.parametrize("env", ["course/Rooms-v0", "course/GridWorld-v0"])
def test_solve_headers_sit_over_their_values(env):
    import gymnasium as gym

    import envs  # noqa: F401  (registers the course envs)
    from harness.api import solve
    from harness.course.solution import format_text

    text = format_text(gym.make(env), solve(env)).splitlines()
    header = next(i for i, line in enumerate(text) if line.startswith("state "))
    heads = [m.end() for m in re.finditer(r"V\*|Q\*\([^)]*\)", text[header])]
    values = [m.end() for m in re.finditer(r"-?\d+\.\d+", text[header + 1])]
    assert len(heads) >= 3 and heads == values, (text[header], text[header + 1])



@pytest.mark.parametrize("args", [["harness.list"], ["harness.solve", "FrozenLake-v1"], ["harness.benchmark", "--list"],
                                  ["harness.train", "--help"]])
def test_a_closed_pipe_ends_the_command_quietly(args, tmp_path):
    """`python -m harness.list | true`: the reader is gone before the first line; no traceback, exit 0."""
    env = {**os.environ, "HARNESS_RESULTS": str(tmp_path)}
    read_end, write_end = os.pipe()
    os.close(read_end)  # closed before the command writes anything: every write fails with EPIPE
    proc = subprocess.Popen([sys.executable, "-m", *args], cwd=ROOT, env=env, stdout=write_end,
                            stderr=subprocess.PIPE)
    os.close(write_end)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err.decode()
    assert err.decode() == ""


def test_list_to_a_pipe_is_100_columns_one_line_per_experiment():
    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"}
    proc = subprocess.run([sys.executable, "-m", "harness.list"], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=120)
    lines = proc.stdout.splitlines()
    assert max(len(line) for line in lines) <= 100
    names = {p.stem for p in (ROOT / "studies").glob("*.toml")}
    assert sum(1 for line in lines if line.split()[:1] and line.split()[0] in names) == len(names)


@pytest.mark.slow
def test_advice_points_the_right_way(results, monkeypatch, capsys):
    """The random agent takes no training: no "raise --timesteps" advice, and tune says what is missing; a
    misspelt experiment in compare is named as such, with the one meant; --tensorboard on complete runs says why
    it wrote nothing. In-process (each command's main): what it checks is what they print."""
    from harness.compare import main as compare
    from harness.train import main as train
    from harness.tune import main as tune_main

    def cli(main, *args):
        code, out, err = run_main(main, *args, results=results, monkeypatch=monkeypatch, capsys=capsys)
        return SimpleNamespace(returncode=code, stdout=out, stderr=err)

    random = cli(train, "rooms_random", "--seeds", "0-1")
    assert random.returncode == 0, random.stderr
    assert "timesteps" not in random.stdout + random.stderr and "no training steps" in random.stdout
    assert "score 64.40 (exact; sampled" in random.stdout  # its one number, the exact expected return
    header = next(line for line in random.stdout.splitlines() if line.startswith("rooms_random: random on"))
    assert header.endswith("seeds 0-1, 2 worker(s)"), header  # piped: a line stays whole, however long
    tune = cli(tune_main, "rooms_random")
    assert tune.returncode == 2 and "has no [search] table" in tune.stderr and "timesteps" not in tune.stderr
    typo = cli(compare, "rooms_random", "rooms_randm")
    assert typo.returncode == 2 and "no experiment 'rooms_randm' (did you mean: rooms_random" in typo.stderr
    assert "harness.train rooms_randm" not in typo.stderr
    learned = cli(train, "rooms_qlearning", "--seeds", "0-1")
    assert learned.returncode == 0, learned.stderr
    both = cli(compare, "rooms_qlearning", "rooms_random")
    assert both.returncode == 0, both.stderr
    out = both.stdout.splitlines()
    table = out[1:next(i for i, line in enumerate(out) if line.startswith("(* = exact")) + 1]  # compact by default:
    # it fits 80 columns and gives every seed's score
    assert all(len(line) <= 80 for line in table), table
    assert "  IQM 64.4* [64.4, 64.4], normalised 0.00; per seed: 64.4, 64.4" in table
    wide = cli(compare, "rooms_qlearning", "rooms_random", "--wide")
    assert "steps_to_reference" in wide.stdout and "steps_to_reference" not in both.stdout
    again = cli(train, "rooms_random", "--seeds", "0-1", "--tensorboard")
    assert again.returncode == 0 and "--tensorboard wrote no logs for seed(s) 0, 1: they were already complete" \
        in again.stdout, again.stdout


def test_a_results_root_that_is_a_file_is_refused_in_one_line(tmp_path, monkeypatch, capsys):
    from harness.train import main

    afile = tmp_path / "notes.md"
    afile.write_text("x")
    code, out, err = run_main(main, "rooms_qlearning", "--results", str(afile), monkeypatch=monkeypatch,
                              capsys=capsys)
    assert code == 2 and "is a file, not a folder" in err and len(err.strip().splitlines()) == 1
    assert afile.read_text() == "x"


def test_the_api_takes_the_command_lines_seeds_and_says_what_is_wrong(results):
    from harness import api
    from harness.common.errors import UserError
    from harness.experiment.seeds import seed_list

    assert seed_list("0-2") == [0, 1, 2] and seed_list("12") == [12] and seed_list(range(3)) == [0, 1, 2]
    assert seed_list(4) == [4]
    for bad, message in [([-1], "seeds are integers from 0"), ([], "seeds is empty"), (["a"], "give integers"),
                         ("0-x", "bad seeds")]:
        with pytest.raises(UserError, match=message):
            seed_list(bad)
    with pytest.raises(UserError, match="seeds are integers from 0"):
        api.train("rooms_qlearning", seeds=[-1], results=results)
    assert not (results / "runs").exists()  # refused before a folder was made
    api.train("rooms_qlearning", seeds="0", results=results, timesteps=300)
    with pytest.raises(UserError, match="no run folder of 'rooms_qlearnin'.*did you mean: rooms_qlearning"):
        api.runs(results, name="rooms_qlearnin")



def test_enjoy_and_leaderboard_name_what_is_unknown(results, monkeypatch, capsys):
    from harness import api
    from harness.enjoy import main as enjoy
    from harness.leaderboard import main as leaderboard

    api.train("rooms_qlearning", seeds="0", results=results, timesteps=300)
    code, _, err = run_main(enjoy, "rooms_qlerning", results=results, monkeypatch=monkeypatch, capsys=capsys)
    assert code == 2 and "unknown experiment 'rooms_qlerning' (did you mean: rooms_qlearning" in err
    code, _, err = run_main(enjoy, "rooms_qlearning", "--config", "zzz", results=results, monkeypatch=monkeypatch,
                            capsys=capsys)
    assert code == 2 and "no run of rooms_qlearning seed 0 has a config-id starting 'zzz'; its configs: " in err
    code, _, err = run_main(leaderboard, "--env", "Nope", results=results, monkeypatch=monkeypatch, capsys=capsys)
    assert code == 2 and "unknown env 'Nope'" in err and "course/Rooms-v0" in err


def _wait_for(what, proc, lines, results, timeout=120.0):
    """Until `what` has happened in the command: "importing" (1.5 s after it started: it is still importing torch),
    "started" (it printed its first line: it has imported and is starting its workers), "training" (a run's
    Monitor file exists, or a study has said how its first trial ended: runs or trials are training)."""
    if what == "importing":
        time.sleep(1.5)
        return
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if what == "started" and lines:
            return
        if what == "training" and (any(line.lstrip().startswith("trial ") for line in lines)
                                   or next(results.rglob("monitor/*.monitor.csv"), None) is not None):
            return
        time.sleep(0.05)
    pytest.fail(f"the command never reached {what!r}: exit {proc.poll()}, output {lines[-5:]}")


@pytest.mark.slow
@pytest.mark.parametrize("command", [["harness.tune", "rooms_qlearning", "--trials", "6"],
                                     ["harness.train", "rooms_a2c", "--seeds", "1-2"]], ids=["tune", "train"])
@pytest.mark.parametrize("moment", ["importing", "started", "training"])
def test_ctrl_c_at_any_moment_is_one_line_and_nothing_outlives_the_command(tmp_path, command, moment):
    """Ctrl-C as a terminal sends it (SIGINT to the whole process group) while the command imports torch, as it
    has started and asks the forkserver for its first children, and while trials or runs train: one line,
    "interrupted", never a traceback of whatever was importing, and no process of the command left behind (a
    child asked for before the Ctrl-C but forked after it once trained to the end, for nobody). Each moment is
    waited for as an event in the command's output or its results, not as a delay, so it holds at any load."""
    import threading

    proc = subprocess.Popen([sys.executable, "-m", *command], cwd=ROOT,
                            env={**os.environ, "HARNESS_RESULTS": str(tmp_path), "PYTHONUNBUFFERED": "1"},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: (signal.signal(signal.SIGINT, signal.SIG_DFL), os.setpgrp()))
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")), daemon=True)
    reader.start()
    _wait_for(moment, proc, lines, tmp_path)
    os.killpg(proc.pid, signal.SIGINT)
    err = proc.stderr.read()  # returns once every process holding its stderr is gone
    proc.wait(timeout=120)
    reader.join(timeout=30)
    assert proc.returncode in (130, -signal.SIGINT), err
    assert err.strip() in ("interrupted", ""), err[-2000:]
    assert "Traceback" not in err
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.2)
    else:
        left = subprocess.run(["ps", "-o", "pid,etime,cmd", "-g", str(proc.pid)], capture_output=True, text=True)
        pytest.fail(f"processes of the interrupted command still run 10 s after it ended:\n{left.stdout}")
    complete = list(tmp_path.glob("runs/*/*/seed_*/complete"))
    assert not complete or command[0] == "harness.tune", f"runs completed after the Ctrl-C: {complete}"


def test_a_ctrl_c_swallowed_by_a_callback_is_raised_again_in_the_main_thread(monkeypatch):
    """A KeyboardInterrupt in a weakref callback (importlib's module-lock cleanup, while a command imports torch) is
    one Python prints as "Exception ignored" and drops; `cli` raises it again, so the command still stops."""
    import weakref

    from harness.common import cli as cli_module

    monkeypatch.setattr(sys, "unraisablehook", cli_module._redeliver_lost_interrupts)

    class Thing:
        pass

    def callback(_):
        raise KeyboardInterrupt

    import signal

    # twice: with Ctrl-C's SIGINT handled, and as a command a shell started in the background has it (SIGINT
    # ignored; its stop comes by SIGTERM, which `cli` turns into KeyboardInterrupt)
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        for sigint in (signal.default_int_handler, signal.SIG_IGN):
            signal.signal(signal.SIGINT, sigint)
            signal.signal(signal.SIGTERM, cli_module._raise_interrupt)
            thing = Thing()
            ref = weakref.ref(thing, callback)  # noqa: F841 - kept alive so its callback runs
            with pytest.raises(KeyboardInterrupt):
                del thing
                time.sleep(5)
    finally:
        for s, handler in saved.items():
            signal.signal(s, handler)


def test_a_ctrl_c_while_torch_imports_is_held_until_the_import_has_finished():
    """A KeyboardInterrupt inside torch's C++ initialisation aborts the process (SIGABRT, "terminate called after
    throwing an instance of 'pybind11::error_already_set'"); `cli` holds SIGINT and SIGTERM while torch imports
    and raises the interrupt after."""
    import signal

    from harness.common.interrupts import TorchImportShield, interrupts_held

    saved = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # as a terminal's command has it
    reached = False
    try:
        with pytest.raises(KeyboardInterrupt, match="held while torch imported"):
            with interrupts_held():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.2)  # the handler runs here: noted, not raised
                reached = True
    finally:
        signal.signal(signal.SIGINT, saved)
    assert reached and signal.getsignal(signal.SIGINT) is saved  # the block ran to its end; the handler is back
    spec = TorchImportShield().find_spec("torch")
    assert spec is not None and "TorchImportShield" in spec.loader.exec_module.__qualname__
    assert TorchImportShield().find_spec("numpy") is None  # only torch


def test_a_command_holds_ctrl_c_from_its_first_import_of_torch():
    """`python -m harness.tune` imports torch as its module loads (through SB3), before its `cli` wrapper runs:
    the shield is put in place as the harness package loads, so no command's torch import runs unshielded (a
    fresh clone's CI aborted with exit -6 when the Ctrl-C test's "importing" moment fell there)."""
    probe = textwrap.dedent("""
        import importlib, pkgutil, sys
        asked = []

        class Probe:  # behind the shield, it is never asked for torch
            def find_spec(self, fullname, path=None, target=None):
                if fullname == "torch":
                    asked.append(fullname)
                return None

        sys.meta_path.insert(0, Probe())
        sys.argv = ["-m"]  # as `python -m harness.X` has it while the package loads
        import harness
        for info in pkgutil.iter_modules(harness.__path__):
            if not info.ispkg and not info.name.startswith("_"):
                importlib.import_module(f"harness.{info.name}")
        loaded = "torch" in sys.modules
        import torch  # wherever it comes first
        print(loaded, asked)
    """)
    out = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    loaded, asked = out.split()
    assert asked == "[]", f"torch was imported without the shield: {out}"
