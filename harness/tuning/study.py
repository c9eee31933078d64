"""An Optuna study for a TuneConfig: its sampler and pruner, creating or joining it (refused when the stored study
is another), deleting it, failing trials left running by dead workers, and reading its trials back (complete
trials best first, the candidates for the race and validation, why a trial failed). Optuna's public API only.

The study records its search space, objective and base experiment as study attributes; a process whose study file
says otherwise refuses to join.
"""
from __future__ import annotations

import json
import os
import socket
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from harness.common.errors import UserError
from harness.experiment.experiment import Experiment
from harness.tuning import schedule
from harness.tuning.baseline import is_baseline, optuna_params
from harness.tuning.config import TuneConfig, warmup_steps
from harness.tuning.space import Param, decode
from harness.tuning.storage import journal_path

# Optuna flags long-standing features (heartbeat retry, multivariate TPE, the plots) as experimental on every use;
# the notice is for Optuna's users, not ours, and would break "one line" error output.
warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)

FINISHED = (TrialState.COMPLETE, TrialState.PRUNED)
"""Trials that count towards the budget."""
NOT_RUN = "not_run"
"""The user attribute of a trial that did not run because the study's budget was already taken (a value on the
trial, set by the worker that drew it): not a failure."""
LEGACY_NOT_RUN_REASON = "not run: the study's trial budget was already taken by earlier trials"
"""How studies made before the attribute existed said the same (their fail_reason)."""


def make_sampler(name: str, seed: int, startup_trials: int = 10) -> optuna.samplers.BaseSampler:
    """The sampler for a name of harness.tuning.config.SAMPLERS (checked there). TPE is multivariate (the
    parameters are modelled jointly: a learning rate that suits one architecture need not suit another) with the
    constant liar (parallel workers do not all sample where the running trials already are)."""
    if name == "tpe":  # both set explicitly: Optuna 5 changed their defaults
        return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True,
                                          n_startup_trials=startup_trials)
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if name == "qmc":
        return optuna.samplers.QMCSampler(seed=seed, scramble=True)
    raise ValueError(f"unknown sampler {name!r}")


def make_pruner(name: str, base: Experiment, warmup: int | None = None, startup: int = 5) -> optuna.pruners.BasePruner:
    """The pruner for a name of harness.tuning.config.PRUNERS (checked there), never before the warm-up
    (`warmup` env steps; None: warmup_steps(base))."""
    warmup = warmup_steps(base) if warmup is None else warmup
    if name == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=startup, n_warmup_steps=warmup)
    if name == "halving":
        return optuna.pruners.SuccessiveHalvingPruner(min_resource=max(warmup, 1))
    if name == "hyperband":
        return optuna.pruners.HyperbandPruner(min_resource=max(warmup, 1), max_resource=base.total_timesteps)
    if name == "none":
        return optuna.pruners.NopPruner()
    raise ValueError(f"unknown pruner {name!r}")


def no_study(cfg: TuneConfig) -> NoReturn:
    """`--report` of a study that is not in its storage: where its report is, if one is, and what makes it."""
    name = cfg.spec.name
    report = cfg.study_dir / "report.md"
    if report.is_file():  # a study whose report is here but not its journal (one published before journals were)
        raise UserError(f"no study {name!r} in {cfg.describe_storage()} (its journal is not in this folder); "
                        f"its report is {report}; `python -m harness.tune {name}` makes the study again in your "
                        "workspace")
    raise UserError(f"no study {name!r} in {cfg.describe_storage()}; run without --report first")


