"""`python -m harness.perf tuners`: harness.tune and RL Zoo's own tuner on the same budget, both picks retrained on
the same fresh seeds, RL Zoo's conversion of its pick checked by its own training."""
import json
import os
import re

import pytest
from conftest import run_here, run_main

from harness.perf.command import main as perf_main
from harness.perf.tuners import VARIANTS, zoo_env_steps, zoo_tune_command

# RL Zoo's own hyperparameters for CartPole-v1 DQN (those of studies/cartpole_dqn.toml), so that our run of RL Zoo's
# converted pick trains what RL Zoo's training of it does; a budget of 1,280 steps (RL Zoo learns from step 1,000:
# 280 steps of learning, where RL Zoo's space reaches batches of 2,048 on [400, 300] at every step; 1,280 is five of
# the 256-step rollouts of train_freq 256, so our trials stop at it too).
TINY = """description = "a tiny DQN study for harness.perf tuners"
[experiment]
env_id = "CartPole-v1"
algo = "dqn"
total_timesteps = 1280
eval_freq = 128
eval_episodes = 2
final_eval_episodes = 2
[hyperparams]
learning_rate = 2.3e-3
batch_size = 64
buffer_size = 100_000
learning_starts = 1_000
gamma = 0.99
target_update_interval = 10
train_freq = 256
gradient_steps = 128
exploration_fraction = 0.16
exploration_final_eps = 0.04
policy_kwargs.net_arch = [256, 256]
[search]
learning_rate = {log_uniform = [1e-4, 1e-2]}
"train_freq,gradient_steps" = {choice = [[256, 128], [16, 8]]}
[objective]
last = 2
[tune]
trials = 2
seeds_per_trial = 1
race = 2
race_seeds = 2
validation_seeds = "0-1"
pruner = "none"
"""


def _needs_zoo():
    try:
        import rl_zoo3  # noqa: F401
    except ImportError:
        if os.environ.get("CI"):  # make setup installs the zoo extra: in CI its absence is a failure
            pytest.fail("RL Zoo is required in CI (pip install -e '.[zoo]')")
        pytest.skip("RL Zoo is not installed (pip install -e '.[zoo]')")


def test_rl_zoos_tuner_runs_as_its_readme_says_with_pruning_as_a_variant():
    from harness.experiment import build_experiment
    from harness.experiment.overrides import apply_sets

    base = apply_sets(build_experiment("cartpole_dqn"), [("total_timesteps", 20_000), ("eval_freq", 2_000)])
    defaults, pruning = VARIANTS
    cmd = " ".join(zoo_tune_command(base, defaults, 7, __import__("pathlib").Path("/x"), 36)[1:])
    assert cmd.startswith("-m rl_zoo3.train --algo dqn --env CartPole-v1 -n 20000 -optimize --sampler tpe "
                          "--pruner median --seed 7 --n-jobs 2 --max-total-trials 36")
    assert "--n-evaluations" not in cmd  # its default: one evaluation per 100,000 steps, so 1 here
    assert zoo_tune_command(base, pruning, 7, __import__("pathlib").Path("/x"), 36)[-4:] == [
        "--n-evaluations", "10", "--n-startup-trials", "5"]


def test_the_verdict_table_says_when_no_pick_could_be_shown_better_than_rl_zoos():
    from harness.experiment.envs import episode_cap
    from harness.perf.tuners import ceiling_cell

    assert episode_cap("CartPole-v1") == 500 and episode_cap("LunarLander-v3") is None
    # RL Zoo's pruning pick at sampler seed 2, validated on seeds 200-205: even 500 at every evaluation of every
    # seed is not shown better (Welch's interval holds 0); its defaults' pick, 407.3 on the same seeds, could be
    assert ceiling_cell(500, [500.0, 372.9, 498.5, 466.1, 455.5, 500.0]) == "+34.5 [-17.2, +86.2]: out of reach"
    assert ceiling_cell(500, [355.8, 443.6, 385.4, 500.0, 337.9, 421.1]) == "+92.7 [+29.6, +155.8]"
    assert ceiling_cell(500, [500.0] * 6) == "+0.0 [+0.0, +0.0]: out of reach"


