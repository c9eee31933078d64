"""The race: a study's leading candidates re-scored on more seeds before one is chosen.

A trial's value is the mean over its own few seeds, and on CartPole DQN one seed's score spreads by ~50 around its
configuration's mean: among many trials, the best one is often only the luckiest (the winner's curse: round 2's
pick scored 252 on its tuning seeds and 172 on fresh ones). The race retrains the `race` best distinct tuned trials
(COMPLETE, by tuning value; the study file's own configuration is not a candidate, validation compares with it) on
the same `race_seeds` racing seeds (harness.experiment.seeds.racing_seeds: no trial ran on them and nothing is
reported on them), scores each run with the study's objective, and picks the candidate with the best mean over the
racing seeds alone: the tuning seeds it was chosen on do not count. Every candidate runs on the same seeds, so the
comparison is paired (a hard seed is hard for all of them).

Optuna has no stage for this (its pruners work along one trial's steps, not across seeds of finished trials), so
it is ours; the runs go through harness.tuning.scoring into results/studies/<study>/race/.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from harness.experiment.seeds import racing_seeds
from harness.tuning import scoring
from harness.tuning.config import TuneConfig
from harness.tuning.scoring import Scored
from harness.tuning.space import apply_params
from harness.tuning.study import Candidate


@dataclass(kw_only=True)
class Entrant(Scored):
    """One candidate of the race, retrained on the racing seeds."""

    trial: int
    tuning_value: float
    """Its value in the study (on its own tuning seeds, where it was chosen)."""


@dataclass
class Race:
    seeds: list[int]
    entrants: list[Entrant]
    """The finalists (every candidate, without a cut), each on every racing seed: best racing mean first."""
    maximize: bool = True
    cut: list[Entrant] = dataclasses.field(default_factory=list)
    """Successive halving (`[tune] race_keep`): the candidates stopped after the first racing seed, best first."""

    @property
    def winner(self) -> Entrant | None:
        return self.entrants[0] if self.entrants else None


def run_race(cfg: TuneConfig, field: Sequence[Candidate], workers: int,
             report: Callable[[str], None] = print) -> Race:
    """Retrain the candidates (the best distinct tuned trials) on the study's racing seeds; best racing mean first.
    With `race_keep` (successive halving), every candidate races the first racing seed and the race_keep best by it
    race the rest. A candidate that did not finish its racing seeds is out of the race."""
    n_seeds, keep = cfg.settings.race_seeds, cfg.settings.race_keep
    seeds = racing_seeds(cfg.spec.name, n_seeds, cfg.settings.sampler_seed)
    if not field:
        return Race(seeds, [], cfg.maximize)
    trials = ", ".join(str(c.trial) for c in field)
    if len(field) < cfg.settings.race:  # --race 10 with 3 trials: say why fewer race than were asked for
        report(f"race: {cfg.settings.race} racers were asked for (race) and {len(field)} tuned trials with distinct "
               "configurations finished (the study file's own, the baseline, is never a racer): all of them "
               "race")
    if not keep or keep >= len(field):
        report(f"race: trials {trials} (the {len(field)} best by tuning value) on the same {n_seeds} racing seeds")
        return Race(seeds, sorted(_race(cfg, field, seeds, workers, report), key=_order(cfg)), cfg.maximize)
    report(f"race: trials {trials} (the {len(field)} best by tuning value) on racing seed {seeds[0]:,}; the {keep} "
           f"best by it race {n_seeds - 1} more")
    first = sorted(_race(cfg, field, seeds[:1], workers, report), key=_order(cfg))
    on = {e.trial for e in first[:keep]}
    finalists = sorted(_race(cfg, [c for c in field if c.trial in on], seeds, workers, report), key=_order(cfg))
    return Race(seeds, finalists, cfg.maximize, cut=first[keep:])


def _order(cfg: TuneConfig) -> Callable[[Entrant], float]:
    return lambda e: -e.mean if cfg.maximize else e.mean


def _race(cfg: TuneConfig, field: Sequence[Candidate], seeds: list[int], workers: int,
          report: Callable[[str], None]) -> list[Entrant]:
    """The candidates trained on `seeds` (runs already in the race's folder are read back, not trained again), those
    that finished every one of them."""
    exps = [apply_params(cfg.base, c.hyperparams) for c in field]
    scored = scoring.score(cfg, exps, seeds, "race", workers, report)
    entrants = [scoring.as_record(Entrant, scored[exp.config_id()], hyperparams=c.hyperparams, trial=c.trial,
                                  tuning_value=c.tuning_value)
                for c, exp in zip(field, exps, strict=True)
                if exp.config_id() in scored and scored[exp.config_id()].seeds == seeds]
    for e in sorted(entrants, key=_order(cfg)):
        score = (f"racing mean {e.mean:.1f} [{e.ci[0]:.1f}, {e.ci[1]:.1f}]" if len(seeds) > 1
                 else f"racing seed {seeds[0]:,}: {e.mean:.1f}")
        report(f"  trial {e.trial}: tuning value {e.tuning_value:.1f}, {score}")
    return entrants


def encode(race: Race) -> dict[str, Any]:
    return {"seeds": race.seeds, "maximize": race.maximize, "entrants": scoring.encode(race.entrants),
            **({"cut": scoring.encode(race.cut)} if race.cut else {})}


def decode(data: dict[str, Any] | None) -> Race | None:
    if data is None:
        return None
    return Race(data["seeds"], scoring.decode(Entrant, data["entrants"]), data.get("maximize", True),
                scoring.decode(Entrant, data.get("cut", [])))