def open_study(cfg: TuneConfig, *, create: bool = True, worker: int = 0) -> optuna.Study:
    """Create the study, or join it after checking it is the same study (direction, space, objective, base).
    Its sampler and pruner keep to the in-order schedule of the window it was made with (harness.tuning.schedule;
    a study made before `[tune] window` existed keeps the free schedule it ran with)."""
    if not create and cfg.storage_url is None and not journal_path(cfg.study_dir).is_file():
        no_study(cfg)  # before opening the journal, which would leave an empty one (and its folder) behind
    storage, s, spec = cfg.storage(), cfg.settings, cfg.spec
    existing = optuna.get_all_study_names(storage)
    if spec.name in existing:
        probe = optuna.load_study(study_name=spec.name, storage=storage)
        attrs = made_attributes(probe)
        window = int(attrs.get("window", 0))
        sampler, pruner = sampler_and_pruner(cfg, window, worker, len(probe.get_trials(deepcopy=False)))
        study = optuna.load_study(study_name=spec.name, storage=storage, pruner=pruner, sampler=sampler)
        check_same_study(study, cfg)
        return study
    if not create:
        no_study(cfg)
    sampler, pruner = sampler_and_pruner(cfg, s.window, worker, 0)
    study = optuna.create_study(study_name=spec.name, storage=storage, sampler=sampler, pruner=pruner,
                                direction=spec.objective.direction,  # type: ignore[arg-type]  # checked by parse_objective
                                load_if_exists=True)
    if not study.trials:  # trial 0: the study file's own configuration; then the priors ([tune] enqueue), once each
        if spec.baseline:
            study.enqueue_trial(optuna_params(spec.params, spec.baseline), user_attrs={"baseline": True})
        for label, values in spec.enqueued.items():
            study.enqueue_trial(optuna_params(spec.params, values), user_attrs={"enqueued": label})
    # the attributes last, the window first and the search space after it: a worker that joins the study the moment
    # it appears waits for its search space (made_attributes), and then finds its window and first trials there
    attrs = cfg.attributes()
    for k in sorted(attrs, key=lambda k: k != "window"):
        study.set_user_attr(k, attrs[k])
    streams = (f"each trial's stream by SeedSequence; in order, window {s.window}" if s.window
               else "worker streams by SeedSequence")
    study.set_user_attr("sampler", f"{s.sampler} (seed {s.sampler_seed}; {streams})")
    return study


def made_attributes(study: optuna.Study, wait: float = 30.0) -> dict[str, Any]:
    """The study's attributes, once the process that created it has written them: a worker joining a study
    another machine created a moment ago waits for them (else it would take a new study for one made before
    `[tune] window` and join it on the free schedule). A study that never gets them is taken as it is."""
    deadline = time.monotonic() + wait
    attrs = study.user_attrs
    while "search_space" not in attrs and time.monotonic() < deadline:
        time.sleep(0.1)
        attrs = study.user_attrs
    return attrs


def sampler_and_pruner(cfg: TuneConfig, window: int, worker: int, trials_so_far: int
                       ) -> tuple[optuna.samplers.BaseSampler, optuna.pruners.BasePruner]:
    """The study's sampler and pruner: with a window, the in-order schedule's (each trial its own stream, its
    history fixed); without one, worker `worker`'s own stream (`sampler_seed`) over whatever has finished."""
    s = cfg.settings
    pruner = make_pruner(s.pruner, cfg.base, cfg.prune_warmup, s.prune_startup)
    if not window:
        return make_sampler(s.sampler, sampler_seed(s.sampler_seed, worker, trials_so_far), s.startup_trials), pruner
    return (schedule.InOrderSampler(lambda seed: make_sampler(s.sampler, seed, s.startup_trials), s.sampler_seed,
                                    window),
            schedule.InOrderPruner(pruner, window))


def sampler_seed(seed: int, worker: int, trials_so_far: int) -> int:
    """The seed of worker `worker`'s sampler, drawn by numpy's SeedSequence from (seed, worker, trials so far):
    each worker of a study draws its own stream, no two sampler seeds share one (with `seed + worker`, sampler
    seed 15's second worker drew exactly sampler seed 16's first worker's trials), and a study resumed with trials
    already in it draws new ones (else its random trials would repeat the first command's, draw for draw)."""
    return int(np.random.SeedSequence([seed, worker, trials_so_far]).generate_state(1)[0])