def test_the_table_says_when_each_search_began():
    from harness.perf.tuners import Pick, started_line

    def pick(tuner, started):
        return Pick(tuner=tuner, sampler_seed=0, trials=1, pruned=0, env_steps=1, cpu_seconds=1.0, wall_seconds=1.0,
                    reported=1.0, hyperparams={}, started=started)

    line = started_line([pick("harness.tune", "2026-12-24 00:33"), pick("RL Zoo (defaults)", "2026-12-23 21:17"),
                         pick("RL Zoo (pruning)", "")])
    assert line.startswith("Each search began (UTC): harness.tune 0: 2026-12-24 00:33; RL Zoo (defaults) 0: "
                           "2026-12-23 21:17; RL Zoo (pruning) 0: not known. "), line
    assert "compare them between rows made in one sitting only" in line


def test_a_finished_rl_zoo_search_is_extended_when_our_side_spent_more(tmp_path, monkeypatch):
    import harness.perf.power as power
    import harness.perf.zoo as zoo
    from harness.experiment import build_experiment
    from harness.perf.tuners import COMPLETE, run_zoo_tuner, zoo_folder

    base = build_experiment("cartpole_dqn")
    defaults = VARIANTS[0]
    folder = zoo_folder(tmp_path, defaults, 4)
    folder.mkdir(parents=True)
    (folder / "meta.json").write_text(json.dumps({"variant": "defaults", "sampler_seed": 4, "budget_env_steps": 40_000,
                                                  "env_steps": 50_000, "rounds": [], "cpu_seconds": 1.0,
                                                  "wall_seconds": 1.0, "started_at": "2026-12-23T21:17:00+00:00"}))
    (folder / COMPLETE).write_text("done\n")
    ran = []
    monkeypatch.setattr(zoo, "require_zoo", lambda: None)

    def run_process(cmd, log, **kw):
        ran.append(cmd)
        raise power.Interrupted(0.5)

    monkeypatch.setattr(power, "run_process", run_process)
    assert run_zoo_tuner(base, defaults, 4, 50_000, tmp_path, print) == folder and not ran  # enough: read back
    with pytest.raises(power.Interrupted):
        run_zoo_tuner(base, defaults, 4, 60_000, tmp_path, print)  # our side spent more: it resumes
    assert len(ran) == 1 and "--max-total-trials" in ran[0] and not (folder / COMPLETE).exists()
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["budget_env_steps"] == 60_000 and meta["cpu_seconds"] == 1.5 and meta["started_at"].startswith("2026")


def test_rl_zoos_env_steps_count_a_pruned_trial_to_its_last_evaluation():
    import optuna

    study = optuna.create_study(direction="maximize")
    for k in range(3):
        t = study.ask()
        if k == 0:
            study.tell(t, 100.0)  # complete: its whole budget
        elif k == 1:
            t.report(10.0, 1), t.report(12.0, 2), t.report(9.0, 3)
            study.tell(t, state=optuna.trial.TrialState.PRUNED)  # stopped at evaluation 3 of 10: 6,000 steps
        else:
            study.tell(t, state=optuna.trial.TrialState.FAIL)  # nothing
    assert zoo_env_steps(study, 20_000, 10) == 20_000 + 6_000


def test_bad_tuners_input_is_refused_in_one_line(tmp_path, monkeypatch, capsys):
    _needs_zoo()
    code, _, err = run_main(perf_main, "tuners", "--zoo-variants", "everything", results=tmp_path,
                            monkeypatch=monkeypatch, capsys=capsys)
    assert code == 2 and "bad --zoo-variants 'everything'; allowed: defaults, pruning" in err
    code, _, err = run_main(perf_main, "tuners", "--study", "cartpole_ppo", "--power-dir", str(tmp_path / "p"),
                            results=tmp_path, monkeypatch=monkeypatch, capsys=capsys)
    assert code == 2 and "only DQN studies" in err
    code, _, err = run_main(perf_main, "tuners", "--validation-seeds", "0-5", "--power-dir", str(tmp_path / "p"),
                            results=tmp_path, monkeypatch=monkeypatch, capsys=capsys)
    assert code == 2 and "were used by a tuner" in err
    code, _, err = run_main(perf_main, "tuners", "--protocols", "current,round3", "--power-dir", str(tmp_path / "p"),
                            results=tmp_path, monkeypatch=monkeypatch, capsys=capsys)
    assert code == 2 and "tuners reads one protocol of ours" in err and "got --protocols 'current,round3'" in err
    code, _, err = run_main(perf_main, "tuners", "--protocols", "round3", "--study", "studies/cartpole_dqn_book.toml",
                            "--power-dir", str(tmp_path / "p"), results=tmp_path, monkeypatch=monkeypatch,
                            capsys=capsys)
    assert code == 2 and "--protocols round3 is a protocol of cartpole_dqn" in err
    assert not (tmp_path / "p").exists() and not (tmp_path / "bench.md").exists()


