"""Tuning: search spaces, objectives, seeds, a real tiny study resumed, zombie recovery, bad input."""
import json
import os
import re
import time

import optuna
import pandas as pd
import pytest
from conftest import ROOT, run_here, run_main
from optuna.trial import TrialState

from harness.common.dotted import nest
from harness.common.errors import UserError
from harness.experiment import build_experiment
from harness.experiment.seeds import RACING_SEED_BASE, TUNING_SEED_BASE, trial_seeds
from harness.tuning import config
from harness.tuning.objective import Objective, parse_objective
from harness.tuning.space import check_space, parse_space
from harness.tuning.study import open_study, recover_zombies

# 16 gradient steps per update, not cartpole_dqn's 128: these tests check the study, its stages and files, not learning
TINY = ["--no-full-budget", "--no-ablation", "--timesteps", "600", "--set", "eval_freq=200", "--set", "eval_episodes=2", "--set", "final_eval_episodes=2",
        "--set", "learning_starts=100", "--seeds-per-trial", "2", "--top-k", "1", "--validation-seeds", "0-1",
        "--workers", "2", "--pruner", "none", "--race", "2", "--race-seeds", "2"]


def test_space_parses_every_kind_and_checks_names():
    space = parse_space({"learning_rate": {"log_uniform": [1e-5, 5e-2]}, "gamma": {"uniform": [0.9, 0.99]},
                         "batch_size": {"choice": [32, 64]}, "train_freq": {"int": [1, 8], "step": 1},
                         "policy_kwargs": {"net_arch": {"choice": [[32], [64, 32]]},
                                           "activation_fn": {"choice": ["relu", "tanh"]}}})
    assert {p.name for p in space} == {"learning_rate", "gamma", "batch_size", "train_freq",
                                       "policy_kwargs.net_arch", "policy_kwargs.activation_fn"}
    check_space(build_experiment("cartpole_dqn"), space)
    assert nest({"policy_kwargs.net_arch": [64], "gamma": 0.9}) == {"policy_kwargs": {"net_arch": [64]}, "gamma": 0.9}


def test_one_minus_log_uniform_draws_1_minus_gamma_on_a_log_scale_and_holds_the_baseline():
    # RL Zoo's prior for gamma (one_minus_gamma log-uniform): half the draws of [0.97, 0.9999] above 0.9983, where a
    # uniform draw puts 7%; stored as one_minus_gamma, decoded back to gamma everywhere, trial 0's 0.99 exactly
    import optuna

    from harness.tuning.baseline import baseline_values, optuna_params
    from harness.tuning.space import decode, sample

    space = parse_space({"gamma": {"one_minus_log_uniform": [0.97, 0.9999]}})
    exp = build_experiment("cartpole_dqn")
    check_space(exp, space)
    own, problems = baseline_values(exp, space)
    assert problems == [] and own == {"gamma": 0.99}
    stored = optuna_params(space, own)
    assert list(stored) == ["one_minus_gamma"] and stored["one_minus_gamma"] == pytest.approx(0.01)
    assert decode(space, stored) == {"gamma": 0.99}
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    drawn = []
    for _ in range(400):
        trial = study.ask()
        drawn.append(sample(trial, space)["gamma"])
        assert decode(space, trial.params) == {"gamma": drawn[-1]}
    assert all(0.97 <= g <= 0.9999 for g in drawn)
    assert 0.4 < sum(g > 0.9983 for g in drawn) / len(drawn) < 0.6
    uniform = parse_space({"gamma": {"uniform": [0.97, 0.9999]}})
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    assert sum(sample(study.ask(), uniform)["gamma"] > 0.9983 for _ in range(400)) / 400 < 0.15
    with pytest.raises(UserError, match="needs high < 1"):
        parse_space({"gamma": {"one_minus_log_uniform": [0.9, 1.0]}})


def test_a_joint_choice_sets_its_parameters_together_and_holds_the_baseline():
    import optuna

    from harness.tuning.baseline import baseline_values, optuna_params
    from harness.tuning.space import decode, sample

    space = parse_space({"train_freq,gradient_steps": {"choice": [[256, 128], [4, 1], [4, 4]]},
                         "gamma": {"uniform": [0.9, 0.99]}})
    exp = build_experiment("cartpole_dqn")
    check_space(exp, space)
    own, problems = baseline_values(exp, space)
    assert problems == [] and own["train_freq,gradient_steps"] == [256, 128]
    stored = optuna_params(space, own)
    assert stored["train_freq,gradient_steps"] == "[256, 128]"  # Optuna stores the choice by its JSON label
    assert decode(space, stored) == {"train_freq": 256, "gradient_steps": 128, "gamma": 0.99}
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=3))
    drawn = [sample(study.ask(), space) for _ in range(12)]
    assert {(d["train_freq"], d["gradient_steps"]) for d in drawn} <= {(256, 128), (4, 1), (4, 4)}
    assert all("train_freq,gradient_steps" not in d for d in drawn)
    outside = parse_space({"train_freq,gradient_steps": {"choice": [[4, 1], [8, 8]]}})
    assert "is not in the choices" in baseline_values(exp, outside)[1][0]
    with pytest.raises(UserError, match="gradient_steps: expected an integer"):
        check_space(exp, parse_space({"train_freq,gradient_steps": {"choice": [[4, "many"]]}}))


