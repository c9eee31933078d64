import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# The commands a test runs see what a user's pipe gives them, not the test runner's terminal: pytest-xdist's
# workers inherit a COLUMNS (the terminal's width) that made rich cut table cells ("CartPole-…") and wrap lines.
for _name in ("COLUMNS", "LINES"):
    os.environ.pop(_name, None)


COSTS = Path(__file__).resolve().parent / "data" / "test_seconds.json"


def pytest_addoption(parser):
    parser.addoption("--record-seconds", action="store_true",
                     help=f"write each test's wall seconds (setup, call, teardown) of this run to {COSTS.name}, "
                          "which orders the next runs' tests longest first")
    parser.addoption("--cpu", type=int, default=0, metavar="N",
                     help="after the run, the N tests that used the most CPU: their own process's and the child "
                          "processes' they waited for (commands, forkservers, RL Zoo), setup and teardown included; "
                          "with -n the wall time of a test says little about what it costs the others")


def _recorded() -> dict[str, float]:
    import json

    return json.loads(COSTS.read_text()) if COSTS.is_file() else {}


QUICK_SECONDS = 2.0  # a test that took longer at the last --record-seconds is left out of make quick (marked slow)


@pytest.hookimpl(tryfirst=True)  # before -m "not slow" deselects
def pytest_collection_modifyitems(session, config, items):
    """Longest first, so that pytest-xdist's workers (which take the tests in this order) are not left with one long
    test at the end while the other idles: each test's seconds from tests/data/test_seconds.json (made by
    `pytest -n auto --dist loadgroup --record-seconds`), a test it does not know counted as a minute if marked slow.
    A test that took more than QUICK_SECONDS there is marked slow as well, so `make quick` stays a minute."""
    known = _recorded()
    for item in items:
        if known.get(item.nodeid, 0.0) > QUICK_SECONDS and not item.get_closest_marker("slow"):
            item.add_marker(pytest.mark.slow)
    items.sort(key=lambda item: -known.get(item.nodeid, 60.0 if item.get_closest_marker("slow") else 0.0))


def _record_seconds(terminalreporter) -> None:
    import json

    seconds: dict[str, float] = {}  # this run's tests; a test it did not run (-m, -k) keeps its recorded figure
    for reports in terminalreporter.stats.values():
        for rep in reports:
            if getattr(rep, "when", None) in ("setup", "call", "teardown"):
                seconds[rep.nodeid] = seconds.get(rep.nodeid, 0.0) + rep.duration
    kept = _recorded()
    kept.update({k: round(v, 1) for k, v in seconds.items()})
    COSTS.write_text(json.dumps(dict(sorted(kept.items())), indent=0) + "\n")
    terminalreporter.write_line(f"wrote {COSTS} ({len(seconds)} tests)")


def _forkserver_cpu_seconds() -> float:
    """This process's forkserver (commands run in-process start one, and later tests reuse it): its own CPU and its
    ended children's (the runs it forked), which RUSAGE_CHILDREN does not see until the forkserver is waited for."""
    from multiprocessing import forkserver

    pid = getattr(forkserver._forkserver, "_forkserver_pid", None)
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split() if pid else []
    except OSError:
        return 0.0
    return sum(int(f) for f in fields[11:15]) / os.sysconf("SC_CLK_TCK") if fields else 0.0


def _cpu_seconds() -> float:
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime + _forkserver_cpu_seconds()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item):
    item.cpu_start = _cpu_seconds()
    return (yield)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item):
    item.cpu_start = _cpu_seconds()
    return (yield)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_teardown(item):
    item.cpu_start = _cpu_seconds()
    return (yield)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    report = yield
    if hasattr(item, "cpu_start"):
        report.user_properties.append(("cpu_seconds", _cpu_seconds() - item.cpu_start))
    return report


