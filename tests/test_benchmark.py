"""Benchmark suites: definitions, validation, a small suite end to end (failures, resume), the ETA."""
import json

import pytest
from conftest import ROOT, run_here, run_main

from harness.common.errors import UserError
from harness.experiment import build_experiment, suites
from harness.training.pool import Outcome, Running
from harness.training.progress import PastRun, Tracker, estimate
from harness.training.run import RunResult


def write(tmp_path, name, text):
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def test_every_shipped_suite_resolves_and_full_is_course_plus_classic():
    for name in suites.suite_names():
        assert suites.experiments(suites.load_suite(name)), name
    full = [e.experiment for e in suites.load_suite("full").entries]
    parts = [e.experiment for n in ("course", "classic") for e in suites.load_suite(n).entries]
    assert full == parts
    classic = {(exp.env_id, exp.algo) for exp in suites.experiments(suites.load_suite("classic"))}
    assert classic == {(env, algo) for env in ("CartPole-v1", "LunarLander-v3")
                       for algo in ("dqn", "a2c", "ppo", "random")}
    smoke_envs = {exp.env_id for exp in suites.experiments(suites.load_suite("smoke"))}
    course_envs = {exp.env_id for exp in suites.experiments(suites.load_suite("course"))}
    assert course_envs | {"CartPole-v1", "LunarLander-v3"} == smoke_envs  # every env once


def test_a_suite_entry_takes_the_same_overrides_as_train(tmp_path):
    path = write(tmp_path, "mine", '[[runs]]\nexperiment = "cartpole_ppo"\ntimesteps = 512\nset = ["n_steps=64"]\n')
    (exp,) = suites.experiments(suites.load_suite(str(path)))
    same = build_experiment("cartpole_ppo", timesteps=512, sets=["n_steps=64"])
    assert exp.config_id() == same.config_id() and exp.hyperparams["n_steps"] == 64


def test_a_suite_entry_may_have_its_own_seeds_and_seeds_on_the_command_line_replace_them_all(tmp_path):
    path = write(tmp_path, "mine", 'experiments = ["cartpole_ppo"]\nseeds = "0-1"\n'
                                   '[[runs]]\nexperiment = "cartpole_dqn"\nseeds = "0-3"\n'
                                   '[[runs]]\nexperiment = "cartpole_dqn"\nseeds = "7"\n')
    suite = suites.load_suite(str(path))
    own = {exp.name: seeds for exp, seeds in suites.experiments_with_seeds(suite)}
    assert own == {"cartpole_ppo": [0, 1], "cartpole_dqn": [0, 1, 2, 3, 7]}  # listed twice: the union, run once
    given = {exp.name: seeds for exp, seeds in suites.experiments_with_seeds(suite, [5])}
    assert given == {"cartpole_ppo": [5], "cartpole_dqn": [5]}
    classic = {exp.name: seeds for exp, seeds in suites.experiments_with_seeds(suites.load_suite("classic"))}
    assert classic["lunarlander_dqn"] == list(range(10)) and classic["lunarlander_ppo"] == list(range(5))
    # `params`: the committed study's best.toml, its own configuration and budget, on seeds it did not choose on
    tuned = [(exp, seeds) for exp, seeds in suites.experiments_with_seeds(suites.load_suite("classic"))
             if exp.name == "cartpole_dqn" and exp.total_timesteps == 20_000]
    assert len(tuned) == 1 and tuned[0][1] == [10, 11, 12, 13, 14]


@pytest.mark.parametrize("text, message", [
    ('experiments = ["cartpole_ppo"]\nworkers = 3\n', "unknown key(s) workers"),
    ('experiments = "cartpole_ppo"\n', "experiments must be a list of strings"),
    ('include = ["loop"]\n', "includes itself"),
    ('include = ["nowhere"]\n', "unknown suite 'nowhere'"),
    ('description = "empty"\n', "lists no experiments"),
    ('[[runs]]\ntimesteps = 5\n', "needs `experiment`"),
    ('[[runs]]\nexperiment = "cartpole_ppo"\ntimesteps = -5\n', "timesteps must be an integer >= 1"),
    ('experiments = ["cartpole_ppo"]\nresults = "../elsewhere"\n', "relative folder name"),
    ('experiments = ["cartpole_ppo"]\nseeds = "4-0"\n', "reversed"),
    ('[[runs]]\nexperiment = "cartpole_ppo"\nseeds = "x"\n', "].seeds: bad seeds"),
    ('[[runs]]\nexperiment = "cartpole_ppo"\nparams = 3\n', "].params must be the path of a best.toml, got 3"),
])
def test_bad_suite_files_are_refused_with_the_reason(tmp_path, text, message):
    with pytest.raises(UserError, match=message.replace("(", r"\(").replace(")", r"\)")):
        suites.load_suite(str(write(tmp_path, "loop", text)))