@pytest.mark.parametrize("table,message", [
    ({}, "no [search] table"),
    ({"batch_size": {"choice": []}}, "non-empty list"),
    ({"gamma": {"uniform": [0.99, 0.9]}}, "low 0.99 > high 0.9"),
    ({"gamma": {"normal": [0, 1]}}, "give exactly one of"),
    ({"learning_rate": {"log_uniform": [0, 1]}}, "needs low > 0"),
    ({"gamma": 0.9}, "expected a table"),
    ({"batch_size": {"int": [1.5, 4]}}, "int bounds must be integers"),
    ({"train_freq,gradient_steps": {"choice": [[4, 1], [8]]}}, "needs each choice a list of 2 values"),
    ({"train_freq,gradient_steps": {"int": [1, 8]}}, "are a joint choice"),
])
def test_bad_spaces(table, message):
    with pytest.raises(UserError) as info:
        parse_space(table)
    assert message in str(info.value)


@pytest.mark.parametrize("table,message", [
    ({"learning_rat": {"uniform": [1e-4, 1e-3]}}, "unknown hyperparameter 'learning_rat'"),
    ({"policy_kwargs": {"activation_fn": {"choice": ["relu", "swish"]}}}, "unknown name 'swish'"),
    ({"batch_size": {"choice": [32, "big"]}}, "batch_size: expected an integer"),
    # a bound outside the values the hyperparameter can take: refused when the study loads, not at that trial
    ({"gamma": {"uniform": [0.9, 1.01]}}, "[search] gamma: gamma = 1.01 is outside the values it can take"),
    ({"batch_size": {"int": [0, 64]}}, "[search] batch_size: batch_size = 0 is outside"),
])
def test_space_values_are_checked_against_the_algorithm(table, message):
    with pytest.raises(UserError) as info:
        check_space(build_experiment("cartpole_dqn"), parse_space(table))
    assert message in str(info.value)


def test_objective_metrics():
    curve = pd.DataFrame({"timesteps": [1000, 2000, 3000, 4000], "mean_return": [10.0, 20.0, 30.0, 60.0]})
    assert Objective("last_evals", 3).of_curve(curve) == pytest.approx(110 / 3)
    assert Objective("mean_evals").of_curve(curve) == pytest.approx(30)
    assert Objective("final").of_curve(curve, {"mean_return": 7.0}) == 7.0
    with pytest.raises(UserError, match="metric must be one of"):
        parse_objective({"metric": "best"})
    with pytest.raises(UserError, match="direction"):
        parse_objective({"direction": "up"})


def test_trial_seeds_are_deterministic_and_disjoint_from_validation():
    a = trial_seeds("cartpole_dqn", 7, 3)
    assert a == trial_seeds("cartpole_dqn", 7, 3) and len(set(a)) == 3
    assert a != trial_seeds("cartpole_dqn", 8, 3) and a != trial_seeds("other", 7, 3)
    assert min(a) >= TUNING_SEED_BASE


def finished(study):
    return [t for t in study.trials if t.state in (TrialState.COMPLETE, TrialState.PRUNED)]