def check_same_study(study: optuna.Study, cfg: TuneConfig) -> None:
    direction = study.direction.name.lower()
    if direction != cfg.spec.objective.direction:
        raise UserError(f"study {cfg.spec.name!r} was created to {direction}, but the study file says "
                        f"{cfg.spec.objective.direction}; use --fresh to start over or --study-name for a new study")
    stored = study.user_attrs
    for key, value in cfg.attributes().items():
        if key in stored and not same_attribute(key, stored[key], value):
            raise UserError(f"study {cfg.spec.name!r} was created with a different {key.replace('_', ' ')}; "
                            "refusing to mix them (use --fresh, or --study-name for a new study)")


def same_attribute(key: str, stored: str, now: str) -> bool:
    """Whether a stored study attribute says what this command's does. A base experiment stored before a field
    was added (harness.experiment.experiment.ADDED_FIELDS) is the same experiment when the field is at the value
    that reproduces it: a study made before `total_episodes` existed is resumed, not refused."""
    if stored == now:
        return True
    if key != "base_experiment":
        return False
    from harness.experiment.experiment import ADDED_FIELDS

    old, new = json.loads(stored), json.loads(now)
    for field_name, default in ADDED_FIELDS.items():
        old.setdefault(field_name, default)
        new.setdefault(field_name, default)
    return bool(old == new)


def delete_study(cfg: TuneConfig) -> None:
    """The study (in an external storage) and its folder of outputs, gone."""
    import shutil

    if cfg.storage_url is not None:
        storage = cfg.storage()
        if cfg.spec.name in optuna.get_all_study_names(storage):
            optuna.delete_study(study_name=cfg.spec.name, storage=storage)
    if cfg.study_dir.exists():
        shutil.rmtree(cfg.study_dir)


def pid_alive(pid: int) -> bool:
    """Whether process `pid` on this host is running (a zombie, dead but not yet reaped by its parent, is not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state not in ("Z", "X")


def recover_zombies(study: optuna.Study) -> list[int]:
    """RUNNING trials whose worker (this host, recorded PID) is gone: mark FAIL and queue their parameters again,
    so a resumed study carries no zombie trials. Returns their numbers. For the journal storage, which has no
    heartbeat; RDB storages use Optuna's heartbeat instead, which also covers workers on other machines. Why the
    trial failed is told by `fail_reason` from its retry's `retry_of`."""
    host = socket.gethostname()
    recovered = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        pid = t.user_attrs.get("pid")
        if t.user_attrs.get("host") != host or pid is None or pid_alive(int(pid)):
            continue
        study.tell(t.number, state=TrialState.FAIL)
        kept = {k: v for k, v in t.user_attrs.items() if k not in ("host", "pid", "fail_reason")}  # e.g. baseline
        study.enqueue_trial(t.params, user_attrs={**kept, "retry_of": t.number}, skip_if_exists=False)
        recovered.append(t.number)
    return recovered


def trial_share(t: FrozenTrial, timesteps: int) -> float:
    """What a finished trial takes of a `[tune] budget = "steps"` budget: a complete trial one, a pruned one the
    share of `timesteps` it trained (its last reported evaluation's step; one when it reported none)."""
    if t.state != TrialState.PRUNED or not t.intermediate_values:
        return 1.0
    return min(1.0, max(t.intermediate_values) / timesteps)


def spent(trials: list[FrozenTrial], cfg: TuneConfig) -> float:
    """How much of the study's `[tune] trials` budget `trials` take: finished ones as `[tune] budget` counts them
    (trials: one each; steps: `trial_share`), RUNNING ones one each (a running trial may yet run to the end)."""
    total = 0.0
    for t in trials:
        if t.state == TrialState.RUNNING or (t.state in FINISHED and cfg.settings.budget == "trials"):
            total += 1.0
        elif t.state in FINISHED:
            total += trial_share(t, cfg.base.total_timesteps)
    return total


def budget_spent(study: optuna.Study, cfg: TuneConfig) -> float:
    """The study's finished trials as they count towards `[tune] trials` (see `spent`)."""
    return spent(study.get_trials(deepcopy=False, states=FINISHED), cfg)


