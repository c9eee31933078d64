"""Suites on a real Dask cluster on loopback: a scheduler and workers as separate processes bound to 127.0.0.1.
No test here contacts any other address."""
import json
import os
import signal
import socket
import subprocess
import sys
import time

import pandas as pd
import pytest
from conftest import ROOT, run_cli, run_here, run_main

from harness.training import runfolder

if not os.environ.get("CI"):  # in CI a missing Dask is a failure, not a skip
    pytest.importorskip("distributed")

# a CartPole DQN run of a few seconds (a worker is killed during one): 16 gradient steps per update, not 128, and
# 2 evaluation episodes, not 10, cost about a fifth of the study file's settings at 3,000 steps
SUITE = """description = "a few runs of every kind, for the cluster tests"
seeds = "0-1"

[[runs]]
experiment = "cartpole_dqn"
timesteps = 3_000
set = ["eval_freq=1000", "learning_starts=500", "final_eval_episodes=5", "eval_episodes=2", "gradient_steps=16"]

[[runs]]
experiment = "gridworld_qlearning"
timesteps = 2_000
set = ["eval_freq=1000"]

[[runs]]
experiment = "sixstate_value_iteration"
"""

# the lost-scheduler test needs runs still queued when the scheduler dies, not learning: many tabular runs of a
# fraction of a second each (a CartPole run per job cost that test about 40 CPU-s more)
QUICK_SUITE = """description = "many quick tabular runs, for the lost-scheduler test"
seeds = "0-29"

[[runs]]
experiment = "gridworld_qlearning"
timesteps = 2_000
set = ["eval_freq=1000"]
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def benchmark(*args, results, **kw):
    return run_cli("harness.benchmark", *args, "--no-leaderboard", results=results, **kw)


@pytest.fixture
def suite_file(tmp_path):
    path = tmp_path / "clustertest.toml"
    path.write_text(SUITE)
    return path


def test_an_unreachable_scheduler_is_one_line_and_exit_2_without_hanging(results, monkeypatch, capsys):
    from harness.benchmark import main
    from harness.cluster import connect

    monkeypatch.setattr(connect, "CONNECT_TIMEOUT", 1.0)  # the default (8 s) is for a real network
    address = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    start = time.monotonic()
    code, _, err = run_main(main, "smoke", "--cluster", address, results=results, monkeypatch=monkeypatch,
                            capsys=capsys)
    took = time.monotonic() - start
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and address in err and "cannot reach" in err and "within 1 s" in err
    assert took < 60, took  # it gives up (at its connect timeout), not hang; timings are the benchmarks' job
    assert not any(results.rglob("*"))


@pytest.mark.parametrize("args,message", [
    (["--cluster", "127.0.0.1:8786"], "write it with its protocol"),
    (["--cluster", "tls://127.0.0.1:1"], "--cluster-security"),
    (["--cluster", "tcp://127.0.0.1:1", "--workers", "2"], "--workers is for this machine's pool"),
])
def test_bad_cluster_flags(args, message, results, monkeypatch, capsys):
    from harness.benchmark import main

    code, _, err = run_main(main, "smoke", *args, results=results, monkeypatch=monkeypatch, capsys=capsys)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not any(results.rglob("*"))


def _curves(results):
    return {str(p.relative_to(results)): (p / "evaluations.csv").read_text()
            for p in runfolder.iter_run_dirs(results)}


@pytest.mark.slow
def test_a_suite_on_two_workers_survives_one_killed_and_matches_the_local_pool(tmp_path, suite_file, monkeypatch,
                                                                               capsys):
    from distributed import Client

    from harness.perf import dasktemp

    local = tmp_path / "local"  # the local pool, in this process (its children are processes of their own)
    proc = run_here("harness.benchmark", str(suite_file), "--workers", "2", "--no-leaderboard", results=local,
                    monkeypatch=monkeypatch, capsys=capsys)
    assert proc.returncode == 0, proc.stderr

    remote = tmp_path / "remote"
    cluster = dasktemp.start(2, root=tmp_path / "dask")
    try:
        bench = subprocess.Popen([sys.executable, "-m", "harness.benchmark", str(suite_file), "--cluster",
                                  cluster.address, "--results", str(remote), "--no-leaderboard"], cwd=ROOT,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        killed = killed_addr = None
        killed_seeds: set[int] = set()
        with Client(cluster.address, timeout=10, set_as_default=False) as client:
            deadline = time.monotonic() + 120
            while killed is None and time.monotonic() < deadline:  # kill a worker while it trains cartpole_dqn
                names = {a: w["name"] for a, w in client.scheduler_info()["workers"].items()}
                for addr, keys in client.processing().items():
                    if any("cartpole_dqn" in str(k) for k in keys):
                        time.sleep(1.0)  # well into the run
                        keys = client.processing().get(addr, keys)  # what it runs as it dies
                        killed, killed_addr = names[addr], addr
                        killed_seeds = {int(k.split("-seed")[1].split("-")[0]) for k in keys if "cartpole_dqn" in k}
                        cluster.kill_worker(int(str(killed).split("-")[1]))
                        break
                time.sleep(0.2)
        assert killed is not None, "no worker was seen training cartpole_dqn"
        out, err = bench.communicate(timeout=300)
        assert bench.returncode == 0, err
    finally:
        cluster.stop()

    # every run home, complete, once, and identical to the local pool's
    assert _curves(remote) == _curves(local) and len(_curves(local)) == 6
    assert all(runfolder.is_complete(p) for p in runfolder.iter_run_dirs(remote))
    assert not [p for p in remote.rglob(".incoming-*")] and not [p for p in remote.rglob(".replaced-*")]
    for a, b in zip(runfolder.iter_run_dirs(local), runfolder.iter_run_dirs(remote), strict=True):
        assert (a / "final.json").read_text() == (b / "final.json").read_text()
        assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir())
    record = json.loads((remote / "benchmarks" / "clustertest.json").read_text())
    assert record["pool"] == f"dask {cluster.address}" and record["trained"] == 6 and record["failed"] == 0
    assert len(record["jobs"]) == 6 and len({(j["experiment"], j["seed"]) for j in record["jobs"]}) == 6
    survivors = {j["worker"] for j in record["jobs"] if j["experiment"] == "cartpole_dqn"}
    assert all("127.0.0.1" in w for w in survivors) and all(j["bytes_shipped"] > 0 for j in record["jobs"])
    # the run the killed worker was training was run again, on the other worker, and came home from there
    again_on = {j["seed"]: j["worker"] for j in record["jobs"] if j["experiment"] == "cartpole_dqn"
                and j["seed"] in killed_seeds}
    assert killed_seeds and set(again_on) == killed_seeds, (killed_seeds, record["jobs"])
    assert not any(w.startswith(f"{killed_addr} ") for w in again_on.values()), (killed_addr, again_on)

    # resumed (here on the local pool): nothing left to do
    again = run_here("harness.benchmark", str(suite_file), "--no-leaderboard", results=remote, monkeypatch=monkeypatch,
                     capsys=capsys)
    assert again.returncode == 0 and "6 already complete" in again.stdout


@pytest.mark.slow
def test_a_scheduler_lost_mid_suite_ends_in_one_line_and_keeps_what_came_home(tmp_path):
    from harness.perf import dasktemp

    suite_file = tmp_path / "quick.toml"
    suite_file.write_text(QUICK_SUITE)
    results = tmp_path / "results"
    cluster = dasktemp.start(1, root=tmp_path / "dask")
    try:
        bench = subprocess.Popen([sys.executable, "-m", "harness.benchmark", str(suite_file), "--cluster",
                                  cluster.address, "--results", str(results), "--no-leaderboard"], cwd=ROOT,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 300  # a loaded machine takes its time to start a worker
        while time.monotonic() < deadline and not any(runfolder.is_complete(p)
                                                      for p in runfolder.iter_run_dirs(results)):
            time.sleep(0.2)
        assert any(runfolder.is_complete(p) for p in runfolder.iter_run_dirs(results)), "no run came home"
        cluster.scheduler.send_signal(signal.SIGKILL)
        lost = time.monotonic()
        out, err = bench.communicate(timeout=60)
        took = time.monotonic() - lost
    finally:
        cluster.stop()
    assert bench.returncode == 2, err
    assert len(err.strip().splitlines()) == 1 and cluster.address in err and "lost the Dask scheduler" in err
    assert took < 60, took  # it ends once the scheduler is gone, not hang; timings are the benchmarks' job
    home = [p for p in runfolder.iter_run_dirs(results)]
    assert home and all(runfolder.is_complete(p) for p in home)
    assert len(home) < 30, "every run came home before the scheduler was lost: nothing tested the loss mid-suite"
    assert not [p for p in results.rglob(".incoming-*")]
    curve = pd.read_csv(home[0] / "evaluations.csv")
    assert len(curve) >= 1


def test_a_run_folder_comes_home_whole_with_complete_last_and_never_outside_itself(tmp_path):
    from harness.cluster.dask_pool import unpack

    target = tmp_path / "runs" / "x" / "abc" / "seed_0"
    target.mkdir(parents=True)
    (target / "stale.txt").write_text("from an interrupted run")
    unpack({"complete": b"now\n", "meta.json": b"{}", "monitor/0.monitor.csv": b"r,l,t\n"}, target)
    assert sorted(p.name for p in target.rglob("*")) == ["0.monitor.csv", "complete", "meta.json", "monitor"]
    assert not list(target.parent.glob(".incoming-*")) and not list(target.parent.glob(".replaced-*"))
    with pytest.raises(ValueError, match="outside the run folder"):
        unpack({"../../evil.txt": b"x"}, target)
    assert (target / "complete").is_file() and not (tmp_path / "runs" / "x" / "evil.txt").exists()


@pytest.mark.slow
def test_a_throwaway_cluster_keeps_its_files_in_its_folder_and_stop_removes_it():
    """Its logs, worker folders and Dask's scratch space (the scheduler's went to /tmp/dask-scratch-space) in one
    temporary folder, gone after stop(): suites of tests once left two folders in /tmp per run."""
    from harness.perf import dasktemp

    cluster = dasktemp.start(1)
    try:
        assert cluster.owns_root and (cluster.root / "scheduler.log").is_file()
        assert (cluster.root / "dask-scratch-space").is_dir()
    finally:
        cluster.stop()
    assert not cluster.root.exists()
