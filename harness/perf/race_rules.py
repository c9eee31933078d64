"""`harness.perf race-rules`: which rule should crown the race's winner? A designed comparison on finished studies.

Issue 32 found the race crowning lucky racers: a candidate with a wide spread over its three racing seeds (one
seed at 425) wins on its mean and validates at the baseline's level. Whether another rule would do better is a
question of one factor, the rule, with everything else held: the same studies (their trials, their race field,
their racing runs) and the same validation seeds. So for each finished `harness.perf tuning-power` study this
retrains *every* race entrant on the study's validation seeds (the one the study chose is read from its
validation.json: a run repeats bit for bit, so retraining it would give the same numbers), then asks each rule
which entrant it would have chosen, from what the race knew (the racing seeds and the trial's own seed, never the
validation seeds), and scores that pick against the study's validated baseline exactly as validation does
(harness.tuning.validation.verdict: the CI of the difference decides).

The *oracle* row (the entrant that validated best) is no rule: it is what the field held, the ceiling for any rule
at that race. Where the oracle itself is no better than the baseline, the loss is the search's (or the field's),
not the race's.

Runs go into each study's own folder, `<study>/race-rules/runs/...`, through the same pool as the race; resumable.
"""
from __future__ import annotations

import statistics
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from harness.common import format as fmt
from harness.perf.power import not_run_line, study_folder
from harness.tuning import config, racing, scoring, validation
from harness.tuning.config import TuneConfig
from harness.tuning.validation import Validated, Verdict

Emit = Callable[[str], None]
STAGE = "race-rules"


def _sem(values: list[float]) -> float:
    return statistics.stdev(values) / len(values) ** 0.5 if len(values) > 1 else 0.0


@dataclass(frozen=True)
class Rule:
    name: str
    about: str
    key: Callable[[racing.Entrant], float]
    """Higher is chosen (for an objective to maximise; the direction is flipped for one to minimise)."""


RULES = (
    Rule("mean", "the best mean over the racing seeds (make run's rule)", lambda e: e.mean),
    Rule("no race", "the best tuning value (one seed, the trial's own): what choosing without a race picks",
         lambda e: e.tuning_value),
    Rule("all seeds", "the best mean over the racing seeds and the trial's own seed together",
         lambda e: (sum(e.values) + e.tuning_value) / (len(e.values) + 1)),
    Rule("median", "the best median over the racing seeds", lambda e: statistics.median(e.values)),
    Rule("mean - 1 SE", "the best mean less one standard error over the racing seeds (spread is penalised)",
         lambda e: e.mean - _sem(e.values)),
    Rule("worst seed", "the best worst racing seed", lambda e: min(e.values)),
)


@dataclass
class Pick:
    rule: str
    trial: int
    verdict: Verdict


@dataclass
class StudyPicks:
    sampler_seed: int
    study_dir: Path
    entrants: list[racing.Entrant]
    validated: dict[int, Validated]
    """Each entrant's validation, by trial."""
    baseline: Validated
    picks: list[Pick]
    """One per rule, then the oracle."""
    cfg: TuneConfig
    """The study's TuneConfig as `load_config` built it (for the runs a caller adds: race-shape's)."""
    cut: list[racing.Entrant] = field(default_factory=list)
    """Entrants a halving race ([tune] race_keep) cut after one racing seed: not in the rules' field."""


def load_config(study_dir: Path, seeds: list[int], study: str = "cartpole_dqn") -> TuneConfig:
    """The finished study's TuneConfig, as harness.tune built it (`study`: the study file as it is now, or the
    protocol's derived file; the study's validation seeds)."""
    return config.load(study, study_dir.parent.parent,
                       {"validation_seeds": ",".join(map(str, seeds)), "ablation": False, "full_budget": False},
                       study_name=study_dir.name, command="python -m harness.perf race-rules")


