"""The tuning protocol's parts that give it power: the race, the claim-centred ablation and its 'not tested'
verdict, the anneal counted where it acts, sampler seeds on resume, the budget story of best.toml."""
import json
import zlib

import pytest

from harness.experiment import build_experiment
from harness.experiment.seeds import RACING_SEED_BASE, TUNING_SEED_BASE, racing_seeds, trial_seeds
from harness.tuning import ablation
from harness.tuning.config import load as plan
from harness.tuning.study import sampler_seed

CLAIM_STUDY = """description = "a tiny DQN study with a claim-centred ablation, for the tests"
[experiment]
env_id = "CartPole-v1"
algo = "dqn"
total_timesteps = 600
eval_freq = 200
eval_episodes = 2
final_eval_episodes = 2
[hyperparams]
learning_starts = 300
learning_rate = 2.3e-3
exploration_fraction = 0.5
policy_kwargs.net_arch = [32]
[search]
learning_rate = {log_uniform = [1e-4, 1e-2]}
[tune]
trials = 2
seeds_per_trial = 1
validation_seeds = "0-1"
[ablation]
claim = "a wider layer, and an anneal that (here) ends before learning starts either way"
from = ["claim"]
seeds = "100-104"
[ablation.factors]
"policy_kwargs.net_arch" = {claim = [64], alternative = [16]}
exploration_fraction = {claim = 0.1, alternative = 0.4}
"""


def test_racing_seeds_are_shared_and_disjoint_from_every_trial_seed():
    race = racing_seeds("cartpole_dqn", 3)
    assert race == racing_seeds("cartpole_dqn", 3) and len(set(race)) == 3 and min(race) >= RACING_SEED_BASE
    highest_trial_seed = max(max(trial_seeds("cartpole_dqn", n, 3)) for n in range(2000))
    assert highest_trial_seed < RACING_SEED_BASE


def test_a_resumed_study_draws_new_random_trials():
    assert sampler_seed(0, 1, 0) == sampler_seed(0, 1, 0)  # the same study, the same stream
    assert len({sampler_seed(0, 1, n) for n in (0, 3, 5)}) == 3


def test_no_two_sampler_seeds_share_a_workers_stream():
    # with seed + worker, sampler seed S's worker 1 drew exactly sampler seed S + 1's worker 0 trials
    streams = [sampler_seed(s, w, 0) for s in range(100) for w in range(4)]
    assert len(set(streams)) == len(streams)
    assert all(0 <= x < 2**32 for x in streams)


def test_each_sampler_seed_trains_its_trials_and_race_on_its_own_seeds():
    # before, every sampler seed trained trial 0 (the study file's configuration) on one seed: one lucky draw
    # (281 against the 146 it validates at) steered TPE alike at every sampler seed, so replicates were not independent
    trial0 = [trial_seeds("cartpole_dqn", 0, 1, s)[0] for s in range(50)]
    assert len(set(trial0)) == 50
    races = [tuple(racing_seeds("cartpole_dqn", 3, s)) for s in range(50)]
    assert len(set(races)) == 50 and all(min(r) >= RACING_SEED_BASE for r in races)
    assert max(max(trial_seeds("cartpole_dqn", n, 3, s)) for n in range(200) for s in range(20)) < RACING_SEED_BASE
    # sampler seed 0, make run's default, keeps the seeds earlier rounds' studies were made on
    assert trial_seeds("cartpole_dqn", 7, 1, 0) == trial_seeds("cartpole_dqn", 7, 1) == [
        TUNING_SEED_BASE + 100 * (zlib.crc32(b"cartpole_dqn:7") % 10_000_000)]


