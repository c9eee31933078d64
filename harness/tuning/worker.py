"""One tuning process: Optuna's optimize loop over `train_trial` until the study has its budget of finished trials
(all workers together) or the timeout; the budget and failure callbacks; waiting for trials still running
elsewhere and failing those whose worker died.

A trial whose predecessors (finished or still running) already fill the budget does not run: it is marked with the
`not_run` attribute (a value on the trial, harness.tuning.study.NOT_RUN) and ends as FAIL, which Optuna does not
count as finished; the worker then stops. Optuna's log lines for such a trial are dropped by their exception type.
"""
from __future__ import annotations

import gc
import logging
import os
import socket
import time
from collections.abc import Callable

import optuna
from optuna.trial import FrozenTrial, TrialState

from harness.tuning.config import TuneConfig
from harness.tuning.storage import heartbeat_settings
from harness.tuning.study import (
    FINISHED,
    LEGACY_NOT_RUN_REASON,
    NOT_RUN,
    budget_spent,
    budget_taken,
    fail_dead,
    is_not_run,
    open_study,
)
from harness.tuning.trial import TrialFailed, train_trial


class NotRun(Exception):
    """Raised by a trial that started after the study's budget was already taken by earlier trials."""


def real_failures(study: optuna.Study) -> int:
    """FAIL trials that ran and failed (not those that did not run because the budget was taken)."""
    return sum(not is_not_run(t) for t in study.get_trials(deepcopy=False, states=(TrialState.FAIL,)))


def objective(cfg: TuneConfig) -> Callable[[optuna.Trial], float]:
    """The function Optuna optimises: one trial of `cfg`, unless the budget is already taken."""
    def run(trial: optuna.Trial) -> float:
        trial.set_user_attr("host", socket.gethostname())
        trial.set_user_attr("pid", os.getpid())
        # the budget is checked after a trial, so concurrent workers can each start one too many. A trial whose
        # predecessors (finished or still running) already fill the budget does not run: --trials stays exact.
        if budget_taken(trial.study, cfg, before=trial.number):
            trial.set_user_attr(NOT_RUN, True)
            trial.set_user_attr("fail_reason", LEGACY_NOT_RUN_REASON)
            trial.study.stop()
            raise NotRun(LEGACY_NOT_RUN_REASON)
        return train_trial(trial, cfg)

    return run


class StopAtBudget:
    """Stop a worker once finished and running trials fill the budget (`[tune] budget` counts them): Optuna's
    MaxTrialsCallback, counting a pruned trial as `[tune] budget` says."""

    def __init__(self, cfg: TuneConfig):
        self.cfg = cfg

    def __call__(self, study: optuna.Study, trial: FrozenTrial) -> None:
        if budget_taken(study, self.cfg):
            study.stop()


class StopAfterFailures:
    """Stop a worker once failures reach `limit`: a study whose every trial diverges should end, not spin."""

    def __init__(self, limit: int):
        self.limit = limit

    def __call__(self, study: optuna.Study, trial: FrozenTrial) -> None:
        if real_failures(study) >= self.limit:
            study.stop()


class _NotRunFilter(logging.Filter):
    """Optuna logs every FAIL with its exception; a trial that did not run because the budget was taken is not a
    failure, so its record (told by the exception's type) is dropped, as is the "failed with value None" line that
    follows every failure (the reason is on the line before, and on the trial). So is an interrupted trial's
    traceback: Ctrl-C is not a failure to explain (the command says "interrupted", the report "interrupted")."""

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        return (not isinstance(exc, NotRun | KeyboardInterrupt)
                and not record.getMessage().endswith("failed with value None."))


def worker_process(cfg: TuneConfig, index: int = 0) -> None:
    """A tuning process's main (`harness.tune` starts one per worker): `worker`, with Ctrl-C or SIGTERM ending it
    quietly with status 130 (its trial is failed as interrupted; the command says "interrupted" once)."""
    from harness.common.processes import child_ready

    try:
        child_ready()
        worker(cfg, index)
    except KeyboardInterrupt:
        raise SystemExit(130) from None