@pytest.mark.slow
def test_tiny_study_runs_resumes_and_exports_a_usable_best_toml(results, monkeypatch, capsys):
    # one seed per trial: trained in the tuning worker's own process, as make run's are (the pinned tiny study's
    # trials have two seeds, in lock-step)
    proc = run_here("harness.tune", "cartpole_dqn", "--trials", "3", *TINY, "--seeds-per-trial", "1", results=results,
                    monkeypatch=monkeypatch, capsys=capsys)  # its workers are processes of their own
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Warning" not in proc.stdout + proc.stderr  # Optuna's importance caveats go into report.md
    out = results / "studies" / "cartpole_dqn"
    for name in ("best.toml", "trials.csv", "report.md", "journal.log", "optimization_history.png"):
        assert (out / name).is_file(), name
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(out / "journal.log")))
    study = optuna.load_study(study_name="cartpole_dqn", storage=storage)
    first = {t.number: t.value for t in finished(study)}
    assert len(first) == 3
    for t in finished(study):
        assert len(t.user_attrs["seed_values"]) == 1 and min(t.user_attrs["seeds"]) >= TUNING_SEED_BASE
        assert t.value == pytest.approx(t.user_attrs["seed_values"][0])
    cost = json.loads((out / "cost.json").read_text())
    assert cost["commands"] == 1 and cost["total_seconds"] == pytest.approx(sum(cost["stage_seconds"].values()), abs=0.2)

    again = run_here("harness.tune", "cartpole_dqn", "--trials", "5", *TINY, "--seeds-per-trial", "1", results=results,
                     monkeypatch=monkeypatch, capsys=capsys)
    assert again.returncode == 0, again.stdout + again.stderr
    study = optuna.load_study(study_name="cartpole_dqn", storage=storage)
    numbers = [t.number for t in finished(study)]
    assert len(numbers) == 5 and len(set(numbers)) == 5            # nothing lost, nothing repeated
    assert {t.number: t.value for t in finished(study) if t.number in first} == first
    # the study's wall is both commands' (it was the last command's alone: a resumed study looked cheap)
    resumed = json.loads((out / "cost.json").read_text())
    assert resumed["commands"] == 2 and resumed["stage_seconds"]["trials"] > cost["stage_seconds"]["trials"]
    assert resumed["total_seconds"] > cost["total_seconds"] and "over the 2 commands that worked on it" in again.stdout

    best = (out / "best.toml").read_text()
    import tomllib

    data = tomllib.loads(best)
    assert data["validation"]["seeds"] == [0, 1] and len(data["validation"]["ci95"]) == 2
    assert "policy_kwargs" in data["hyperparams"] and data["experiment"]["total_timesteps"] == 600
    report = (out / "report.md").read_text()
    assert report.splitlines()[2] == "## Did tuning help?" and "Validated on fresh seeds" in report
    assert "Exploratory: the claim of lecture notes 004" in report and "not a test" in report
    assert "Not measured at the study file's own budget (50,000 steps" in report  # --no-full-budget, said so
    validated = json.loads((out / "validation.json").read_text())["validated"]
    best_is_baseline = max(validated, key=lambda v: v["mean"])["baseline"]  # best.toml holds the higher validated
    assert data["validation"]["winner"] == ("baseline" if best_is_baseline else "tuned")
    assert data["validation"]["score"] == max(v["mean"] for v in validated) and "verdict" in data["validation"]
    baseline = study.trials[0]
    assert baseline.user_attrs["baseline"] and baseline.params["exploration_fraction"] == 0.16  # the study file's
    assert "Traceback" not in proc.stdout + proc.stderr

    # validation trains its own runs in the study's folder, never results/runs (where published runs live)
    assert len(list((out / "validation" / "runs").glob("cartpole_dqn/*/seed_*/complete"))) >= 2 * 2
    assert not (results / "runs").exists()
    # best.toml feeds harness.train directly
    train = run_here("harness.train", "cartpole_dqn", "--params", str(out / "best.toml"), "--seeds", "0",
                     "--set", "eval_freq=200", "--set", "eval_episodes=2", "--set", "final_eval_episodes=2",
                     results=results, monkeypatch=monkeypatch, capsys=capsys)
    assert train.returncode == 0, train.stderr
    assert "already complete" not in train.stdout and "seed 0: final return" in train.stdout, train.stdout
    assert len(list((results / "runs" / "cartpole_dqn").glob("*/seed_0/complete"))) == 1

    report_only = run_here("harness.tune", "cartpole_dqn", "--report", *TINY, "--seeds-per-trial", "1",
                           results=results, monkeypatch=monkeypatch, capsys=capsys)
    assert report_only.returncode == 0 and "top trials" in report_only.stdout
    assert len(finished(optuna.load_study(study_name="cartpole_dqn", storage=storage))) == 5

    # the race (--race 2 --race-seeds 2): the leading tuned trials on the same racing seeds, and the one validated
    # is the race's winner, not the best trial by tuning value
    race = json.loads((out / "race.json").read_text())
    assert len(race["seeds"]) == 2 and min(race["seeds"]) >= RACING_SEED_BASE
    assert race["entrants"] and all(len(e["values"]) == 2 for e in race["entrants"])
    means = [e["mean"] for e in race["entrants"]]
    assert means == sorted(means, reverse=True)
    validation = json.loads((out / "validation.json").read_text())["validated"]
    assert [v["trial"] for v in validation if not v["baseline"]] == [race["entrants"][0]["trial"]]
    report = (out / "report.md").read_text()
    assert "## The race" in report and "(chosen)" in report
    assert len(list((out / "race" / "runs").glob("cartpole_dqn/*/seed_*/complete"))) >= 2 * len(race["entrants"])
    # one budget story: what best.toml trains, said in the report and in best.toml, and what it records
    assert ("trains what was validated here: 600 steps per run, evaluated every 200 steps on 2 episodes "
            "(10 evaluation envs)") in report
    assert data["experiment"]["eval_envs"] == 10 and data["experiment"]["eval_freq"] == 200
    assert "which trains 600 steps per run" in best
    # importances from a handful of trials carry their caveat
    assert "complete trials are too few to rank parameters" in report

    # harness.perf tuning-power reads a finished study back (here this one, as sampler seed 0 of "current")
    from harness.perf.power import power_section, study_folder

    power = tmp_path_factory_dir(results) / "power"
    study_folder(power, "current", 0).parent.mkdir(parents=True)
    study_folder(power, "current", 0).symlink_to(out)
    lines: list[str] = []
    rows = power_section([0], ["current"], power, lines.append)
    assert len(rows) == 1 and rows[0].reused and rows[0].seeds == [0, 1]
    row = next(line for line in lines if line.startswith("| current | 0 |"))
    assert "(reused)" in row and f"{rows[0].env_steps:,}" in row and rows[0].env_steps > 0
    summary = next(line for line in lines if line.startswith("- current: tuning helped in "))
    helped = int(rows[0].answer == "better")
    assert f"in {helped} of 1 sampler seeds (exact 95% CI of the rate [{0.03 if helped else 0.0:.2f}, " in summary

    # validated again on more seeds (as harness.perf tuning-power does to a finished study asked for other ones):
    # its trials and race are read back, only the runs on the new seed are trained, and asking for the first seeds
    # again reads the first verdict back
    first_verdict = json.loads((out / "validation.json").read_text())["validated"]
    runs = out / "validation" / "runs"
    kept = {p: p.stat().st_mtime_ns for p in runs.glob("cartpole_dqn/*/seed_*/complete")}
    more = run_here("harness.tune", "cartpole_dqn", "--trials", "5", *TINY, "--seeds-per-trial", "1",
                    "--validation-seeds", "0-2", results=results, monkeypatch=monkeypatch, capsys=capsys)
    assert more.returncode == 0, more.stdout + more.stderr
    validated = json.loads((out / "validation.json").read_text())["validated"]
    assert all(v["seeds"] == [0, 1, 2] for v in validated)
    assert {p: p.stat().st_mtime_ns for p in kept} == kept           # the runs on seeds 0-1 read back, not retrained
    assert len(list(runs.glob("cartpole_dqn/*/seed_2/complete"))) == len(validated)
    assert len(finished(optuna.load_study(study_name="cartpole_dqn", storage=storage))) == 5  # no trial added
    with pytest.raises(UserError, match=r"validated on seeds \[0, 1, 2\], not \[0, 1\]: run without --no-run"):
        power_section([0], ["current"], power, lines.append, run=False, validation_seeds=[0, 1])
    back = run_here("harness.tune", "cartpole_dqn", "--trials", "5", *TINY, "--seeds-per-trial", "1",
                    results=results, monkeypatch=monkeypatch, capsys=capsys)
    assert back.returncode == 0 and json.loads((out / "validation.json").read_text())["validated"] == first_verdict
    # and the table counts that verdict's runs, not the seed-2 runs the folder also holds
    again_rows = power_section([0], ["current"], power, [].append, run=False, validation_seeds=[0, 1])
    assert again_rows[0].env_steps == rows[0].env_steps and again_rows[0].cpu_seconds == rows[0].cpu_seconds


