"""`harness.perf trial-mix`: what the sampler drew in finished `harness.perf tuning-power` studies, by the values of
one search dimension (`--dimension`, default the update schedule `train_freq,gradient_steps`).

Per study: its trials (pruned), trial 0's value (the study file's own configuration, the baseline), how many of the
sampler's trials took trial 0's value of the dimension (and how many of those the pruner stopped), and which value
the validated pick had. Pooled over the studies, per value of the dimension: trials the sampler drew (the enqueued
trials apart: trial 0 and the priors are the study file's, not the sampler's), the share the pruner stopped, the
completed trials' mean and best value, and how many of the studies' validated picks had it, with their mean
validated score. Read from the studies' journals and validation.json: nothing is trained.

Descriptive only. The trials are an optimiser's adaptive samples (TPE draws more where earlier trials did well), so
a pattern here is a hypothesis for a designed experiment (a protocol of harness.perf.power that changes one
factor, measured over sampler seeds), never evidence of a cause.
"""
from __future__ import annotations

import json
import statistics
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import optuna

Emit = Callable[[str], None]
DEFAULT_DIMENSION = "train_freq,gradient_steps"


@dataclass
class StudyMix:
    sampler_seed: int
    finished: int
    pruned: int
    trial0_value: float | None
    own_value: str | None
    """Trial 0's value of the dimension (as the study stores it)."""
    drawn_on_own: int
    pruned_on_own: int
    pick_trial: int | None
    pick_value: str | None
    pick_score: float | None
    drawn: list[tuple[str, str, float | None]] = field(default_factory=list)
    """The sampler's finished trials: (value of the dimension, "COMPLETE" or "PRUNED", objective value)."""


def load_study(study_dir: Path) -> optuna.Study:
    """The finished study in `study_dir`, from its journal (the storage harness.tune made it in)."""
    import optuna

    from harness.tuning.storage import make_storage

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.load_study(study_name=study_dir.name, storage=make_storage(study_dir, None))


def study_mix(study_dir: Path, sampler_seed: int, dimension: str) -> StudyMix:
    """One finished study's mix (its journal and validation.json)."""
    from optuna.trial import TrialState

    from harness.tuning import scoring, validation

    study = load_study(study_dir)
    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED))
    if dimension not in {k for t in trials for k in t.params}:
        from harness.common.errors import UserError

        raise UserError(f"--dimension {dimension!r} is not searched by {study_dir}; searched: "
                        f"{', '.join(sorted({k for t in trials for k in t.params}))}")
    by_number = {t.number: t for t in trials}
    trial0 = by_number.get(0)
    own = None if trial0 is None else _label(trial0.params.get(dimension))
    drawn = [(_label(t.params.get(dimension)), t.state.name, t.value) for t in trials
             if not (t.user_attrs.get("baseline") or t.user_attrs.get("enqueued"))]
    on_own = [d for d in drawn if own is not None and d[0] == own]
    verdict = validation.decode(scoring.read(study_dir / "validation.json")).verdict
    pick = verdict.tuned if verdict is not None else None
    picked = None if pick is None or pick.trial is None else by_number.get(pick.trial)
    return StudyMix(sampler_seed=sampler_seed, finished=len(trials),
                    pruned=sum(t.state == TrialState.PRUNED for t in trials),
                    trial0_value=None if trial0 is None else trial0.value, own_value=own,
                    drawn_on_own=len(on_own), pruned_on_own=sum(d[1] == "PRUNED" for d in on_own),
                    pick_trial=None if pick is None else pick.trial,
                    pick_value=None if picked is None else _label(picked.params.get(dimension)),
                    pick_score=None if pick is None else pick.mean, drawn=drawn)


def _label(value: object) -> str:
    return value if isinstance(value, str) else json.dumps(value)


@dataclass
class ValueMix:
    value: str
    drawn: int
    pruned: int
    completed: list[float]
    picks: list[float]


def pooled(studies: list[StudyMix]) -> list[ValueMix]:
    """Per value of the dimension over `studies`, most drawn first."""
    rows: dict[str, ValueMix] = {}
    for s in studies:
        for value, state, objective in s.drawn:
            row = rows.setdefault(value, ValueMix(value, 0, 0, [], []))
            row.drawn += 1
            row.pruned += state == "PRUNED"
            if state == "COMPLETE" and objective is not None:
                row.completed.append(float(objective))
        if s.pick_value is not None and s.pick_score is not None:
            rows.setdefault(s.pick_value, ValueMix(s.pick_value, 0, 0, [], [])).picks.append(s.pick_score)
    return sorted(rows.values(), key=lambda r: (-r.drawn, r.value))