def test_anneal_is_counted_after_learning_starts():
    base = build_experiment("cartpole_dqn", timesteps=20_000)  # learning_starts 1,000
    after, eps0, last = ablation.anneal(base, {"exploration_fraction": 0.061})
    assert after == 220 and eps0 == pytest.approx(1 - 0.96 * 1000 / 1220) and last == 0.04
    assert ablation.anneal(base, {"exploration_fraction": 0.02})[0] == 0  # ends at step 400, before learning
    same = ablation.acts_the_same(base, "exploration_fraction", {"exploration_fraction": 0.0113},
                                  {"exploration_fraction": 0.02})
    assert "before learning starts (step 1,000)" in same
    assert ablation.acts_the_same(base, "exploration_fraction", {"exploration_fraction": 0.061},
                                  {"exploration_fraction": 0.135}) == ""
    assert ablation.acts_the_same(base, "learning_rate", {"learning_rate": 0.1}, {"learning_rate": 0.2}) == ""


@pytest.mark.slow
def test_claim_centred_ablation_shares_cells_and_says_what_it_did_not_test(tmp_path):
    study_file = tmp_path / "claimed.toml"
    study_file.write_text(CLAIM_STUDY)
    p = plan(str(study_file), tmp_path / "results", {})
    assert p.spec.ablation is not None and p.spec.ablation.starts == ("claim",)
    best = {"learning_rate": 0.003}
    found = ablation.run_ablation(p, p.spec.ablation, {"best": best}, workers=2, report=lambda line: None)
    # the claim (best + every claimed value), and from it each factor alone at its alternative: 3 configurations
    assert {c.config_id for c in found.cells} == {c.config_id for c in found.cells if c.label != "the claim"} | {
        next(c.config_id for c in found.cells if c.label == "the claim")}
    assert len({c.config_id for c in found.cells}) == 3 and not found.full
    center = next(c for c in found.cells if c.label == "the claim")
    assert center.hyperparams == {"learning_rate": 0.003, "policy_kwargs.net_arch": [64], "exploration_fraction": 0.1}
    verdicts = {v.factor.name: v for v in found.factors}
    # 0.1 and 0.4 of 600 steps end at 60 and 240, both before learning_starts = 300: the same runs
    assert verdicts["exploration_fraction"].verdict == "not tested"
    assert verdicts["exploration_fraction"].with_claim.values == verdicts["exploration_fraction"].with_alternative.values
    arch = verdicts["policy_kwargs.net_arch"]
    _, lo, hi = arch.difference  # the verdict is what the CI of the difference says
    assert arch.verdict == ("supported" if lo > 0 else "refuted" if hi < 0 else "inconclusive")
    from harness.tuning import scoring

    scoring.write(tmp_path / "ablation.json", ablation.encode(found))
    again = ablation.decode(scoring.read(tmp_path / "ablation.json"), p.spec.ablation)
    assert again is not None and [v.verdict for v in again.factors] == [v.verdict for v in found.factors]
    # read back, the interval is made from the cells' scores by today's statistics, not the one stored when it ran
    data = scoring.read(tmp_path / "ablation.json")
    for f in data["factors"]:
        f["difference"] = [0.0, 1.0, 2.0]  # as a study saved under another interval would hold it
    stale = ablation.decode(data, p.spec.ablation)
    assert stale is not None and [v.difference for v in stale.factors] == [v.difference for v in found.factors]
    from harness.tuning.report import ablation_lines

    found.anneals = ablation.anneal_words(p.base, p.spec.ablation, found.factors, 22.0)
    text = "\n".join(ablation_lines(found, p, 22.0))
    assert "| the claim | exploration_fraction | 0.1 | 0.4 |" in text and "**not tested** (1)" in text
    assert "(1) Not tested: exploration_fraction from the claim: both anneals end before learning starts" in text
    assert "the anneal ends before learning starts" in text
    saved = json.loads((tmp_path / "ablation.json").read_text())
    assert any(f.get("same") for f in saved["factors"])


def test_tune_experiment_table_takes_evaluation_fields_only():
    from harness.common.errors import UserError
    from harness.tuning.config import resolve_settings

    assert resolve_settings({"experiment": {"eval_freq": 2000, "eval_envs": 10}}, {}).experiment["eval_envs"] == 10
    with pytest.raises(UserError, match="cannot set total_timesteps.*the budget is \\[tune\\] timesteps"):
        resolve_settings({"experiment": {"total_timesteps": 5}}, {})
    with pytest.raises(UserError, match="cannot set learning_rate"):
        resolve_settings({"experiment": {"learning_rate": 0.1}}, {})


