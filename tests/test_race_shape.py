"""`harness.perf race-shape`: each race shape (m racers x k racing seeds) crowns what `harness.tune` with that
shape would, from the same field and the same racing runs, scored against the study's own baseline."""
import statistics

import pytest

from harness.perf.race_shape import MAKE_RUN, Shape, crown, race_shape_section, shapes, study_shapes
from harness.reports.stats import bootstrap_ci
from harness.tuning import racing, scoring, validation
from harness.tuning.space import apply_params
from harness.tuning.validation import Validated

SEEDS = [20, 21, 22, 23, 24, 25]
BASELINE = [150.0, 160.0, 155.0, 165.0, 145.0, 170.0]
# trial -> (tuning value, values on racing seeds 1-6, validated values). Trial 3 races luckily on the first three
# (make run's 4 x 3 crowns it) and validates at the baseline's level; trial 5 races steadily, validates high, and is
# third by tuning value; trial 7 has the best tuning value and races badly; trial 9 is fourth by tuning value and the
# best racer on seeds 4-6 (outside a field of 3, so only 4 x 5 and 4 x 6 crown it).
FIELD = {7: (340.0, [120, 110, 130, 100, 120, 110], [100, 120, 110, 90, 105, 115]),
         3: (300.0, [425, 132, 190, 150, 140, 160], [150, 170, 160, 140, 180, 165]),
         5: (250.0, [235, 230, 240, 235, 240, 245], [260, 280, 255, 270, 265, 275]),
         9: (200.0, [130, 135, 120, 500, 500, 500], [200, 210, 190, 205, 195, 200])}


def _entrant(trial):
    tuning, values, _ = FIELD[trial]
    return racing.Entrant(config_id=str(trial), values=[float(v) for v in values[:3]],
                          mean=statistics.fmean(values[:3]), ci=(0.0, 0.0), trial=trial, tuning_value=tuning,
                          hyperparams={})


def test_a_shape_crowns_the_best_mean_over_its_seeds_among_its_racers_by_tuning_value():
    entrants = [_entrant(t) for t in FIELD]
    values = {t: [float(v) for v in FIELD[t][1]] for t in FIELD}
    assert crown(Shape(*MAKE_RUN), entrants, values) == 3  # the lucky racer
    assert crown(Shape(1, 0), entrants, values) == 7  # no race: the best tuning value
    assert crown(Shape(2, 6), entrants, values) == 3  # trial 5 is not among the 2 best by tuning value
    assert crown(Shape(3, 4), entrants, values) == 5  # four seeds: the steady one
    assert crown(Shape(3, 6), entrants, values) == 5  # trial 9 is fourth by tuning value: never in a field of 3
    assert crown(Shape(4, 4), entrants, values) == 5 and crown(Shape(4, 5), entrants, values) == 9
    # a field short of the shape's racers is raced whole, as harness.tune races the candidates there are
    assert crown(Shape(4, 4), entrants[:3], values) == 5
    # for an objective to minimise, the lowest mean and the lowest tuning value
    assert crown(Shape(1, 0), entrants, values, maximize=False) == 9
    assert crown(Shape(2, 3), entrants, values, maximize=False) == 9


def test_the_shapes_are_every_field_and_seed_count_cheapest_first():
    got = shapes(4, 6)
    assert got[0] == Shape(1, 0) and len(got) == 1 + 3 * 6
    assert [s.runs for s in got] == sorted(s.runs for s in got)
    assert {s for s in got if s.runs == 12} == {Shape(4, 3), Shape(3, 4), Shape(2, 6)}


