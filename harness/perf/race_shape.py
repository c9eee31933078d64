"""`harness.perf race-shape`: how many trials should race, and on how many racing seeds? A designed comparison.

make run's race retrains the 4 best trials by tuning value on 3 racing seeds (12 runs) and crowns the best mean.
Where it loses (harness.perf race-rules: the rule is not the trouble, every rule picked the same lucky racer), the
winner's mean over three seeds, whose one-seed scores spread by ~100, is itself the luck. Fewer racers on more
seeds cost the same runs (3 x 4, 2 x 6) and shrink that noise; more seeds for all of them cost more. Which shape
picks better is one factor, the shape, with everything else held: the same finished studies (their trials, so
their race fields), the same racing seeds (harness.experiment.seeds.racing_seeds gives a study's first k racing
seeds whatever k is, so the first three are the race's own runs) and the same validation seeds.

So for each finished `harness.perf tuning-power` study this has every entrant validated as race-rules does
(harness.perf.race_rules.validate_field: the same runs, read back), trains every entrant on the racing seeds the
race did not (up to --racing-seeds, into `<study>/race-rules/`, resumable), and asks each shape (the m best by
tuning value, each on the first k racing seeds, the best mean crowned) which entrant it crowns. Each shape's pick is
what `harness.tune` with `[tune] race = m, race_seeds = k` would crown in that study: its trials stage does not
depend on the race, so its field is the first m of this one and its racing runs are these.
"""
from __future__ import annotations

import statistics
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from harness.common import format as fmt
from harness.perf.power import not_run_line, place, study_folder
from harness.perf.race_rules import STAGE, WORDS, StudyPicks, validate_field
from harness.tuning import racing, scoring, validation
from harness.tuning.validation import Verdict

Emit = Callable[[str], None]
MAKE_RUN = (4, 3)
"""make run's shape as studies/cartpole_dqn.toml has it ([tune] race = 4, race_seeds = 3): what a study that ran
with it crowns. The tables compare against each study's own shape (`StudyShapes.raced`, from its config)."""


@dataclass(frozen=True)
class Shape:
    racers: int
    seeds: int

    @property
    def runs(self) -> int:
        return self.racers * self.seeds if self.racers > 1 else 0

    @property
    def name(self) -> str:
        return "no race" if self.racers == 1 else f"{self.racers} x {self.seeds}"


@dataclass
class StudyShapes:
    picks: StudyPicks
    """The field, each entrant validated, and the baseline (race-rules' record of the study)."""
    racing: dict[int, list[float]]
    """Each entrant's objective on the first n racing seeds, by trial."""
    chosen: dict[Shape, tuple[int, Verdict]]
    """Each shape's crowned trial and its verdict against the baseline."""
    raced: Shape
    """The shape the study itself raced with: its [tune] race and race_seeds."""


def shapes(field: int, n: int) -> list[Shape]:
    """Every shape the field and the racing seeds allow: no race (the best tuning value), then m racers on k seeds
    for m = 2..field, k = 1..n, cheapest first."""
    return [Shape(1, 0)] + sorted((Shape(m, k) for m in range(2, field + 1) for k in range(1, n + 1)),
                                  key=lambda s: (s.runs, -s.seeds))


def crown(shape: Shape, entrants: list[racing.Entrant], racing_values: dict[int, list[float]],
          maximize: bool = True) -> int:
    """The trial `harness.tune` would crown with `[tune] race = m, race_seeds = k`: among the m best entrants by
    tuning value, the best mean over the first k racing seeds (ties: the better tuning value, then the lower trial)."""
    sign = 1 if maximize else -1
    by_tuning = sorted(entrants, key=lambda e: (-sign * e.tuning_value, e.trial))
    if shape.racers == 1:
        return by_tuning[0].trial
    field = by_tuning[:shape.racers]
    return max(field, key=lambda e: (sign * statistics.fmean(racing_values[e.trial][:shape.seeds]),
                                     sign * e.tuning_value, -e.trial)).trial