def validate_field(study_dir: Path, workers: int = 2, run: bool = True, say: Emit = print,
                   study: str = "cartpole_dqn") -> StudyPicks | None:
    """Every entrant of a finished study's race on its validation seeds, and each rule's pick. None when the study
    has no race or (with run=False) not every entrant has a validation or complete runs in race-rules/ yet."""
    from harness.common.errors import UserError
    from harness.training import runfolder
    from harness.tuning.space import apply_params

    race = racing.decode(scoring.read(study_dir / "race.json"))
    done = validation.decode(scoring.read(study_dir / "validation.json"))
    base = done.baseline
    if race is None or not race.entrants or base is None:
        return None
    seeds = list(base.seeds)
    cfg = load_config(study_dir, seeds, study)
    exps = {e.trial: apply_params(cfg.base, e.hyperparams) for e in race.entrants}
    for e in race.entrants:
        if exps[e.trial].config_id() != e.config_id:
            raise UserError(f"{study_dir}: trial {e.trial}'s configuration is {e.config_id} in race.json but "
                            f"{exps[e.trial].config_id()} from {study} as it is now: the study "
                            "file changed since this study ran")
    known: dict[int, Validated] = {v.trial: v for v in done.validated
                                   if v.trial is not None and not v.baseline and list(v.seeds) == seeds}
    missing = [e for e in race.entrants if e.trial not in known]
    if missing and not run:
        # --no-run: read back the entrants' runs in race-rules/ only when every one of them is complete
        if not all(runfolder.is_complete(runfolder.run_dir(cfg.study_dir / STAGE, exps[e.trial], s))
                   for e in missing for s in seeds):
            return None
    if missing:
        say(f"  {study_dir.parent.parent.name}: trials {', '.join(str(e.trial) for e in missing)} on seeds "
            f"{seeds[0]}-{seeds[-1]} (runs already in {STAGE}/ are read back"
            f"{', the rest trained' if run else ''})")
        scored = scoring.score(cfg, [exps[e.trial] for e in missing], seeds, STAGE, workers, say)
        for e in missing:
            got = scored.get(e.config_id)
            if got is None or list(got.seeds) != seeds:
                raise RuntimeError(f"{study_dir}: trial {e.trial} did not finish every validation seed")
            known[e.trial] = scoring.as_record(Validated, got, trial=e.trial, tuning_value=e.tuning_value,
                                               hyperparams=e.hyperparams, maximize=race.maximize)
    sign = 1 if race.maximize else -1
    picks = []
    for rule in RULES:
        def by_rule(e: racing.Entrant, r: Rule = rule) -> tuple[float, float]:
            return sign * r.key(e), sign * e.mean

        chosen = max(race.entrants, key=by_rule)
        picks.append(Pick(rule.name, chosen.trial, validation.verdict(known[chosen.trial], base)))
    best = max(race.entrants, key=lambda e: sign * known[e.trial].mean)
    picks.append(Pick("oracle", best.trial, validation.verdict(known[best.trial], base)))
    return StudyPicks(int(study_dir.parent.parent.name.removeprefix("sampler_")), study_dir, race.entrants, known,
                      base, picks, cfg, cut=list(race.cut))


WORDS = {"better": "helped", "worse": "worse", "no evidence of a difference": "no evidence"}


def _emit_fields(studies: list[StudyPicks], emit: Emit) -> None:
    """Per study, each entrant's tuning value, racing seeds and validated score against the baseline."""
    emit("The fields: each entrant's one-seed tuning value, its racing seeds, and its validated score [95% CI]; "
         "the baseline validated as shown.")
    emit("")
    emit("| sampler seed | trial | tuning value | racing seeds | racing mean | validated [95% CI] | vs baseline "
         "[95% CI] |")
    emit("|---|---|---|---|---|---|---|")
    for s in studies:
        for e in s.entrants:
            v = s.validated[e.trial]
            d, lo, hi = validation.verdict(v, s.baseline).difference
            emit(f"| {s.sampler_seed} | {e.trial} | {e.tuning_value:.1f} | "
                 f"{', '.join(f'{x:.0f}' for x in e.values)} | {e.mean:.1f} | {v.mean:.1f} "
                 f"[{v.ci[0]:.1f}, {v.ci[1]:.1f}] | {d:+.1f} [{lo:+.1f}, {hi:+.1f}] |")
        emit(f"| {s.sampler_seed} | baseline | | | | {s.baseline.mean:.1f} [{s.baseline.ci[0]:.1f}, "
             f"{s.baseline.ci[1]:.1f}] | |")
    emit("")