def test_a_bad_experiment_in_a_suite_names_the_suite_and_the_experiment(tmp_path):
    path = write(tmp_path, "typo", 'experiments = ["cartpole_pop"]\n')
    with pytest.raises(UserError, match="suite typo, experiment cartpole_pop: unknown experiment"):
        suites.experiments(suites.load_suite(str(path)))


def test_cli_refuses_unknown_suite_with_exit_2(results, monkeypatch, capsys):
    from harness.benchmark import main

    code, _, err = run_main(main, "nope", results=results, monkeypatch=monkeypatch, capsys=capsys)
    assert code == 2 and "unknown suite 'nope'" in err and "smoke" in err
    assert not any(results.iterdir())


@pytest.mark.slow
def test_a_suite_runs_records_failures_goes_on_resumes_and_builds_the_leaderboard(tmp_path, results, monkeypatch,
                                                                                 capsys):
    suite = write(tmp_path, "tiny", """
description = "two quick learners, one agent that raises and one whose process dies"
[[runs]]
experiment = "knapsack_qlearning"
timesteps = 300
[[runs]]
experiment = "knapsack_random"
[[runs]]
experiment = "knapsack_qlearning"
timesteps = 50
set = ["algo=tests.crashing_agents:Raises"]
[[runs]]
experiment = "knapsack_qlearning"
timesteps = 50
set = ["algo=tests.crashing_agents:Dies"]
""")
    res = run_here("harness.benchmark", str(suite), "--seeds", "0-1", "--workers", "2", results=results,
                   monkeypatch=monkeypatch, capsys=capsys)  # the runs are processes of their own (one dies)
    assert res.returncode == 1, res.stderr  # some runs failed
    record = json.loads((results / "benchmarks" / "tiny.json").read_text())
    status = {(j["experiment"], j["seed"]): j for j in record["jobs"]}
    assert len(status) == 8 and record["failed"] == 4 and record["trained"] == 4
    raised = status[("knapsack_qlearning__Raises", 0)]
    assert raised["status"] == "failed" and "RuntimeError: this agent always fails" in raised["error"]
    died = status[("knapsack_qlearning__Dies", 1)]
    assert died["status"] == "failed" and "exit code 9" in died["error"]
    assert status[("knapsack_qlearning", 1)]["status"] == "trained"
    assert record["machine"]["cores"] >= 1 and record["git"]["commit"]
    assert "FAILED" in res.stdout and "this agent always fails" in res.stdout
    board = (results / "leaderboard.md").read_text()
    assert "knapsack_qlearning" in board and "knapsack_random" in board
    assert "knapsack_qlearning__Raises" not in board  # a failed run is never counted as a result
    (raised_folder,) = results.glob("runs/knapsack_qlearning__Raises/*/seed_0")
    assert "RuntimeError" in (raised_folder / "traceback.txt").read_text()
    assert not (raised_folder / "complete").exists()

    again = run_here("harness.benchmark", str(suite), "--seeds", "0-1", "--workers", "2", results=results,
                     monkeypatch=monkeypatch, capsys=capsys)  # the resume, in this process
    record = json.loads((results / "benchmarks" / "tiny.json").read_text())
    assert record["already_complete"] == 4 and record["trained"] == 0 and record["failed"] == 4, again.stdout


def _job(name="a", seed=0, timesteps=1000):
    exp = build_experiment("knapsack_qlearning", timesteps=timesteps)
    exp.name = name
    return exp, seed


def test_eta_uses_past_runs_of_the_same_configuration_then_the_same_env_and_algorithm():
    exp, _ = _job("knapsack_qlearning", timesteps=1000)
    same = PastRun(exp.name, exp.config_id(), exp.env_id, exp.algo, 1000, 40.0)
    alike = PastRun("other", "x", exp.env_id, exp.algo, 500, 10.0)
    assert estimate(exp, [same, alike]) == 40.0
    assert estimate(exp, [alike]) == 20.0  # 10 s for 500 steps, scaled to 1000
    elsewhere = PastRun("other", "y", "CartPole-v1", exp.algo, 2000, 10.0)
    assert estimate(exp, [elsewhere]) == 5.0
    assert estimate(exp, []) is None


