"""Tuning on a real PostgreSQL server: several workers on one study, a worker killed mid-trial, clear failures,
and a password that never shows."""
import os
import time
from types import SimpleNamespace

import optuna
import pytest
from conftest import files_under, run_here, run_main
from optuna.trial import TrialState

pytestmark = [pytest.mark.slow,  # starts a server or a browser
              pytest.mark.xdist_group("postgres")]  # one PostgreSQL server for them all, in one process

TINY = ["--no-full-budget", "--no-ablation", "--timesteps", "600", "--set", "eval_freq=200", "--set", "eval_episodes=2", "--set", "final_eval_episodes=2",
        "--set", "learning_starts=100", "--set", "gradient_steps=16", "--seeds-per-trial", "1", "--top-k", "0", "--race", "0", "--pruner", "none"]
# trials only, one seed each, 16 gradient steps per update (not 128) (trained in the tuning worker's process): what these tests check is the shared study
# and its workers, not the stages after it (cartpole_dqn's [tune] races) or a trial's seeds (test_tune checks those)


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


def test_three_workers_share_one_study_and_its_budget(postgres, results, monkeypatch, capsys):
    url = postgres.url()
    proc = run_here("harness.tune", "cartpole_dqn", "--storage", url, "--study-name", "three", "--workers", "3",
                    "--trials", "6", *TINY, results=results, monkeypatch=monkeypatch, capsys=capsys)  # the workers: processes
    assert proc.returncode == 0, proc.stdout + proc.stderr
    study = load(url, "three")  # what optuna-dashboard's storage loader sees
    numbers = [t.number for t in finished(study)]
    assert len(numbers) == 6 and len(set(numbers)) == 6
    assert len({t.user_attrs["pid"] for t in finished(study)}) == 3  # three worker processes took part
    assert study.user_attrs["search_space"] and study.user_attrs["objective"]
    assert_no_password(postgres, proc, results)


@pytest.mark.parametrize("case,message", [
    ("unreachable", "server unreachable"),
    ("password", "authentication failed"),
    ("database", "the database does not exist"),
    ("driver", "missing database driver"),
])
def test_clear_failures_never_show_the_password(postgres, results, case, message, monkeypatch, capsys):
    from harness.perf.pgtemp import PASSWORD, free_port
    from harness.tune import main

    url = {"unreachable": postgres.url().replace(str(postgres.port), str(free_port())),
           "password": postgres.url(password=PASSWORD + "x"),
           "database": postgres.url(database="nosuchdb"),
           "driver": postgres.url(driver="pg8000")}[case]
    start = time.time()
    code, out, err = run_main(main, "cartpole_dqn", "--storage", url, *TINY, results=results,
                              monkeypatch=monkeypatch, capsys=capsys)  # in-process: no start-up to wait for
    assert time.time() - start < 60  # it gives up (the connection in 10 s) rather than hang; imports included
    assert code == 2, out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], err
    assert "***" in lines[0] and "127.0.0.1" in lines[0]  # the URL is named, redacted
    assert_no_password(postgres, SimpleNamespace(stdout=out, stderr=err), results)


def test_password_from_pgpass_or_environment(postgres, results, tmp_path, monkeypatch, capsys):
    from harness.perf.pgtemp import PASSWORD

    monkeypatch.setenv("PGPASSWORD", PASSWORD)  # libpq's own variable; the URL has no password
    proc = run_here("harness.tune", "cartpole_dqn", "--storage", postgres.url(password=None), "--study-name", "envpw",
                    "--trials", "1", "--workers", "1", *TINY, results=results, monkeypatch=monkeypatch, capsys=capsys)
    assert proc.returncode == 0, proc.stderr
    assert len(finished(load(postgres.url(), "envpw"))) == 1
    assert_no_password(postgres, proc, results)


def test_one_of_two_workers_killed_the_survivor_finishes_the_budget(postgres, results):
    """The survivor waits for the dead worker's trial to go stale, fails it, retries it and reaches --trials; no
    second command. The heartbeat is 2 s beats and a 6 s grace here, to keep the suite short;
    HARNESS_TEST_HEARTBEAT=default runs it with the defaults (10 s, 120 s grace), as the README's figures were."""
    from conftest import SLEEPY, assert_survivor_finished_the_budget, kill_one_of_two_tuning_workers

    setting = os.environ.get("HARNESS_TEST_HEARTBEAT", "2,6")
    env = {} if setting == "default" else {"HARNESS_HEARTBEAT": setting}
    grace = 120 if setting == "default" else int(setting.split(",")[1])
    outcome = kill_one_of_two_tuning_workers(postgres.url(), results, "survive", 4,
                                             [*TINY, *SLEEPY], env=env)
    assert_survivor_finished_the_budget(outcome, 4)
    assert outcome["seconds_after_kill"] > grace  # the dead trial was failed after the grace period, not guessed
    if setting == "default":  # the survivor's own trials end long before 120 s: it waits, and says for what
        assert f"waiting for trial {outcome['killed']}" in outcome["stdout"]
        assert "if its heartbeat stops for 120 s" in outcome["stdout"]
    print(f"kill test (PostgreSQL, heartbeat {setting}):",
          {t.number: (t.state.name, t.value) for t in outcome["study"].get_trials()})