def tmp_path_factory_dir(results):
    return results.parent


def test_zombie_trials_are_failed_and_requeued(tmp_path):
    base = build_experiment("cartpole_dqn", timesteps=600)
    table = {"gamma": {"uniform": [0.9, 0.99]}}
    spec = config.StudySpec(name="z", base=base, params=parse_space(table), search_table=table, objective=Objective(),
                            baseline={}, baseline_note="", enqueued={}, file_budget=600, ablation=None)
    cfg = config.TuneConfig(spec, config.TuneSettings(), study_dir=tmp_path)
    study = open_study(cfg)
    trial = study.ask()
    trial.suggest_float("gamma", 0.9, 0.99)
    import socket
    import subprocess
    import sys

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    trial.set_user_attr("host", socket.gethostname())
    trial.set_user_attr("pid", int(dead.stdout))
    live = study.ask()
    live.set_user_attr("host", socket.gethostname())
    live.set_user_attr("pid", os.getpid())
    assert recover_zombies(study) == [trial.number]
    states = {t.number: t.state for t in study.get_trials()}
    assert states[trial.number] == TrialState.FAIL and states[live.number] == TrialState.RUNNING
    waiting = study.get_trials(states=(TrialState.WAITING,))
    assert len(waiting) == 1 and waiting[0].system_attrs["fixed_params"] == trial.params  # queued again


@pytest.mark.slow
@pytest.mark.xdist_group("tiny_study")  # the study is made once, in the process that runs both
def test_study_with_baseline_verdict_full_budget_and_ablation(tiny_study):
    out = tiny_study
    results = out.parent.parent
    report = (out / "report.md").read_text()
    lines = report.splitlines()
    assert lines[2] == "## Did tuning help?" and lines[4].startswith("**") and "difference" in lines[4]
    assert "At the study file's own budget (1,200 steps" in report
    assert "| baseline (study file) | 0 |" in report  # the baseline is trial 0 and is validated
    assert "## The claim, tested by ablation" in report
    assert "| best tuned | policy_kwargs.net_arch | [64] | [16] |" in report
    assert "| best tuned | the full claim | all claimed values | as validated |" in report
    validation = json.loads((out / "validation.json").read_text())
    assert [v["budget"] for v in validation["full_budget"]] == [1200, 1200]
    assert sum(v["baseline"] for v in validation["validated"]) == 1
    cells = json.loads((out / "ablation.json").read_text())["cells"]
    assert {c["label"] for c in cells} >= {"as validated", "policy_kwargs.net_arch = [64]",
                                          "policy_kwargs.net_arch = [16]", "the full claim"}
    assert all(len(c["values"]) == 5 for c in cells)
    ablation_runs = list((out / "ablation" / "runs").glob("tiny_pinned/*/seed_*/complete"))
    assert {p.parent.name for p in ablation_runs} == {f"seed_{s}" for s in range(100, 105)}
    assert not (results / "runs").exists()


def test_a_study_whose_budget_leaves_no_trained_evaluation_is_refused(results, monkeypatch, capsys):
    proc = run_here("harness.tune", "cartpole_dqn", "--trials", "3", "--timesteps", "1500", results=results,
                    monkeypatch=monkeypatch, capsys=capsys)  # refused before anything runs: in this process
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert ("1,500 steps with eval_freq 2,000 leave 0 evaluation(s) after training starts" in proc.stderr
            and "--set eval_freq=" in proc.stderr)
    assert not any(results.rglob("*"))


def test_objective_never_counts_an_untrained_evaluation():
    import pandas as pd

    curve = pd.DataFrame({"timesteps": [0, 500, 1000, 1500, 2000], "mean_return": [300.0, 9.0, 20.0, 40.0, 60.0]})
    assert Objective(metric="last_evals", last=3).of_curve(curve, trained_after=1000) == pytest.approx(50.0)
    assert Objective(metric="mean_evals").of_curve(curve) == pytest.approx((9 + 20 + 40 + 60) / 4)  # step 0 dropped
    with pytest.raises(ValueError, match="no evaluation after training started"):
        Objective().of_curve(curve.iloc[:2], trained_after=1000)


