"""Optuna studies for an experiment: storage, sampler, pruner, creating or joining a study, and the trial loop.

Storage: an embedded JournalStorage file under results/studies/<study>/ by default (Optuna's documented choice for
several processes on one machine; `optuna-dashboard results/studies/<study>/journal.log` opens it), or any Optuna
storage URL. The study records its search space, objective and base experiment as study attributes; a process
whose study file says otherwise refuses to join.
"""
from __future__ import annotations

import json
import os
import socket
import statistics
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import TrialState

from harness.config import Experiment
from harness.errors import UserError
from harness.objective import Objective
from harness.search import Param, apply_params, decode, sample
from harness.trial import TrialFailed, run_trial, trial_seeds, warmup_steps

# Optuna flags long-standing features (heartbeat retry, multivariate TPE, the plots) as experimental on every use;
# the notice is for Optuna's users, not ours, and would break "one line" error output.
warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)

SAMPLERS = ("tpe", "random", "qmc")
PRUNERS = ("median", "halving", "hyperband", "none")
FINISHED = (TrialState.COMPLETE, TrialState.PRUNED)


@dataclass
class TuneConfig:
    """Everything a tuning worker needs; picklable, so worker processes rebuild storage and sampler from it."""

    study_name: str
    base: Experiment
    params: list[Param]
    objective: Objective
    study_dir: Path
    storage_url: str | None = None
    command: str = ""  # the tune command line, password redacted; recorded in every trial's run folders
    sampler: str = "tpe"
    sampler_seed: int = 0
    pruner: str = "median"
    n_trials: int = 30
    seeds_per_trial: int = 3
    timeout: float | None = None
    search_table: dict[str, Any] = field(default_factory=dict)

    def attributes(self) -> dict[str, str]:
        """What a study is: joining it with anything else is refused."""
        base = self.base.to_dict()
        base.pop("description")
        return {"search_space": json.dumps(self.search_table, sort_keys=True),
                "objective": json.dumps(self.objective.__dict__, sort_keys=True),
                "base_experiment": json.dumps(base, sort_keys=True)}


def redact(url: str) -> str:
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # noqa: BLE001 - a URL sqlalchemy cannot parse is shown without anything after '@'
        return url.split("@")[-1] if "@" in url else url


def journal_path(study_dir: Path) -> Path:
    return Path(study_dir) / "journal.log"


def make_storage(cfg: TuneConfig):
    if cfg.storage_url is None:
        from optuna.storages import JournalStorage
        from optuna.storages.journal import JournalFileBackend, JournalFileOpenLock

        path = journal_path(cfg.study_dir)
        path.parent.mkdir(parents=True, exist_ok=True)
        return JournalStorage(JournalFileBackend(str(path), lock_obj=JournalFileOpenLock(str(path))))
    return rdb_storage(cfg.storage_url)


def heartbeat_settings() -> tuple[int, int]:
    """(heartbeat_interval, grace_period) in seconds. A live worker beats every 10 s; a trial is declared stale
    only after 120 s without one, so a busy but live trial is never failed. HARNESS_HEARTBEAT="interval,grace"
    overrides (the crash tests use short ones)."""
    text = os.environ.get("HARNESS_HEARTBEAT")
    if not text:
        return 10, 120
    try:
        interval, grace = (int(x) for x in text.split(","))
    except ValueError:
        raise UserError(f"HARNESS_HEARTBEAT must be 'interval,grace' in seconds, got {text!r}") from None
    if interval < 1 or grace <= interval:
        raise UserError(f"HARNESS_HEARTBEAT needs interval >= 1 and grace > interval, got {text!r}")
    return interval, grace


CONNECT_TIMEOUT = 10  # seconds; a server that does not answer is reported well within 15 s