def budget_taken(study: optuna.Study, cfg: TuneConfig, before: int | None = None) -> bool:
    """Whether finished and running trials (those numbered below `before`, if given) fill `[tune] trials`."""
    trials = study.get_trials(deepcopy=False, states=(*FINISHED, TrialState.RUNNING))
    if before is not None:
        trials = [t for t in trials if t.number < before]
    return spent(trials, cfg) >= cfg.settings.trials - 1e-9


def complete_trials(study: optuna.Study) -> list[FrozenTrial]:
    """The COMPLETE trials, best first (by the study's direction)."""
    maximize = study.direction == optuna.study.StudyDirection.MAXIMIZE
    done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    return sorted(done, key=lambda t: float(t.value or 0.0), reverse=maximize)  # COMPLETE trials have values


@dataclass(frozen=True)
class Candidate:
    """A trial's configuration, as the race and validation take it."""

    trial: int
    tuning_value: float | None
    """Its value in the study, on its own tuning seeds (None: a trial that did not complete)."""
    hyperparams: dict[str, Any]
    """Its searched values, decoded (dotted SB3 names)."""


def candidates(study: optuna.Study, params: list[Param], n: int) -> list[Candidate]:
    """The n best COMPLETE tuned trials with distinct configurations, best first (the baseline is never one)."""
    out: list[Candidate] = []
    seen: set[str] = set()
    for t in complete_trials(study):
        if len(out) >= n:
            break
        key = json.dumps(t.params, sort_keys=True)
        if key in seen:
            continue
        seen.add(key)
        if not is_baseline(t):
            out.append(Candidate(t.number, float(t.value or 0.0), decode(params, t.params)))
    return out


def baseline_trial(study: optuna.Study) -> Candidate | None:
    """The study file's own configuration as a trial (a retried baseline: the run that finished), if it was one."""
    trials = study.get_trials(deepcopy=False)
    own = next((t for t in trials if is_baseline(t) and t.state == TrialState.COMPLETE),
               next((t for t in trials if is_baseline(t)), None))
    return None if own is None else Candidate(own.number, own.value, {})


def is_not_run(t: FrozenTrial) -> bool:
    """A trial that did not run because the budget was taken by earlier trials (not a failure)."""
    return bool(t.user_attrs.get(NOT_RUN)) or t.user_attrs.get("fail_reason") == LEGACY_NOT_RUN_REASON


def fail_reason(t: FrozenTrial, trials: list[FrozenTrial]) -> str:
    """Why a FAIL trial failed, in words: its recorded reason, a worker that died (the trial was queued again), or
    an interruption (Ctrl-C or a stop while it ran: Optuna records no reason then)."""
    if "fail_reason" in t.user_attrs:
        return str(t.user_attrs["fail_reason"])
    retry = next((r.number for r in trials if r.user_attrs.get("retry_of") == t.number), None)
    if retry is not None:
        where = f"{t.user_attrs.get('host', '?')}:{t.user_attrs.get('pid', '?')}"
        return f"worker {where} died mid-trial (its configuration ran again as trial {retry})"
    return "interrupted (Ctrl-C or the command stopped while it ran); re-run the command to resume the study"


def fail_dead(study: optuna.Study, cfg: TuneConfig, say: Callable[[str], None] = print) -> None:
    """Fail (and queue again) the RUNNING trials whose worker is gone: Optuna's stale-heartbeat check on RDB
    storages (its RetryHeartbeatStaleTrialCallback queues the retry), the PID check on the journal file."""
    if cfg.storage_url is None:
        for n in recover_zombies(study):
            say(f"trial {n} was left running by a dead worker: failed, its parameters queued again")
        return
    before = {t.number for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))}
    optuna.storages.fail_stale_trials(study)
    after = {t.number for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))}
    for n in sorted(before - after):
        if study.get_trials(deepcopy=False)[n].state == TrialState.FAIL:
            say(f"trial {n}: no heartbeat for the grace period, its worker is gone: failed, queued again")