def test_the_baseline_must_be_a_point_of_the_space_or_the_study_says_why():
    from harness.tuning.baseline import baseline_values, explain

    base = build_experiment("cartpole_dqn")
    values, problems = baseline_values(base, parse_space({"exploration_fraction": {"choice": [0.02, 0.16]},
                                                          "policy_kwargs.activation_fn": {"choice": ["tanh", "relu"]},
                                                          "learning_rate": {"log_uniform": [1e-4, 1e-2]}}))
    assert values == {"exploration_fraction": 0.16, "policy_kwargs.activation_fn": "relu",  # SB3's default
                      "learning_rate": 2.3e-3} and not problems
    _, problems = baseline_values(base, parse_space({"exploration_fraction": {"choice": [0.02, 0.05]},
                                                     "learning_rate": {"log_uniform": [1e-2, 5e-2]}}))
    assert problems == ["exploration_fraction = 0.16 is not in the choices [0.02, 0.05]",
                        "learning_rate = 0.0023 is not in log_uniform [0.01, 0.05]"]
    assert "validation still retrains that configuration" in explain(problems)


@pytest.mark.slow
def test_one_of_two_workers_killed_on_the_journal_file_the_survivor_finishes(results):
    from conftest import SLEEPY, assert_survivor_finished_the_budget, kill_one_of_two_tuning_workers

    outcome = kill_one_of_two_tuning_workers(None, results, "survive", 4,  # trials only: no race, no validation
                                             [*TINY, *SLEEPY, "--race", "0", "--top-k", "0",
                                              "--seeds-per-trial", "1"])
    assert_survivor_finished_the_budget(outcome, 4)
    assert f"waiting for trial {outcome['killed']}" in outcome["stdout"]  # it said what it was waiting for
    print("kill test (journal file):", {t.number: (t.state.name, t.value) for t in outcome["study"].get_trials()})


@pytest.mark.parametrize("args,message", [
    (["cartpol_dqn"], "unknown experiment"),
    (["cartpole_dqn", "--workers", "0"], "--workers must be >= 1"),
    (["cartpole_dqn", "--stage-workers", "0"], "--stage-workers must be >= 1"),
    (["cartpole_dqn", "--trials", "0"], "--trials must be an integer >= 1"),
    (["cartpole_dqn", "--storage", "not a url"], "is not a storage URL"),
    (["cartpole_dqn", "--storage", "nosuchdb://x"], "cannot open storage"),
    (["cartpole_dqn", "--report"], "no study 'cartpole_dqn'"),
    (["cartpole_dqn_book"], "no [search] table"),
    (["cartpole_dqn", "--validation-seeds", "10000000"], "validation seeds must be below"),
    (["cartpole_dqn", "--race-seeds", "1"], "--race-seeds must be an integer >= 2"),
    (["cartpole_dqn", "--validation-seeds", "5"], "--validation-seeds must name at least 2 seeds"),  # ran 25 min, then could say nothing
    (["cartpole_dqn", "--race", "-1"], "--race must be an integer >= 0"),
    (["cartpole_dqn", "--race-keep", "4"], "--race-keep must be 0 (no cut: every candidate races every seed) or an "
                                           "integer from 1 to race - 1 (3), got 4"),
    (["cartpole_dqn", "--prune-warmup", "-5"], "--prune-warmup must be an integer >= 0"),
    (["cartpole_dqn", "--sampler-seed", "-1"], "--sampler-seed must be an integer >= 0"),  # was numpy's traceback
    (["cartpole_dqn", "--seeds-after-startup", "0"], "--seeds-after-startup must be an integer >= 1"),
])
def test_bad_tune_input(args, message, results, monkeypatch, capsys):
    from harness.tune import main

    code, out, err = run_main(main, *args, results=results, monkeypatch=monkeypatch, capsys=capsys)
    assert code == 2, out + err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert [p for p in results.rglob("*") if p.is_file()] == []  # nothing written (not even an empty journal)


@pytest.mark.slow
def test_direction_contradicting_the_stored_study_is_refused(results, tmp_path, monkeypatch, capsys):
    study_file = tmp_path / "mystudy.toml"
    text = (ROOT / "studies" / "cartpole_dqn.toml").read_text()
    study_file.write_text(text)
    ok = run_here("harness.tune", str(study_file), "--trials", "1", *TINY, "--race", "0", "--top-k", "0",
                  "--workers", "1", results=results, monkeypatch=monkeypatch, capsys=capsys)  # the trial stored is all it needs
    assert ok.returncode == 0, ok.stderr
    journal = results / "studies" / "mystudy" / "journal.log"
    before = journal.read_bytes()
    # refused before anything runs, so in this process (the command's main)
    study_file.write_text(text.replace('direction = "maximize"', 'direction = "minimize"'))
    bad = run_here("harness.tune", str(study_file), "--trials", "2", *TINY, results=results, monkeypatch=monkeypatch,
                   capsys=capsys)
    assert bad.returncode == 2 and "was created to maximize" in bad.stderr
    study_file.write_text(text.replace("batch_size = {choice = [32, 64, 128]}", "batch_size = {choice = [16]}"))
    bad = run_here("harness.tune", str(study_file), "--trials", "2", *TINY, results=results, monkeypatch=monkeypatch,
                   capsys=capsys)
    assert bad.returncode == 2 and "different search space" in bad.stderr
    assert journal.read_bytes() == before


def test_every_learnable_experiment_ships_a_valid_search_space():
    from harness.experiment import experiment_names, load_experiment_file

    learnable = {"dqn", "a2c", "ppo", "qlearning", "epsilon_greedy"}
    # a lecture's run as written: the values it gives are the point, not a search around them
    as_written = {"cartpole_dqn_book", "flagfire_qlearning", "flagfire_qlearning_cs188", "mountaincar_qlearning_notes"}
    checked = 0
    for name in experiment_names():
        exp, others = load_experiment_file(name)
        if exp.algo not in learnable or name in as_written:
            continue
        assert "search" in others, name
        check_space(exp, parse_space(others["search"]))
        checked += 1
    assert checked >= 20