def rdb_storage(url: str) -> optuna.storages.RDBStorage:
    """An RDB storage (PostgreSQL, MySQL, SQLite) with Optuna's heartbeat: a trial whose worker died is marked FAIL
    once its heartbeat is stale and queued again (RetryHeartbeatStaleTrialCallback). Connection problems become
    one line naming the problem, with the password redacted."""
    if "://" not in url:
        raise UserError(f"--storage {redact(url)!r} is not a storage URL (e.g. sqlite:///study.db, "
                        "postgresql+psycopg2://user@host/db); leave it out for the embedded journal file")
    interval, grace = heartbeat_settings()
    engine_kwargs = {}
    if url.startswith("postgresql"):
        engine_kwargs = {"connect_args": {"connect_timeout": CONNECT_TIMEOUT}, "pool_pre_ping": True}
    try:
        return optuna.storages.RDBStorage(
            url, engine_kwargs=engine_kwargs, heartbeat_interval=interval, grace_period=grace,
            heartbeat_stale_trial_callback=optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=3))
    except Exception as exc:  # noqa: BLE001 - driver and server errors become one line, never a traceback
        raise UserError(f"cannot open storage {redact(url)}: {storage_problem(exc, url)}") from None


def storage_problem(exc: Exception, url: str) -> str:
    """What went wrong opening a storage, in words, with any secret scrubbed."""
    text = " ".join(str(exc).split())
    low = text.lower()
    if (isinstance(exc, ModuleNotFoundError) or "no module named" in low or "can't load plugin" in low
            or "failed to import db access module" in low):
        driver = url.split("://")[0]
        return f"missing database driver for {driver}; install it (psycopg2-binary, the project's own, is for postgresql+psycopg2)"
    if "password authentication failed" in low or "no password supplied" in low:
        return "authentication failed: wrong user or password (the password may come from the URL, PGPASSWORD or ~/.pgpass)"
    if "does not exist" in low and "database" in low:
        return "the database does not exist; create it first (e.g. createdb)"
    if "connection refused" in low or "could not connect" in low or "timeout expired" in low or "timed out" in low:
        return "server unreachable (connection refused or timed out); is it running, and is the host/port right?"
    first = text.split(" (Background on this error")[0]
    return _scrub(first, url)


def _scrub(text: str, url: str) -> str:
    try:
        from sqlalchemy.engine import make_url

        password = make_url(url).password
    except Exception:  # noqa: BLE001
        password = None
    text = text.replace(url, redact(url))
    return text.replace(password, "***") if password else text


def make_sampler(name: str, seed: int) -> optuna.samplers.BaseSampler:
    if name == "tpe":  # both set explicitly: Optuna 5 changed their defaults
        return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True)
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if name == "qmc":
        return optuna.samplers.QMCSampler(seed=seed, scramble=True)
    raise UserError(f"unknown sampler {name!r}; allowed: {', '.join(SAMPLERS)}")


def make_pruner(name: str, base: Experiment) -> optuna.pruners.BasePruner:
    warmup = warmup_steps(base)
    if name == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=warmup)
    if name == "halving":
        return optuna.pruners.SuccessiveHalvingPruner(min_resource=max(warmup, 1))
    if name == "hyperband":
        return optuna.pruners.HyperbandPruner(min_resource=max(warmup, 1), max_resource=base.total_timesteps)
    if name == "none":
        return optuna.pruners.NopPruner()
    raise UserError(f"unknown pruner {name!r}; allowed: {', '.join(PRUNERS)}")


def open_study(cfg: TuneConfig, *, create: bool = True, worker: int = 0) -> optuna.Study:
    """Create the study, or join it after checking it is the same study (direction, space, objective, base)."""
    storage = make_storage(cfg)
    sampler = make_sampler(cfg.sampler, cfg.sampler_seed + worker)
    pruner = make_pruner(cfg.pruner, cfg.base)
    existing = optuna.get_all_study_names(storage)
    if cfg.study_name in existing:
        study = optuna.load_study(study_name=cfg.study_name, storage=storage, sampler=sampler, pruner=pruner)
        check_same_study(study, cfg)
        return study
    if not create:
        raise UserError(f"no study {cfg.study_name!r} in {describe_storage(cfg)}; run without --report first")
    study = optuna.create_study(study_name=cfg.study_name, storage=storage, sampler=sampler, pruner=pruner,
                                direction=cfg.objective.direction, load_if_exists=True)
    for k, v in cfg.attributes().items():
        study.set_user_attr(k, v)
    study.set_user_attr("sampler", f"{cfg.sampler} (seed {cfg.sampler_seed} + worker index)")
    return study


