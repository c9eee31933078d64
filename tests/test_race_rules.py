"""`harness.perf race-rules`: each rule's pick from a race as it ran, scored against the study's own baseline."""
import statistics

import pytest

from harness.perf.power import place
from harness.perf.race_rules import RULES, race_rules_section, validate_field
from harness.reports.stats import bootstrap_ci
from harness.tuning import racing, scoring, validation
from harness.tuning.space import apply_params
from harness.tuning.validation import Validated

SEEDS = [20, 21, 22, 23, 24, 25]
# trial -> (tuning value, racing values, validated values): trial 3 is the lucky racer (one racing seed at 425,
# best racing mean) that validates at the baseline's level; trial 5 races steadily and validates far higher;
# trial 7 had the best tuning value of all and races badly.
FIELD = {3: (300.0, [425.0, 132.0, 190.0], [150.0, 170.0, 160.0, 140.0, 180.0, 165.0]),
         5: (250.0, [235.0, 230.0, 240.0], [260.0, 280.0, 255.0, 270.0, 265.0, 275.0]),
         7: (340.0, [120.0, 110.0, 130.0], [100.0, 120.0, 110.0, 90.0, 105.0, 115.0])}
BASELINE = [150.0, 160.0, 155.0, 165.0, 145.0, 170.0]


def _record(cls, exp, values, **extra):
    return cls(config_id=exp.config_id(), values=values, mean=statistics.fmean(values), ci=bootstrap_ci(values),
               **extra)


def _finished_study(root, sampler_seed=10, validated=(3, 5, 7), protocol="current", cut=()):
    """A tuning-power study folder as harness.tune leaves it: race.json and validation.json (the trials in
    `validated` among its validated configurations; the trials in `cut` cut after one racing seed)."""
    from harness.perf.power import PROTOCOLS, study_file
    from harness.perf.race_rules import load_config

    study = root / protocol / f"sampler_{sampler_seed}" / "studies" / "cartpole_dqn"
    cfg = load_config(study, SEEDS, study_file(PROTOCOLS[protocol], root))
    entrants, checked = [], []
    for trial, (tuning, racing_values, valid) in FIELD.items():
        hp = {"learning_rate": 1e-3 * trial}
        if protocol != "current":  # a dimension only the protocol's space has
            hp |= {"gamma": 0.98, "train_freq": 4, "gradient_steps": 4}
        exp = apply_params(cfg.base, hp)
        entrants.append(_record(racing.Entrant, exp, racing_values, trial=trial, tuning_value=tuning,
                                hyperparams=hp, seeds=[1, 2, 3]))
        if trial in validated:
            checked.append(_record(Validated, exp, valid, trial=trial, tuning_value=tuning, hyperparams=hp,
                                   seeds=SEEDS))
    checked.append(_record(Validated, cfg.base, BASELINE, trial=0, tuning_value=150.0, hyperparams={},
                           seeds=SEEDS, baseline=True))
    entrants.sort(key=lambda e: e.mean, reverse=True)
    cut_ones = [_record(racing.Entrant, apply_params(cfg.base, {"learning_rate": 1e-4 * t}), [90.0], trial=t,
                        tuning_value=200.0, hyperparams={"learning_rate": 1e-4 * t}, seeds=[1]) for t in cut]
    scoring.write(study / "race.json", racing.encode(racing.Race([1, 2, 3], entrants, cut=cut_ones)))
    scoring.write(study / "validation.json", validation.encode(validation.Validation(checked)))
    return study


def test_each_rule_picks_from_what_the_race_knew_and_is_scored_against_the_baseline(tmp_path):
    got = validate_field(_finished_study(tmp_path), run=False)
    picks = {p.rule: p for p in got.picks}
    assert [p.rule for p in got.picks] == [r.name for r in RULES] + ["oracle"]
    # the racing mean crowns the lucky racer, which validates at the baseline's level: no evidence
    assert picks["mean"].trial == 3 and picks["mean"].verdict.answer == "no evidence of a difference"
    assert picks["no race"].trial == 7 and picks["no race"].verdict.answer == "worse"
    # a rule that penalises spread picks the steady one, and so does the oracle (validated best): helped
    for rule in ("median", "mean - 1 SE", "worst seed", "oracle"):
        assert picks[rule].trial == 5 and picks[rule].verdict.answer == "better", rule
    assert picks["oracle"].verdict.tuned.mean == pytest.approx(267.5)
    assert picks["mean"].verdict.baseline.mean == pytest.approx(statistics.fmean(BASELINE))


def test_a_halving_race_says_its_cut_entrants_are_not_in_the_rules_field(tmp_path):
    """A race with [tune] race_keep cut some entrants after one racing seed: the rules choose among the finalists,
    and the section says so (which trials were cut) rather than calling the finalists' best the field's ceiling."""
    _finished_study(tmp_path, cut=(11, 12))
    got = validate_field(tmp_path / "current" / "sampler_10" / "studies" / "cartpole_dqn", run=False)
    assert [e.trial for e in got.cut] == [11, 12]
    assert {p.trial for p in got.picks} <= {3, 5, 7}
    lines = []
    race_rules_section([10], tmp_path, lines.append, run=False)
    said = [line for line in lines if "cut trials 11, 12 after one racing seed" in line]
    assert len(said) == 1 and "among its 3 finalists only" in said[0] and "not the field's" in said[0]
    lines = []
    _finished_study(tmp_path / "plain")
    race_rules_section([10], tmp_path / "plain", lines.append, run=False)
    assert not any("after one racing seed" in line for line in lines)