def worker(cfg: TuneConfig, index: int = 0, say: Callable[[str], None] = print) -> None:
    """One tuning process: trials until the study has `trials` finished (all workers together) or the timeout.
    A trial of one seed (make run's) trains in this process; a trial of several trains them in lock-step, each in a
    process of harness.training.pool (harness.tuning.trial).

    When the budget looks taken only because other workers' trials are RUNNING, this worker waits for them: a
    trial whose worker died (a stale heartbeat on an RDB storage, a dead PID on this host for the journal file) is
    failed and queued again, and this worker runs it, so the survivors reach `trials` with no second command."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    logging.getLogger("optuna.study._optimize").addFilter(_NotRunFilter())  # where Optuna logs failed trials
    study = open_study(cfg, worker=index)
    # Optuna's gc_after_trial (_trials) frees what a trial left in reference cycles, but a full collection walks
    # every object: with torch and SB3 imported, ~340,000 of them, 0.26 s a trial (and more in a process forked
    # from a bigger one). What exists now (modules, the config, the study) lives as long as the worker, so it is
    # moved out of the collector's sight while the trials run (gc.freeze: not walked, not collected); each trial's
    # collection then walks only what came after. Unfrozen at the end, for a worker run inside another command,
    # unless that command had frozen objects itself (gc.unfreeze cannot tell ours from its).
    frozen_before = gc.get_freeze_count()
    gc.collect()
    gc.freeze()
    try:
        _trials(study, cfg, index, say)
    finally:
        if not frozen_before:
            gc.unfreeze()


def _trials(study: optuna.Study, cfg: TuneConfig, index: int, say: Callable[[str], None]) -> None:
    budget = cfg.settings.trials
    deadline = None if cfg.settings.timeout is None else time.monotonic() + cfg.settings.timeout
    waited_for: set[int] = set()
    while budget_spent(study, cfg) < budget - 1e-9 and real_failures(study) < max(10, budget):
        left = None if deadline is None else deadline - time.monotonic()
        if left is not None and left <= 0:
            return
        running = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
        queued = study.get_trials(deepcopy=False, states=(TrialState.WAITING,))
        if queued or not budget_taken(study, cfg):  # room for a trial: run trials
            # stop once finished + running trials fill the budget: no worker starts a trial it cannot count, and
            # a trial that fails while running elsewhere brings this worker back through the loop above
            study.optimize(objective(cfg), timeout=left, catch=(TrialFailed, NotRun), gc_after_trial=True,
                           callbacks=[StopAtBudget(cfg), StopAfterFailures(max(10, budget))])
            continue
        # the budget is taken only by trials still RUNNING elsewhere: wait for them, fail the dead ones
        for t in running:
            if t.number not in waited_for:
                waited_for.add(t.number)
                say(f"worker {index}: {budget_text(study, cfg)}; waiting for trial "
                    f"{t.number} (worker {t.user_attrs.get('host', '?')}:{t.user_attrs.get('pid', '?')}): "
                    f"{_stale_rule(cfg)}")
        time.sleep(2.0 if cfg.storage_url is None else float(heartbeat_settings()[0]))
        fail_dead(study, cfg, say)


def budget_text(study: optuna.Study, cfg: TuneConfig) -> str:
    """How far the study is through its budget, in words: "12/32 trials finished" (with `[tune] budget = "steps"`,
    the finished trials and the full runs' worth of env steps they took)."""
    n = len(study.get_trials(deepcopy=False, states=FINISHED))
    if cfg.settings.budget == "trials":
        return f"{n}/{cfg.settings.trials} trials finished"
    return (f"{n} trials finished, {budget_spent(study, cfg):.1f}/{cfg.settings.trials} full runs' worth of env "
            "steps")


def _stale_rule(cfg: TuneConfig) -> str:
    if cfg.storage_url is None:
        return "if its worker process is gone, the trial is failed and run again"
    return f"if its heartbeat stops for {heartbeat_settings()[1]} s, the trial is failed and run again"