def test_eta_spreads_what_is_left_over_the_workers():
    jobs = [_job("a", s) for s in range(4)]
    exp = jobs[0][0]
    past = [PastRun("a", exp.config_id(), exp.env_id, exp.algo, 1000, 30.0)]
    t = Tracker(jobs, workers=2, past=past, started=0.0)
    assert t.eta(now=0.0) == 60.0  # 4 x 30 s over 2 workers
    t.start(Running(*jobs[0], started=0.0))
    t.start(Running(*jobs[1], started=0.0))
    assert t.eta(now=10.0) == (20 + 20 + 30 + 30) / 2
    result = RunResult(path=None, seed=0, skipped=False, final_mean=1.0, final_std=0.0, wall_seconds=31.0, fps=1.0)
    t.finish(Outcome(*jobs[0], result=result))
    t.finish(Outcome(*jobs[1], error="boom"))
    assert (t.done, t.failed, len(t.running)) == (1, 1, 0)
    assert "2/4 finished" in t.line(now=10.0) and "1 failed" in t.line(now=10.0)
    assert Tracker([_job("b")], workers=1, past=[]).eta() is None


def test_jobs_handed_out_beyond_the_workers_are_queued_not_half_done():
    """A pool gives each worker its next batch early: four jobs out on two workers are two running, two waiting
    (the ETA took all four as 10 s along, and the line said "4 running")."""
    jobs = [_job("a", s) for s in range(4)]
    exp = jobs[0][0]
    t = Tracker(jobs, workers=2, past=[PastRun("a", exp.config_id(), exp.env_id, exp.algo, 1000, 30.0)])
    for k, job in enumerate(jobs):
        t.start(Running(*job, started=float(k)))  # handed out in order
    assert t.eta(now=10.0) == ((30 - 10) + (30 - 9) + 30 + 30) / 2
    assert "2 running, 2 queued" in t.line(now=10.0)
    assert [line.split(" (")[0] for line in t.running_lines(now=10.0)] == ["  running a seed 0", "  running a seed 1"]


def test_a_run_folder_being_trained_by_another_process_is_refused_not_shared(results):
    from harness.training import runfolder
    from harness.training.run import run

    exp = build_experiment("knapsack_qlearning", timesteps=50)
    path = runfolder.run_dir(results, exp, 0)
    with runfolder.lock(path):
        with pytest.raises(UserError, match=r"being trained by pid \d+ on .* right now"):
            run(exp, 0, results)
    assert run(exp, 0, results).skipped is False  # the lock went with its holder


@pytest.mark.slow
@pytest.mark.parametrize("how", ["ctrl-c", "kill"])
def test_ctrl_c_or_kill_stops_the_suite_marks_the_runs_interrupted_and_keeps_its_record(tmp_path, results, how):
    import os
    import signal
    import subprocess
    import sys
    import time

    suite = write(tmp_path, "long", '[[runs]]\nexperiment = "knapsack_qlearning"\ntimesteps = 50_000_000\n')
    env = {**os.environ, "HARNESS_RESULTS": str(results)}
    # a shell that runs this suite in the background leaves SIGINT ignored for its children: give Ctrl-C back
    proc = subprocess.Popen([sys.executable, "-m", "harness.benchmark", str(suite), "--seeds", "0-1"], cwd=ROOT,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120

    def training() -> int:  # runs that have evaluated at least once: well into their 50M steps
        return sum(len(p.read_text().splitlines()) >= 2 for p in results.glob("runs/*/*/seed_*/evaluations.csv"))

    while training() < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.1)
    assert training() == 2, "the two runs never started training"
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does: the whole process group
    else:
        proc.terminate()  # `kill PID`: SIGTERM to the benchmark process alone
    try:
        out, err = proc.communicate(timeout=120)
    finally:  # never leave a 50M-step suite running for the rest of the tests
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    metas = [json.loads(p.read_text()) for p in results.glob("runs/*/*/seed_*/meta.json")]
    assert len(metas) == 2 and {m["status"] for m in metas} == {"interrupted"}
    record = json.loads((results / "benchmarks" / "long.json").read_text())
    assert record["status"] == "interrupted" and record["not_finished"] == 2