def test_enqueue_claim_is_trial_1_and_must_be_a_point_of_the_space(tmp_path):
    """[tune] enqueue = ["claim"]: trial 0 the study file's configuration, trial 1 the lecture notes' claim on top of
    it, both queued before the sampler draws; a claim the space cannot hold is refused in one line."""
    cfg = config.load("cartpole_dqn", tmp_path, {})
    assert cfg.settings.enqueue == ["claim"]
    study = open_study(cfg)
    waiting = study.get_trials(states=(TrialState.WAITING,))
    assert [t.user_attrs for t in waiting] == [{"baseline": True}, {"enqueued": "claim"}]
    claim = waiting[1].system_attrs["fixed_params"]
    assert claim == {**waiting[0].system_attrs["fixed_params"], "policy_kwargs.net_arch": "[64]",
                     "policy_kwargs.activation_fn": "tanh", "learning_rate": 0.02, "exploration_fraction": 0.061}
    assert claim["batch_size"] == 64  # not a factor of the claim: the study file's own value
    assert config.load("cartpole_dqn", tmp_path, {"enqueue": []}).spec.enqueued == {}

    text = (ROOT / "studies" / "cartpole_dqn.toml").read_text()
    for old, new, message in [
        ('learning_rate = {log_uniform = [1e-5, 5e-2]}', 'learning_rate = {log_uniform = [1e-5, 1e-2]}',
         "the claim's learning_rate = 0.02 is outside its [search] range"),
        ('policy_kwargs.activation_fn = {choice = ["relu", "tanh", "sigmoid"]}\n', '',
         "policy_kwargs.activation_fn is not searched"),
        ('enqueue = ["claim"]', 'enqueue = ["best"]', "[tune] enqueue must be a list of claim"),
    ]:
        assert old in text
        path = tmp_path / "enq.toml"
        path.write_text(text.replace(old, new))
        with pytest.raises(UserError, match=re.escape(message)):
            config.load(str(path), tmp_path, {})


def test_a_study_made_before_a_field_was_added_is_joined_not_refused(tmp_path):
    """A study stored before `total_episodes` existed (its base experiment has no such key) is the same experiment
    at the field's old value: resuming it or `--report` works; a real difference is still refused."""
    cfg = config.load("cartpole_dqn", tmp_path, {})
    study = open_study(cfg)
    base = json.loads(study.user_attrs["base_experiment"])
    assert base.pop("total_episodes") == 0
    study.set_user_attr("base_experiment", json.dumps(base, sort_keys=True))
    open_study(cfg)  # joined
    study.set_user_attr("base_experiment", json.dumps({**base, "eval_episodes": 3}, sort_keys=True))
    with pytest.raises(UserError, match="different base experiment"):
        open_study(cfg)


def test_a_bad_tune_table_value_names_the_file_key_not_a_flag(tmp_path):
    """A bad value in [tune] is blamed on the key that holds it; the same value given as a flag, on the flag."""
    text = (ROOT / "studies" / "cartpole_dqn.toml").read_text()
    path = tmp_path / "many.toml"
    path.write_text(text.replace("trials = 32", 'trials = "many"'))
    with pytest.raises(UserError, match=re.escape("[tune] trials must be an integer >= 1, got 'many'")):
        config.load(str(path), tmp_path, {})
    with pytest.raises(UserError, match=re.escape("--trials must be an integer >= 1, got 0")):
        config.load("cartpole_dqn", tmp_path, {"trials": 0})


def test_every_tune_flag_is_a_documented_settings_field():
    """The flags are made from TuneSettings: each field's docstring is its --help, and each flag overrides its field."""
    from harness.tune import make_parser

    parser = make_parser()
    docs = config.field_docs(config.TuneSettings)
    flags = {a.dest: a for a in parser._actions}
    for name in config.FIELDS:
        if name == "experiment":
            assert name not in flags  # set through --set, not a flag
            continue
        assert name in flags and docs[name] and flags[name].help.startswith(docs[name]), name
    args = vars(parser.parse_args(["cartpole_dqn", "--seeds-per-trial", "2", "--no-ablation", "--enqueue", "none"]))
    s = config.resolve_settings({"trials": 5}, args)
    assert (s.seeds_per_trial, s.ablation, s.enqueue, s.trials) == (2, False, [], 5)


@pytest.mark.slow
@pytest.mark.xdist_group("tiny_study")
def test_the_tiny_study_makes_the_pinned_numbers_digit_for_digit(tiny_study):
    """A one-worker study's numbers depend on its seeds, not on the code's shape: every trial, race, validation and
    ablation figure and report.md of the tiny study (tests/pinned.py) are those pinned in tests/data/tiny_study.json,
    made before the tuning room was rebuilt (`python -m tests.pinned write` makes it again)."""
    from pinned import DATA, study_numbers

    got = study_numbers(tiny_study)
    pinned = json.loads((DATA / "tiny_study.json").read_text())
    for key in ("trials", "race", "validation", "ablation", "best"):
        assert got[key] == pinned[key], key
    assert got["report"] == pinned["report"]