def test_the_studys_tune_table_makes_every_run_evaluate_as_best_toml_says():
    p = plan("cartpole_dqn", __import__("pathlib").Path("/nonexistent"), {})
    assert (p.base.eval_freq, p.base.eval_envs, p.base.total_timesteps) == (2000, 10, 20_000)
    assert p.settings.race == 4 and p.settings.seeds_per_trial == 1
    assert p.spec.file_budget == 50_000  # harness.train cartpole_dqn alone: the study file's own budget


def test_the_wide_protocol_changes_only_the_search_space(tmp_path):
    # a designed comparison: studies/cartpole_dqn.toml with RL Zoo's costly dimensions (batches of 256, [400, 300]
    # layers) added to [search], every other table (trials, race, validation, objective, the experiment and its
    # baseline) as make run has it
    from harness.perf.power import PROTOCOLS, ZOO_DIMENSIONS, study_file

    path = study_file(PROTOCOLS["wide"], tmp_path)
    wide, current = plan(path, tmp_path, {}), plan("cartpole_dqn", tmp_path, {})
    assert wide.spec.base.config_id() == current.spec.base.config_id()  # the same baseline runs
    assert wide.spec.baseline == current.spec.baseline
    assert wide.settings == current.settings and wide.spec.objective == current.spec.objective
    # the same dimensions in the same order (the sampler draws them so), two of them wider
    assert [p.name for p in wide.spec.params] == [p.name for p in current.spec.params]
    assert set(ZOO_DIMENSIONS) <= {p.name for p in current.spec.params}
    differ = {p.name for p, q in zip(wide.spec.params, current.spec.params, strict=True) if p != q}
    assert differ == {"batch_size", "policy_kwargs.net_arch"}
    assert study_file(PROTOCOLS["current"], tmp_path) == "cartpole_dqn"  # the others run the study as it is


def test_the_gammalog_protocol_changes_only_how_gamma_is_drawn(tmp_path):
    # one factor: gamma's prior (RL Zoo's, 1 - gamma log-uniform) on the same interval, in the same place of the
    # draw order; trial 0, the claim, the baseline's runs and every other table as make run has them
    from harness.perf.power import PROTOCOLS, study_file

    ours, current = plan(study_file(PROTOCOLS["gammalog"], tmp_path), tmp_path, {}), plan("cartpole_dqn", tmp_path, {})
    assert ours.spec.base.config_id() == current.spec.base.config_id()
    assert ours.spec.baseline == current.spec.baseline and ours.spec.enqueued == current.spec.enqueued
    assert ours.settings == current.settings and ours.spec.objective == current.spec.objective
    assert [p.name for p in ours.spec.params] == [p.name for p in current.spec.params]
    differ = [(p, q) for p, q in zip(ours.spec.params, current.spec.params, strict=True) if p != q]
    assert [(p.name, p.kind, q.kind) for p, q in differ] == [("gamma", "one_minus_log_uniform", "uniform")]
    assert (differ[0][0].low, differ[0][0].high) == (differ[0][1].low, differ[0][1].high)


def test_round3_is_the_study_file_before_rl_zoos_dimensions_and_nothing_else(tmp_path):
    # the space as one factor: round 3's file is the study file with [search] as it was, every other table the same,
    # and the dimensions both have drawn in the same order
    from harness.perf.power import PROTOCOLS, study_file

    before, now = plan(study_file(PROTOCOLS["round3"], tmp_path), tmp_path, {}), plan("cartpole_dqn", tmp_path, {})
    assert before.spec.base.config_id() == now.spec.base.config_id() and before.settings == now.settings
    assert before.spec.objective == now.spec.objective  # trial 0, the study file's own values of the new dimensions:
    assert now.spec.baseline == before.spec.baseline | {"gamma": 0.99, "target_update_interval": 10,
                                                        "train_freq,gradient_steps": [256, 128]}
    names = [p.name for p in now.spec.params]
    assert names[:len(before.spec.params)] == [p.name for p in before.spec.params]
    assert names[len(before.spec.params):] == ["gamma", "target_update_interval", "train_freq,gradient_steps"]
    changed = {p.name for p, q in zip(before.spec.params, now.spec.params) if p != q}
    assert changed == {"learning_rate"}  # down to 1e-5, as RL Zoo's