@pytest.mark.slow
def test_the_bench_runs_both_tuners_on_one_budget_and_validates_both_picks(tmp_path, monkeypatch, capsys):
    _needs_zoo()
    study = tmp_path / "tiny_tuners.toml"
    study.write_text(TINY)
    power = tmp_path / "power"
    args = ("harness.perf", "tuners", "--study", str(study), "--sampler-seeds", "3", "--validation-seeds", "200-201",
            "--zoo-variants", "defaults", "--power-dir", str(power), "--results", str(tmp_path))
    res = run_here(*args, monkeypatch=monkeypatch, capsys=capsys)  # RL Zoo's tuner and ours: processes of their own
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    bench = (tmp_path / "bench.md").read_text()
    rows = {line.split(" | ")[0].lstrip("| "): line.split(" | ") for line in bench.splitlines()
            if line.startswith(("| harness.tune | 3", "| RL Zoo (defaults) | 3"))}
    assert set(rows) == {"harness.tune", "RL Zoo (defaults)"}
    ours_steps, zoo_steps = (int(rows[t][3].replace(",", "")) for t in ("harness.tune", "RL Zoo (defaults)"))
    # ours: 2 trials (trial 0 the baseline) + the 1 tuned trial raced on 2 seeds, 1,280 steps each; RL Zoo: as
    # many 1,280-step trials as it takes to spend at least as many, and at most one more: RL Zoo stops its study
    # with Optuna's MaxTrialsCallback, called as a trial ends, by which time its other job may have started one)
    assert ours_steps == 4 * 1280 and ours_steps <= zoo_steps < ours_steps + 2 * 1280
    meta = json.loads((power / "tuners" / "zoo" / "defaults" / "sampler_3" / "meta.json").read_text())
    assert meta["trials"] == -(-ours_steps // 1280) and meta["rounds"][0]["command"].startswith(
        "-m rl_zoo3.train --algo dqn --env CartPole-v1 -n 1280 -optimize")
    # its trials' SB3 logger folder inside the search's (without $SB3_LOGDIR: an empty /tmp/SB3-<date> per trial)
    assert (power / "tuners" / "zoo" / "defaults" / "sampler_3" / "logs" / "sb3_logger").is_dir()
    verdicts = bench.split("Ours minus RL Zoo's")[1]
    assert "| 3 | " in verdicts  # the comparison row, with a verdict, and the most any pick could show there
    assert "| the most any pick could show [95% CI] |" in verdicts
    assert re.search(r"\| 3 \| .* \| [+-]\d+\.\d \[[+-]\d+\.\d, [+-]\d+\.\d\](: out of reach)? \|$",
                     next(line for line in verdicts.splitlines() if line.startswith("| 3 | ")))
    # when each search began, so that costs made in different sessions are not read as comparable
    began = next(line for line in bench.splitlines() if line.startswith("Each search began (UTC): "))
    assert re.search(r"harness\.tune 3: 20\d\d-\d\d-\d\d \d\d:\d\d; RL Zoo \(defaults\) 3: 20\d\d-", began), began
    # the section holds the record, not the progress lines printed on the way (a round's command, validating ...)
    section = bench.split("<!-- section tuners -->")[1]
    assert "running to" not in section and "validating" not in section
    shown = [line for line in section.split("_Measured")[1].splitlines()[1:] if line and not line.startswith("<!--")]
    assert shown[0].startswith("## harness.tune beside RL Zoo"), shown[:3]  # an HTML comment (our command) aside
    # RL Zoo's own training of its converted pick trains what our run of it does: the same score, seed for seed
    conversion = [line for line in bench.split("The conversion checked")[1].splitlines()
                  if line.startswith("| RL Zoo (defaults), sampler seed 3 |")]
    assert len(conversion) == 2 and all(line.rstrip(" |").endswith("yes") for line in conversion), conversion
    # read back, nothing trained: the same table
    code, out, err = run_main(perf_main, *args[1:], "--no-run", monkeypatch=monkeypatch, capsys=capsys)
    assert code == 0, err
    assert out.count("| RL Zoo (defaults) | 3 |") == 1 and "running to" not in out
    # a variant whose search is not there: said inside the section (it once sat above the heading), and the
    # verdict says which variant it was made without
    both = [a if a != "defaults" else "defaults,pruning" for a in args[1:]]
    code, out, err = run_main(perf_main, *both, "--no-run", monkeypatch=monkeypatch, capsys=capsys)
    assert code == 0, err
    section = (tmp_path / "bench.md").read_text().split("<!-- section tuners -->")[1]
    heading, after = section.split("## harness.tune beside RL Zoo")
    assert "not run" not in heading
    assert "Not in the table: RL Zoo (pruning), sampler seed 3 (not run: no finished search in" in after
    assert "(without RL Zoo's pruning: not finished) |" in after.split("Ours minus RL Zoo's")[1]
    # --no-run trains nothing: a pick whose validation runs are gone is said to be not validated yet, and stays so
    import shutil

    validated = sorted((power / "tuners").rglob("validation/runs/*/*/seed_201"))
    assert len(validated) >= 2
    shutil.rmtree(validated[-1])
    code, out, err = run_main(perf_main, *args[1:], "--no-run", monkeypatch=monkeypatch, capsys=capsys)
    assert code == 0, err
    assert "not validated yet (run without --no-run)" in out or "the baseline is not validated" in out
    assert not validated[-1].exists()


