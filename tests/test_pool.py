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


@pytest.mark.slow
def test_long_lived_workers_end_when_their_parent_is_sigkilled(tmp_path):
    """A command SIGKILLed mid-batch cannot stop its workers: they must not go on training for nobody (a killed
    `harness.perf tuning-power` once left two running for half an hour)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "parent.py"
    script.write_text(
        "from pathlib import Path\n"
        "from harness.experiment import build_experiment\n"
        "from harness.experiment.overrides import apply_sets\n"
        "from harness.training.pool import run_many\n"
        "exp = apply_sets(build_experiment('cartpole_dqn'), [('total_timesteps', 500_000)])\n"
        "if __name__ == '__main__':  # the workers import this file\n"
        f"    run_many([(exp, s) for s in range(4)], Path({str(tmp_path / 'results')!r}), workers=2,"
        " long_lived=True)\n")
    parent = subprocess.Popen([sys.executable, str(script)], cwd=tmp_path)

    def descendants(pid: int) -> list[int]:  # the workers are the forkserver's children, the parent's grandchildren
        out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True)
        kids = [int(p) for p in out.stdout.split()]
        return kids + [d for k in kids for d in descendants(k)]

    deadline = time.monotonic() + 120
    started = tmp_path / "results" / "runs" / "cartpole_dqn"
    while len(list(started.glob("*/seed_*/meta.json"))) < 2 and time.monotonic() < deadline:  # both into a run
        time.sleep(0.2)
    workers = descendants(parent.pid)
    assert len(list(started.glob("*/seed_*/meta.json"))) >= 2, "the pool never started its runs"
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 20
    alive = workers
    while alive and time.monotonic() < deadline:
        alive = [p for p in alive if os.path.exists(f"/proc/{p}") and
                 open(f"/proc/{p}/stat").read().split()[2] != "Z"]
        time.sleep(0.2)
    for p in alive:  # do not leave them to the rest of the suite
        os.kill(p, signal.SIGKILL)
    assert not alive, f"workers {alive} outlived their SIGKILLed parent"


def _write_env(path, name):
    import os
    from pathlib import Path

    Path(path).write_text(os.environ.get(name, "<unset>"))


def test_a_child_has_the_environment_its_parent_has_now_not_the_forkservers(tmp_path, monkeypatch):
    """A variable set after the forkserver started (PGPASSWORD in a notebook between two studies) reaches the
    children the harness starts: each target is wrapped in processes.InParentEnv. Unwrapped, a child has the
    server's environment."""
    from harness.common import processes

    ctx = processes.context()  # the forkserver runs from here on (or ran already) without the variable
    monkeypatch.setenv("HARNESS_TEST_LATE", "set after the server started")
    made = {"wrapped": processes.process(ctx, _write_env, (tmp_path / "wrapped", "HARNESS_TEST_LATE")),
            "plain": ctx.Process(target=_write_env, args=(tmp_path / "plain", "HARNESS_TEST_LATE"))}
    for proc in made.values():
        proc.start()
        proc.join(60)
        assert proc.exitcode == 0
    assert (tmp_path / "wrapped").read_text() == "set after the server started"
    assert (tmp_path / "plain").read_text() == "<unset>"


def test_every_child_process_is_made_by_processes_so_none_misses_its_parents_environment():
    """`processes.process` and `processes.process_pool` are the only places a child process is made, so none can
    miss InParentEnv. Two modules make processes of their own on purpose: perf/startup.py measures spawn against the
    forkserver, and perf/zoo.py runs RL Zoo's own training, whose children are not the harness's runs."""
    import re

    from conftest import ROOT

    allowed = {"harness/common/processes.py", "harness/perf/startup.py", "harness/perf/zoo.py"}
    found = [f"{path.relative_to(ROOT)}:{n}" for path in sorted((ROOT / "harness").rglob("*.py"))
             for n, line in enumerate(path.read_text().splitlines(), 1)
             if str(path.relative_to(ROOT)) not in allowed and re.search(r"\.Process\(|ProcessPoolExecutor\(", line)]
    assert not found, f"child processes made outside harness.common.processes: {found}"