def test_protocols_are_compared_paired_by_sampler_seed():
    from scipy import stats

    from harness.perf.power import Outcome, paired_lines

    def outcome(protocol, seed, tuned):
        return Outcome(protocol, seed, "better", "", tuned, (tuned, tuned), 1, 150.0, (140.0, 160.0),
                       (tuned - 150.0, 0.0, 0.0), [20, 21], 60.0, 1000, True)

    before = {10: 200.0, 11: 160.0, 12: 220.0}
    after = {10: 320.0, 11: 370.0, 12: 150.0, 13: 390.0}  # seed 13 has no pair: left out
    rows = [outcome("round3", s, v) for s, v in before.items()] + [outcome("current", s, v) for s, v in after.items()]
    (line,) = paired_lines(rows, ["round3", "current"])
    ci = stats.ttest_rel([320.0, 370.0, 150.0], [200.0, 160.0, 220.0]).confidence_interval(0.95)
    assert line == (f"- current minus round3, the tuned scores paired by sampler seed (10-12): +86.7 "
                    f"[{ci.low:+.1f}, {ci.high:+.1f}] (paired t, 95%); higher at 2 of 3.")
    rows.append(outcome("round3", 13, 390.0))  # seed 13 paired now, the same pick: said, not hidden among "not higher"
    assert paired_lines(rows, ["round3", "current"])[0].endswith("higher at 2 of 4, the same score at 1.")
    assert paired_lines(rows, ["current"]) == [] and paired_lines(rows[:1] + rows[3:4], ["round3", "current"]) == []


def test_a_protocol_leaving_out_an_entry_the_study_file_lacks_says_so(tmp_path):
    from harness.perf.power import Protocol, study_file

    with pytest.raises(RuntimeError, match=r"has no \[search\] \['tau'\]"):
        study_file(Protocol("narrow", "cartpole_dqn", "?", search={}, without=("gamma", "tau")), tmp_path)


@pytest.mark.parametrize("protocol,setting,theirs,ours", [("steps", "budget", "steps", "trials"),
                                                          ("noprune", "pruner", "none", "median"),
                                                          ("noclaim", "enqueue", [], ["claim"]),
                                                          ("startup6", "startup_trials", 6, 12)])
def test_a_tune_protocol_changes_only_its_one_setting(tmp_path, protocol, setting, theirs, ours):
    """`steps`: a pruned trial counts the share of a run it trained; `noprune`: no pruner; `noclaim`: no trial at
    the lecture notes' claim before the sampler draws; `startup6`: TPE models the space after 6 trials. Nothing else
    differs."""
    from harness.perf.power import PROTOCOLS, study_file

    other, now = plan(study_file(PROTOCOLS[protocol], tmp_path), tmp_path, {}), plan("cartpole_dqn", tmp_path, {})
    assert getattr(other.settings, setting) == theirs and getattr(now.settings, setting) == ours
    assert other.settings.__dict__ | {setting: ours} == now.settings.__dict__
    assert other.spec.params == now.spec.params and other.spec.baseline == now.spec.baseline
    assert other.spec.base.config_id() == now.spec.base.config_id() and other.spec.objective == now.spec.objective


