"""Ctrl-C around starting the forkserver: blocked for the server and its children, never lost for the command."""
import os
import signal
import subprocess
import sys
import textwrap

import pytest

from harness.common import processes

pytestmark = pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="POSIX signal masks")


@pytest.fixture
def ctrl_c_handled():
    """SIGINT handled as in a command run from a terminal (a test process started in the background, as CI's may
    be, has it ignored)."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def test_a_ctrl_c_while_sigint_is_blocked_is_raised_as_the_block_ends(ctrl_c_handled):
    """The moment a command starts its forkserver, SIGINT is blocked in the starting thread, so that the server
    inherits the block. A Ctrl-C in that moment stays pending and is raised as the block ends; the handler is never
    changed (an ignored SIGINT that another thread took was lost: the command ran on to its end)."""
    import threading

    with pytest.raises(KeyboardInterrupt):
        with processes.sigint_blocked():
            assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
            signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])


def test_a_ctrl_c_another_thread_takes_while_the_main_thread_blocks_sigint_still_stops_the_command(ctrl_c_handled):
    """A command is not always alone in its process (a library's thread, pytest-xdist's): a Ctrl-C meanwhile goes
    to a thread with SIGINT unblocked. With the handler left as it is, Python raises it in the main thread at once."""
    import threading
    import time

    other = threading.Thread(target=lambda: time.sleep(1.0))
    other.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            with processes.sigint_blocked():
                signal.pthread_kill(other.ident, signal.SIGINT)  # to the other thread, as the kernel may choose
                for _ in range(100):  # raised here, in the block, by the main thread's own handler
                    time.sleep(0.01)
                pytest.fail("the Ctrl-C taken by another thread was lost")
    finally:
        other.join()


CHILD = textwrap.dedent("""
    import signal, sys
    from harness.common import processes

    def report(path):
        from harness.common.processes import child_ready
        before = (signal.getsignal(signal.SIGINT) is signal.default_int_handler,
                  signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, []))
        child_ready()
        after = (signal.getsignal(signal.SIGINT) is signal.default_int_handler,
                 signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, []))
        open(path, "w").write(repr((before, after)))

    if __name__ == "__main__":
        signal.signal(signal.SIGINT, signal.default_int_handler)  # as from a terminal, also where CI ignores it
        ctx = processes.context()
        p = processes.process(ctx, report, (sys.argv[1],))
        p.start()
        p.join()
        print(signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, []), p.exitcode)
""")


def test_a_forkserver_child_starts_with_sigint_blocked_and_takes_it_in_child_ready(tmp_path):
    """The server inherits the block; a child it forks keeps it until `child_ready`, which takes Ctrl-C (a block
    left there would keep every run from ever seeing a Ctrl-C). The command itself ends the window with SIGINT
    unblocked, and never ignores it."""
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, str(script), str(tmp_path / "child.txt")], cwd=root, capture_output=True,
                         text=True, timeout=300, env={**os.environ, "PYTHONPATH": root})
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["False", "0"]
    assert (tmp_path / "child.txt").read_text() == "((True, True), (True, False))"


INTERRUPTED_START = textwrap.dedent("""
    import os, signal
    from multiprocessing import forkserver
    from harness.common import processes

    start = forkserver.ensure_running

    def start_then_ctrl_c():
        start()
        os.kill(os.getpid(), signal.SIGINT)  # a Ctrl-C just as the server has started

    forkserver.ensure_running = start_then_ctrl_c
    signal.signal(signal.SIGINT, signal.default_int_handler)  # as from a terminal, also where CI ignores it
    try:
        processes.context()
    except KeyboardInterrupt:
        pid = forkserver._forkserver._forkserver_pid
        print("interrupted", pid in processes._STOPPED_AT_EXIT)
