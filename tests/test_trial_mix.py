"""`harness.perf trial-mix`: a finished study's trials counted by one searched dimension, from its journal."""
import optuna
import pytest
from optuna.distributions import CategoricalDistribution, FloatDistribution
from optuna.trial import TrialState, create_trial

from harness.common.errors import UserError
from harness.perf.power import place
from harness.perf.trial_mix import pooled, study_mix, trial_mix_section
from harness.tuning import scoring, validation
from harness.tuning.validation import Validated

SCHEDULE = "train_freq,gradient_steps"
CHOICES = CategoricalDistribution(["[256, 128]", "[1, 1]", "[4, 4]"])
LR = FloatDistribution(1e-5, 5e-2, log=True)


def _study(root, seed, trials, protocol="current"):
    """A tuning-power study folder: its journal holds `trials` as (schedule, state, value, user attrs); its
    validation.json validates trial 3 at 400 beside the baseline at 150."""
    from harness.perf.power import study_folder
    from harness.tuning.storage import make_storage

    out = study_folder(root, protocol, seed)
    study = optuna.create_study(study_name="cartpole_dqn", storage=make_storage(out, None), direction="maximize")
    for schedule, state, value, attrs in trials:
        study.add_trial(create_trial(
            state=state, value=value if state == TrialState.COMPLETE else None,
            intermediate_values={8000: value}, params={SCHEDULE: schedule, "learning_rate": 1e-3},
            distributions={SCHEDULE: CHOICES, "learning_rate": LR}, user_attrs=attrs))
    seeds = [20, 21, 22]
    pick = Validated(config_id="a", values=[390.0, 400.0, 410.0], mean=400.0, ci=[390.0, 410.0], trial=3,
                     tuning_value=300.0, hyperparams={}, seeds=seeds)
    base = Validated(config_id="b", values=[140.0, 150.0, 160.0], mean=150.0, ci=[140.0, 160.0], trial=0,
                     tuning_value=120.0, hyperparams={}, seeds=seeds, baseline=True)
    scoring.write(out / "validation.json", validation.encode(validation.Validation([pick, base])))
    return out


TRIALS = [("[256, 128]", TrialState.COMPLETE, 120.0, {"baseline": True}),   # trial 0: the study file's
          ("[256, 128]", TrialState.COMPLETE, 200.0, {"enqueued": "claim"}),  # trial 1: a prior
          ("[256, 128]", TrialState.PRUNED, 9.0, {}),
          ("[1, 1]", TrialState.COMPLETE, 300.0, {}),
          ("[1, 1]", TrialState.PRUNED, 10.0, {}),
          ("[256, 128]", TrialState.COMPLETE, 250.0, {})]


def test_the_sampler_s_trials_are_counted_by_the_dimension_without_trial_0_and_the_priors(tmp_path):
    mix = study_mix(_study(tmp_path, 10, TRIALS), 10, SCHEDULE)
    assert (mix.finished, mix.pruned, mix.trial0_value, mix.own_value) == (6, 2, 120.0, "[256, 128]")
    assert (mix.drawn_on_own, mix.pruned_on_own, len(mix.drawn)) == (2, 1, 4)  # trials 2 and 5 of 2-5
    assert (mix.pick_trial, mix.pick_value, mix.pick_score) == (3, "[1, 1]", 400.0)
    rows = {r.value: r for r in pooled([mix])}
    assert (rows["[256, 128]"].drawn, rows["[256, 128]"].pruned, rows["[256, 128]"].completed) == (2, 1, [250.0])
    assert (rows["[1, 1]"].drawn, rows["[1, 1]"].pruned, rows["[1, 1]"].picks) == (2, 1, [400.0])


def test_the_section_pools_the_studies_and_says_which_seeds_have_none(tmp_path):
    _study(tmp_path, 10, TRIALS)
    _study(tmp_path, 11, TRIALS)
    lines = []
    trial_mix_section([10, 11, 12], tmp_path, lines.append)
    text = "\n".join(lines)
    assert f"- current: not run at sampler seed 12: no finished study in {place(tmp_path)}" in text
    assert "| current | 10 | 6 (2) | 120.0 | 2 of 4 (1) | [1, 1] (3) | 400.0 |" in text
    assert "| [256, 128] | 4 | 50% | 2 (50%) | 250.0 | 250.0 | 0 |  |" in text  # pooled over 10 and 11
    assert "| [1, 1] | 4 | 50% | 2 (50%) | 300.0 | 300.0 | 2 | 400.0 |" in text


def test_a_dimension_the_study_does_not_search_is_one_line(tmp_path):
    with pytest.raises(UserError, match="--dimension 'gamma' is not searched by .*searched: learning_rate, "):
        study_mix(_study(tmp_path, 10, TRIALS), 10, "gamma")


def test_the_command_writes_its_section_and_refuses_an_unsearched_dimension_in_one_line(tmp_path, monkeypatch,
                                                                                     capsys):
    from conftest import run_main

    from harness.perf.command import main as perf_main

    _study(tmp_path / "power", 10, TRIALS)
    args = ["trial-mix", "--sampler-seeds", "10", "--power-dir", str(tmp_path / "power"), "--results", str(tmp_path)]
    code, out, err = run_main(perf_main, *args, "--dimension", "gama", monkeypatch=monkeypatch, capsys=capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "--dimension 'gama' is not searched" in err
    assert out == "" and not (tmp_path / "bench.md").exists()
    code, out, err = run_main(perf_main, *args, monkeypatch=monkeypatch, capsys=capsys)
    assert code == 0, err
    bench = (tmp_path / "bench.md").read_text()
    assert "<!-- section trial-mix -->" in bench and "| [1, 1] | 2 | 50% | 1 (50%) | 300.0 |" in bench


def test_several_protocols_get_a_row_per_study_and_a_pooled_table_each(tmp_path):
    """A designed test's two arms in one section: each protocol's studies named in their rows, each pooled apart."""
    _study(tmp_path, 15, TRIALS)
    _study(tmp_path, 15, TRIALS[:4], protocol="noprune")
    lines = []
    mixes = trial_mix_section([15, 16], tmp_path, lines.append, protocol=["current", "noprune"])
    text = "\n".join(lines)
    assert len(mixes) == 2 and "protocols `current`, `noprune`" in text
    assert f"- current: not run at sampler seed 16: no finished study in {place(tmp_path)}" in text
    assert "- noprune: not run at sampler seed 16:" in text
    assert "| current | 15 | 6 (2) |" in text and "| noprune | 15 | 4 (1) |" in text
    current, noprune = text.split("`current` pooled over sampler seeds 15")[1].split("`noprune` pooled over sampler seeds 15")
    assert "| [256, 128] | 2 | 50% | 1 (50%) | 250.0 |" in current  # trials 2 and 5
    assert "| [256, 128] | 1 | 50% | 1 (100%) | n/a |" in noprune  # trial 2 only (its trials 0-3)