def trial_mix_section(sampler_seeds: list[int], root: Path, emit: Emit, protocol: str | list[str] = "current",
                      dimension: str = DEFAULT_DIMENSION) -> list[StudyMix]:
    """The section over the finished studies of each protocol in `protocol` (one name or several, as
    --protocols gives them) at `sampler_seeds`: one row per (protocol, sampler seed), pooled per protocol."""
    from harness.perf.power import place

    protocols = [protocol] if isinstance(protocol, str) else list(protocol)
    found, missing = _read_studies(protocols, sampler_seeds, root, dimension)
    emit(f"## What the sampler drew, by {dimension} (harness.perf trial-mix)")
    emit("")
    emit(f"The finished `harness.perf tuning-power` studies of protocol{'s' if len(protocols) > 1 else ''} "
         f"{', '.join(f'`{n}`' for n in protocols)} in {place(root)}, read from their journals: nothing trained. "
         "*Drawn*: the sampler's finished trials (trial 0, the study file's own configuration, and the enqueued priors apart). "
         "Descriptive only: TPE draws more where earlier trials did well, so a pattern here is a hypothesis for a "
         "designed experiment, not evidence of a cause.")
    emit("")
    for line in missing:
        emit(line)
    if not found:
        return []
    emit("")
    emit(f"| protocol | sampler seed | trials (pruned) | trial 0's value | drawn on trial 0's {dimension} (pruned) | "
         f"pick's {dimension} (trial) | pick validated (on the study's validation seeds) |")
    emit("|---|---|---|---|---|---|---|")
    for name, s in found:
        t0 = "n/a" if s.trial0_value is None else f"{s.trial0_value:.1f}"
        score = "n/a" if s.pick_score is None else f"{s.pick_score:.1f}"
        emit(f"| {name} | {s.sampler_seed} | {s.finished} ({s.pruned}) | {t0} | {s.drawn_on_own} of {len(s.drawn)} "
             f"({s.pruned_on_own}) | {s.pick_value} ({s.pick_trial}) | {score} |")
    for name in protocols:
        studies = [s for n, s in found if n == name]
        if studies:
            _emit_pooled(name, studies, dimension, emit)
    return [s for _, s in found]


def _read_studies(protocols: list[str], sampler_seeds: list[int], root: Path,
                  dimension: str) -> tuple[list[tuple[str, StudyMix]], list[str]]:
    """Every finished study's mix, and a line per protocol naming the sampler seeds it has not finished. Read before
    anything is printed: a dimension no study searches is refused first."""
    from harness.perf.power import not_run_line, study_folder

    found: list[tuple[str, StudyMix]] = []
    missing: list[str] = []
    for name in protocols:
        absent = []
        for seed in sampler_seeds:
            out = study_folder(root, name, seed)
            if (out / "validation.json").is_file():
                found.append((name, study_mix(out, seed, dimension)))
            else:
                absent.append(seed)
        if absent:
            missing.append(not_run_line(name, absent, root))
    return found, missing


def _emit_pooled(name: str, studies: list[StudyMix], dimension: str, emit: Emit) -> None:
    """One protocol's studies pooled, per value of the dimension."""
    emit("")
    emit(f"`{name}` pooled over sampler seeds {', '.join(str(s.sampler_seed) for s in studies)}, per value of "
         f"{dimension} (trial 0's: {studies[0].own_value}):")
    emit("")
    emit("| value | drawn | share of drawn | pruned | completed: mean value | best value | picks | picks' mean "
         "validated |")
    emit("|---|---|---|---|---|---|---|---|")
    rows = pooled(studies)
    total = sum(r.drawn for r in rows) or 1
    for r in rows:
        mean = f"{statistics.fmean(r.completed):.1f}" if r.completed else "n/a"
        best = f"{max(r.completed):.1f}" if r.completed else "n/a"
        share = f"{r.pruned / r.drawn:.0%}" if r.drawn else "n/a"
        picks = f"{statistics.fmean(r.picks):.1f}" if r.picks else ""
        emit(f"| {r.value} | {r.drawn} | {r.drawn / total:.0%} | {r.pruned} ({share}) | {mean} | {best} | "
             f"{len(r.picks)} | {picks} |")