def pytest_terminal_summary(terminalreporter, config):
    if config.getoption("--record-seconds") and not hasattr(config, "workerinput"):
        _record_seconds(terminalreporter)
    n = config.getoption("--cpu")
    if not n:
        return
    by_test: dict[str, float] = {}
    for reports in terminalreporter.stats.values():
        for rep in reports:
            for key, value in getattr(rep, "user_properties", ()):
                if key == "cpu_seconds":
                    by_test[rep.nodeid] = by_test.get(rep.nodeid, 0.0) + value
    total = sum(by_test.values())
    terminalreporter.write_sep("=", f"CPU: {total:.0f} s over {len(by_test)} tests; the {n} that used the most")
    for nodeid, seconds in sorted(by_test.items(), key=lambda kv: -kv[1])[:n]:
        terminalreporter.write_line(f"{seconds:8.1f}s {100 * seconds / max(total, 1e-9):5.1f}%  {nodeid}")


@pytest.fixture
def results(tmp_path) -> Path:
    """A scratch results root; nothing a test writes goes near the project's results/."""
    path = tmp_path / "results"
    path.mkdir()
    return path


def run_cli(module: str, *args: str, results: Path | None = None, timeout: float = 600, **kw):
    """Run `python -m module args...` as a user would; returns the CompletedProcess."""
    env = dict(os.environ)
    if results is not None:
        env["HARNESS_RESULTS"] = str(results)
    return subprocess.run([sys.executable, "-m", module, *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=timeout, **kw)


def run_main(main, *args: str, results: Path | None = None, monkeypatch=None, capsys=None) -> tuple[int, str, str]:
    """A command's `main(argv)` in this process, as `python -m` would run it: (exit status, stdout, stderr).
    For argument and bad-input checks, which need no process of their own."""
    if results is not None:
        monkeypatch.setenv("HARNESS_RESULTS", str(results))
    try:
        code = main(list(args))
    except SystemExit as exc:  # argparse's usage errors
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


MAINS = {"harness.perf": "harness.perf.command"}  # where a package's `python -m` finds its main(argv)


def run_here(module: str, *args: str, results: Path | None = None, monkeypatch=None, capsys=None):
    """`run_cli`'s answer (returncode, stdout, stderr) from `module`'s `main(argv)` in this process: for a command's
    output and files, which need no process of their own (a start-up imports torch: seconds of CPU each)."""
    import importlib
    import types

    main = importlib.import_module(MAINS.get(module, module)).main
    code, out, err = run_main(main, *args, results=results, monkeypatch=monkeypatch, capsys=capsys)
    return types.SimpleNamespace(returncode=code, stdout=out, stderr=err)


def files_under(path: Path) -> list[Path]:
    return sorted(p for p in Path(path).rglob("*") if p.is_file())


@pytest.fixture(scope="session")
def postgres():
    """A real PostgreSQL server for the scale-out tests. Skipped (with the reason) only where no server can be
    started outside CI; in CI ($CI set, as .ci/run sets it) a missing server is a failure."""
    from harness.perf import pgtemp as pg

    try:
        server = pg.start()
    except (FileNotFoundError, RuntimeError, OSError) as exc:
        if os.environ.get("CI"):
            pytest.fail(f"PostgreSQL is required in CI: {exc}")
        pytest.skip(f"no PostgreSQL server could be started: {exc}")
    yield server
    server.stop()


SLEEPY = ["--timesteps", "2000", "--set", "eval_freq=500", "--set", "gradient_steps=128", "--set",
          "algo=tests.slow_agents:SleepyDQN"]
"""What the kill tests' trials train: 2,000 steps of DQN whose 128 gradient steps per update are a sleep (about 4 s
of wall time, 1 s of CPU): a trial still running when its worker is killed, at little cost to the other tests."""


def kill_one_of_two_tuning_workers(storage_url: str | None, results: Path, study: str, trials: int,
                                   extra: list[str], env: dict | None = None) -> dict:
    """`harness.tune --workers 2` on a tiny CartPole DQN study; once a trial has finished and another is running,
    SIGKILL the worker process of a running trial (a power cut). Returns what happened, for the assertions:
    the command's CompletedProcess-like output, the killed trial's number and the values finished before."""
    import signal
    import time

    import optuna
    from optuna.trial import TrialState

    from harness.tuning.storage import make_storage

    finished_states = (TrialState.COMPLETE, TrialState.PRUNED)
    args = [sys.executable, "-m", "harness.tune", "cartpole_dqn", "--study-name", study, "--workers", "2",
            "--trials", str(trials), *extra, *(["--storage", storage_url] if storage_url else [])]
    run_env = {**os.environ, "HARNESS_RESULTS": str(results), **(env or {})}
    proc = subprocess.Popen(args, cwd=ROOT, env=run_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)

    def load():
        storage = make_storage(results / "studies" / study, storage_url)
        return optuna.load_study(study_name=study, storage=storage)

    deadline, target = time.time() + 300, None
    while time.time() < deadline and target is None and proc.poll() is None:
        time.sleep(0.5)
        try:
            s = load()
        except (KeyError, FileNotFoundError, OSError):
            continue
        trials = s.get_trials()  # one snapshot: a trial that ends between two reads must not be the target
        ends = [t.datetime_complete for t in trials if t.state in finished_states]
        full = max((len(t.params) for t in trials if t.state in finished_states), default=0)
        # a trial that started after one had finished (the first two start together, and SLEEPY's trials all last
        # about as long, so the other first one is near its end then) and has its worker's pid and every parameter
        # of the space (a trial just asked for has neither yet, and its objective suggests them one by one: killed
        # half-way, it is retried with those it had and the rest drawn again)
        running = [t for t in trials if t.state == TrialState.RUNNING and "pid" in t.user_attrs
                   and ends and len(t.params) == full and t.datetime_start >= min(ends)]
        if running:
            target = max(running, key=lambda t: t.datetime_start)  # the one furthest from its end: seconds from it
    assert target is not None, "never saw a finished trial beside a running one"
    before = {t.number: t.value for t in load().get_trials() if t.state in finished_states}
    os.kill(target.user_attrs["pid"], signal.SIGKILL)
    killed_at = time.time()
    out, err = proc.communicate(timeout=900)
    return {"returncode": proc.returncode, "stdout": out, "stderr": err, "killed": target.number,
            "killed_params": target.params, "before": before, "study": load(),
            "seconds_after_kill": time.time() - killed_at}


def assert_survivor_finished_the_budget(outcome: dict, trials: int) -> None:
    import optuna
    from optuna.trial import TrialState

    study = outcome["study"]
    assert outcome["returncode"] == 0, outcome["stdout"] + outcome["stderr"]
    states = {t.number: t.state for t in study.get_trials()}
    finished = [t for t in study.get_trials() if t.state in (TrialState.COMPLETE, TrialState.PRUNED)]
    assert len(finished) == trials  # exactly the budget, with no second command
    assert not [n for n, s in states.items() if s == TrialState.RUNNING]
    assert len({t.number for t in study.get_trials()}) == len(study.get_trials())  # each number once
    assert states[outcome["killed"]] == TrialState.FAIL
    retried = [t for t in study.get_trials()
               if t.user_attrs.get("retry_of") == outcome["killed"]
               or optuna.storages.RetryHeartbeatStaleTrialCallback.retried_trial_number(t) == outcome["killed"]]
    assert retried and retried[0].params == outcome["killed_params"]
    assert {t.number: t.value for t in finished if t.number in outcome["before"]} == outcome["before"]
    assert "Traceback" not in outcome["stdout"] + outcome["stderr"]


@pytest.fixture(scope="session")
def tiny_study(tmp_path_factory) -> Path:
    """The tiny study of tests/pinned.py (trials, race, validation, the study file's budget, an ablation), made once
    per test session through the real command with one worker; tests read its folder, none writes to it."""
    from pinned import run_tiny_study

    results = tmp_path_factory.mktemp("tiny") / "results"
    results.mkdir()
    return run_tiny_study(results)

