"""The in-order schedule ([tune] window): a study drawn by TPE and pruned by the median pruner is the same study
whatever the number of workers and whichever trial finishes first; without it, it is not."""
import math
import multiprocessing
import random
import time

import optuna
import pytest
from optuna.trial import TrialState

from harness.tuning import config, schedule, trial, worker
from harness.tuning.study import open_study


def fake_run_trial(trial_, exp, seeds, trial_dir, objective, warmup, command=""):
    """A trial's runs without training: a smooth score of the configuration and the seed, reported at each
    evaluation as a learning curve, each evaluation after a random pause (so the workers finish in a random order)."""
    h = exp.hyperparams
    peak = 500 - 60 * (math.log10(h["learning_rate"]) + 3) ** 2 - 2000 * abs(h["gamma"] - 0.99) + 3 * (seeds[0] % 7)
    for step in range(2000, 20_001, 2000):
        time.sleep(random.random() * 0.02)
        trial_.report(peak * step / 20_000, step)
        if step >= warmup and trial_.should_prune():
            raise optuna.TrialPruned()
    return [peak]


def run_study(results, workers, window, trials=10):
    cfg = config.load("cartpole_dqn", results, {"trials": trials, "window": window, "startup_trials": 4,
                                                "prune_startup": 2, "sampler_seed": 7})
    procs = [multiprocessing.get_context("fork").Process(target=worker.worker, args=(cfg, i)) for i in range(workers)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
        assert p.exitcode == 0
    study = open_study(cfg, create=False)
    return [(t.number, t.state, t.params, t.value, sorted(t.intermediate_values)) for t in study.trials
            if t.state in (TrialState.COMPLETE, TrialState.PRUNED)]


@pytest.fixture
def fake_training(monkeypatch):
    monkeypatch.setattr(trial, "run_trial", fake_run_trial)
    random.seed()


@pytest.mark.slow  # three small studies, about 15 s
def test_a_windowed_study_is_the_same_with_one_worker_or_two_in_any_order(tmp_path, fake_training):
    one = run_study(tmp_path / "one", workers=1, window=2)
    two = run_study(tmp_path / "two", workers=2, window=2)
    again = run_study(tmp_path / "again", workers=2, window=2)
    assert len(one) == 10
    assert any(state == TrialState.PRUNED for _, state, *_ in one)  # the pruner had its say
    assert two == one and again == one


def test_a_workers_trials_collect_garbage_without_walking_what_was_there_before_them(tmp_path, monkeypatch):
    import gc

    seen = []

    def run_trial(trial_, exp, seeds, trial_dir, objective, warmup, command=""):
        seen.append(gc.get_freeze_count())  # the objects from before the trials: frozen, not walked by gc_after_trial
        return [100.0]

    monkeypatch.setattr(trial, "run_trial", run_trial)
    cfg = config.load("cartpole_dqn", tmp_path, {"trials": 2, "window": 0, "pruner": "none"})
    assert gc.get_freeze_count() == 0
    worker.worker(cfg, 0, say=lambda line: None)
    assert len(seen) == 2 and all(n > 10_000 for n in seen), seen  # torch and SB3 alone are far more
    assert gc.get_freeze_count() == 0  # unfrozen again for the command that ran the worker
    # a command that froze objects of its own keeps them frozen (gc.unfreeze would thaw everything)
    gc.freeze()
    try:
        mine = gc.get_freeze_count()
        worker.worker(cfg, 0, say=lambda line: None)
        assert gc.get_freeze_count() >= mine
    finally:
        gc.unfreeze()


@pytest.mark.slow  # two small studies
def test_without_a_window_the_workers_draw_other_trials(tmp_path, fake_training):
    one = run_study(tmp_path / "one", workers=1, window=0)
    two = run_study(tmp_path / "two", workers=2, window=0)
    assert [params for _, _, params, *_ in two] != [params for _, _, params, *_ in one]


def test_a_trial_sees_the_finished_trials_a_window_back_and_those_between_as_running(tmp_path):
    study = optuna.create_study()
    for x in range(3):
        study.enqueue_trial({"x": float(x)})
        study.optimize(lambda t: t.suggest_float("x", 0, 9), n_trials=1)
    running = study.ask({"x": optuna.distributions.FloatDistribution(0, 9)})
    running.set_user_attr(schedule.DRAWN, "c")
    fresh = study.ask()
    trials = study.get_trials(deepcopy=False)
    assert schedule.ready(trials, fresh.number, 2)  # trial 2 finished, trial 3 drawn
    assert not schedule.ready(trials, fresh.number + 1, 3)  # for trial 5: trial 4 runs but has drawn nothing yet
    seen = {t.number: t.state for t in schedule.history(trials, fresh.number, 3)}
    assert seen == {0: TrialState.COMPLETE, 1: TrialState.COMPLETE, 2: TrialState.RUNNING, 3: TrialState.RUNNING,
                    4: TrialState.RUNNING}
    assert [t.number for t in schedule.view(study, fresh.number, 3, finished_only=True).get_trials()] == [0, 1]


def test_a_window_is_refused_with_hyperband_and_must_be_a_whole_number():
    from harness.common.errors import UserError

    with pytest.raises(UserError, match=r"\[tune\] pruner hyperband with \[tune\] window = 4: Hyperband's brackets"):
        config.resolve_settings({"pruner": "hyperband"}, {})
    with pytest.raises(UserError, match=r"--pruner hyperband with \[tune\] window = 4: .* \(--window 0\)"):
        config.resolve_settings({}, {"pruner": "hyperband"})
    with pytest.raises(UserError, match=r"\[tune\] window must be an integer >= 0"):
        config.resolve_settings({"window": -1}, {})
    assert config.resolve_settings({"pruner": "hyperband", "window": 0}, {}).window == 0


def test_the_report_says_how_the_trials_were_scheduled_and_what_waiting_cost():
    from harness.tuning.report import schedule_words

    study = optuna.create_study()
    assert schedule_words(study).startswith("Free schedule")  # a study made before the window existed
    study.set_user_attr("window", "4")
    for waited in (1.5, None, 2.25):
        t = study.ask()
        if waited:
            t.set_user_attr("waited_s", waited)
        study.tell(t, 1.0)
    assert schedule_words(study) == ("In order, window 4: each trial was drawn and judged on the trials up to 4 "
                                     "numbers before it, finished (the same study with any number of workers); "
                                     "2 trials waited for their turn, 3.8 s in all.")


def test_more_workers_than_the_window_are_told_they_will_wait():
    from harness.tuning.pipeline import idle_workers_words

    assert idle_workers_words(4, 2) is None and idle_workers_words(2, 2) is None and idle_workers_words(0, 8) is None
    said = idle_workers_words(2, 3)
    assert said is not None and "up to 1 worker(s) at a time will wait their turn" in said and "--window 3" in said