def test_rl_zoo_searches_start_as_soon_as_our_study_sets_their_budget_and_run_side_by_side(tmp_path, monkeypatch):
    import threading
    import time

    from harness.perf import tuners

    events: list[str] = []
    both = threading.Barrier(2, timeout=10)  # two searches must be running at once, or this times out

    def ours(study, seed, power_dir, emit, protocol_name):
        events.append(f"ours {seed} {protocol_name}")
        return tuners.Pick("harness.tune", seed, 2, 0, 1000 * (seed + 1), 1.0, 1.0, 100.0, {})

    def zoo(base, variant, seed, budget, power_dir, emit):
        events.append(f"zoo {seed} {budget}")
        if seed in (0, 1):
            both.wait()
        folder = tuners.zoo_folder(power_dir, variant, seed)
        folder.mkdir(parents=True)
        (folder / tuners.COMPLETE).write_text("done\n")
        return folder

    monkeypatch.setattr(tuners, "our_pick", ours)
    monkeypatch.setattr(tuners, "zoo_pick", lambda base, v, seed, folder: tuners.Pick(
        f"RL Zoo ({v.name})", seed, 3, 1, 0, 1.0, 1.0, 500.0, {"gamma": 0.9}))
    opts = tuners.TunersOptions(sampler_seeds=[0, 1, 2], power_dir=tmp_path, variants=("defaults",), workers=2,
                                protocol="round3")
    start = time.perf_counter()
    picks = tuners.searches(opts, None, [tuners.VARIANTS[0]], print, zoo=zoo)
    assert time.perf_counter() - start < 10
    assert [(p.tuner, p.sampler_seed) for p in picks] == [
        ("harness.tune", 0), ("RL Zoo (defaults)", 0), ("harness.tune", 1), ("RL Zoo (defaults)", 1),
        ("harness.tune", 2), ("RL Zoo (defaults)", 2)]
    # each search is given the env steps our study spent at its own sampler seed
    assert sorted(e for e in events if e.startswith("zoo")) == ["zoo 0 1000", "zoo 1 2000", "zoo 2 3000"]
    assert events.index("zoo 0 1000") > events.index("ours 0 round3")  # our side: the protocol asked for