def test_a_tie_is_called_a_tie(tmp_path):
    """A baseline and a tuned pick that validate alike: best.toml keeps the study file's, and says it was a tie."""
    from harness.tuning.report import answer
    from harness.tuning.validation import Validated, Validation

    cfg = config.load("rooms_qlearning", tmp_path, {})

    def v(baseline):
        return Validated(trial=0 if baseline else 3, tuning_value=100.0, hyperparams={}, config_id="x",
                         seeds=[0, 1, 2], values=[100.0] * 3, mean=100.0, ci=(100.0, 100.0), baseline=baseline)

    said = answer(cfg, Validation([v(True), v(False)]))
    assert "No evidence that tuning helped" in said[2]
    assert said[4] == ("best.toml holds the study file's own configuration: the tuned one validated exactly as high "
                       "(a tie), and a tie keeps what the study file has.")


def test_candidates_are_the_n_best_distinct_tuned_trials_and_none_for_n_0():
    from optuna.distributions import FloatDistribution
    from optuna.trial import create_trial

    from harness.tuning.study import candidates

    params = parse_space({"gamma": {"uniform": [0.9, 0.99]}})
    study = optuna.create_study(direction="maximize")
    dist = {"gamma": FloatDistribution(0.9, 0.99)}
    for value, gamma, attrs in [(5.0, 0.95, {"baseline": True}), (9.0, 0.91, {}), (7.0, 0.92, {}), (8.0, 0.91, {})]:
        study.add_trial(create_trial(value=value, params={"gamma": gamma}, distributions=dist, user_attrs=attrs))
    assert candidates(study, params, 0) == []
    assert [c.trial for c in candidates(study, params, 2)] == [1, 2]  # trial 3 repeats trial 1's configuration
    assert [c.trial for c in candidates(study, params, 5)] == [1, 2]  # the baseline is never a candidate


@pytest.mark.parametrize("budget,expected", [("trials", 3), ("steps", 4)])
def test_a_steps_budget_counts_a_pruned_trial_as_the_share_of_a_run_it_trained(budget, expected, tmp_path,
                                                                               monkeypatch):
    # trials alternate pruned at step 300 of 600 (half a run) and complete; a budget of 3: three trials, or, counted
    # in env steps, 0.5 + 1 + 0.5 + 1 = 3 runs' worth after four
    from harness.tuning import worker
    from harness.tuning.study import budget_spent

    def fake_trial(trial, cfg):
        trial.suggest_float("gamma", 0.9, 0.99)
        if trial.number % 2 == 0:
            trial.report(1.0, 300)
            raise optuna.TrialPruned()
        return 2.0

    monkeypatch.setattr(worker, "train_trial", fake_trial)
    base = build_experiment("cartpole_dqn", timesteps=600)
    table = {"gamma": {"uniform": [0.9, 0.99]}}
    spec = config.StudySpec(name="b", base=base, params=parse_space(table), search_table=table, objective=Objective(),
                            baseline={}, baseline_note="", enqueued={}, file_budget=600, ablation=None)
    cfg = config.TuneConfig(spec, config.TuneSettings(trials=3, budget=budget), study_dir=tmp_path)
    worker.worker(cfg, say=lambda line: None)
    study = open_study(cfg)
    assert len(finished(study)) == expected and budget_spent(study, cfg) == 3
    assert [t.state for t in finished(study)][:2] == [TrialState.PRUNED, TrialState.COMPLETE]
    assert not [t for t in study.trials if t.state == TrialState.FAIL]  # nothing started that could not count
    text = worker.budget_text(study, cfg)
    assert text == ("3/3 trials finished" if budget == "trials"
                    else "4 trials finished, 3.0/3 full runs' worth of env steps")


def test_the_budget_is_trials_or_steps(tmp_path):
    with pytest.raises(UserError, match="unknown budget 'episodes'; allowed: trials, steps"):
        config.resolve_settings({"budget": "episodes"}, {})
    assert config.resolve_settings({}, {"budget": "steps"}).budget == "steps"


@pytest.mark.slow  # two runs on a worker process
def test_a_stage_says_how_far_it_is_with_an_eta(tmp_path, monkeypatch):
    """The race, validation and ablation said nothing for minutes (make run's race: 7.6 min); each run trained now
    says how many are done and what is left (at most every PROGRESS_SECONDS), a stage read back says nothing."""
    from harness.tuning import config, scoring

    monkeypatch.setattr(scoring, "PROGRESS_SECONDS", 0.0)
    cfg = config.load("rooms_qlearning", tmp_path, {})
    lines: list[str] = []
    scored = scoring.score(cfg, [cfg.base], [0, 1], "race", workers=1, report=lines.append)
    assert list(scored) == [cfg.base.config_id()] and scored[cfg.base.config_id()].seeds == [0, 1]
    assert [line.split(" · ")[0] for line in lines] == ["  race: 1/2 finished (1 trained, 0 already complete)",
                                                        "  race: 2/2 finished (2 trained, 0 already complete)"]
    assert "ETA" in lines[0], lines
    again: list[str] = []
    scoring.score(cfg, [cfg.base], [0, 1], "race", workers=1, report=again.append)
    assert again == []  # read back: nothing trained, nothing to say


