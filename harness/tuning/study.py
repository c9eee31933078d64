"""An Optuna study for an experiment: its configuration, sampler, pruner, creating or joining it, recovering trials
left running by dead workers, the worker loop, and reading its trials back (complete trials, best first).

The study records its search space, objective and base experiment as study attributes; a process whose study file
says otherwise refuses to join.
"""
from __future__ import annotations

import json
import logging
import os
import socket
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import FrozenTrial, TrialState

from harness.common.errors import UserError
from harness.experiment.experiment import Experiment
from harness.tuning.objective import Objective
from harness.tuning.space import Param, decode
from harness.tuning.storage import describe_storage, make_storage

# Optuna flags long-standing features (heartbeat retry, multivariate TPE, the plots) as experimental on every use;
# the notice is for Optuna's users, not ours, and would break "one line" error output.
warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)

FINISHED = (TrialState.COMPLETE, TrialState.PRUNED)
"""Trials that count towards the budget."""


@dataclass
class TuneConfig:
    """Everything a tuning worker needs; picklable, so worker processes rebuild storage and sampler from it."""

    study_name: str
    """The study's name in its storage (default: the experiment's name)."""
    base: Experiment
    """The experiment every trial starts from (the study file, at the study's budget)."""
    params: list[Param]
    """The search space."""
    objective: Objective
    study_dir: Path
    """results/studies/<study>/: the journal file, trial run folders, the outputs."""
    storage_url: str | None = None
    """An Optuna storage URL, or None for the journal file in study_dir."""
    command: str = ""
    """The tune command line, password redacted; recorded in every trial's run folders."""
    sampler: str = "tpe"
    sampler_seed: int = 0
    pruner: str = "median"
    n_trials: int = 30
    seeds_per_trial: int = 3
    timeout: float | None = None
    startup_trials: int = 10
    """TPE: random trials before the sampler models the space."""
    prune_warmup: int | None = None
    """Env steps before which no trial is pruned (None: warmup_steps of the base experiment)."""
    prune_startup: int = 5
    """Median pruner: finished trials before any is pruned."""
    search_table: dict[str, Any] = field(default_factory=dict)
    """The [search] table as written: part of what the study is."""
    baseline: dict[str, Any] = field(default_factory=dict)
    """The study file's own value of every searched parameter (harness.tuning.baseline): trial 0."""
    file_budget: int | None = None
    """The study file's own total_timesteps (what `harness.train NAME` runs)."""
    full_budget: int | None = None
    """The study file's own total_timesteps when tuning used fewer: the baseline and the best tuned configuration
    are also validated there."""
    baseline_note: str = ""
    enqueued: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Configurations tried right after trial 0 (`[tune] enqueue`): a label ("claim") -> every searched value."""
    """Why there is no baseline trial, when the space cannot hold the study file's own configuration."""

    def attributes(self) -> dict[str, str]:
        """What a study is: joining it with anything else is refused."""
        base = self.base.to_dict()
        base.pop("description")
        return {"search_space": json.dumps(self.search_table, sort_keys=True),
                "objective": json.dumps(self.objective.__dict__, sort_keys=True),
                "base_experiment": json.dumps(base, sort_keys=True)}

    def storage(self) -> optuna.storages.BaseStorage:
        return make_storage(self.study_dir, self.storage_url)

    def describe_storage(self) -> str:
        return describe_storage(self.study_dir, self.storage_url)