def extend_race(study_dir: Path, picks: StudyPicks, n: int, workers: int = 2, run: bool = True,
                say: Emit = print) -> dict[int, list[float]] | None:
    """Each entrant's objective on the study's first `n` racing seeds: the race's own runs for the seeds it raced,
    the others trained into `<study>/race-rules/` (read back where complete). None with run=False while some are
    not complete."""
    from harness.experiment.seeds import racing_seeds
    from harness.training import runfolder
    from harness.tuning.space import apply_params

    cfg = picks.cfg
    race = racing.decode(scoring.read(study_dir / "race.json"))
    assert race is not None
    seeds = racing_seeds(cfg.spec.name, max(n, len(race.seeds)), picks.sampler_seed)
    if len(race.seeds) != cfg.settings.race_seeds or seeds[:len(race.seeds)] != list(race.seeds):
        raise RuntimeError(f"{study_dir}: race.json raced seeds {race.seeds}, not the study file's first "
                           f"{cfg.settings.race_seeds} racing seeds {seeds[:cfg.settings.race_seeds]} (made with "
                           "another study file?)")
    values = {e.trial: list(e.values) for e in race.entrants}
    extra = seeds[len(race.seeds):n]
    if not extra:
        return {t: v[:n] for t, v in values.items()}
    exps = {e.trial: apply_params(cfg.base, e.hyperparams) for e in race.entrants}
    if not run and not all(runfolder.is_complete(runfolder.run_dir(cfg.study_dir / STAGE, exp, s))
                           for exp in exps.values() for s in extra):
        return None
    say(f"  {study_dir.parent.parent.name}: trials {', '.join(map(str, exps))} on racing seeds "
        f"{extra[0]:,}-{extra[-1]:,} (runs already in {STAGE}/ are read back{', the rest trained' if run else ''})")
    scored = scoring.score(cfg, list(exps.values()), extra, STAGE, workers, say)
    for trial, exp in exps.items():
        got = scored.get(exp.config_id())
        if got is None or list(got.seeds) != extra:
            raise RuntimeError(f"{study_dir}: trial {trial} did not finish every racing seed")
        values[trial] += got.values
    return values


def study_shapes(study_dir: Path, n: int, workers: int = 2, run: bool = True, say: Emit = print,
                 study: str = "cartpole_dqn") -> StudyShapes | None:
    picks = validate_field(study_dir, workers, run, say, study)
    if picks is None or picks.cut:
        return None
    cfg = picks.cfg
    values = extend_race(study_dir, picks, n, workers, run, say)
    if values is None:
        return None
    raced = Shape(cfg.settings.race, cfg.settings.race_seeds)
    maximize = picks.baseline.maximize
    chosen = {}
    # every study gets its own race's shapes: a field short of its racers (fewer distinct finished trials) is raced
    # whole, as `harness.tune` races the candidates there are
    for shape in shapes(max(len(picks.entrants), raced.racers), n):
        trial = crown(shape, picks.entrants, values, maximize)
        chosen[shape] = (trial, validation.verdict(picks.validated[trial], picks.baseline))
    return StudyShapes(picks, values, chosen, raced)


def _read_studies(sampler_seeds: list[int], root: Path, n: int, workers: int,
                  run: bool) -> tuple[list[StudyShapes], list[int], list[int]]:
    """Each finished study's shapes; the sampler seeds with no finished study, and those whose field is not raced
    on `n` seeds yet."""
    got, absent, waiting = [], [], []
    for seed in sampler_seeds:
        out = study_folder(root, "current", seed)
        if not (out / "race.json").is_file() or not (out / "validation.json").is_file():
            absent.append(seed)
            continue
        s = study_shapes(out, n, workers, run, say=lambda line: print(line, flush=True))
        if s is None:
            waiting.append(seed)
            continue
        got.append(s)
    return got, absent, waiting


def _emit_field(got: list[StudyShapes], n: int, emit: Emit) -> None:
    """Per study, each entrant on every racing seed and validated, and the baseline."""
    emit("| sampler seed | trial | tuning value | racing seeds 1-" + str(n) + " | validated [95% CI] |")
    emit("|---|---|---|---|---|")
    for s in got:
        for e in sorted(s.picks.entrants, key=lambda e: -e.tuning_value):
            v = s.picks.validated[e.trial]
            emit(f"| {s.picks.sampler_seed} | {e.trial} | {e.tuning_value:.1f} | "
                 f"{', '.join(f'{x:.0f}' for x in s.racing[e.trial])} | {v.mean:.1f} [{v.ci[0]:.1f}, {v.ci[1]:.1f}] |")
        b = s.picks.baseline
        emit(f"| {s.picks.sampler_seed} | baseline | | | {b.mean:.1f} [{b.ci[0]:.1f}, {b.ci[1]:.1f}] |")
    emit("")