def test_late2_spends_the_same_trial_runs_on_fewer_two_seed_trials(tmp_path):
    # one factor, the trials stage's allocation at the same 32 runs of 20,000 steps (before pruning): 32 one-seed
    # trials, or 12 one-seed trials then 10 of two seeds; everything else as make run has it
    from harness.perf.power import PROTOCOLS, study_file

    other, now = plan(study_file(PROTOCOLS["late2"], tmp_path), tmp_path, {}), plan("cartpole_dqn", tmp_path, {})
    assert other.settings.__dict__ | {"seeds_after_startup": None, "trials": 32} == now.settings.__dict__

    def runs(s):
        return sum(s.trial_seed_count(n) for n in range(s.trials))

    assert runs(other.settings) == runs(now.settings) == 32
    assert other.spec.params == now.spec.params and other.spec.baseline == now.spec.baseline
    assert other.spec.base.config_id() == now.spec.base.config_id() and other.spec.objective == now.spec.objective


def test_halving6_races_a_wider_field_for_the_same_race_runs(tmp_path):
    # one factor, the race's shape at the same 12 runs: 4 trials on 3 racing seeds, or 6 on the first and the best
    # 3 by it on the other 2; everything else as make run has it
    from harness.perf.power import PROTOCOLS, study_file

    other, now = plan(study_file(PROTOCOLS["halving6"], tmp_path), tmp_path, {}), plan("cartpole_dqn", tmp_path, {})
    assert other.settings.__dict__ | {"race": 4, "race_keep": 0} == now.settings.__dict__

    def runs(s):
        keep = s.race_keep or s.race
        return s.race + keep * (s.race_seeds - 1)

    assert runs(other.settings) == runs(now.settings) == 12
    assert other.spec.params == now.spec.params and other.spec.baseline == now.spec.baseline
    assert other.spec.base.config_id() == now.spec.base.config_id() and other.spec.objective == now.spec.objective


def test_fewer_racers_on_more_seeds_cost_the_same_race_runs(tmp_path):
    # one factor, the race's shape at the same 12 runs: 4 trials on 3 racing seeds, or fewer on more; everything
    # else as make run has it (so the trials stage, and the field's order, are make run's)
    from harness.perf.power import PROTOCOLS, study_file

    other, now = plan(study_file(PROTOCOLS["race3x4"], tmp_path), tmp_path, {}), plan("cartpole_dqn", tmp_path, {})
    assert other.settings.__dict__ | {"race": 4, "race_seeds": 3} == now.settings.__dict__
    assert (other.settings.race, other.settings.race_seeds) == (3, 4)
    assert other.spec.params == now.spec.params and other.spec.baseline == now.spec.baseline
    assert other.spec.base.config_id() == now.spec.base.config_id() and other.spec.objective == now.spec.objective
    # its racing seeds begin with make run's: the first 3 are the same runs
    assert racing_seeds("cartpole_dqn", 4, 11)[:3] == racing_seeds("cartpole_dqn", 3, 11)