def test_an_interrupted_stage_counts_in_the_studys_wall(tmp_path):
    """A command stopped in its validation and resumed: cost.json said the second command's minutes alone."""
    from harness.tuning.pipeline import LEDGER, Clock

    first = Clock(tmp_path / LEDGER)
    with first.stage("trials"):
        time.sleep(0.2)
    with pytest.raises(KeyboardInterrupt), first.stage("validation"):
        time.sleep(0.2)
        raise KeyboardInterrupt
    second = Clock(tmp_path / LEDGER)
    with second.stage("validation"):
        time.sleep(0.1)
    assert second.seconds == {"validation": pytest.approx(0.1, abs=0.1)}  # this command's
    study = second.study_seconds()
    assert study["trials"] == pytest.approx(0.2, abs=0.1) and study["validation"] == pytest.approx(0.3, abs=0.1)
    assert second.commands() == 2


@pytest.mark.slow
@pytest.mark.xdist_group("tiny_study")
def test_the_answer_is_on_disk_before_the_ablation_trains_and_a_stop_there_keeps_it(tiny_study, tmp_path,
                                                                                   monkeypatch):
    """make run's verdict comes with its report and best.toml once validation ends; the ablation (minutes more,
    and it cannot change the verdict) follows. Stopped in the ablation, the study keeps the answer and the same
    command finishes the ablation. On a copy of the tiny study without its ablation.json and report: the command
    resumes it (every run is there), so only the order of the writes is under test."""
    import contextlib
    import io
    import shutil

    from pinned import TINY_STUDY

    from harness.tune import main as tune
    from harness.tuning import ablation

    results = tmp_path / "results"
    shutil.copytree(tiny_study.parent.parent, results)
    out = results / "studies" / "tiny_pinned"
    finished = (out / "report.md").read_text()
    (out / "report.md").unlink()
    (out / "ablation.json").unlink()
    study_file = tmp_path / "tiny_pinned.toml"
    study_file.write_text(TINY_STUDY)
    seen: dict[str, str] = {}
    real = ablation.run_ablation

    def stopped(*args, **kwargs):
        seen["report"] = (out / "report.md").read_text()
        seen["best"] = (out / "best.toml").read_text()
        raise KeyboardInterrupt

    monkeypatch.setattr(ablation, "run_ablation", stopped)
    argv = [str(study_file), "--workers", "2", "--stage-workers", "2", "--results", str(results)]
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(io.StringIO()):
        code = tune(argv)
    assert code == 130
    lines = seen["report"].splitlines()
    assert lines[2] == "## Did tuning help?" and lines[4] == finished.splitlines()[4]  # the answer, as it will stay
    assert "## The claim, tested by ablation\n\nRunning when this report was written" in seen["report"]
    assert "[validation]" in seen["best"]
    said = printed.getvalue()
    assert "The answer, before the ablation" in said and "now the ablation of the claim" in said
    assert (out / "report.md").read_text() == seen["report"]  # the stop left the answer as it was
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert tune(argv + ["--report"]) == 0  # made again from the study's files: says what is missing
    again = (out / "report.md").read_text()
    assert again.splitlines()[4] == lines[4] and "Not run to its end (the claim (a wider hidden layer)" in again

    monkeypatch.setattr(ablation, "run_ablation", real)
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert tune(argv) == 0
    report = (out / "report.md").read_text()
    assert report.splitlines()[4] == lines[4]
    assert "Running when this report was written" not in report and "| best tuned | the full claim |" in report
    assert json.loads((out / "ablation.json").read_text())["cells"]


def test_the_top_trials_table_names_sb3s_hyperparameters_not_optunas_stored_keys():
    import optuna
    from rich.console import Console

    from harness.common import format as fmt
    from harness.tuning.pipeline import top_table
    from harness.tuning.space import sample

    space = parse_space({"gamma": {"one_minus_log_uniform": [0.97, 0.9999]},
                         "train_freq,gradient_steps": {"choice": [[256, 128], [4, 1]]}})
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.RandomSampler(seed=1))
    trial = study.ask()
    gamma = sample(trial, space)["gamma"]
    study.tell(trial, 100.0)
    console = Console(width=300, record=True)
    console.print(top_table(study, space))
    text = console.export_text()
    assert fmt.params({"gamma": gamma}) in text and ("train_freq=256" in text or "train_freq=4" in text)
    assert "one_minus_gamma" not in text and "train_freq,gradient_steps" not in text


def test_seeds_after_startup_gives_the_sampled_trials_more_seeds(results, monkeypatch, capsys):
    # trials 0-1 (trial 0 and the random start-up) on one seed, trial 2 on, where the sampler models the space, on
    # two; the study says so
    from harness.tuning.config import TuneSettings

    s = TuneSettings(seeds_per_trial=1, seeds_after_startup=2, startup_trials=12)
    assert [s.trial_seed_count(n) for n in (0, 11, 12, 31)] == [1, 1, 2, 2]
    assert s.seeds_words() == "1 seed per trial (2 from trial 12 on)"
    assert TuneSettings(seeds_per_trial=1).seeds_words() == "1 seed per trial"
    proc = run_here("harness.tune", "cartpole_dqn", "--trials", "3", *TINY, "--seeds-per-trial", "1",
                    "--seeds-after-startup", "2", "--startup-trials", "2", "--race", "0", "--top-k", "0",
                    results=results, monkeypatch=monkeypatch, capsys=capsys)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "1 seed per trial (2 from trial 2 on)" in proc.stdout
    out = results / "studies" / "cartpole_dqn"
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(out / "journal.log")))
    study = optuna.load_study(study_name="cartpole_dqn", storage=storage)
    assert {t.number: len(t.user_attrs["seeds"]) for t in finished(study)} == {0: 1, 1: 1, 2: 2}
    assert "1 seed per trial (2 from trial 2 on)" in (out / "report.md").read_text()
