"""Tuning on a real PostgreSQL server: several workers on one study, a worker killed mid-trial, clear failures,
and a password that never shows."""
import os
import signal
import subprocess
import sys
import time

import optuna
import pytest
from conftest import ROOT, files_under, run_cli
from optuna.trial import TrialState

pytestmark = pytest.mark.slow  # starts a server or a browser

TINY = ["--no-full-budget", "--no-ablation", "--timesteps", "600", "--set", "eval_freq=200", "--set", "eval_episodes=2", "--set", "final_eval_episodes=2",
        "--set", "learning_starts=100", "--seeds-per-trial", "2", "--top-k", "0", "--pruner", "none"]


def load(url, name):
    return optuna.load_study(study_name=name, storage=url)


def finished(study):
    return [t for t in study.get_trials() if t.state in (TrialState.COMPLETE, TrialState.PRUNED)]


def assert_no_password(pg, proc, results):
    from harness.perf.pgtemp import PASSWORD

    assert PASSWORD not in proc.stdout + proc.stderr
    for path in files_under(results):
        if path.suffix in (".zip", ".npz"):
            continue
        assert PASSWORD not in path.read_text(errors="replace"), path


def test_three_workers_share_one_study_and_its_budget(postgres, results):
    url = postgres.url()
    proc = run_cli("harness.tune", "cartpole_dqn", "--storage", url, "--study-name", "three", "--workers", "3",
                   "--trials", "9", *TINY, results=results, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    study = load(url, "three")  # what optuna-dashboard's storage loader sees
    numbers = [t.number for t in finished(study)]
    assert len(numbers) == 9 and len(set(numbers)) == 9
    assert len({t.user_attrs["pid"] for t in finished(study)}) == 3  # three worker processes took part
    assert study.user_attrs["search_space"] and study.user_attrs["objective"]
    assert_no_password(postgres, proc, results)


def test_a_killed_worker_is_failed_by_heartbeat_and_its_trial_retried(postgres, results):
    url = postgres.url()
    env = {**os.environ, "HARNESS_RESULTS": str(results), "HARNESS_HEARTBEAT": "1,4"}
    args = [sys.executable, "-m", "harness.tune", "cartpole_dqn", "--storage", url, "--study-name", "kill",
            "--workers", "1", "--trials", "4", *TINY, "--timesteps", "3000", "--set", "eval_freq=500"]
    victim = subprocess.Popen(args, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              start_new_session=True)
    # wait until one trial has finished and a second is running, then kill its worker like a power cut
    deadline, target = time.time() + 300, None
    while time.time() < deadline and target is None:
        time.sleep(0.5)
        try:
            study = load(url, "kill")
        except KeyError:
            continue
        trials = study.get_trials()  # one snapshot: a trial that ends between two reads must not be the target
        running = [t for t in trials if t.state == TrialState.RUNNING and "pid" in t.user_attrs]
        if any(t.state in (TrialState.COMPLETE, TrialState.PRUNED) for t in trials) and running:
            target = running[0]
    assert target is not None, "never saw a finished trial and a running one"
    before = {t.number: t.value for t in finished(load(url, "kill"))}
    os.kill(target.user_attrs["pid"], signal.SIGKILL)
    victim.communicate(timeout=300)

    time.sleep(5)  # longer than the grace period: the dead worker's heartbeat is now stale
    survivor = subprocess.run(args, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert survivor.returncode == 0, survivor.stdout + survivor.stderr
    study = load(url, "kill")
    killed = study.get_trials()[target.number]
    assert killed.state == TrialState.FAIL
    retried = [t for t in study.get_trials()
               if optuna.storages.RetryHeartbeatStaleTrialCallback.retried_trial_number(t) == target.number]
    assert retried and retried[0].params == killed.params
    assert len(finished(study)) == 4
    assert {t.number: t.value for t in finished(study) if t.number in before} == before
    print("kill test:", {t.number: (t.state.name, t.value) for t in study.get_trials()})


@pytest.mark.parametrize("case,message", [
    ("unreachable", "server unreachable"),
    ("password", "authentication failed"),
    ("database", "the database does not exist"),
    ("driver", "missing database driver"),
])
def test_clear_failures_never_show_the_password(postgres, results, case, message):
    from harness.perf.pgtemp import PASSWORD, free_port

    url = {"unreachable": postgres.url().replace(str(postgres.port), str(free_port())),
           "password": postgres.url(password=PASSWORD + "x"),
           "database": postgres.url(database="nosuchdb"),
           "driver": postgres.url(driver="pg8000")}[case]
    start = time.time()
    proc = run_cli("harness.tune", "cartpole_dqn", "--storage", url, *TINY, results=results, timeout=60)
    assert time.time() - start < 15 + 10  # the CLI's own start-up included; the connection gives up in 10 s
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert "***" in lines[0] and "127.0.0.1" in lines[0]  # the URL is named, redacted
    assert_no_password(postgres, proc, results)


def test_password_from_pgpass_or_environment(postgres, results, tmp_path):
    from harness.perf.pgtemp import PASSWORD

    env = {**os.environ, "HARNESS_RESULTS": str(results), "PGPASSWORD": PASSWORD}
    proc = subprocess.run([sys.executable, "-m", "harness.tune", "cartpole_dqn", "--storage",
                           postgres.url(password=None), "--study-name", "envpw", "--trials", "1", "--workers", "1",
                           *TINY], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert len(finished(load(postgres.url(), "envpw"))) == 1
    assert_no_password(postgres, proc, results)


def test_one_of_two_workers_killed_the_survivor_finishes_the_budget(postgres, results):
    """Default heartbeat settings (10 s beats, 120 s grace): the survivor waits for the dead worker's trial to go
    stale, fails it, retries it and reaches --trials; no second command."""
    from conftest import assert_survivor_finished_the_budget, kill_one_of_two_tuning_workers

    assert "HARNESS_HEARTBEAT" not in os.environ
    outcome = kill_one_of_two_tuning_workers(postgres.url(), results, "survive", 6,
                                             [*TINY, "--timesteps", "2000", "--set", "eval_freq=500"])
    assert_survivor_finished_the_budget(outcome, 6)
    assert "if its heartbeat stops for 120 s" in outcome["stdout"]
    assert outcome["seconds_after_kill"] > 120  # it did wait for the grace period, not guess
    print("kill test (PostgreSQL, default heartbeat):",
          {t.number: (t.state.name, t.value) for t in outcome["study"].get_trials()})