""")


def test_a_ctrl_c_as_the_forkserver_starts_stops_the_command_and_the_server_is_still_stopped_at_its_exit(tmp_path):
    """The blocked Ctrl-C is raised as the window ends: the command stops, and the server it started is still one it
    stops at its exit (otherwise it would go on importing torch for seconds, holding the command's stdout open)."""
    script = tmp_path / "start.py"
    script.write_text(INTERRUPTED_START)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, str(script)], cwd=root, capture_output=True, text=True, timeout=300,
                         env={**os.environ, "PYTHONPATH": root})
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["interrupted", "True"]


IDLE_POOL = textwrap.dedent("""
    import multiprocessing, os, signal, sys, time
    from harness.common import processes
    from harness.common.cli import interrupt_on_sigterm

    def _worker_init():  # harness.training.pool's, without importing torch here and in the server
        try:
            processes.child_ready()
        except KeyboardInterrupt:
            os._exit(130)

    def task(seconds):
        time.sleep(seconds)
        return os.getpid()

    if __name__ == "__main__":
        signal.signal(signal.SIGINT, signal.default_int_handler)  # as from a terminal, also where CI ignores it
        interrupt_on_sigterm()  # as every command does
        ctx = multiprocessing.get_context("forkserver")  # the harness's, without its preloads: seconds faster
        pool = processes.process_pool(ctx, 3, _worker_init)
        pids = set(pool.map(task, [0.5, 0.5, 0.5]))  # three workers started, now all waiting for work
        procs = list(pool._processes.values())
        try:
            os.killpg(0, signal.SIGINT if sys.argv[1] == "INT" else signal.SIGTERM)  # Ctrl-C: the whole group
            time.sleep(30)
        except KeyboardInterrupt:  # as the harness's pool does when interrupted: no more work, then a moment
            pool.shutdown(wait=False, cancel_futures=True)  # to end, then SIGTERM: a worker the Ctrl-C left
            processes.stop_processes(procs, grace=5.0)      # waiting on its queue's lock (1 in 3 here) ends then
        print(len(pids), sum(p.is_alive() for p in procs), flush=True)  # exit codes: 255 where the server died too
        os._exit(0)  # not the executor's exit handler: what is under test is the workers' quiet end
""")


@pytest.mark.parametrize("sig", ["INT", "TERM"])
def test_pool_workers_waiting_for_work_end_quietly_on_ctrl_c(tmp_path, sig):
    """A Ctrl-C (or a SIGTERM to the group) while a stage's pool has a worker waiting for its next task, as at every
    stage's end: each worker ends (status 130) and says nothing. multiprocessing printed a KeyboardInterrupt
    traceback per idle worker (`harness.tune ... --workers 4`, Ctrl-C in its validation). A Ctrl-C (never a SIGTERM)
    leaves one idle worker waiting on its task queue's lock in about 1 in 3 tries (measured, 5 of 15), the lock most
    likely left held by a worker the same Ctrl-C ended inside multiprocessing's acquire; the harness's pools stop
    their workers with `stop_processes`, whose SIGTERM ends it, so the script does the same."""
    script = tmp_path / "idle.py"
    script.write_text(IDLE_POOL)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, str(script), sig], cwd=root, capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": root}, start_new_session=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["3", "0"], out.stdout + out.stderr[-2000:]  # three workers, none left
    assert "Traceback" not in out.stderr, out.stderr[-2000:]


@pytest.mark.parametrize("command,args", [("harness.train", ["rooms_qlearning"]),
                                          ("harness.tune", ["rooms_qlearning", "--trials", "1"]),
                                          ("harness.benchmark", ["smoke"])])
def test_a_command_that_trains_starts_its_forkserver_before_reading_the_study_file(command, args):
    """So the server imports torch and SB3 on the other core while the command checks the study file (which imports
    them too), not after it. The study file is never read here: the spy stops the command where it would be."""
    code = textwrap.dedent(f"""
        import importlib
        from multiprocessing import forkserver
        import harness.experiment.files as files

        def spy(*args, **kwargs):
            print("server running:", forkserver._forkserver._forkserver_pid is not None, flush=True)
            raise SystemExit(0)

        files.load_experiment_file = spy
        files.read_toml = spy
        importlib.import_module({command!r}).main({args!r})
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "server running: True" in done.stdout, done.stdout + done.stderr