def _finished_study(root, sampler_seed=10, extra_complete=True):
    """A tuning-power study folder as harness.tune leaves it (race.json on the study's first 3 racing seeds,
    validation.json with every entrant validated, as race-rules leaves it), and the entrants' runs on racing
    seeds 4-6 in race-rules/ (complete when `extra_complete`)."""
    from harness.experiment.seeds import racing_seeds
    from harness.perf.race_rules import STAGE, load_config
    from harness.training import runfolder

    study = root / "current" / f"sampler_{sampler_seed}" / "studies" / "cartpole_dqn"
    cfg = load_config(study, SEEDS)
    seeds = racing_seeds("cartpole_dqn", 6, sampler_seed)
    entrants, checked, exps = [], [], {}
    for trial, (tuning, values, valid) in FIELD.items():
        hp = {"learning_rate": 1e-3 * trial}
        exp = exps[trial] = apply_params(cfg.base, hp)
        race_values = [float(v) for v in values[:3]]
        entrants.append(racing.Entrant(config_id=exp.config_id(), values=race_values,
                                       mean=statistics.fmean(race_values), ci=bootstrap_ci(race_values),
                                       seeds=seeds[:3], trial=trial, tuning_value=tuning, hyperparams=hp))
        checked.append(Validated(config_id=exp.config_id(), values=valid, mean=statistics.fmean(valid),
                                 ci=bootstrap_ci(valid), seeds=SEEDS, trial=trial, tuning_value=tuning,
                                 hyperparams=hp))
        for s in seeds[3:]:
            folder = runfolder.run_dir(study / STAGE, exp, s)
            folder.mkdir(parents=True)
            if extra_complete or trial != 9:
                (folder / runfolder.COMPLETE).write_text("")
    checked.append(Validated(config_id=cfg.base.config_id(), values=BASELINE, mean=statistics.fmean(BASELINE),
                             ci=bootstrap_ci(BASELINE), seeds=SEEDS, trial=0, tuning_value=150.0, hyperparams={},
                             baseline=True))
    entrants.sort(key=lambda e: e.mean, reverse=True)
    scoring.write(study / "race.json", racing.encode(racing.Race(seeds[:3], entrants)))
    scoring.write(study / "validation.json", validation.encode(validation.Validation(checked)))
    return study, exps, seeds


def _read_back(exps, asked):
    from harness.tuning.scoring import Scored

    def score(cfg, wanted, seeds, stage, workers, report):  # what scoring.score returns for complete runs
        asked.append((stage, list(seeds)))
        out = {}
        for t, exp in exps.items():
            if exp in wanted:
                values = [float(v) for v in FIELD[t][1][3:]]
                out[exp.config_id()] = Scored(hyperparams={}, config_id=exp.config_id(), seeds=list(seeds),
                                              values=values, mean=statistics.fmean(values), ci=bootstrap_ci(values))
        return out

    return score


def test_the_entrants_racing_seeds_beyond_the_race_are_read_back_and_each_shape_scored(tmp_path, monkeypatch):
    study, exps, seeds = _finished_study(tmp_path)
    asked = []
    monkeypatch.setattr(scoring, "score", _read_back(exps, asked))
    got = study_shapes(study, 6, run=False)
    assert asked == [("race-rules", seeds[3:])]  # the race's own three seeds are read from race.json
    assert got.racing == {t: [float(v) for v in FIELD[t][1]] for t in FIELD}
    chosen = {s: (t, v.answer) for s, (t, v) in got.chosen.items()}
    assert chosen[Shape(*MAKE_RUN)] == (3, "no evidence of a difference")
    assert chosen[Shape(3, 4)] == (5, "better") and chosen[Shape(1, 0)] == (7, "worse")
    assert chosen[Shape(4, 6)] == (9, "better")


def test_make_runs_shape_is_the_studys_own_and_a_race_of_another_shape_is_refused(tmp_path, monkeypatch):
    """The shape compared against is the study file's [tune] race x race_seeds (what a study of protocol `current`
    raced with), not a number written into race-shape; a race.json raced on other seeds than that says so."""
    study, exps, seeds = _finished_study(tmp_path)
    monkeypatch.setattr(scoring, "score", _read_back(exps, []))
    assert study_shapes(study, 6, run=False).raced == Shape(*MAKE_RUN)
    race = racing.decode(scoring.read(study / "race.json"))
    four = racing.Race(seeds[:4], [racing.Entrant(**{**vars(e), "seeds": seeds[:4], "values": [*e.values, 1.0]})
                                   for e in race.entrants])
    scoring.write(study / "race.json", racing.encode(four))
    with pytest.raises(RuntimeError, match=r"race.json raced seeds .* not the study file's first 3 racing seeds"):
        study_shapes(study, 6, run=False)