def check_same_study(study: optuna.Study, cfg: TuneConfig) -> None:
    direction = study.direction.name.lower()
    if direction != cfg.objective.direction:
        raise UserError(f"study {cfg.study_name!r} was created to {direction}, but the study file says "
                        f"{cfg.objective.direction}; use --fresh to start over or --study-name for a new study")
    stored = study.user_attrs
    for key, value in cfg.attributes().items():
        if key in stored and stored[key] != value:
            raise UserError(f"study {cfg.study_name!r} was created with a different {key.replace('_', ' ')}; "
                            "refusing to mix them (use --fresh, or --study-name for a new study)")


def describe_storage(cfg: TuneConfig) -> str:
    return redact(cfg.storage_url) if cfg.storage_url else str(journal_path(cfg.study_dir))


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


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
        study.enqueue_trial(t.params, user_attrs={"retry_of": t.number}, skip_if_exists=False)
        recovered.append(t.number)
    return recovered


class BudgetReached(TrialFailed):
    """Raised by a trial that started after the study's budget was already taken by earlier trials."""


BUDGET_REASON = "not run: the study's trial budget was already taken by earlier trials"


def make_objective(cfg: TuneConfig):
    def objective(trial: optuna.Trial) -> float:
        trial.set_user_attr("host", socket.gethostname())
        trial.set_user_attr("pid", os.getpid())
        # MaxTrialsCallback checks after a trial, so concurrent workers can each start one too many. A trial whose
        # predecessors (finished or still running) already fill the budget does not run: --trials stays exact.
        earlier = [t for t in trial.study.get_trials(deepcopy=False, states=(*FINISHED, TrialState.RUNNING))
                   if t.number < trial.number]
        if len(earlier) >= cfg.n_trials:
            trial.set_user_attr("fail_reason", BUDGET_REASON)
            trial.study.stop()
            raise BudgetReached(BUDGET_REASON)
        values = sample(trial, cfg.params)
        exp = apply_params(cfg.base, values)
        seeds = trial_seeds(cfg.study_name, trial.number, cfg.seeds_per_trial)
        trial.set_user_attr("seeds", seeds)
        trial.set_user_attr("config_id", exp.config_id())
        try:
            per_seed = run_trial(trial, exp, seeds, cfg.study_dir / "trials" / f"trial_{trial.number:04d}",
                                 cfg.objective, command=cfg.command)
        except TrialFailed as exc:
            trial.set_user_attr("fail_reason", str(exc))
            raise
        trial.set_user_attr("seed_values", per_seed)
        return statistics.fmean(per_seed)

    return objective


class StopAfterFailures:
    """Stop a worker once failures reach `limit`: a study whose every trial diverges should end, not spin."""

    def __init__(self, limit: int):
        self.limit = limit

    def __call__(self, study: optuna.Study, trial) -> None:
        if len(study.get_trials(deepcopy=False, states=(TrialState.FAIL,))) >= self.limit:
            study.stop()


def worker(cfg: TuneConfig, index: int = 0) -> None:
    """One tuning process: trials until the study has `n_trials` finished (all workers together) or the timeout."""
    import torch

    torch.set_num_threads(1)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = open_study(cfg, worker=index)
    if len(study.get_trials(deepcopy=False, states=FINISHED)) >= cfg.n_trials:
        return
    study.optimize(make_objective(cfg), timeout=cfg.timeout, catch=(TrialFailed,), gc_after_trial=True,
                   callbacks=[optuna.study.MaxTrialsCallback(cfg.n_trials, states=FINISHED),
                              StopAfterFailures(max(10, cfg.n_trials))])


def best_trials(study: optuna.Study, params: list[Param], k: int) -> list[tuple[optuna.trial.FrozenTrial, dict]]:
    """The top k COMPLETE trials with distinct configurations, best first, with decoded hyperparameters."""
    maximize = study.direction == optuna.study.StudyDirection.MAXIMIZE
    done = sorted(study.get_trials(states=(TrialState.COMPLETE,)), key=lambda t: t.value, reverse=maximize)
    out, seen = [], set()
    for t in done:
        key = json.dumps(t.params, sort_keys=True)
        if key not in seen:
            seen.add(key)
            out.append((t, decode(params, t.params)))
        if len(out) == k:
            break
    return out
