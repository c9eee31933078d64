"""tests/suite_profile.py: py-spy's raw samples of the suite, read into where the CPU went."""
from suite_profile import kind, main, read, report

XDIST = 'process 11:"/v/bin/python -u -c import sys;exec(eval(sys.stdin.readline()))"'
SERVER = 'process 12:"/v/bin/python -B -c from multiprocessing.forkserver import main; main(3, 4)"'
IMPORT = "_find_and_load (<frozen importlib._bootstrap>:1176);_load_unlocked (<frozen importlib._bootstrap>:690)"
RAW = [
    f"{XDIST};<module> (xdist/remote.py:1);runtest (_pytest/python.py:5) 30\n",
    f"{XDIST};{SERVER};main (multiprocessing/forkserver.py:9);{IMPORT};<module> (/s/site-packages/torch/__init__.py:1);"
    "<module> (/s/site-packages/torch/nn/__init__.py:2) 50\n",
    f'{XDIST};process 13:"/v/bin/python -m harness.train rooms_qlearning --seeds 0-1";<module> (runpy:1);'
    f"main (harness/train.py:3);{IMPORT};<module> (/w/harness/training/run.py:17) 15\n",
    f'{XDIST};process 13:"/v/bin/python -m harness.train rooms_qlearning --seeds 0-1";learn (harness/course/agent.py:9) 5\n',
    "\n",
]


def test_the_profile_counts_imports_by_process_kind_and_by_the_module_first_asked_for():
    p = read(RAW)
    assert p.total == 100 and p.importing == 65
    assert p.by_kind == {"pytest-xdist worker (in-process tests)": 30,
                         "forkserver (its imports, and the runs it forks)": 50, "command: harness.train": 20}
    assert p.importing_by_kind["command: harness.train"] == 15
    assert p.by_module == {"torch/__init__.py": 50, "/w/harness/training/run.py": 15}
    lines = report(p)
    assert lines[0] == "100 samples; importing modules:  65.0% of them"
    assert " 50.0%   50.0%            forkserver (its imports, and the runs it forks)" in lines
    assert kind('-m rl_zoo3.train --algo dqn') == "command: rl_zoo3.train" and kind("").startswith("other: (")


def test_a_missing_file_is_one_line_and_status_2(tmp_path, capsys):
    assert main([str(tmp_path / "none.txt")]) == 2
    assert capsys.readouterr().err.startswith("cannot read ")
    assert main([]) == 2