def _emit_shapes(got: list[StudyShapes], ref: Shape, emit: Emit) -> None:
    """Per shape: how often its pick helped, its picks' mean, and its picks minus make run's, paired."""
    from scipy import stats

    emit(f"Per shape over the {len(got)} studies: how often its pick helped, its picks' mean validated score, and its "
         f"picks minus make run's ({ref.name}) paired by sampler seed (paired t 95% CI; where the two crown the same "
         "trial the difference is 0).")
    emit("")
    emit("| shape (racers x racing seeds) | race runs | helped | mean validated | minus make run's [95% CI] | "
         "other crown at |")
    emit("|---|---|---|---|---|---|")
    for shape in got[0].chosen:
        helped = sum(s.chosen[shape][1].answer == "better" for s in got)
        mine = [s.chosen[shape][1].tuned.mean for s in got]
        theirs = [s.chosen[ref][1].tuned.mean for s in got]
        diff = statistics.fmean(mine) - statistics.fmean(theirs)
        other = [s.picks.sampler_seed for s in got if s.chosen[shape][0] != s.chosen[ref][0]]
        if shape == ref or not other:
            versus = "(the same)" if shape != ref else "(make run's)"
        elif len(got) > 1:
            ci = stats.ttest_rel(mine, theirs).confidence_interval(0.95)
            versus = f"{diff:+.1f} [{ci.low:+.1f}, {ci.high:+.1f}]"
        else:
            versus = f"{diff:+.1f}"
        emit(f"| {shape.name} | {shape.runs} | {helped} of {len(got)} | {statistics.fmean(mine):.1f} | {versus} | "
             f"{fmt.seeds(other) if other else ''} |")
    emit("")


def _emit_same_cost(got: list[StudyShapes], ref: Shape, emit: Emit) -> None:
    """The shapes that cost make run's race runs, side by side per sampler seed."""
    same_cost = [sh for sh in got[0].chosen if sh.runs == ref.runs]
    emit("The shapes that cost make run's race runs, per sampler seed (crowned trial: validated, verdict):")
    emit("")
    emit("| sampler seed | " + " | ".join(sh.name for sh in same_cost) + " |")
    emit("|---|" + "---|" * len(same_cost))
    for s in got:
        cells = [f"{s.chosen[sh][0]}: {s.chosen[sh][1].tuned.mean:.1f} {WORDS[s.chosen[sh][1].answer]}"
                 for sh in same_cost]
        emit(f"| {s.picks.sampler_seed} | " + " | ".join(cells) + " |")
    emit("")


def race_shape_section(sampler_seeds: list[int], root: Path, emit: Emit, workers: int = 2, run: bool = True,
                       n: int = 6) -> list[StudyShapes]:
    """The tables: per study each entrant on every racing seed and validated; per shape how often its crown helped,
    its picks' mean validated, and against make run's shape, paired by sampler seed."""
    emit("## How many trials race, on how many seeds (harness.perf race-shape)")
    emit("")
    got, absent, waiting = _read_studies(sampler_seeds, root, n, workers, run)
    raced = {s.raced for s in got} or {Shape(*MAKE_RUN)}
    if len(raced) > 1:
        raise RuntimeError(f"the studies in {place(root)} raced with different shapes: "
                           f"{', '.join(sorted(r.name for r in raced))}")
    ref = raced.pop()
    emit(f"Each finished `harness.perf tuning-power` study of protocol `current` in {place(root)}: every entrant "
         f"of its race (the {ref.racers} best trials by tuning value) on the study's first {n} racing seeds (the "
         f"first {ref.seeds} are the race's own runs; the rest trained for this) and on the study's validation "
         "seeds. A shape *m x k* crowns the best mean over the first k racing seeds among the m best by tuning "
         "value: what `harness.tune` with `[tune] race = m, race_seeds = k` crowns in that study (its trials do not "
         "depend on the race). Its pick is scored against the study's validated baseline as validation scores it "
         f"(Welch's t 95% CI above 0: *helped*). make run's shape: {ref.name}.")
    emit("")
    if absent:
        emit(not_run_line("current", absent, root))
    if waiting:
        emit(f"- sampler seed{'s' if len(waiting) > 1 else ''} {fmt.seeds(waiting)}: not every entrant validated and "
             f"raced on {n} racing seeds yet (run without --no-run), or a halving race (no full field to reshape)")
    if not got:
        return got
    emit("")
    _emit_field(got, n, emit)
    _emit_shapes(got, ref, emit)
    _emit_same_cost(got, ref, emit)
    emit(f"Over {len(got)} sampler seed{'s' if len(got) > 1 else ''} ({fmt.seeds([s.picks.sampler_seed for s in got])}). "
         "A shape chosen on these studies is shaped on them: its power belongs to be measured on other sampler seeds "
         "(`harness.perf tuning-power` with a protocol of that shape).")
    return got