def test_successive_halving_races_everyone_on_one_seed_and_the_best_on_all(tmp_path, monkeypatch):
    """race_keep 2 of 4 candidates on 3 racing seeds: all four race the first seed, the two best by it race the
    other two, the winner is the finalist with the best mean over all three; the first seed's runs of the finalists
    are asked for again (read back from the race's folder, not trained twice) and the cut ones never see seed 2."""
    from harness.tuning import racing, scoring
    from harness.tuning.study import Candidate

    cfg = plan("cartpole_dqn", tmp_path, {"race": 4, "race_keep": 2, "race_seeds": 3})
    seeds = racing_seeds("cartpole_dqn", 3, 0)
    # trial: its score on each racing seed; trial 4 would win over all three seeds but is cut on the first
    table = {1: [300, 100, 100], 2: [250, 300, 300], 3: [200, 100, 100], 4: [150, 500, 500]}
    lr = {t: 1e-3 * t for t in table}
    asked: list[tuple[str, int]] = []

    def fake_score(cfg_, exps, seeds_, stage, workers, report=print):
        out = {}
        for exp in exps:
            trial = next(t for t, v in lr.items() if exp.hyperparams["learning_rate"] == v)
            values = [float(table[trial][seeds.index(s)]) for s in seeds_]
            asked.extend((exp.config_id(), s) for s in seeds_)
            out[exp.config_id()] = scoring.Scored(hyperparams={}, config_id=exp.config_id(), seeds=list(seeds_),
                                                  values=values, mean=sum(values) / len(values), ci=(0.0, 0.0))
        return out

    monkeypatch.setattr(scoring, "score", fake_score)
    field = [Candidate(t, 400.0 - t, {"learning_rate": lr[t]}) for t in table]
    lines: list[str] = []
    race = racing.run_race(cfg, field, workers=1, report=lines.append)
    assert [e.trial for e in race.entrants] == [2, 1] and race.winner.trial == 2
    assert [e.trial for e in race.cut] == [3, 4] and all(len(e.values) == 1 for e in race.cut)
    assert all(e.seeds == seeds for e in race.entrants)
    assert len(asked) == 4 + 2 * 3 and len(set(asked)) == 4 + 2 * 2  # the finalists' first seed asked twice
    assert lines[0].startswith("race: trials 1, 2, 3, 4 (the 4 best by tuning value) on racing seed ")
    assert racing.decode(racing.encode(race)) == race
    # without a cut: every candidate on every seed, as before
    cfg0 = plan("cartpole_dqn", tmp_path, {"race": 4, "race_seeds": 3})
    assert [e.trial for e in racing.run_race(cfg0, field, workers=1, report=lines.append).entrants] == [4, 2, 1, 3]


def test_a_protocol_with_no_finished_study_says_so_rather_than_0_of_0(tmp_path):
    from harness.perf.power import power_section

    lines: list[str] = []
    assert power_section([10], ["current", "noclaim"], tmp_path, lines.append, run=False) == []
    assert "- noclaim: no finished study at these sampler seeds" in lines
    assert not any("0 of 0" in line or "0.0 min" in line for line in lines), lines


def test_a_study_resumed_before_its_commands_were_summed_has_no_known_wall(tmp_path):
    """cost.json without `commands` (before the ledger) holds the last command's seconds; where its trials stage is
    shorter than trials.csv shows the trials running, the wall is 'not known', not a tiny number in the table."""
    from harness.perf.power import minutes, stage_walls

    (tmp_path / "trials.csv").write_text("number,state,datetime_start,duration\n"
                                         "0,COMPLETE,2026-12-21 15:00:00,0 days 00:02:00\n"
                                         "1,COMPLETE,2026-12-21 15:20:00,0 days 00:02:00\n")  # 22 minutes of trials
    resumed = {"stage_seconds": {"trials": 13.8, "race": 0.2, "validation": 432.1}, "total_seconds": 451.8}
    (tmp_path / "cost.json").write_text(json.dumps(resumed))
    assert stage_walls(tmp_path) is None and minutes(None) == "not known (resumed)"
    (tmp_path / "cost.json").write_text(json.dumps({**resumed, "stage_seconds": {"trials": 1320.0}}))
    assert stage_walls(tmp_path) == {"trials": 1320.0}  # one command, start to end
    (tmp_path / "cost.json").write_text(json.dumps({**resumed, "commands": 2}))  # summed by the ledger
    assert stage_walls(tmp_path) == resumed["stage_seconds"]


def test_seeds_not_run_are_said_once_under_the_table_with_where_the_studies_would_be(tmp_path):
    from harness.perf.power import place, power_section

    lines: list[str] = []
    power_section([20, 21, 22, 23], ["current", "noclaim"], tmp_path, lines.append, run=False)
    assert not any("not run" in line for line in lines if line.startswith("|")), lines  # no empty rows
    assert f"- noclaim: not run at sampler seeds 20-23: no finished study in {place(tmp_path)}" in lines
    assert "outside the repository" in place(tmp_path)  # a scratch folder is named as one
    from harness.common.paths import PROJECT_ROOT

    assert place(PROJECT_ROOT / "results" / "tuning-power") == "`results/tuning-power`"