def test_a_field_not_yet_validated_is_not_read_back_without_running(tmp_path):
    assert validate_field(_finished_study(tmp_path, validated=(3,)), run=False) is None
    lines = []
    race_rules_section([10, 11], tmp_path, lines.append, run=False)
    assert any("sampler seed 10: not every entrant validated" in line for line in lines)
    assert f"- current: not run at sampler seed 11: no finished study in {place(tmp_path)}" in lines


def test_entrants_retrained_into_race_rules_are_read_back_without_running(tmp_path, monkeypatch):
    """--no-run reads back the entrants' runs in <study>/race-rules/ once every one is complete (before, it
    returned "not every entrant validated yet" however many had finished), and trains nothing."""
    from harness.perf import race_rules
    from harness.training import runfolder
    from harness.tuning.scoring import Scored

    study = _finished_study(tmp_path, validated=(3,))
    cfg = race_rules.load_config(study, SEEDS)
    exps = {t: apply_params(cfg.base, {"learning_rate": 1e-3 * t}) for t in (5, 7)}
    folders = [runfolder.run_dir(study / race_rules.STAGE, exp, s) for exp in exps.values() for s in SEEDS]
    read = []

    def read_back(cfg_, wanted, seeds, stage, workers, report):  # what scoring.score returns for complete runs
        read.append(stage)
        return {exp.config_id(): Scored(hyperparams={}, config_id=exp.config_id(), seeds=list(seeds),
                                        values=FIELD[t][2], mean=statistics.fmean(FIELD[t][2]),
                                        ci=bootstrap_ci(FIELD[t][2]))
                for t, exp in exps.items() if exp in wanted}

    monkeypatch.setattr(scoring, "score", read_back)
    for f in folders[:-1]:
        f.mkdir(parents=True)
        (f / runfolder.COMPLETE).write_text("")
    assert validate_field(study, run=False) is None and read == []  # one run not complete: nothing read
    folders[-1].mkdir(parents=True)
    (folders[-1] / runfolder.COMPLETE).write_text("")
    got = validate_field(study, run=False)
    assert read == [race_rules.STAGE]
    picks = {p.rule: p.trial for p in got.picks}
    assert picks["mean"] == 3 and picks["worst seed"] == 5 and picks["oracle"] == 5


def test_the_table_counts_how_often_each_rule_helped(tmp_path):
    _finished_study(tmp_path, 10)
    _finished_study(tmp_path, 11)
    lines = []
    race_rules_section([10, 11], tmp_path, lines.append, run=False)
    rows = {line.split(" | ")[0].lstrip("| "): line for line in lines if line.startswith("| ") and "helped" in line
            or line.startswith(("| mean |", "| oracle |"))}
    assert rows["mean"].endswith("| 0 of 2 | 160.8 |"), rows["mean"]
    assert rows["oracle"].endswith("| 2 of 2 | 267.5 |"), rows["oracle"]


def test_a_study_file_changed_since_the_study_is_refused(tmp_path):
    from harness.common.errors import UserError

    study = _finished_study(tmp_path)
    data = scoring.read(study / "race.json")
    data["entrants"][0]["config_id"] = "0000000000"
    scoring.write(study / "race.json", data)
    with pytest.raises(UserError, match="the study file changed since this study ran"):
        validate_field(study, run=False)


def test_the_command_reads_finished_studies_back_into_bench_md(tmp_path, monkeypatch, capsys):
    from conftest import run_main

    from harness.perf.command import main as perf_main

    _finished_study(tmp_path / "power", 10)
    code, out, err = run_main(perf_main, "race-rules", "--sampler-seeds", "10", "--power-dir", str(tmp_path / "power"),
                              "--no-run", "--results", str(tmp_path), monkeypatch=monkeypatch, capsys=capsys)
    assert code == 0, err
    bench = (tmp_path / "bench.md").read_text()
    assert "<!-- section race-rules -->" in bench and any(line.startswith("| 10 | 3: 160.8 no evidence |")
                                                        and line.endswith("| 5: 267.5 helped |")  # mean ... oracle
                                                        for line in bench.splitlines())


def test_another_protocols_studies_are_read_from_its_own_folders(tmp_path, monkeypatch, capsys):
    from conftest import run_main

    from harness.perf.command import main as perf_main

    _finished_study(tmp_path, 10, protocol="round3")
    lines = []
    race_rules_section([10], tmp_path, lines.append, run=False, protocol="round3")
    assert "of protocol `round3` in" in lines[2] and any(line.startswith("| 10 | ") and line.endswith("| 5: 267.5 helped |")
                                                        for line in lines)
    lines = []
    race_rules_section([10], tmp_path, lines.append, run=False)
    assert f"- current: not run at sampler seed 10: no finished study in {place(tmp_path)}" in lines
    code, _, err = run_main(perf_main, "race-rules", "--protocols", "current,round3", "--power-dir", str(tmp_path),
                            "--no-run", "--results", str(tmp_path), monkeypatch=monkeypatch, capsys=capsys)
    assert code == 2 and "race-rules reads one protocol of ours, got --protocols 'current,round3'" in err