def _emit_picks(studies: list[StudyPicks], emit: Emit) -> None:
    """Each rule's pick per sampler seed, then per rule how often it helped and its picks' mean."""
    names = [r.name for r in RULES] + ["oracle"]
    emit("Each rule's pick per sampler seed: its trial and validated score, and *helped* where the 95% CI of its "
         "difference against the baseline lies above 0 (each entrant's difference and interval are in the table "
         "above). A row a sampler seed, so the table stays readable however many studies it pools.")
    emit("")
    emit("| sampler seed | " + " | ".join(names) + " |")
    emit("|---|" + "---|" * len(names))
    helped: dict[str, int] = dict.fromkeys(names, 0)
    scores: dict[str, list[float]] = {name: [] for name in names}
    for s in studies:
        cells = []
        for name in names:
            p = next(p for p in s.picks if p.rule == name)
            helped[name] += p.verdict.answer == "better"
            scores[name].append(p.verdict.tuned.mean)
            cells.append(f"{p.trial}: {p.verdict.tuned.mean:.1f} {WORDS[p.verdict.answer]}")
        emit(f"| {s.sampler_seed} | " + " | ".join(cells) + " |")
    emit("")
    emit("| rule | helped | mean validated |")
    emit("|---|---|---|")
    for name in names:
        emit(f"| {name} | {helped[name]} of {len(studies)} | {statistics.fmean(scores[name]):.1f} |")
    emit("")


def race_rules_section(sampler_seeds: list[int], root: Path, emit: Emit, workers: int = 2,
                       run: bool = True, protocol: str = "current") -> list[StudyPicks]:
    """The tables: per study its field (each entrant's racing values and validated score), per rule its pick;
    then per rule over the studies how often tuning helped and the mean validated score of its picks."""
    emit("## The race's rule, compared on finished studies (harness.perf race-rules)")
    emit("")
    from harness.perf.power import PROTOCOLS, place, study_file

    study = study_file(PROTOCOLS[protocol], root)
    emit(f"Each finished `harness.perf tuning-power` study of protocol `{protocol}` in {place(root)}, its race held as "
         "it ran (the same field, the same racing runs): every entrant retrained on the study's validation seeds, "
         "then each rule's pick scored against the study's validated baseline as validation scores it (the "
         "objective: mean of the last evaluations at 20,000 steps; the 95% CI of the difference, Welch's t, "
         "decides *helped*). Rules see only the racing seeds and the trial's own seed. *Oracle*: the entrant that "
         "validated best, the ceiling any rule has at that race.")
    emit("")
    for rule in RULES:
        emit(f"- *{rule.name}*: {rule.about}")
    emit("")
    studies, absent = [], []
    for seed in sampler_seeds:
        out = study_folder(root, protocol, seed)
        if not (out / "race.json").is_file() or not (out / "validation.json").is_file():
            absent.append(seed)
            continue
        got = validate_field(out, workers, run, say=lambda line: print(line, flush=True), study=study)
        if got is None:
            emit(f"- sampler seed {seed}: not every entrant validated yet (run without --no-run)")
            continue
        studies.append(got)
    if absent:
        emit(not_run_line(protocol, absent, root))
    if not studies:
        return studies
    for s in studies:
        if s.cut:
            emit(f"- sampler seed {s.sampler_seed}: its race cut trial{'s' if len(s.cut) > 1 else ''} "
                 f"{', '.join(str(e.trial) for e in s.cut)} after one racing seed ([tune] race_keep); the rules "
                 f"and the oracle choose among its {len(s.entrants)} finalists only (a cut entrant has no mean "
                 "over the racing seeds to compare), so the oracle is the finalists' ceiling, not the field's")
    emit("")
    _emit_fields(studies, emit)
    _emit_picks(studies, emit)
    emit(f"Over {len(studies)} sampler seed{'s' if len(studies) > 1 else ''} "
         f"({fmt.seeds([s.sampler_seed for s in studies])}). A rule chosen on these studies is shaped on them: its "
         "power belongs to be measured on other sampler seeds.")
    return studies