def test_a_failed_search_stops_the_bench_with_its_error_and_stops_the_search_beside_it(tmp_path, monkeypatch):
    import sys
    import time

    from harness.perf import tuners
    from harness.perf.power import run_process

    monkeypatch.setattr(tuners, "our_pick", lambda study, seed, power_dir, emit, protocol_name: tuners.Pick(
        "harness.tune", seed, 2, 0, 1000, 1.0, 1.0, 100.0, {}))
    codes = {}

    def zoo(base, variant, seed, budget, power_dir, emit):
        if seed == 4:  # a long search, running when the other fails
            with open(tmp_path / "log", "w") as sink:
                codes[seed] = run_process([sys.executable, "-c", "import time; time.sleep(60)"], sink)[0]
            return tmp_path
        time.sleep(0.5)
        raise RuntimeError(f"RL Zoo's tuner (sampler seed {seed}) exited 1")

    opts = tuners.TunersOptions(sampler_seeds=[4, 5], power_dir=tmp_path, variants=("defaults",), workers=2)
    start = time.perf_counter()
    with pytest.raises(RuntimeError, match=r"sampler seed 5\) exited 1"):
        tuners.searches(opts, None, [tuners.VARIANTS[0]], print, zoo=zoo)
    assert codes == {4: -15} and time.perf_counter() - start < 30  # SIGTERMed, not waited out


def test_a_command_run_beside_another_is_charged_only_its_own_cpu(tmp_path):
    import sys
    from concurrent.futures import ThreadPoolExecutor

    from harness.perf.power import run_process

    spin = [sys.executable, "-c", "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.6: pass"]
    idle = [sys.executable, "-c", "import time; time.sleep(1.0)"]
    with open(tmp_path / "log", "w") as sink, ThreadPoolExecutor(2) as pool:
        busy, quiet = pool.map(lambda cmd: run_process(cmd, sink), [spin, idle])
    assert busy[0] == 0 and quiet[0] == 0
    assert 0.6 <= busy[1] < 1.5  # its own spin (and its start-up)
    assert quiet[1] < 0.5  # the sleeper, not charged the spinner's 0.6 s


def test_a_running_search_says_how_far_it_is_and_when_it_ends(tmp_path, capsys):
    import sys

    import optuna

    from harness.perf.power import run_process
    from harness.perf.tuners import ZOO_STUDY, _Progress

    calls = []

    def tick():
        calls.append(1)
        raise OSError("the journal is being rotated")  # a failing progress line does not stop the command

    with open(tmp_path / "log", "w") as sink:
        code, _ = run_process([sys.executable, "-c", "import time; time.sleep(1.0)"], sink, tick=(0.2, tick))
    assert code == 0 and len(calls) >= 2 and "progress line failed: OSError" in capsys.readouterr().out

    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(tmp_path / "journal.log")))
    study = optuna.create_study(study_name=ZOO_STUDY, storage=storage, direction="maximize")
    progress = _Progress("RL Zoo (defaults), sampler seed 7", tmp_path, 20_000, 1, have=0, budget=100_000)
    progress()
    assert "0 trials done, 0 of 100,000 env steps; ETA after its first trial" in capsys.readouterr().out
    study.tell(study.ask(), 120.0)
    progress.start -= 60  # a trial of 20,000 steps a minute: 80,000 steps to go, four minutes
    progress()
    out = capsys.readouterr().out
    assert "RL Zoo (defaults), sampler seed 7: 1 trials done, 20,000 of 100,000 env steps; ETA 4" in out, out


def test_an_interrupted_command_is_stopped_and_its_cpu_still_counted(tmp_path):
    import signal
    import sys

    from harness.perf.power import Interrupted, run_process

    def interrupt(*_):
        raise KeyboardInterrupt

    import threading
    import time

    # a command that never ends by itself; once it has spun 0.5 CPU-seconds of its own it says so, and then the
    # Ctrl-C comes (an event, not a delay, so it holds at any load)
    spun = tmp_path / "spun"
    spin = [sys.executable, "-c", "import pathlib, time\nwhile time.process_time() < 0.5: pass\n"
            f"pathlib.Path({str(spun)!r}).touch()\nwhile True: pass"]
    main = threading.main_thread().ident

    def ctrl_c_when_spun():
        deadline = time.monotonic() + 60
        while not spun.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        signal.pthread_kill(main, signal.SIGALRM)

    old = signal.signal(signal.SIGALRM, interrupt)
    watcher = threading.Thread(target=ctrl_c_when_spun, daemon=True)
    watcher.start()
    try:
        with open(tmp_path / "log", "w") as sink, pytest.raises(Interrupted) as stop:
            run_process(spin, sink)
    finally:
        watcher.join(timeout=70)
        signal.signal(signal.SIGALRM, old)
    assert spun.exists()
    assert 0.5 <= stop.value.cpu_seconds < 5  # what it spun before its SIGTERM, charged to the search
