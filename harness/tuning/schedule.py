"""The in-order schedule (`[tune] window`): a study that is a function of its sampler seed, not of which worker
finishes first.

With several workers, what TPE draws for a trial depends on which trials have finished when it is asked, and what
the median pruner decides at a step depends on which have finished by then: two runs of one study at one sampler
seed draw different trials (a fresh clone's `make run` crowned another trial than the committed study). With a
window of W, trial n is shown a fixed history instead:

- it starts only when every trial numbered n - W or lower has finished (complete, pruned or failed), and every
  trial between has drawn its configuration; the worker waits until then;
- its sampler sees exactly those finished trials, the ones between as running (TPE's constant liar: their
  configurations, no values), nothing newer, and draws from a random stream of its own (the sampler seed and the
  trial's number, not the worker's);
- its pruner sees exactly those finished trials.

So a study draws the same trials, prunes them at the same steps and picks the same configuration whatever the
number of workers (one, two, or a cluster's) and whatever their speed, on one machine (a run repeats bit for bit
on one CPU type, not across them). The cost: a worker idles while a trial W numbers back is still running; W at
least the workers in all keeps that rare. Optuna's own samplers and pruners do the work, each handed a view of the
study that holds only that history.
"""
from __future__ import annotations

import copy
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import optuna
from optuna.distributions import BaseDistribution
from optuna.trial import FrozenTrial, TrialState

DONE = (TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL)
DRAWN = "config_id"
"""The user attribute a trial sets once its configuration is drawn (harness.tuning.trial.train_trial)."""


def trial_seed(sampler_seed: int, number: int) -> int:
    """The random stream of trial `number`'s sampler: numpy's SeedSequence of (sampler seed, trial number)."""
    return int(np.random.SeedSequence([sampler_seed, number]).generate_state(1)[0])


def ready(trials: Sequence[FrozenTrial], number: int, window: int) -> bool:
    """Whether trial `number` may start: every trial up to number - window finished, every one between drawn."""
    for t in trials:
        if t.number <= number - window and t.state not in DONE:
            return False
        if number - window < t.number < number and t.state not in DONE and DRAWN not in t.user_attrs:
            return False
    return True


def as_running(t: FrozenTrial) -> FrozenTrial:
    """A trial as it looked while it ran: its configuration, no value, no evaluations."""
    c = copy.copy(t)
    c.state, c._values, c.datetime_complete, c.intermediate_values = TrialState.RUNNING, None, None, {}
    return c


def history(trials: Sequence[FrozenTrial], number: int, window: int) -> list[FrozenTrial]:
    """What trial `number`'s sampler sees: the trials up to number - window as they are, the ones between as
    running (failed ones left out), and trial `number` itself."""
    seen = []
    for t in trials:
        if t.number <= number - window or t.number == number:
            seen.append(t)
        elif t.number < number and t.state != TrialState.FAIL:
            seen.append(as_running(t))
    return seen


class StudyView:
    """A study as one trial is shown it: `get_trials` returns a fixed history; everything else is the study's."""

    def __init__(self, study: optuna.Study, trials: list[FrozenTrial]):
        self._view_study, self._view_trials = study, trials

    def get_trials(self, deepcopy: bool = True, states: Any = None) -> list[FrozenTrial]:
        return [t for t in self._view_trials if states is None or t.state in states]

    def _get_trials(self, deepcopy: bool = True, states: Any = None, use_cache: bool = False) -> list[FrozenTrial]:
        return self.get_trials(states=states)

    @property
    def trials(self) -> list[FrozenTrial]:
        return self.get_trials()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._view_study, name)


def view(study: optuna.Study, number: int, window: int, *, finished_only: bool = False) -> StudyView:
    """Trial `number`'s view of `study` (`finished_only`: the pruner's, the finished trials up to number - window)."""
    trials = study.get_trials(deepcopy=False)
    if finished_only:
        return StudyView(study, [t for t in trials if t.number <= number - window])
    return StudyView(study, history(trials, number, window))


def wait_turn(study: optuna.Study, number: int, window: int, *, poll: float = 0.2,
              idle: Callable[[], object] | None = None, idle_every: float = 10.0) -> float:
    """Block until trial `number` may start (`ready`); returns the seconds waited. `idle` runs every `idle_every`
    seconds of waiting (failing trials whose worker died, so a dead worker cannot stall the study)."""
    start = last = time.monotonic()
    while not ready(study.get_trials(deepcopy=False), number, window):
        time.sleep(poll)
        if idle is not None and time.monotonic() - last >= idle_every:
            idle()
            last = time.monotonic()
    return time.monotonic() - start


class InOrderSampler(optuna.samplers.BaseSampler):
    """A sampler (made by `make(seed)`, e.g. multivariate TPE) that draws trial n from its history alone, with a
    stream of its own: `make(trial_seed(sampler_seed, n))`."""

    def __init__(self, make: Callable[[int], optuna.samplers.BaseSampler], sampler_seed: int, window: int):
        self.make, self.sampler_seed, self.window = make, sampler_seed, window
        self._by_trial: dict[int, optuna.samplers.BaseSampler] = {}

    def _for(self, number: int) -> optuna.samplers.BaseSampler:
        if number not in self._by_trial:
            self._by_trial = {number: self.make(trial_seed(self.sampler_seed, number))}  # one trial at a time
        return self._by_trial[number]

    def _view(self, study: optuna.Study, trial: FrozenTrial) -> StudyView:
        return view(study, trial.number, self.window)

    def infer_relative_search_space(self, study: optuna.Study, trial: FrozenTrial) -> dict[str, BaseDistribution]:
        return self._for(trial.number).infer_relative_search_space(self._view(study, trial), trial)  # type: ignore[arg-type]

    def sample_relative(self, study: optuna.Study, trial: FrozenTrial,
                        search_space: dict[str, BaseDistribution]) -> dict[str, Any]:
        return self._for(trial.number).sample_relative(self._view(study, trial), trial, search_space)  # type: ignore[arg-type]

    def sample_independent(self, study: optuna.Study, trial: FrozenTrial, param_name: str,
                           param_distribution: BaseDistribution) -> Any:
        return self._for(trial.number).sample_independent(self._view(study, trial), trial,  # type: ignore[arg-type]
                                                          param_name, param_distribution)

    def before_trial(self, study: optuna.Study, trial: FrozenTrial) -> None:
        self._for(trial.number).before_trial(study, trial)

    def after_trial(self, study: optuna.Study, trial: FrozenTrial, state: TrialState,
                    values: Sequence[float] | None) -> None:
        self._for(trial.number).after_trial(study, trial, state, values)


class InOrderPruner(optuna.pruners.BasePruner):
    """A pruner (e.g. the median pruner) that judges trial n against its history's finished trials alone."""

    def __init__(self, inner: optuna.pruners.BasePruner, window: int):
        self.inner, self.window = inner, window

    def prune(self, study: optuna.Study, trial: FrozenTrial) -> bool:
        return self.inner.prune(view(study, trial.number, self.window, finished_only=True), trial)  # type: ignore[arg-type]