def test_a_field_not_raced_on_every_seed_yet_is_not_read_back_without_running(tmp_path, monkeypatch):
    study, exps, _ = _finished_study(tmp_path, extra_complete=False)
    asked = []
    monkeypatch.setattr(scoring, "score", _read_back(exps, asked))
    assert study_shapes(study, 6, run=False) is None and asked == []
    lines = []
    race_shape_section([10], tmp_path, lines.append, run=False)
    assert any("sampler seed 10: not every entrant validated and raced on 6 racing seeds yet" in line
               for line in lines)
    # three racing seeds need nothing beyond the race: read back as it is
    assert study_shapes(study, 3, run=False) is not None and asked == []


@pytest.mark.filterwarnings("ignore:Precision loss occurred")  # two studies alike: every paired difference equal
def test_the_table_pairs_each_shape_with_make_runs(tmp_path, monkeypatch):
    for seed in (10, 11):
        _, exps, _ = _finished_study(tmp_path, seed)
    asked = []
    monkeypatch.setattr(scoring, "score", _read_back(exps, asked))
    lines = []
    race_shape_section([10, 11, 12], tmp_path, lines.append, run=False)
    rows = {line.split(" | ")[0].lstrip("| "): line for line in lines if line.startswith("| ")}
    assert rows["4 x 3"] == "| 4 x 3 | 12 | 0 of 2 | 160.8 | (make run's) |  |"
    assert rows["3 x 4"] == "| 3 x 4 | 12 | 2 of 2 | 267.5 | +106.7 [+106.7, +106.7] | 10-11 |"
    assert rows["no race"] == "| no race | 0 | 0 of 2 | 106.7 | -54.2 [-54.2, -54.2] | 10-11 |"
    assert any(line == "| 10 | 3: 160.8 no evidence | 5: 267.5 helped | 3: 160.8 no evidence |" for line in lines)
    assert any(line.startswith("- current: not run at sampler seed 12") for line in lines)


def test_the_command_refuses_another_protocol_and_a_bad_seed_count(tmp_path, monkeypatch, capsys):
    from conftest import run_main

    from harness.perf.command import main as perf_main

    code, _, err = run_main(perf_main, "race-shape", "--protocols", "halving6", "--power-dir", str(tmp_path),
                            "--no-run", "--results", str(tmp_path), monkeypatch=monkeypatch, capsys=capsys)
    assert code == 2 and "race-shape reads protocol current's studies only" in err
    code, _, err = run_main(perf_main, "race-shape", "--racing-seeds", "0", "--power-dir", str(tmp_path),
                            "--no-run", "--results", str(tmp_path), monkeypatch=monkeypatch, capsys=capsys)
    assert code == 2 and "--racing-seeds must be >= 1, got 0" in err
    assert not (tmp_path / "bench.md").exists()


def test_a_race_asked_for_more_racers_than_finished_says_why_fewer_race(monkeypatch):
    """`harness.tune NAME --trials 3 --race 10` races the two tuned trials it has (trial 0 is the baseline); it says
    so instead of leaving a student to count."""
    from types import SimpleNamespace

    from harness.tuning import racing
    from harness.tuning.study import Candidate

    monkeypatch.setattr(racing, "_race", lambda cfg, field, seeds, workers, report: [])
    cfg = SimpleNamespace(spec=SimpleNamespace(name="rooms_qlearning"), maximize=True,
                          settings=SimpleNamespace(race=10, race_seeds=4, race_keep=0, sampler_seed=0))
    said: list[str] = []
    racing.run_race(cfg, [Candidate(1, 90.0, {}), Candidate(2, 80.0, {})], 1, report=said.append)
    assert said[0] == ("race: 10 racers were asked for (race) and 2 tuned trials with distinct configurations finished "
                       "(the study file's own, the baseline, is never a racer): all of them race")
    said.clear()
    cfg.settings.race = 2
    racing.run_race(cfg, [Candidate(1, 90.0, {}), Candidate(2, 80.0, {})], 1, report=said.append)
    assert said == ["race: trials 1, 2 (the 2 best by tuning value) on the same 4 racing seeds"]