def make_sampler(name: str, seed: int, startup_trials: int = 10) -> optuna.samplers.BaseSampler:
    """The sampler for a name of harness.tuning.settings.SAMPLERS (checked there). TPE is multivariate (the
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


def warmup_steps(exp: Experiment) -> int:
    """Env steps before which no trial is pruned: DQN's `learning_starts` plus one evaluation. A learner that has
    not started learning is not judged (rl-baselines3-zoo #344)."""
    return int(exp.hyperparams.get("learning_starts", 0)) + exp.eval_freq


def make_pruner(name: str, base: Experiment, warmup: int | None = None, startup: int = 5) -> optuna.pruners.BasePruner:
    """The pruner for a name of harness.tuning.settings.PRUNERS (checked there), never before the warm-up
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


def open_study(cfg: TuneConfig, *, create: bool = True, worker: int = 0) -> optuna.Study:
    """Create the study, or join it after checking it is the same study (direction, space, objective, base)."""
    storage = cfg.storage()
    pruner = make_pruner(cfg.pruner, cfg.base, cfg.prune_warmup, cfg.prune_startup)
    existing = optuna.get_all_study_names(storage)
    if cfg.study_name in existing:
        probe = optuna.load_study(study_name=cfg.study_name, storage=storage)
        seed = sampler_seed(cfg.sampler_seed, worker, len(probe.get_trials(deepcopy=False)))
        study = optuna.load_study(study_name=cfg.study_name, storage=storage, pruner=pruner,
                                  sampler=make_sampler(cfg.sampler, seed, cfg.startup_trials))
        check_same_study(study, cfg)
        return study
    sampler = make_sampler(cfg.sampler, sampler_seed(cfg.sampler_seed, worker, 0), cfg.startup_trials)
    if not create:
        raise UserError(f"no study {cfg.study_name!r} in {cfg.describe_storage()}; run without --report first")
    study = optuna.create_study(study_name=cfg.study_name, storage=storage, sampler=sampler, pruner=pruner,
                                direction=cfg.objective.direction,  # type: ignore[arg-type]  # checked by parse_objective
                                load_if_exists=True)
    for k, v in cfg.attributes().items():
        study.set_user_attr(k, v)
    study.set_user_attr("sampler", f"{cfg.sampler} (seed {cfg.sampler_seed} + worker index)")
    if not study.trials:  # trial 0: the study file's own configuration; then the priors ([tune] enqueue), once each
        from harness.tuning.baseline import optuna_params

        if cfg.baseline:
            study.enqueue_trial(optuna_params(cfg.params, cfg.baseline), user_attrs={"baseline": True})
        for label, values in cfg.enqueued.items():
            study.enqueue_trial(optuna_params(cfg.params, values), user_attrs={"enqueued": label})
    return study


def sampler_seed(seed: int, worker: int, trials_so_far: int) -> int:
    """The seed of worker `worker`'s sampler: `seed + worker` in a new study; in a study resumed with trials already
    in it, a different one for each resumption (else a resumed study's random trials repeat the first command's,
    draw for draw)."""
    if trials_so_far == 0:
        return seed + worker
    return (seed + worker + 1_000_003 * trials_so_far) % (2**32)


def check_same_study(study: optuna.Study, cfg: TuneConfig) -> None:
    direction = study.direction.name.lower()
    if direction != cfg.objective.direction:
        raise UserError(f"study {cfg.study_name!r} was created to {direction}, but the study file says "
                        f"{cfg.objective.direction}; use --fresh to start over or --study-name for a new study")
    stored = study.user_attrs
    for key, value in cfg.attributes().items():
        if key in stored and not same_attribute(key, stored[key], value):
            raise UserError(f"study {cfg.study_name!r} was created with a different {key.replace('_', ' ')}; "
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
        if cfg.study_name in optuna.get_all_study_names(storage):
            optuna.delete_study(study_name=cfg.study_name, storage=storage)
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
    heartbeat; RDB storages use Optuna's heartbeat instead, which also covers workers on other machines."""
    host = socket.gethostname()
    recovered = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        pid = t.user_attrs.get("pid")
        if t.user_attrs.get("host") != host or pid is None or pid_alive(int(pid)):
            continue
        study._storage.set_trial_user_attr(t._trial_id, "fail_reason", f"worker {host}:{pid} died mid-trial")
        study._storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
        kept = {k: v for k, v in t.user_attrs.items() if k not in ("host", "pid", "fail_reason")}  # e.g. baseline
        study.enqueue_trial(t.params, user_attrs={**kept, "retry_of": t.number}, skip_if_exists=False)
        recovered.append(t.number)
    return recovered


def finished_count(study: optuna.Study) -> int:
    return len(study.get_trials(deepcopy=False, states=FINISHED))


def complete_trials(study: optuna.Study) -> list[FrozenTrial]:
    """The COMPLETE trials, best first (by the study's direction)."""
    maximize = study.direction == optuna.study.StudyDirection.MAXIMIZE
    done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    return sorted(done, key=lambda t: float(t.value or 0.0), reverse=maximize)  # COMPLETE trials have values


def best_trials(study: optuna.Study, params: list[Param], k: int) -> list[tuple[FrozenTrial, dict[str, Any]]]:
    """The top k COMPLETE trials with distinct configurations, best first, with decoded hyperparameters."""
    out, seen = [], set()
    for t in complete_trials(study):
        key = json.dumps(t.params, sort_keys=True)
        if key not in seen:
            seen.add(key)
            out.append((t, decode(params, t.params)))
        if len(out) == k:
            break
    return out


class StopAfterFailures:
    """Stop a worker once failures reach `limit`: a study whose every trial diverges should end, not spin."""

    def __init__(self, limit: int):
        self.limit = limit

    def __call__(self, study: optuna.Study, trial: FrozenTrial) -> None:
        if real_failures(study) >= self.limit:
            study.stop()


def real_failures(study: optuna.Study) -> int:
    """FAIL trials that ran and failed (not those that did not run because the budget was taken)."""
    from harness.tuning.trial import BUDGET_REASON

    return sum(t.user_attrs.get("fail_reason") != BUDGET_REASON
               for t in study.get_trials(deepcopy=False, states=(TrialState.FAIL,)))


class _NotRunFilter(logging.Filter):
    """Optuna logs every FAIL with its traceback; a trial that did not run because the budget was taken is not a
    failure, and a successful study ends without a stack."""

    def filter(self, record: logging.LogRecord) -> bool:
        from harness.tuning.trial import BUDGET_REASON, NOT_RUN

        text = record.getMessage()
        return BUDGET_REASON not in text and not any(text.startswith(f"Trial {n} failed") for n in NOT_RUN)


def worker(cfg: TuneConfig, index: int = 0, say: Callable[[str], None] = print) -> None:
    """One tuning process: trials until the study has `n_trials` finished (all workers together) or the timeout.
    Each trial's seeds train in their own processes (harness.training.pool), so this one does not train.

    When the budget looks taken only because other workers' trials are RUNNING, this worker waits for them: a
    trial whose worker died (a stale heartbeat on an RDB storage, a dead PID on this host for the journal file) is
    failed and queued again, and this worker runs it, so the survivors reach `n_trials` with no second command."""
    from harness.tuning.trial import TrialFailed, make_objective

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    logging.getLogger("optuna.study._optimize").addFilter(_NotRunFilter())  # where Optuna logs failed trials
    study = open_study(cfg, worker=index)
    deadline = None if cfg.timeout is None else time.monotonic() + cfg.timeout
    waited_for: set[int] = set()
    while finished_count(study) < cfg.n_trials and not _too_many_failures(study, cfg):
        left = None if deadline is None else deadline - time.monotonic()
        if left is not None and left <= 0:
            return
        running = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
        queued = study.get_trials(deepcopy=False, states=(TrialState.WAITING,))
        if queued or finished_count(study) + len(running) < cfg.n_trials:  # room for a trial: run trials
            # stop once finished + running trials fill the budget: no worker starts a trial it cannot count, and
            # a trial that fails while running elsewhere brings this worker back through the loop above
            study.optimize(make_objective(cfg), timeout=left, catch=(TrialFailed,), gc_after_trial=True,
                           callbacks=[optuna.study.MaxTrialsCallback(cfg.n_trials,
                                                                     states=(*FINISHED, TrialState.RUNNING)),
                                      StopAfterFailures(max(10, cfg.n_trials))])
            continue
        # the budget is taken only by trials still RUNNING elsewhere: wait for them, fail the dead ones
        for t in running:
            if t.number not in waited_for:
                waited_for.add(t.number)
                say(f"worker {index}: {finished_count(study)}/{cfg.n_trials} trials finished; waiting for trial "
                    f"{t.number} (worker {t.user_attrs.get('host', '?')}:{t.user_attrs.get('pid', '?')}): "
                    f"{_stale_rule(cfg)}")
        time.sleep(_poll_seconds(cfg))
        _fail_dead(study, cfg, say)


def _too_many_failures(study: optuna.Study, cfg: TuneConfig) -> bool:
    return real_failures(study) >= max(10, cfg.n_trials)


def _stale_rule(cfg: TuneConfig) -> str:
    if cfg.storage_url is None:
        return "if its worker process is gone, the trial is failed and run again"
    from harness.tuning.storage import heartbeat_settings

    _, grace = heartbeat_settings()
    return f"if its heartbeat stops for {grace} s, the trial is failed and run again"


def _poll_seconds(cfg: TuneConfig) -> float:
    if cfg.storage_url is None:
        return 2.0
    from harness.tuning.storage import heartbeat_settings

    return float(heartbeat_settings()[0])


def _fail_dead(study: optuna.Study, cfg: TuneConfig, say: Callable[[str], None]) -> None:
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
